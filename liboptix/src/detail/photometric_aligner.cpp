// Inverse-compositional photometric homography alignment on a small pyramid (photometric_aligner.hpp).
#include "detail/photometric_aligner.hpp"

#include <opencv2/imgproc.hpp>

#include <Eigen/Dense>

#include <algorithm>
#include <cmath>
#include <cstddef>
#include <cstdint>
#include <cstring>
#include <limits>
#include <stdexcept>
#include <vector>

namespace optix::detail {

namespace {

// Level 0 (the dense, accurate refinement) keeps the full-resolution normalization of session 1 unchanged:
// Smoothed image divided by its local mean (normalized convolution inside the valid mask), times 100. The
// illumination of a ring light falls off smoothly over the image (vignetting) and is fixed to the camera, not the
// floor; after the division each pixel depends on the floor's reflectance pattern only, so the photometric error
// of a correct alignment is zero again. Lighting flicker (a global gain) cancels as well.
// The normalization's denominator (the valid mask's two box passes), once per mask and radius.
void PrepareDenominator(const cv::Mat& valid_mask, int radius_px, NormalizeWorkspace* w) {
  if (w->den_source == valid_mask.data && w->den_size == valid_mask.size() && w->den_radius == radius_px) return;
  const cv::Size box(2 * radius_px + 1, 2 * radius_px + 1);
  valid_mask.convertTo(w->mask_f, CV_32F, 1.0 / 255.0);
  w->mask_f.copyTo(w->den);
  for (int pass = 0; pass < 2; ++pass)
    cv::boxFilter(w->den, w->den, CV_32F, box, cv::Point(-1, -1), true, cv::BORDER_CONSTANT);
  w->den_source = valid_mask.data;
  w->den_size = valid_mask.size();
  w->den_radius = radius_px;
  w->levels.reserve(static_cast<std::size_t>(valid_mask.total() / 64 + 1));
}

// The level-0 local mean, num / den where the denominator is usable (else 0; written so that it vectorizes: the
// division never sees a denominator it would not use).
inline float NormalizedLocalMean(float n, float d) {
  const bool usable = d > 0.05f;
  const float q = n / (usable ? d : 1.0f);
  return usable ? q : 0.0f;
}

// Normalize's output: 100 * smooth / local mean where the local mean is usable (in (1, bright)) and the pixel is
// not saturated, else -1, the local mean (NormalizedLocalMean of num over den) formed pixel by pixel. kExcluded:
// den is *out itself (the excluded region's denominator, read at each pixel before the pixel is written: one
// pointer, so the loop still vectorizes), and a valid pixel outside the weights (an excluded one) has local mean 0;
// else den is the valid mask's (cached) and every pixel is counted.
template <bool kExcluded>
void NormalizedOutput(const cv::Mat& smooth, const cv::Mat& image, const cv::Mat& num, const cv::Mat& den,
                      const cv::Mat& valid_mask, const cv::Mat& weight, float bright, int saturation_level,
                      cv::Mat* out) {
  for (int v = 0; v < out->rows; ++v) {
    const float* ps = smooth.ptr<float>(v);
    const float* pn = num.ptr<float>(v);
    const unsigned char* pi = image.ptr<unsigned char>(v);
    float* po = out->ptr<float>(v);
    const float* pd = kExcluded ? po : den.ptr<float>(v);
    const unsigned char* pm = valid_mask.ptr<unsigned char>(v);
    const float* pw = weight.ptr<float>(v);
    for (int u = 0; u < out->cols; ++u) {
      float l = NormalizedLocalMean(pn[u], pd[u]);
      if (kExcluded) l = pw[u] > 0.0f || pm[u] == 0 ? l : 0.0f;
      const bool usable = l > 1.0f && l < bright && pi[u] < saturation_level;
      const float q = 100.0f * ps[u] / (usable ? l : 1.0f);
      po[u] = usable ? q : -1.0f;
    }
  }
}

// excluded (SetExcludedRegion: content fixed in the image, e.g. a drape; non-zero = excluded, 1/2^shift of the
// image size; empty = none) is left out of the local mean: a dark drape inside the window would lower the local
// mean of the floor pixels next to it by a factor fixed in the image, which the floor moving under it then carries
// as a fixed-in-image intensity pattern that biases the alignment toward the drape's edge staying put (a zoom /
// motion bias of ~3e-4 on a low-contrast floor moving across the edge: tests/test_static_region_mask.cpp). Its
// pixels are marked unusable (-1), like hot spots. An empty excluded region gives the unmasked result exactly.
// Saturated pixels (image >= saturation_level) are marked -1 as well: the level-0 alignment and the dense set's
// selection skip both, so they test the normalized image alone (a sample reads one image instead of two).
void Normalize(const cv::Mat& image, const cv::Mat& valid_mask, double sigma, int radius_px, int saturation_level,
               NormalizeWorkspace* w, cv::Mat* out, const cv::Mat& excluded, int shift) {
  image.convertTo(w->as_float, CV_32F);
  cv::Mat& smooth = w->as_float;  // smoothed in place
  if (sigma > 0.0) {
    const int r = std::max(1, static_cast<int>(std::ceil(3.0 * sigma)));
    cv::GaussianBlur(smooth, smooth, cv::Size(2 * r + 1, 2 * r + 1), sigma, sigma, cv::BORDER_REPLICATE);
  }
  if (radius_px <= 0) {
    smooth.copyTo(*out);
    for (int v = 0; v < out->rows; ++v) {
      const unsigned char* pi = image.ptr<unsigned char>(v);
      float* po = out->ptr<float>(v);
      for (int u = 0; u < out->cols; ++u)
        if (pi[u] >= saturation_level) po[u] = -1.0f;
    }
    return;
  }
  const cv::Size box(2 * radius_px + 1, 2 * radius_px + 1);
  PrepareDenominator(valid_mask, radius_px, w);
  w->local.create(smooth.size(), CV_32F);
  const cv::Mat* den = &w->den;
  const bool exclude = !excluded.empty();
  if (exclude) {
    // Weights valid and not excluded (1, else 0) into local (kept: the pixels the local mean counts), their two box
    // passes into *out (the denominator, which the output overwrites pixel by pixel); it changes with the excluded
    // region, so it is not cached.
    const int half = shift > 0 ? 1 << (shift - 1) : 0;
    for (int v = 0; v < w->local.rows; ++v) {
      const unsigned char* pm = valid_mask.ptr<unsigned char>(v);
      const unsigned char* ex = excluded.ptr<unsigned char>(std::min((v + half) >> shift, excluded.rows - 1));
      float* pl = w->local.ptr<float>(v);
      for (int u = 0; u < w->local.cols; ++u)
        pl[u] = pm[u] != 0 && ex[std::min((u + half) >> shift, excluded.cols - 1)] == 0 ? 1.0f : 0.0f;
    }
    cv::multiply(smooth, w->local, w->num);
    w->local.copyTo(*out);
    for (int pass = 0; pass < 2; ++pass)
      cv::boxFilter(*out, *out, CV_32F, box, cv::Point(-1, -1), true, cv::BORDER_CONSTANT);
    den = out;
  } else {
    cv::multiply(smooth, w->mask_f, w->num);
  }
  for (int pass = 0; pass < 2; ++pass)  // two box passes: a smooth (triangular) window
    cv::boxFilter(w->num, w->num, CV_32F, box, cv::Point(-1, -1), true, cv::BORDER_CONSTANT);
  // The pixels the local mean counts (the weights above: valid, and not excluded).
  const cv::Mat& weight = exclude ? w->local : w->mask_f;
  std::vector<float>& levels = w->levels;
  levels.clear();
  // Every 8th pixel of every 8th row that the local mean counts, in scan order (excluded pixels are unusable, so the
  // hot-spot level is sampled on the used pixels only); the full image's local mean is formed with the output
  // below (one pass instead of a stored local-mean image and a second pass, issue 8).
  for (int v = 0; v < w->local.rows; v += 8) {
    const float* pn = w->num.ptr<float>(v);
    const float* pd = den->ptr<float>(v);
    const float* pw = weight.ptr<float>(v);
    for (int u = 0; u < w->local.cols; u += 8)
      if (pw[u] > 0.0f) levels.push_back(NormalizedLocalMean(pn[u], pd[u]));
  }
  // Specular hot spots of the light are fixed in the image and far brighter than the floor around them: their
  // pixels (local mean well above the image's typical level) are marked unusable (-1) instead of being aligned.
  float bright = std::numeric_limits<float>::max();
  if (!levels.empty()) {
    std::nth_element(levels.begin(), levels.begin() + levels.size() / 2, levels.end());
    bright = 1.35f * levels[levels.size() / 2];
  }
  out->create(smooth.size(), CV_32F);
  if (exclude) {
    NormalizedOutput<true>(smooth, image, w->num, *out, valid_mask, weight, bright, saturation_level, out);
  } else {
    NormalizedOutput<false>(smooth, image, w->num, w->den, valid_mask, weight, bright, saturation_level, out);
  }
}

// 8-parameter projection used in similarity mode: delta8 = P * delta4 with delta4 = (a, b, tx, ty), the
// similarity generator [a -b tx; b a ty; 0 0 0].
Eigen::Matrix<double, 8, 4> SimilarityBasis() {
  Eigen::Matrix<double, 8, 4> basis = Eigen::Matrix<double, 8, 4>::Zero();
  basis(0, 0) = 1.0;   // h11 = a
  basis(4, 0) = 1.0;   // h22 = a
  basis(1, 1) = -1.0;  // h12 = -b
  basis(3, 1) = 1.0;   // h21 = b
  basis(2, 2) = 1.0;   // h13 = tx
  basis(5, 3) = 1.0;   // h23 = ty
  return basis;
}

Eigen::Matrix3d Generator(const Eigen::Matrix<double, 8, 1>& p) {
  Eigen::Matrix3d D;
  D << p(0), p(1), p(2), p(3), p(4), p(5), p(6), p(7), 0.0;
  return D;
}

cv::Size LevelSize(cv::Size size, int level) {
  for (int l = 0; l < level; ++l) size = cv::Size((size.width + 1) / 2, (size.height + 1) / 2);
  return size;
}

// Reflect-101 index (OpenCV's default border) for n >= 3.
inline int Reflect(int i, int n) { return i < 0 ? -i : (i >= n ? 2 * n - 2 - i : i); }

// 5-tap binomial (1 4 6 4 1) / 16 smoothing and 2x decimation, like cv::pyrDown (output pixel (i, j) at input
// (2i, 2j), reflect-101 border), 8-bit. Written out because cv::pyrDown allocates its row buffers on every call and
// this runs on every frame; the loops are plain enough for the compiler to vectorize. row: scratch, reused.
void PyrDown8U(const cv::Mat& src, cv::Mat* dst, std::vector<std::uint16_t>* row) {
  const int w = src.cols, h = src.rows;
  const cv::Size size = LevelSize(src.size(), 1);
  dst->create(size, CV_8UC1);
  row->resize(static_cast<std::size_t>(w) + 4);
  std::uint16_t* padded = row->data();
  std::uint16_t* b = padded + 2;
  for (int i = 0; i < size.height; ++i) {
    const unsigned char* r0 = src.ptr<unsigned char>(Reflect(2 * i - 2, h));
    const unsigned char* r1 = src.ptr<unsigned char>(Reflect(2 * i - 1, h));
    const unsigned char* r2 = src.ptr<unsigned char>(Reflect(2 * i, h));
    const unsigned char* r3 = src.ptr<unsigned char>(Reflect(2 * i + 1, h));
    const unsigned char* r4 = src.ptr<unsigned char>(Reflect(2 * i + 2, h));
    for (int x = 0; x < w; ++x)
      b[x] = static_cast<std::uint16_t>(r0[x] + r4[x] + 4 * (r1[x] + r3[x]) + 6 * r2[x]);
    padded[0] = b[2];
    padded[1] = b[1];
    b[w] = b[w - 2];
    b[w + 1] = b[w - 3];
    unsigned char* out = dst->ptr<unsigned char>(i);
    for (int j = 0; j < size.width; ++j) {
      const std::uint16_t* q = padded + 2 * j;
      out[j] = static_cast<unsigned char>((q[0] + q[4] + 4 * (q[1] + q[3]) + 6 * q[2] + 128) >> 8);
    }
  }
}

// Normalized box filter of radius r with zero outside the image (cv::boxFilter, BORDER_CONSTANT, normalize), float,
// without allocation once *dst and *tmp have the size.
void BoxFilter(const cv::Mat& src, int r, cv::Mat* tmp, cv::Mat* dst) {
  const int w = src.cols, h = src.rows;
  tmp->create(src.size(), CV_32F);
  dst->create(src.size(), CV_32F);
  const float scale = 1.0f / static_cast<float>((2 * r + 1) * (2 * r + 1));
  // Horizontal running sums, four rows at a time (four independent chains of additions instead of one: the same
  // operations in the same order per row).
  constexpr int kRows = 4;
  int v = 0;
  for (; v + kRows <= h; v += kRows) {
    const float* in[kRows];
    float* out[kRows];
    double sum[kRows];
    for (int k = 0; k < kRows; ++k) {
      in[k] = src.ptr<float>(v + k);
      out[k] = tmp->ptr<float>(v + k);
      sum[k] = 0.0;
      for (int u = 0; u <= std::min(r, w - 1); ++u) sum[k] += in[k][u];
    }
    for (int u = 0; u < w; ++u) {
      for (int k = 0; k < kRows; ++k) out[k][u] = static_cast<float>(sum[k]);
      if (u + r + 1 < w)
        for (int k = 0; k < kRows; ++k) sum[k] += in[k][u + r + 1];
      if (u - r >= 0)
        for (int k = 0; k < kRows; ++k) sum[k] -= in[k][u - r];
    }
  }
  for (; v < h; ++v) {
    const float* in = src.ptr<float>(v);
    float* out = tmp->ptr<float>(v);
    double sum = 0.0;
    for (int u = 0; u <= std::min(r, w - 1); ++u) sum += in[u];
    for (int u = 0; u < w; ++u) {
      out[u] = static_cast<float>(sum);
      if (u + r + 1 < w) sum += in[u + r + 1];
      if (u - r >= 0) sum -= in[u - r];
    }
  }
  // Vertical sums of 2r + 1 rows, per pixel from 0 in row order (the same additions), kChunk columns at a time in
  // an accumulator the compiler keeps in registers (instead of adding each row into the output row in memory).
  constexpr int kChunk = 32;
  for (v = 0; v < h; ++v) {
    float* out = dst->ptr<float>(v);
    const int lo = std::max(0, v - r), hi = std::min(h - 1, v + r);
    for (int u0 = 0; u0 < w; u0 += kChunk) {
      float acc[kChunk] = {};
      if (u0 + kChunk <= w) {
        for (int dv = lo; dv <= hi; ++dv) {
          const float* in = tmp->ptr<float>(dv) + u0;
          for (int j = 0; j < kChunk; ++j) acc[j] += in[j];
        }
        for (int j = 0; j < kChunk; ++j) out[u0 + j] = acc[j] * scale;
      } else {
        const int len = w - u0;
        for (int dv = lo; dv <= hi; ++dv) {
          const float* in = tmp->ptr<float>(dv) + u0;
          for (int j = 0; j < len; ++j) acc[j] += in[j];
        }
        for (int j = 0; j < len; ++j) out[u0 + j] = acc[j] * scale;
      }
    }
  }
}

// The per_block strongest-gradient candidates of one block, streamed in scan order. For per_block 1 or 2 they are
// kept in two slots without storing the candidates (a running maximum; the pair: slot 0 the smaller kept, slot 1
// the larger), which selects the same pixels in the same order, ties included, as the std::partial_sort with a
// greater-g2 comparator it replaced (libstdc++'s heap select and sort_heap: a later candidate displaces the
// smaller kept only when strictly greater); larger per_block values keep the candidate vector and partial_sort.
class BlockSelection {
 public:
  BlockSelection(int per_block, std::vector<std::pair<float, cv::Point>>* candidates)
      : per_block_(per_block), candidates_(candidates) {}
  void Clear() {
    n_ = 0;
    if (per_block_ > 2) candidates_->clear();
  }
  void Add(float g2, cv::Point p) {
    if (per_block_ > 2) {
      candidates_->emplace_back(g2, p);
    } else if (per_block_ == 1) {
      if (n_ == 0 || g2 > g_[0]) Set(0, g2, p);
    } else if (n_ == 0) {
      Set(0, g2, p);
    } else if (n_ == 1) {  // the two-element heap: the smaller in slot 0, an equal second candidate too
      if (g2 > g_[0]) {
        Set(1, g2, p);
      } else {
        Set(1, g_[0], p_[0]);
        Set(0, g2, p);
      }
    } else if (g2 > g_[0]) {  // displaces the smaller kept
      if (g_[1] > g2) {
        Set(0, g2, p);
      } else {
        Set(0, g_[1], p_[1]);
        Set(1, g2, p);
      }
    }
    ++n_;
  }
  /// Number kept; Kept(k) in the order of the former partial_sort (largest first).
  int Finish() {
    if (per_block_ > 2) {
      const int keep = std::min<int>(per_block_, static_cast<int>(candidates_->size()));
      std::partial_sort(candidates_->begin(), candidates_->begin() + keep, candidates_->end(),
                        [](const auto& a, const auto& b) { return a.first > b.first; });
      return keep;
    }
    return std::min(per_block_, n_);
  }
  cv::Point Kept(int k) const {
    if (per_block_ > 2) return (*candidates_)[static_cast<std::size_t>(k)].second;
    return per_block_ == 2 && n_ >= 2 ? p_[1 - k] : p_[0];
  }

 private:
  void Set(int slot, float g2, cv::Point p) {
    g_[slot] = g2;
    p_[slot] = p;
  }
  int per_block_;
  std::vector<std::pair<float, cv::Point>>* candidates_;
  int n_ = 0;
  float g_[2] = {0.0f, 0.0f};
  cv::Point p_[2];
};

// Squared gradient of row v of an image (float or 8-bit) at u in [1, cols - 1), central differences
// d/du I = (I(u+1) - I(u-1)) / 2: the values cv::Sobel(ksize 1, scale 0.5) gives, bit for bit (both round the
// difference once and halve it exactly), in one vectorizable pass without the two gradient images. A pixel whose
// valid is 0 or bad is not 0 gets -1 (below any threshold g2 >= min_g2 >= 0). Columns [begin, end), within
// [1, cols - 1); the others are not set.
template <typename T>
void SquaredGradientRow(const T* up, const T* row, const T* down, const unsigned char* valid,
                        const unsigned char* bad, int begin, int end, float* g2) {
  for (int u = begin; u < end; ++u) {
    const float gx = 0.5f * (static_cast<float>(row[u + 1]) - static_cast<float>(row[u - 1]));
    const float gy = 0.5f * (static_cast<float>(down[u]) - static_cast<float>(up[u]));
    const float g = gx * gx + gy * gy;
    g2[u] = valid[u] != 0 && bad[u] == 0 ? g : -1.0f;
  }
}

// The central-difference gradient (gx, gy) at pixel p (the same values as SquaredGradientRow's).
template <typename T>
std::pair<float, float> GradientAt(const cv::Mat& image, cv::Point p) {
  const T* row = image.ptr<T>(p.y);
  return {0.5f * (static_cast<float>(row[p.x + 1]) - static_cast<float>(row[p.x - 1])),
          0.5f * (static_cast<float>(image.ptr<T>(p.y + 1)[p.x]) - static_cast<float>(image.ptr<T>(p.y - 1)[p.x]))};
}

// Cubic B-spline weights of the four taps i - 1 .. i + 2 at fraction t in [0, 1) past tap i: beta3(t + 1), beta3(t),
// beta3(1 - t), beta3(2 - t). Sampling an image with them (the B-spline approximation, no prefilter) at an integer
// position gives its [1 4 1] / 6 smoothing; at fraction t the same smoothing shifted by t with a phase error about a
// tenth of bilinear interpolation's (which Keys bicubic shares exactly), so a sub-pixel shift estimated on it is
// nearly free of the pixel-locking bias (issue 4: the direct path's level-1 scale lag).
inline void BSplineWeights(double t, double* w) {
  const double m = 1.0 - t, t2 = t * t, m2 = m * m;
  w[0] = m2 * m * (1.0 / 6.0);
  w[1] = 2.0 / 3.0 - t2 + 0.5 * t2 * t;
  w[2] = 2.0 / 3.0 - m2 + 0.5 * m2 * m;
  w[3] = t2 * t * (1.0 / 6.0);
}

// The B-spline approximation of an 8-bit image at its pixel p (1 <= p < size - 1): value (the [1 4 1] / 6 smoothing
// in both directions) and its exact gradient there (beta3'(+-1) = -+1/2, beta3'(0) = 0: the central difference of
// the image smoothed [1 4 1] / 6 across it).
void BSplineAt(const cv::Mat& image, cv::Point p, float* value, float* gx, float* gy) {
  const unsigned char* up = image.ptr<unsigned char>(p.y - 1);
  const unsigned char* row = image.ptr<unsigned char>(p.y);
  const unsigned char* down = image.ptr<unsigned char>(p.y + 1);
  const auto smooth = [](double a, double b, double c) { return (a + 4.0 * b + c) * (1.0 / 6.0); };
  const int u = p.x;
  const double left = smooth(up[u - 1], row[u - 1], down[u - 1]);
  const double mid = smooth(up[u], row[u], down[u]);
  const double right = smooth(up[u + 1], row[u + 1], down[u + 1]);
  *value = static_cast<float>(smooth(left, mid, right));
  *gx = static_cast<float>(0.5 * (right - left));
  *gy = static_cast<float>(0.5 * (smooth(down[u - 1], down[u], down[u + 1]) - smooth(up[u - 1], up[u], up[u + 1])));
}

// Per row of a mask: its non-zero pixels as one interval [lo, hi] (an empty row: lo = 1, hi = 0), or lo = -1 when
// they are not one interval. A sample's mask test then reads two small tables instead of the mask (AlignLevel:
// sparse samples over the whole level miss the cache on the mask rows).
void RowIntervals(const cv::Mat& mask, std::vector<int>* lo, std::vector<int>* hi) {
  lo->assign(static_cast<std::size_t>(mask.rows), -1);
  hi->assign(static_cast<std::size_t>(mask.rows), -1);
  for (int v = 0; v < mask.rows; ++v) {
    const unsigned char* m = mask.ptr<unsigned char>(v);
    int first = -1, last = -1, runs = 0;
    for (int u = 0; u < mask.cols; ++u) {
      if (!m[u]) continue;
      if (last != u - 1 || first < 0) ++runs;
      if (first < 0) first = u;
      last = u;
    }
    if (runs == 0) {
      (*lo)[static_cast<std::size_t>(v)] = 1;
      (*hi)[static_cast<std::size_t>(v)] = 0;
    } else if (runs == 1) {
      (*lo)[static_cast<std::size_t>(v)] = first;
      (*hi)[static_cast<std::size_t>(v)] = last;
    }
  }
}

// The k-th smallest of the non-negative values (k < size): the value std::nth_element places at k, found by one
// histogram pass over the values' top bits (exponent and two mantissa bits, which order non-negative doubles; a
// quarter octave per bucket between 2^-20 and 2^12, the ends open) and a selection among those of the k-th value's
// bucket only (AlignLevel's robust scale: about a tenth of the residuals instead of all). Reorders *values; no
// allocation.
double KthSmallestNonNegative(std::vector<double>* values, std::size_t k) {
  constexpr int kBuckets = 128;
  constexpr std::int64_t kFirst = static_cast<std::int64_t>(1023 - 20) << 2;  // bits >> 50 of 2^-20
  auto bucket = [](double x) {
    std::uint64_t bits;
    std::memcpy(&bits, &x, sizeof bits);
    const std::int64_t b = static_cast<std::int64_t>(bits >> 50) - kFirst;
    return static_cast<int>(std::clamp<std::int64_t>(b, 0, kBuckets - 1));
  };
  std::array<std::size_t, kBuckets> count{};
  for (const double x : *values) ++count[static_cast<std::size_t>(bucket(x))];
  std::size_t below = 0;
  int b = 0;
  while (below + count[static_cast<std::size_t>(b)] <= k) below += count[static_cast<std::size_t>(b++)];
  const auto end = std::partition(values->begin(), values->end(), [&](double x) { return bucket(x) == b; });
  const auto kth = values->begin() + static_cast<std::ptrdiff_t>(k - below);
  std::nth_element(values->begin(), kth, end);
  return *kth;
}

// Column c of AddUpperRankOne: a compile-time row count, so the loop is unrolled.
template <int c>
inline void AddUpperColumn(const double* j, double w, double* m) {
  const double wc = w * j[c];
  double* column = m + 8 * c;  // column-major
  for (int r = 0; r <= c; ++r) column[r] += wc * j[r];
}

// Upper triangle of M += w j j^T (Eigen's rankUpdate is not inlined for this size): M(r, c) += (w j_c) j_r, the
// same products in the same order. j is copied into locals first: read through a reference into the template's
// rows, the compiler had to assume that each store into M could change it and reloaded it after every one; and the
// columns are unrolled (issue 8: the rank-one updates were about a third of a level-0 iteration that rebuilds the
// matrix).
inline void AddUpperRankOne(const Eigen::Matrix<double, 8, 1>& j_in, double w, Eigen::Matrix<double, 8, 8>* M) {
  double j[8];
  for (int r = 0; r < 8; ++r) j[r] = j_in(r);
  double* m = M->data();
  AddUpperColumn<0>(j, w, m);
  AddUpperColumn<1>(j, w, m);
  AddUpperColumn<2>(j, w, m);
  AddUpperColumn<3>(j, w, m);
  AddUpperColumn<4>(j, w, m);
  AddUpperColumn<5>(j, w, m);
  AddUpperColumn<6>(j, w, m);
  AddUpperColumn<7>(j, w, m);
}

}  // namespace

void PhotometricAligner::PrepareGeometry(const cv::Mat& valid_mask) {
  if (geometry_.source == valid_mask.data && geometry_.size == valid_mask.size()) return;
  geometry_.source = valid_mask.data;
  geometry_.size = valid_mask.size();
  levels_used_ = std::clamp(options_.coarsest_level, 1, kLevels - 1);
  geometry_.mask[0] = valid_mask;
  cv::Mat eroded;
  for (int l = 1; l < kLevels; ++l) {
    // A level-l pixel (i, j) is level-0 pixel (2^l i, 2^l j); its pyrDown support (and the bilinear neighbour)
    // reaches about 3 * 2^l level-0 pixels, all of which must be valid.
    const int scale = 1 << l, r = 3 * scale;
    cv::erode(valid_mask, eroded, cv::getStructuringElement(cv::MORPH_RECT, cv::Size(2 * r + 1, 2 * r + 1)),
              cv::Point(-1, -1), 1, cv::BORDER_CONSTANT, cv::Scalar(0));
    const cv::Size size = LevelSize(valid_mask.size(), l);
    cv::Mat& mask = geometry_.mask[l];
    mask.create(size, CV_8UC1);
    for (int v = 0; v < size.height; ++v) {
      unsigned char* out = mask.ptr<unsigned char>(v);
      const int v0 = std::min(scale * v, eroded.rows - 1);
      const unsigned char* in = eroded.ptr<unsigned char>(v0);
      for (int u = 0; u < size.width; ++u) out[u] = in[std::min(scale * u, eroded.cols - 1)];
    }
  }
  for (int l = 0; l < kLevels; ++l) RowIntervals(geometry_.mask[l], &geometry_.row_lo[l], &geometry_.row_hi[l]);
  cv::integral(geometry_.mask[0], geometry_.mask0_integral, CV_32S);
  geometry_.mask[kNormLevel].convertTo(geometry_.norm_mask_f, CV_32F, 1.0 / 255.0);
  const int r = std::max(1, static_cast<int>(std::lround(options_.normalization_radius_px / 4.0)));
  cv::Mat tmp, once;
  BoxFilter(geometry_.norm_mask_f, r, &tmp, &once);
  BoxFilter(once, r, &tmp, &geometry_.norm_den);
  levels_sample_.reserve(static_cast<std::size_t>(geometry_.norm_den.total() / 4 + 1));
}

// Local mean (normalized convolution of level kNormLevel inside its mask, two box passes: a smooth triangular
// window of about normalization_radius_px). The illumination of a ring light falls off smoothly over the image
// (vignetting) and is fixed to the camera, not the floor; dividing by it leaves the floor's reflectance pattern,
// and lighting flicker (a global gain) cancels as well. Specular hot spots of the light are fixed in the image and
// far brighter than the floor around them: where the local mean is well above the image's typical level it is set
// to 0, which marks those pixels unusable instead of aligning them.
void PhotometricAligner::BuildImage(const cv::Mat& rectified, Image* image) {
  image->level[0] = rectified;
  PyrDown8U(rectified, &image->level[1], &pyramid_row_);
  BuildFromLevel1(image);
}

void PhotometricAligner::BuildFromLevel1(Image* image) {
  BuildFromLevel1(image, &pyramid_row_, &box_tmp_, &levels_sample_);
}

void PhotometricAligner::BuildFromLevel1(Image* image, std::vector<std::uint16_t>* row, cv::Mat* box_tmp,
                                         std::vector<float>* levels_sample) const {
  for (int l = 2; l < kLevels; ++l) {
    if (l > std::max(levels_used_, kNormLevel)) break;
    PyrDown8U(image->level[l - 1], &image->level[l], row);
  }
  image->has_smooth0 = false;
  if (options_.normalization_radius_px <= 0) return;
  const int r = std::max(1, static_cast<int>(std::lround(options_.normalization_radius_px / 4.0)));
  const cv::Mat& small = image->level[kNormLevel];
  image->masked.create(small.size(), CV_32F);
  for (int v = 0; v < small.rows; ++v) {
    const unsigned char* in = small.ptr<unsigned char>(v);
    const float* m = geometry_.norm_mask_f.ptr<float>(v);
    float* out = image->masked.ptr<float>(v);
    for (int u = 0; u < small.cols; ++u) out[u] = in[u] * m[u];
  }
  BoxFilter(image->masked, r, box_tmp, &image->norm_tmp);
  BoxFilter(image->norm_tmp, r, box_tmp, &image->local);
  // At most a quarter of the level's pixels (+1) are sampled (the capacity PrepareGeometry reserves).
  const std::size_t max_samples = static_cast<std::size_t>(geometry_.norm_den.total() / 4 + 1);
  if (levels_sample->capacity() < max_samples) levels_sample->reserve(max_samples);
  levels_sample->clear();
  const cv::Mat& mask = geometry_.mask[kNormLevel];
  for (int v = 0; v < image->local.rows; ++v) {
    float* pl = image->local.ptr<float>(v);
    const float* pd = geometry_.norm_den.ptr<float>(v);
    // num / den where the denominator is usable, else 0 (the division never sees a denominator it would not use,
    // so the loop vectorizes), then every 2nd pixel of every 2nd row inside the mask sampled, in scan order.
    for (int u = 0; u < image->local.cols; ++u) {
      const bool usable = pd[u] > 0.05f;
      const float q = pl[u] / (usable ? pd[u] : 1.0f);
      pl[u] = usable ? q : 0.0f;
    }
    if ((v % 2) != 0) continue;
    const unsigned char* pm = mask.ptr<unsigned char>(v);
    for (int u = 0; u < image->local.cols; u += 2)
      if (pm[u] && levels_sample->size() < max_samples) levels_sample->push_back(pl[u]);
  }
  float bright = std::numeric_limits<float>::max();
  if (!levels_sample->empty()) {
    std::nth_element(levels_sample->begin(), levels_sample->begin() + levels_sample->size() / 2,
                     levels_sample->end());
    bright = 1.35f * (*levels_sample)[levels_sample->size() / 2];
  }
  for (int v = 0; v < image->local.rows; ++v) {
    float* pl = image->local.ptr<float>(v);
    for (int u = 0; u < image->local.cols; ++u)
      if (!(pl[u] > 1.0f && pl[u] < bright)) pl[u] = 0.0f;
  }
}

void PhotometricAligner::EnsureSmooth0(Image* image) {
  if (image->has_smooth0) return;
  Normalize(image->level[0], geometry_.mask[0], options_.blur_sigma_px, options_.normalization_radius_px,
            options_.saturation_level, &normalize_, &image->smooth0, excluded_, excluded_shift_);
  image->has_smooth0 = true;
}

// Local mean at level-0 position (u0, v0), bilinear on level kNormLevel; 0 when unusable (or 100 when the
// normalization is off, so 100 * S / L = S).
double PhotometricAligner::LocalMean(const Image& image, double u0, double v0) const {
  if (options_.normalization_radius_px <= 0) return 100.0;
  constexpr double kInv = 1.0 / (1 << kNormLevel);
  const double u = u0 * kInv, v = v0 * kInv;
  const int iu = static_cast<int>(std::floor(u)), iv = static_cast<int>(std::floor(v));
  if (iu < 0 || iv < 0 || iu + 1 >= image.local.cols || iv + 1 >= image.local.rows) return 0.0;
  const float* p0 = image.local.ptr<float>(iv);
  const float* p1 = image.local.ptr<float>(iv + 1);
  const float a = p0[iu], b = p0[iu + 1], c = p1[iu], d = p1[iu + 1];
  if (a <= 0.0f || b <= 0.0f || c <= 0.0f || d <= 0.0f) return 0.0;
  const double fu = u - iu, fv = v - iv;
  return (1.0 - fv) * ((1.0 - fu) * a + fu * b) + fv * ((1.0 - fu) * c + fu * d);
}

// The dense level-0 set is built per level-0 alignment, only from the blocks whose pixels can land in the frame's
// view (issue 8: at a keyframe switch about a third of the keyframe has left the view; neither the build nor the
// iterations touch it). A template pixel is used only where its four bilinear neighbours are valid, so one whose
// start position under the start homography is more than kDenseMarginPx - 1 px from every valid pixel is never used
// while the iterates move the pixels by less than that: leaving its block out changes no sum (the kept pixels keep
// their order). AlignLevel checks the iterates' displacement from the set's start at nine points spanning the
// keyframe (an almost affine field between two nearby homographies: its maximum is at the rectangle's corners) and
// stops at kDenseGuardPx, less than half the margin; Align then reruns the level on the full set from the same
// start. Either way the results are those of the full set, bit for bit. A later alignment on the same template
// reuses the set while its start passes the same test.
constexpr int kDenseMarginPx = 10;
constexpr double kDenseGuardPx = 4.0;

void PhotometricAligner::PrepareDenseTemplate() {
  TemplateLevel& t = levels_[0];
  t.x.clear();
  t.y.clear();
  t.value.clear();
  t.jacobian.clear();
  dense_ = DenseState();
  EnsureSmooth0(&key_);
  const cv::Mat& key_rectified = key_.level[0];
  const int rows = key_rectified.rows, cols = key_rectified.cols;
  // The first template: the dense set's buffers at their largest, written now (as when the whole set was built
  // here), so that the first level-0 alignment does not take their page faults.
  const int block = options_.block_px;
  const std::size_t most = static_cast<std::size_t>(rows / block + 1) * static_cast<std::size_t>(cols / block + 1) *
                           static_cast<std::size_t>(options_.pixels_per_block);
  if (t.x.capacity() < most) {
    t.x.assign(most, 0.0);
    t.y.assign(most, 0.0);
    t.value.assign(most, 0.0f);
    t.jacobian.assign(most, Eigen::Matrix<double, 8, 1>::Zero());
    t.SizeWorkspace();
    t.x.clear();
    t.y.clear();
    t.value.clear();
    t.jacobian.clear();
  }
  // A pixel is unusable when any pixel of its 3x3 neighbourhood is saturated in the 8-bit image or a hot spot:
  // both are -1 in the normalized image (Normalize). Those bad pixels, dilated by 3x3 (the selection loop stays
  // one pixel inside the image, so the border never matters).
  cv::compare(key_.smooth0, cv::Scalar(0.0), bad0_, cv::CMP_LT);
  cv::dilate(bad0_, bad0_, cv::Mat());
  // The excluded region as it is now (its owner may change it before the dense set is built).
  if (!excluded_.empty()) {
    for (int v = 1; v + 1 < rows; ++v) {
      const unsigned char* ex = excluded_.ptr<unsigned char>(std::min(ExcludedIndex(v), excluded_.rows - 1));
      unsigned char* bad = bad0_.ptr<unsigned char>(v);
      for (int u = 1; u + 1 < cols; ++u)
        if (ex[std::min(ExcludedIndex(u), excluded_.cols - 1)]) bad[u] = 255;
    }
  }
}

void PhotometricAligner::BuildDenseTemplate(const Eigen::Matrix3d* view_H) {
  // Level 0: the session-1 selection on the normalized full-resolution keyframe, unchanged.
  TemplateLevel& t = levels_[0];
  t.x.clear();
  t.y.clear();
  t.value.clear();
  t.jacobian.clear();
  const cv::Mat& valid_mask = geometry_.mask[0];
  const cv::Mat& smooth = key_.smooth0;
  const int block = options_.block_px;
  const int rows = smooth.rows, cols = smooth.cols;
  const float min_g2 = static_cast<float>(options_.min_gradient * options_.min_gradient);
  // At most pixels_per_block per block: reserved once (a growing vector of 64-byte rows copies megabytes).
  const std::size_t most = static_cast<std::size_t>(rows / block + 1) * static_cast<std::size_t>(cols / block + 1) *
                           static_cast<std::size_t>(options_.pixels_per_block);
  t.x.reserve(most);
  t.y.reserve(most);
  t.value.reserve(most);
  t.jacobian.reserve(most);
  const double cx = center_px_.x(), cy = center_px_.y(), f = focal_px_;
  // Level-0 frame position of keyframe pixel (x, y) under H; false near the horizon.
  const auto warp = [&](const Eigen::Matrix3d& H, double x, double y, Eigen::Vector2d* p) {
    const double xn = (x - cx) / f, yn = (y - cy) / f;
    const double wz = H(2, 0) * xn + H(2, 1) * yn + H(2, 2);
    if (!(wz > 1e-9)) return false;
    *p = Eigen::Vector2d(cx + f * (H(0, 0) * xn + H(0, 1) * yn + H(0, 2)) / wz,
                         cy + f * (H(1, 0) * xn + H(1, 1) * yn + H(1, 2)) / wz);
    return p->allFinite();
  };
  dense_.built = true;
  dense_.full = view_H == nullptr;
  dense_.left_view = false;
  if (view_H) {
    int g = 0;
    for (const double y : {0.0, 0.5 * (rows - 1), rows - 1.0})
      for (const double x : {0.0, 0.5 * (cols - 1), cols - 1.0}) {
        dense_.guard_key_px[g] = Eigen::Vector2d(x, y);
        if (!warp(*view_H, x, y, &dense_.guard_start_px[g])) dense_.full = true;
        ++g;
      }
  }
  // Whether block [x0, x1] x [y0, y1] can reach the view: a valid pixel within kDenseMarginPx of the bounding box
  // of its corners' images (the image of the block, a convex quadrilateral, lies inside it).
  const cv::Mat& integral = geometry_.mask0_integral;
  const auto in_view = [&](int x0, int y0, int x1, int y1) {
    double ua = std::numeric_limits<double>::max(), ub = -ua, va = ua, vb = -ua;
    for (const int y : {y0, y1})
      for (const int x : {x0, x1}) {
        Eigen::Vector2d p;
        if (!warp(*view_H, x, y, &p)) return true;  // near the horizon: kept (AlignLevel decides)
        ua = std::min(ua, p.x()), ub = std::max(ub, p.x()), va = std::min(va, p.y()), vb = std::max(vb, p.y());
      }
    const double u0 = std::floor(ua) - kDenseMarginPx, u1 = std::ceil(ub) + kDenseMarginPx;
    const double v0 = std::floor(va) - kDenseMarginPx, v1 = std::ceil(vb) + kDenseMarginPx;
    if (u1 < 0.0 || v1 < 0.0 || u0 > cols - 1.0 || v0 > rows - 1.0) return false;
    const int ia = u0 < 0.0 ? 0 : static_cast<int>(u0), ib = u1 > cols - 1.0 ? cols - 1 : static_cast<int>(u1);
    const int ja = v0 < 0.0 ? 0 : static_cast<int>(v0), jb = v1 > rows - 1.0 ? rows - 1 : static_cast<int>(v1);
    const int sum = integral.at<int>(jb + 1, ib + 1) - integral.at<int>(ja, ib + 1) - integral.at<int>(jb + 1, ia) +
                    integral.at<int>(ja, ia);
    return sum > 0;
  };
  const bool compact = !dense_.full;
  // Squared gradients of one block row at a time (-1: not a candidate; only the kept blocks' columns), then the
  // per-block selection on them.
  g2_rows0_.create(block, cols, CV_32F);
  block_keep_.assign(static_cast<std::size_t>(cols / block + 1), 1);
  BlockSelection selection(options_.pixels_per_block, &candidates_);
  for (int by = 1; by + 1 < rows; by += block) {
    const int y_end = std::min(by + block, rows - 1);
    int u_begin = 1, u_end = cols - 1;
    if (compact) {
      u_begin = cols, u_end = 0;
      for (int bx = 1, b = 0; bx + 1 < cols; bx += block, ++b) {
        const int x_end = std::min(bx + block, cols - 1);
        const bool keep = in_view(bx, by, x_end - 1, y_end - 1);
        block_keep_[static_cast<std::size_t>(b)] = keep;
        if (keep) u_begin = std::min(u_begin, bx), u_end = std::max(u_end, x_end);
      }
      if (u_begin >= u_end) continue;
    }
    for (int v = by; v < y_end; ++v)
      SquaredGradientRow(smooth.ptr<float>(v - 1), smooth.ptr<float>(v), smooth.ptr<float>(v + 1),
                         valid_mask.ptr<unsigned char>(v), bad0_.ptr<unsigned char>(v), u_begin, u_end,
                         g2_rows0_.ptr<float>(v - by));
    for (int bx = 1, b = 0; bx + 1 < cols; bx += block, ++b) {
      if (!block_keep_[static_cast<std::size_t>(b)]) continue;
      selection.Clear();
      const int x_end = std::min(bx + block, cols - 1);
      for (int v = by; v < y_end; ++v) {
        const float* g2 = g2_rows0_.ptr<float>(v - by);
        for (int u = bx; u < x_end; ++u)
          if (g2[u] >= min_g2) selection.Add(g2[u], cv::Point(u, v));
      }
      const int keep = selection.Finish();
      for (int k = 0; k < keep; ++k) {
        const cv::Point p = selection.Kept(k);
        const double xn = (p.x - center_px_.x()) / focal_px_, yn = (p.y - center_px_.y()) / focal_px_;
        // Gradient with respect to normalized coordinates.
        const auto [gx, gy] = GradientAt<float>(smooth, p);
        const double gu = gx * focal_px_, gv = gy * focal_px_;
        t.Add(xn, yn, smooth.at<float>(p), gu, gv);
      }
    }
  }
  t.SizeWorkspace();
}

void PhotometricAligner::PrepareDenseLevel(const Eigen::Matrix3d& H) {
  dense_.left_view = false;
  if (dense_.built && (dense_.full || !DenseViewLeft(H))) return;  // the set built serves this start too
  if (!options_.compact_dense_set) {
    BuildDenseTemplate(nullptr);
    return;
  }
  BuildDenseTemplate(&H);
  if (levels_[0].x.empty()) BuildDenseTemplate(nullptr);  // nothing in view: the full set (fails as before)
}

bool PhotometricAligner::DenseViewLeft(const Eigen::Matrix3d& H) const {
  const double cx = center_px_.x(), cy = center_px_.y(), f = focal_px_;
  for (std::size_t g = 0; g < dense_.guard_key_px.size(); ++g) {
    const double xn = (dense_.guard_key_px[g].x() - cx) / f, yn = (dense_.guard_key_px[g].y() - cy) / f;
    const double wz = H(2, 0) * xn + H(2, 1) * yn + H(2, 2);
    if (!(wz > 1e-9)) return true;
    const Eigen::Vector2d p(cx + f * (H(0, 0) * xn + H(0, 1) * yn + H(0, 2)) / wz,
                            cy + f * (H(1, 0) * xn + H(1, 1) * yn + H(1, 2)) / wz);
    if (!((p - dense_.guard_start_px[g]).norm() < kDenseGuardPx)) return true;
  }
  return false;
}

void PhotometricAligner::TemplateLevel::Add(double xn, double yn, float intensity, double gu, double gv) {
  Eigen::Matrix<double, 8, 1> j;
  j << gu * xn, gu * yn, gu, gv * xn, gv * yn, gv, -(gu * xn + gv * yn) * xn, -(gu * xn + gv * yn) * yn;
  x.push_back(xn);
  y.push_back(yn);
  value.push_back(intensity);
  jacobian.push_back(j);
}

void PhotometricAligner::TemplateLevel::SizeWorkspace() {
  const std::size_t n = x.size();
  sampled.resize(n);
  residual.resize(n);
  weight.resize(n);
  used.resize(n);
  key_excluded.resize(n);
  abs_residual.reserve(n);
}

void PhotometricAligner::BuildTemplateLevel(int level) {
  TemplateLevel& t = levels_[level];
  t.x.clear();
  t.y.clear();
  t.value.clear();
  t.jacobian.clear();
  const cv::Mat& mask = geometry_.mask[level];
  const cv::Mat& source = key_.level[level];  // 8-bit intensities of this level
  // Saturated pixels (and their 3x3 neighbourhood) are never used.
  cv::compare(source, cv::Scalar(options_.saturation_level), saturated_, cv::CMP_GE);
  cv::dilate(saturated_, saturated_, cv::Mat());

  int block = options_.block_px, per_block = options_.pixels_per_block;
  if (level > 0) {
    const double valid = static_cast<double>(cv::countNonZero(mask));
    const double target = std::max(16.0, options_.pyramid_pixels / std::pow(4.0, level - 1));
    block = std::max(1, static_cast<int>(std::lround(std::sqrt(valid / target))));
    per_block = 1;
  }
  const int scale = 1 << level;
  const double focal_l = focal_px_ / scale;
  const double min_g = options_.min_gradient;
  const bool bspline = level == 1 && options_.bspline_level1;
  const int rows = source.rows, cols = source.cols;
  const std::size_t most = static_cast<std::size_t>(rows / block + 1) * static_cast<std::size_t>(cols / block + 1) *
                           static_cast<std::size_t>(per_block);
  t.x.reserve(most);
  t.y.reserve(most);
  t.value.reserve(most);
  t.jacobian.reserve(most);
  // Squared central-difference gradients of one block row at a time (-1: not a candidate).
  g2_rows_.create(block, cols, CV_32F);
  BlockSelection selection(per_block, &candidates_);
  for (int by = 1; by + 1 < rows; by += block) {
    const int y_end = std::min(by + block, rows - 1);
    for (int v = by; v < y_end; ++v) {
      float* g2 = g2_rows_.ptr<float>(v - by);
      SquaredGradientRow(source.ptr<unsigned char>(v - 1), source.ptr<unsigned char>(v),
                         source.ptr<unsigned char>(v + 1), mask.ptr<unsigned char>(v),
                         saturated_.ptr<unsigned char>(v), 1, cols - 1, g2);
      if (!excluded_.empty()) {
        const unsigned char* ex =
            excluded_.ptr<unsigned char>(std::min(ExcludedIndex(scale * v), excluded_.rows - 1));
        for (int u = 1; u + 1 < cols; ++u)
          if (ex[std::min(ExcludedIndex(scale * u), excluded_.cols - 1)]) g2[u] = -1.0f;
      }
    }
    for (int bx = 1; bx + 1 < cols; bx += block) {
      const int x_end = std::min(bx + block, cols - 1);
      // The local mean is nearly constant over a block: one value scales the threshold, the ranking is exact.
      const double block_mean = LocalMean(key_, scale * 0.5 * (bx + x_end - 1), scale * 0.5 * (by + y_end - 1));
      if (!(block_mean > 0.0)) continue;
      const float min_g2 = static_cast<float>(min_g * min_g * block_mean * block_mean / 1e4);
      selection.Clear();
      for (int v = by; v < y_end; ++v) {
        const float* g2 = g2_rows_.ptr<float>(v - by);
        for (int u = bx; u < x_end; ++u)
          if (g2[u] >= min_g2) selection.Add(g2[u], cv::Point(u, v));
      }
      const int keep = selection.Finish();
      for (int k = 0; k < keep; ++k) {
        const cv::Point p = selection.Kept(k);
        const double u0 = scale * p.x, v0 = scale * p.y;
        const double mean = LocalMean(key_, u0, v0);
        if (!(mean > 0.0)) continue;
        const double norm = 100.0 / mean;
        const double xn = (u0 - center_px_.x()) / focal_px_, yn = (v0 - center_px_.y()) / focal_px_;
        // Gradient of the normalized intensity with respect to normalized coordinates (the local mean's own
        // gradient is neglected: it changes the convergence rate, not the fixed point).
        float value = static_cast<float>(source.at<unsigned char>(p));
        auto [gx, gy] = GradientAt<unsigned char>(source, p);
        if (bspline) BSplineAt(source, p, &value, &gx, &gy);  // the model AlignLevel samples the frame with
        const double gu = gx * norm * focal_l, gv = gy * norm * focal_l;
        t.Add(xn, yn, static_cast<float>(value * norm), gu, gv);
      }
    }
  }
  t.SizeWorkspace();
}

void PhotometricAligner::SetTemplate(const cv::Mat& key_rectified, const cv::Mat& valid_mask,
                                     const Eigen::Vector2d& center_px, double focal_px) {
  center_px_ = center_px;
  focal_px_ = focal_px;
  PrepareGeometry(valid_mask);
  BuildImage(key_rectified, &key_);
  BuildTemplate();
}

void PhotometricAligner::SetTemplateFromFrame(const Eigen::Vector2d& center_px, double focal_px) {
  if (cur_.level[0].empty()) throw std::logic_error("PhotometricAligner::SetTemplateFromFrame: no prepared frame");
  center_px_ = center_px;
  focal_px_ = focal_px;
  // The prepared frame's pyramid, local mean and (when an Align on level 0 built it) normalized level 0 become
  // the template's: the same operators on the same image, so the same template as SetTemplate, without the
  // rebuild. The old template's buffers become the frame workspace (reused by the next PrepareFrame).
  std::swap(key_, cur_);
  cur_.level[0] = cv::Mat();
  cur_.has_smooth0 = false;
  BuildTemplate();
}

void PhotometricAligner::SwapTemplate(PhotometricAligner* other) {
  std::swap(key_, other->key_);
  std::swap(levels_, other->levels_);
  std::swap(bad0_, other->bad0_);
  std::swap(dense_, other->dense_);
  std::swap(has_template_, other->has_template_);
  std::swap(center_px_, other->center_px_);
  std::swap(focal_px_, other->focal_px_);
}

void PhotometricAligner::CopyTemplateFrom(const PhotometricAligner& other) {
  center_px_ = other.center_px_;
  focal_px_ = other.focal_px_;
  for (int l = 0; l < kLevels; ++l) {
    other.key_.level[l].copyTo(key_.level[l]);
    TemplateLevel& t = levels_[l];
    const TemplateLevel& o = other.levels_[l];
    t.x = o.x;
    t.y = o.y;
    t.value = o.value;
    t.jacobian = o.jacobian;
    t.SizeWorkspace();
  }
  other.key_.smooth0.copyTo(key_.smooth0);
  key_.has_smooth0 = other.key_.has_smooth0;
  other.key_.local.copyTo(key_.local);
  other.bad0_.copyTo(bad0_);
  dense_ = other.dense_;
  has_template_ = other.has_template_;
}

void PhotometricAligner::BuildTemplate() {
  PrepareDenseTemplate();
  if (!options_.compact_dense_set) BuildDenseTemplate(nullptr);
  for (int l = 1; l <= levels_used_; ++l) BuildTemplateLevel(l);
  for (int l = levels_used_ + 1; l < kLevels; ++l) levels_[l].x.clear();
  key_.level[0] = cv::Mat();  // the caller's buffer is not needed any more
  has_template_ = true;
}

void PhotometricAligner::PrepareMask(const cv::Mat& valid_mask) {
  PrepareGeometry(valid_mask);
  if (options_.normalization_radius_px > 0) PrepareDenominator(valid_mask, options_.normalization_radius_px, &normalize_);
  // The level-0 float images (keyframe and frame normalized, the normalization's scratch) written once here, at
  // their size: their first use (the first keyframe, the first pair) would otherwise take their first-touch page
  // faults, ~6,000 pages at 1288x964, which cost more than the arithmetic on this host (issue 8). Every pixel is
  // overwritten before it is read, so results do not change.
  for (cv::Mat* m : {&key_.smooth0, &cur_.smooth0, &normalize_.as_float, &normalize_.num, &normalize_.local}) {
    m->create(valid_mask.size(), CV_32F);
    m->setTo(cv::Scalar(0.0));
  }
}

void PhotometricAligner::PrepareFrame(const cv::Mat& cur_rectified, const cv::Mat& valid_mask) {
  PrepareGeometry(valid_mask);
  BuildImage(cur_rectified, &cur_);
}

void PhotometricAligner::PrepareFrameLevel1(const cv::Mat& level1, const cv::Mat& valid_mask) {
  PrepareGeometry(valid_mask);
  if (level1.type() != CV_8UC1 || level1.size() != LevelSize(valid_mask.size(), 1))
    throw std::invalid_argument("PhotometricAligner::PrepareFrameLevel1: level 1 must be 8-bit of half the mask size");
  cur_.level[0] = cv::Mat();
  level1.copyTo(cur_.level[1]);
  BuildFromLevel1(&cur_);
}

void PhotometricAligner::PrepareFrameLevel1(const cv::Mat& level1, const cv::Mat& valid_mask,
                                            PreparedFrame* frame) const {
  if (geometry_.source != valid_mask.data || geometry_.size != valid_mask.size())
    throw std::logic_error("PhotometricAligner::PrepareFrameLevel1: geometry of this mask not prepared");
  if (level1.type() != CV_8UC1 || level1.size() != LevelSize(valid_mask.size(), 1))
    throw std::invalid_argument("PhotometricAligner::PrepareFrameLevel1: level 1 must be 8-bit of half the mask size");
  frame->image.level[0] = cv::Mat();
  level1.copyTo(frame->image.level[1]);
  BuildFromLevel1(&frame->image, &frame->row, &frame->box_tmp, &frame->levels_sample);
  frame->ready = true;
}

void PhotometricAligner::AdoptFrame(PreparedFrame* frame) {
  if (!frame->ready) throw std::logic_error("PhotometricAligner::AdoptFrame: no prepared frame");
  std::swap(cur_, frame->image);
  cur_.level[0] = cv::Mat();
  cur_.has_smooth0 = false;
  frame->ready = false;
}

bool PhotometricAligner::AlignLevel(int level, int max_iterations, double epsilon_px, Eigen::Matrix3d* H_io,
                                    Result* result) {
  TemplateLevel& t = levels_[level];
  const int n = static_cast<int>(t.x.size());
  const int scale = 1 << level;
  const double inv_scale = 1.0 / scale, focal_l = focal_px_ / scale;
  const cv::Mat& mask = geometry_.mask[level];
  const cv::Mat& raw = cur_.level[level];  // 8-bit (saturation test; level >= 1 also the intensities)
  const bool float_source = level == 0;
  const bool bspline = level == 1 && options_.bspline_level1;  // the frame sampled with the cubic B-spline
  if (float_source) EnsureSmooth0(&cur_);
  const cv::Mat& smooth0 = cur_.smooth0;
  const int cols = raw.cols, rows = raw.rows;
  const int sat = options_.saturation_level;
  const int dof = options_.full_homography ? 8 : 4;
  const bool excluded = !excluded_.empty();
  if (excluded && t.key_excluded.size() != t.x.size()) t.key_excluded.resize(t.x.size());  // (sized with the template)
  const std::vector<int>& row_lo = geometry_.row_lo[level];
  const std::vector<int>& row_hi = geometry_.row_hi[level];
  const bool normalized = options_.normalization_radius_px > 0;
  const cv::Mat& local = cur_.local;
  constexpr double kNormInv = 1.0 / (1 << kNormLevel);
  const unsigned char* const raw_data = raw.data;
  const std::size_t raw_step = raw.step[0];
  const unsigned char* const local_data = local.data;
  const std::size_t local_step = local.empty() ? 0 : local.step[0];
  const Eigen::Matrix<double, 8, 4> basis = SimilarityBasis();
  const double corner_x = 0.5 * geometry_.size.width / focal_px_, corner_y = 0.5 * geometry_.size.height / focal_px_;
  std::fill(t.weight.begin(), t.weight.end(), 1.0);
  Eigen::Matrix3d H = *H_io;
  Eigen::Matrix<double, 8, 8> A = Eigen::Matrix<double, 8, 8>::Zero();
  // Level 0 (the dense refinement: a keyframe switch, a first pair) solves with the Huber cost's Newton matrix,
  // whose second derivative psi' is 1 inside the threshold and 0 outside: A sums the inliers' j j^T only, A_out the
  // others' w j j^T. The fixed point sum psi(e) j = 0 is the same as with the IRLS matrix A + A_out, but the IRLS
  // step falls short by the outliers' share (each iteration left ~0.22 of the update at 1288x964, about 0.1 now:
  // a switch 6 -> 5 iterations, a first pair 4 -> 2; issue 8). The covariance stays the IRLS one (A + A_out).
  // Levels >= 1 (the direct path) keep the IRLS matrix.
  const bool newton = level == 0;
  Eigen::Matrix<double, 8, 8> A_out = Eigen::Matrix<double, 8, 8>::Zero();
  result->num_template_pixels = n;
  // Huber M-estimate's covariance (E psi^2 / E psi', psi' = 1 below the threshold) in the increment's parameters,
  // of the last iteration that solved: formed once on the way out (only the last one is read; A is what that
  // iteration solved with, since it is only rebuilt before the solve of the first two iterations).
  double residual_var = -1.0;  // < 0: no iteration solved yet (covariance left as it is)
  auto set_covariance = [&] {
    if (residual_var < 0.0) return;
    const Eigen::Matrix<double, 8, 8> A_cov = newton ? Eigen::Matrix<double, 8, 8>(A + A_out) : A;
    if (dof == 8) {
      result->covariance = residual_var * A_cov.inverse();
    } else {
      const Eigen::Matrix4d A4 = basis.transpose() * A_cov * basis;
      result->covariance = residual_var * basis * A4.inverse() * basis.transpose();
    }
  };

  for (int it = 0; it < max_iterations; ++it) {
    // The view-compacted dense set holds every pixel an iterate can use only while it stays near the start.
    if (level == 0 && !dense_.full && DenseViewLeft(H)) {
      dense_.left_view = true;
      set_covariance();
      return false;
    }
    result->iterations = it + 1;
    // Sample the current frame at the warped template points. The homography, the centre and the template's
    // arrays are read through locals: the 8-bit flag stores below may alias anything, so read through H, the
    // members and the vectors they were reloaded at every pixel (the same values and operations).
    const double h00 = H(0, 0), h01 = H(0, 1), h02 = H(0, 2), h10 = H(1, 0), h11 = H(1, 1), h12 = H(1, 2);
    const double h20 = H(2, 0), h21 = H(2, 1), h22 = H(2, 2);
    const double cx = center_px_.x(), cy = center_px_.y(), focal = focal_px_;
    const double* const tx = t.x.data();
    const double* const ty = t.y.data();
    unsigned char* const used = t.used.data();
    unsigned char* const key_excluded = t.key_excluded.data();
    float* const sampled = t.sampled.data();
    int count = 0;
    for (int i = 0; i < n; ++i) {
      used[i] = 0;
      if (excluded) {  // fixed-in-image content at the template pixel (SetExcludedRegion): once per call
        if (it == 0) key_excluded[i] = Excluded(cx + focal * tx[i], cy + focal * ty[i]);
        if (key_excluded[i]) continue;
      }
      const double wz = h20 * tx[i] + h21 * ty[i] + h22;
      if (!(wz > 1e-9)) continue;
      const double wx = h00 * tx[i] + h01 * ty[i] + h02;
      const double wy = h10 * tx[i] + h11 * ty[i] + h12;
      const double f_over_z = focal / wz;  // one division per pixel
      const double u0 = cx + wx * f_over_z, v0 = cy + wy * f_over_z;
      if (excluded && Excluded(u0, v0)) continue;  // fixed-in-image content where it lands
      const double u = u0 * inv_scale, v = v0 * inv_scale;
      if (!(u >= 0.0 && v >= 0.0)) continue;
      const int iu = static_cast<int>(u), iv = static_cast<int>(v);
      if (iu + 1 >= cols || iv + 1 >= rows) continue;
      // All four bilinear neighbours valid (the mask rows' intervals; the mask itself where a row is not one).
      bool inside = true;
      for (int r = iv; r <= iv + 1 && inside; ++r) {
        const int lo = row_lo[r];
        if (lo >= 0) {
          inside = iu >= lo && iu + 1 <= row_hi[r];
        } else {
          const unsigned char* m = mask.ptr<unsigned char>(r);
          inside = m[iu] && m[iu + 1];
        }
      }
      if (!inside) continue;
      const unsigned char* r0 = raw_data + static_cast<std::size_t>(iv) * raw_step;
      const unsigned char* r1 = r0 + raw_step;
      // (Level 0: saturated pixels are -1 in the normalized image, tested below; the B-spline tests all its 4 x 4
      // taps, the 2 x 2 among them.)
      if (!float_source && !bspline && (r0[iu] >= sat || r0[iu + 1] >= sat || r1[iu] >= sat || r1[iu + 1] >= sat))
        continue;
      const double fu = u - iu, fv = v - iv;
      if (float_source) {
        // Level 0: the normalized image itself (-1 marks hot spots and saturated pixels).
        const float* s0 = smooth0.ptr<float>(iv);
        const float* s1 = smooth0.ptr<float>(iv + 1);
        if (s0[iu] < 0.0f || s0[iu + 1] < 0.0f || s1[iu] < 0.0f || s1[iu + 1] < 0.0f) continue;
        sampled[i] = static_cast<float>((1.0 - fv) * ((1.0 - fu) * s0[iu] + fu * s0[iu + 1]) +
                                        fv * ((1.0 - fu) * s1[iu] + fu * s1[iu + 1]));
      } else {
        // LocalMean(cur_, u0, v0), inline (u0, v0 >= 0 here, so the truncation is its floor).
        double mean = 100.0;
        if (normalized) {
          const double lu = u0 * kNormInv, lv = v0 * kNormInv;
          const int ju = static_cast<int>(lu), jv = static_cast<int>(lv);
          if (ju + 1 >= local.cols || jv + 1 >= local.rows) continue;
          const float* p0 = reinterpret_cast<const float*>(local_data + static_cast<std::size_t>(jv) * local_step);
          const float* p1 = reinterpret_cast<const float*>(local_data + static_cast<std::size_t>(jv + 1) * local_step);
          const float a = p0[ju], b = p0[ju + 1], c = p1[ju], d = p1[ju + 1];
          if (a <= 0.0f || b <= 0.0f || c <= 0.0f || d <= 0.0f) continue;  // hot spot
          const double gu = lu - ju, gv = lv - jv;
          mean = (1.0 - gv) * ((1.0 - gu) * a + gu * b) + gv * ((1.0 - gu) * c + gu * d);
        }
        if (!(mean > 0.0)) continue;  // hot spot
        double s;
        if (bspline) {
          // 4 x 4 taps (iu - 1 .. iu + 2): inside the level's mask erosion wherever the 2 x 2 core is valid.
          if (iu < 1 || iv < 1 || iu + 2 >= cols || iv + 2 >= rows) continue;
          double wu[4], wv[4];
          BSplineWeights(fu, wu);
          BSplineWeights(fv, wv);
          s = 0.0;
          int brightest = 0;
          for (int k = 0; k < 4; ++k) {
            const unsigned char* r = raw_data + static_cast<std::size_t>(iv - 1 + k) * raw_step + (iu - 1);
            brightest = std::max({brightest, static_cast<int>(r[0]), static_cast<int>(r[1]), static_cast<int>(r[2]),
                                  static_cast<int>(r[3])});
            s += wv[k] * (wu[0] * r[0] + wu[1] * r[1] + wu[2] * r[2] + wu[3] * r[3]);
          }
          if (brightest >= sat) continue;
        } else {
          s = (1.0 - fv) * ((1.0 - fu) * r0[iu] + fu * r0[iu + 1]) + fv * ((1.0 - fu) * r1[iu] + fu * r1[iu + 1]);
        }
        sampled[i] = static_cast<float>(100.0 * s / mean);
      }
      used[i] = 1;
      ++count;
    }
    result->num_pixels = count;
    if (count < 8 * dof) {
      set_covariance();
      return false;
    }

    // Photometric gain and offset: weighted least squares of sampled = gain * template + offset.
    const float* const value = t.value.data();
    double* const weight = t.weight.data();
    double* const residual = t.residual.data();
    {
      double sw = 0, st = 0, si = 0, stt = 0, sti = 0;
      for (int i = 0; i < n; ++i) {
        if (!used[i]) continue;
        const double w = weight[i], tv = value[i], s = sampled[i];
        sw += w, st += w * tv, si += w * s, stt += w * tv * tv, sti += w * tv * s;
      }
      const double det = sw * stt - st * st;
      if (det > 1e-9 * sw * sw) {
        gain_ = (sw * sti - st * si) / det;
        offset_ = (si - gain_ * st) / sw;
      }
      if (!(gain_ > 0.2 && gain_ < 5.0)) {
        gain_ = 1.0;
        offset_ = 0.0;
      }
    }
    t.abs_residual.clear();
    const double gain = gain_, offset = offset_;
    for (int i = 0; i < n; ++i) {
      if (!used[i]) continue;
      residual[i] = (sampled[i] - offset) / gain - value[i];
      t.abs_residual.push_back(std::abs(residual[i]));
    }
    const std::size_t mid = t.abs_residual.size() / 2;
    const double robust_scale = std::max(0.5, 1.4826 * KthSmallestNonNegative(&t.abs_residual, mid));
    const double k = options_.huber_scale * robust_scale;

    // The normal matrix is rebuilt on the first two iterations of a level (once the robust weights have settled);
    // later iterations keep it. The fixed point sum w J e = 0 does not depend on it, only the step length (on the
    // dense level 0 the iteration counts stay the same: bench_speed, issue 8).
    const bool rebuild = it < 2;
    if (rebuild) A.setZero();
    if (rebuild && newton) A_out.setZero();
    Eigen::Matrix<double, 8, 1> b = Eigen::Matrix<double, 8, 1>::Zero();
    double sum2 = 0.0, sum_we2 = 0.0;
    int inliers = 0;
    const Eigen::Matrix<double, 8, 1>* const jacobian = t.jacobian.data();
    for (int i = 0; i < n; ++i) {
      if (!used[i]) continue;
      const double e = residual[i], ae = std::abs(e);
      const double w = ae <= k ? 1.0 : k / ae;
      weight[i] = w;
      if (ae <= k) ++inliers;
      sum2 += e * e;
      sum_we2 += (w * e) * (w * e);
      const Eigen::Matrix<double, 8, 1>& j = jacobian[i];
      if (rebuild) AddUpperRankOne(j, w, newton && ae > k ? &A_out : &A);
      b += (w * e) * j;
    }
    if (rebuild) A.triangularView<Eigen::StrictlyLower>() = A.transpose();
    if (rebuild && newton) A_out.triangularView<Eigen::StrictlyLower>() = A_out.transpose();
    result->rms = std::sqrt(sum2 / count);
    result->inlier_fraction = static_cast<double>(inliers) / count;
    result->num_inliers = inliers;
    residual_var = sum_we2 / std::max(1, inliers - dof);
    Eigen::Matrix<double, 8, 1> delta;
    if (dof == 8) {
      delta = A.ldlt().solve(b);
    } else {
      const Eigen::Matrix4d A4 = basis.transpose() * A * basis;
      const Eigen::Vector4d b4 = basis.transpose() * b;
      delta = basis * A4.ldlt().solve(b4);
    }
    if (!delta.allFinite()) {
      set_covariance();
      return false;
    }
    const Eigen::Matrix3d step = Eigen::Matrix3d::Identity() + Generator(delta);
    H = H * step.inverse();
    H /= H(2, 2);
    // Largest displacement of the image corners caused by this step, this level's px.
    double moved = 0.0;
    for (double sx : {-corner_x, corner_x}) {
      for (double sy : {-corner_y, corner_y}) {
        const Eigen::Vector3d c(sx, sy, 1.0);
        const Eigen::Vector3d d = step * c;
        moved = std::max(moved, focal_l * (d.head<2>() / d.z() - c.head<2>()).norm());
      }
    }
    *H_io = H;
    if (moved < epsilon_px) break;
  }
  set_covariance();
  return H.allFinite();
}

PhotometricAligner::Result PhotometricAligner::Align(const Eigen::Matrix3d& H_init, int coarsest, int finest) {
  Result result;
  result.H_cur_key = H_init / H_init(2, 2);
  if (!has_template()) return result;
  coarsest = std::clamp(coarsest, 0, levels_used_);
  finest = std::clamp(finest, 0, coarsest);
  if (cur_.level[finest].empty()) return result;  // no frame prepared (level 0: PrepareFrameLevel1 alone)
  gain_ = 1.0;
  offset_ = 0.0;
  Eigen::Matrix3d H = result.H_cur_key;
  for (int level = coarsest; level >= finest; --level) {
    if (level == 0) PrepareDenseLevel(H);
    if (levels_[level].x.empty()) continue;
    Result level_result;
    const bool dense = level == 0;
    const double gain_start = gain_, offset_start = offset_;
    const Eigen::Matrix3d H_start = H;
    bool ok = AlignLevel(level, dense ? options_.max_iterations : options_.pyramid_max_iterations,
                         dense ? options_.epsilon_px : options_.pyramid_epsilon_px, &H, &level_result);
    if (dense && dense_.left_view) {  // an iterate left the compacted set's margin: the full set, same start
      BuildDenseTemplate(nullptr);
      gain_ = gain_start;
      offset_ = offset_start;
      H = H_start;
      level_result = Result();
      ok = AlignLevel(level, options_.max_iterations, options_.epsilon_px, &H, &level_result);
    }
    level_result.H_cur_key = H;
    level_result.gain = gain_;
    level_result.offset = offset_;
    result = level_result;
    if (!ok) {
      result.success = false;
      return result;
    }
  }
  result.success = result.H_cur_key.allFinite() && result.num_pixels > 0;
  return result;
}

PhotometricAligner::Result PhotometricAligner::Align(const cv::Mat& cur_rectified, const cv::Mat& valid_mask,
                                                     const Eigen::Matrix3d& H_init) {
  PrepareFrame(cur_rectified, valid_mask);
  return Align(H_init, 0, 0);
}

}  // namespace optix::detail
