// Fixed-in-image content from the temporal mean of the image gradient (static_region_mask.hpp).
#include "detail/static_region_mask.hpp"

#include <algorithm>
#include <cmath>
#include <cstdint>
#include <cstring>

namespace optix::detail {

namespace {

// dst = 3 x 3 box sum of src (separable; out-of-image neighbours count as 0), float; tmp: scratch. Written with
// branch-free inner loops (vectorized).
void BoxSum3(const cv::Mat& src, cv::Mat* tmp, cv::Mat* dst) {
  const int w = src.cols, h = src.rows;
  tmp->create(src.size(), CV_32F);
  dst->create(src.size(), CV_32F);
  for (int v = 0; v < h; ++v) {
    const float* in = src.ptr<float>(v);
    float* out = tmp->ptr<float>(v);
    out[0] = in[0] + (w > 1 ? in[1] : 0.0f);
    for (int u = 1; u + 1 < w; ++u) out[u] = in[u - 1] + in[u] + in[u + 1];
    if (w > 1) out[w - 1] = in[w - 2] + in[w - 1];
  }
  for (int v = 0; v < h; ++v) {
    const float* mid = tmp->ptr<float>(v);
    float* out = dst->ptr<float>(v);
    std::memcpy(out, mid, static_cast<std::size_t>(w) * sizeof(float));
    if (v > 0) {
      const float* up = tmp->ptr<float>(v - 1);
      for (int u = 0; u < w; ++u) out[u] += up[u];
    }
    if (v + 1 < h) {
      const float* down = tmp->ptr<float>(v + 1);
      for (int u = 0; u < w; ++u) out[u] += down[u];
    }
  }
}

// Square dilation of radius r (max filter), 8-bit, separable; tmp: scratch.
void Dilate(const cv::Mat& src, int r, cv::Mat* tmp, cv::Mat* dst) {
  const int w = src.cols, h = src.rows;
  tmp->create(src.size(), CV_8UC1);
  dst->create(src.size(), CV_8UC1);
  for (int v = 0; v < h; ++v) {
    const unsigned char* in = src.ptr<unsigned char>(v);
    unsigned char* out = tmp->ptr<unsigned char>(v);
    std::memcpy(out, in, static_cast<std::size_t>(w));
    for (int k = 1; k <= r && k < w; ++k) {
      for (int u = 0; u + k < w; ++u) out[u] = std::max(out[u], in[u + k]);
      for (int u = k; u < w; ++u) out[u] = std::max(out[u], in[u - k]);
    }
  }
  for (int v = 0; v < h; ++v) {
    unsigned char* out = dst->ptr<unsigned char>(v);
    std::memcpy(out, tmp->ptr<unsigned char>(v), static_cast<std::size_t>(w));
    for (int k = std::max(0, v - r); k <= std::min(h - 1, v + r); ++k) {
      if (k == v) continue;
      const unsigned char* in = tmp->ptr<unsigned char>(k);
      for (int u = 0; u < w; ++u) out[u] = std::max(out[u], in[u]);
    }
  }
}

}  // namespace

void StaticRegionMask::Reset() {
  samples_ = 0;
  flagged_fraction_ = 0.0;
  changed_share_ = 0.0;
  if (!mask_.empty()) mask_.setTo(0);
}

bool StaticRegionMask::Offer(const cv::Mat& level_image, const cv::Mat& valid) {
  CV_Assert(level_image.type() == CV_8UC1 && valid.type() == CV_8UC1 && valid.size() == level_image.size());
  const int w = level_image.cols, h = level_image.rows;
  if (gx_.size() != level_image.size() || valid_source_ != valid.data) {
    // Zero-initialized: the one-pixel image border is never written (no central difference there).
    for (cv::Mat* m : {&cur_gx_, &cur_gy_, &last_gx_, &last_gy_, &gx_, &gy_, &energy_, &fixed2_})
      *m = cv::Mat::zeros(level_image.size(), CV_32F);
    mask_ = cv::Mat::zeros(level_image.size(), CV_8UC1);
    // Central differences only where the pixel and its 4 neighbours are valid (1, else 0).
    gradient_weight_ = cv::Mat::zeros(level_image.size(), CV_32F);
    for (int v = 1; v + 1 < h; ++v)
      for (int u = 1; u + 1 < w; ++u)
        gradient_weight_.at<float>(v, u) = valid.at<unsigned char>(v, u) && valid.at<unsigned char>(v, u - 1) &&
                                                   valid.at<unsigned char>(v, u + 1) &&
                                                   valid.at<unsigned char>(v - 1, u) && valid.at<unsigned char>(v + 1, u)
                                               ? 1.0f
                                               : 0.0f;
    valid_source_ = valid.data;
    samples_ = 0;
  }
  // Gradient and how much of the textured view changed since the last sample.
  const float textured_g2 = static_cast<float>(2.0 * options_.min_gradient * options_.min_gradient);
  std::int64_t textured = 0, changed = 0;
  for (int v = 1; v + 1 < h; ++v) {
    float* __restrict cx = cur_gx_.ptr<float>(v);
    float* __restrict cy = cur_gy_.ptr<float>(v);
    const float* __restrict weight = gradient_weight_.ptr<float>(v);
    const unsigned char* row = level_image.ptr<unsigned char>(v);
    const unsigned char* up = level_image.ptr<unsigned char>(v - 1);
    const unsigned char* down = level_image.ptr<unsigned char>(v + 1);
    for (int u = 1; u + 1 < w; ++u) {
      cx[u] = 0.5f * weight[u] * (static_cast<float>(row[u + 1]) - static_cast<float>(row[u - 1]));
      cy[u] = 0.5f * weight[u] * (static_cast<float>(down[u]) - static_cast<float>(up[u]));
    }
    const float* __restrict lx = last_gx_.ptr<float>(v);
    const float* __restrict ly = last_gy_.ptr<float>(v);
    int row_textured = 0, row_changed = 0;
    for (int u = 1; u + 1 < w; ++u) {
      const float both = cx[u] * cx[u] + cy[u] * cy[u] + lx[u] * lx[u] + ly[u] * ly[u];
      const float dx = cx[u] - lx[u], dy = cy[u] - ly[u];
      const int is_textured = both >= textured_g2;
      row_textured += is_textured;
      row_changed += is_textured & (dx * dx + dy * dy >= 0.5f * both);
    }
    textured += row_textured;
    changed += row_changed;
  }
  changed_share_ = textured > 0 ? static_cast<double>(changed) / static_cast<double>(textured) : 0.0;
  if (samples_ > 0 && changed_share_ < options_.min_changed_share) return false;
  std::swap(cur_gx_, last_gx_);
  std::swap(cur_gy_, last_gy_);
  Update(valid);
  return true;
}

void StaticRegionMask::Update(const cv::Mat& valid) {
  const int w = valid.cols, h = valid.rows;
  // Plain running mean over the first samples, then exponential (about `window` samples).
  const float alpha = static_cast<float>(std::max(1.0 / (samples_ + 1), 1.0 / options_.window));
  // (__restrict: six distinct images; with them the loop vectorizes, the same operations per pixel.)
  for (int v = 0; v < h; ++v) {
    float* __restrict pgx = gx_.ptr<float>(v);
    float* __restrict pgy = gy_.ptr<float>(v);
    float* __restrict pe = energy_.ptr<float>(v);
    float* __restrict pf = fixed2_.ptr<float>(v);
    const float* __restrict sx = last_gx_.ptr<float>(v);
    const float* __restrict sy = last_gy_.ptr<float>(v);
    for (int u = 0; u < w; ++u) {
      const float gx = pgx[u] + alpha * (sx[u] - pgx[u]);
      const float gy = pgy[u] + alpha * (sy[u] - pgy[u]);
      pgx[u] = gx;
      pgy[u] = gy;
      pe[u] += alpha * (sx[u] * sx[u] + sy[u] * sy[u] - pe[u]);
      pf[u] = gx * gx + gy * gy;
    }
  }
  ++samples_;
  if (!active()) return;

  // |G|^2 and E summed over 3 x 3 pixels: fixed texture, however fine, keeps |G|^2 = E at every pixel, the floor's
  // per-pixel ~1 / N fluctuates less over 9.
  BoxSum3(fixed2_, &pool_tmp_, &pool_fixed2_);
  BoxSum3(energy_, &pool_tmp_, &pool_e_);
  flagged_.create(valid.size(), CV_8UC1);
  const float ratio = static_cast<float>(options_.fixed_fraction);
  const float min_g2 = static_cast<float>(9.0 * options_.min_gradient * options_.min_gradient);
  for (int v = 0; v < h; ++v) {
    const float* pg = pool_fixed2_.ptr<float>(v);
    const float* pe = pool_e_.ptr<float>(v);
    const unsigned char* m = valid.ptr<unsigned char>(v);
    unsigned char* out = flagged_.ptr<unsigned char>(v);
    for (int u = 0; u < w; ++u)
      out[u] = static_cast<unsigned char>(((m[u] != 0) & (pg[u] >= min_g2) & (pg[u] >= ratio * pe[u])) * 255);
  }
  if (options_.dilate_px > 0) {
    Dilate(flagged_, options_.dilate_px, &dilate_tmp_, &mask_);
  } else {
    flagged_.copyTo(mask_);
  }
  int flagged = 0, total = 0;
  for (int v = 0; v < h; ++v) {
    const unsigned char* m = valid.ptr<unsigned char>(v);
    const unsigned char* f = mask_.ptr<unsigned char>(v);
    for (int u = 0; u < w; ++u) {
      const int in_view = m[u] != 0;
      total += in_view;
      flagged += in_view & (f[u] != 0);
    }
  }
  flagged_fraction_ = total > 0 ? static_cast<double>(flagged) / total : 0.0;
}

namespace {

// Whether rectified (level-0) pixel (u, v) is on a non-zero pixel of mask (at pyramid level `level`).
bool FlaggedOn(const cv::Mat& mask, int level, double u, double v) {
  if (mask.empty()) return false;
  const double scale = 1.0 / (1 << level);
  const int iu = static_cast<int>(std::lround(u * scale)), iv = static_cast<int>(std::lround(v * scale));
  if (iu < 0 || iv < 0 || iu >= mask.cols || iv >= mask.rows) return false;
  return mask.at<unsigned char>(iv, iu) != 0;
}

}  // namespace

bool StaticRegionMask::Flagged(double u, double v) const {
  return active() && FlaggedOn(mask_, options_.level, u, v);
}

void StaticRegionMask::FilterFeatures(FrameFeatures* features) const {
  if (active()) FilterFeatures(mask_, options_.level, features);
}

void StaticRegionMask::FilterFeatures(const cv::Mat& mask, int level, FrameFeatures* features) {
  if (mask.empty() || features == nullptr || features->empty()) return;
  const std::size_t n = features->keypoints_px.size();
  const bool has_points = features->points_cam_mm.size() == n;
  const bool has_descriptors = features->descriptors.rows == static_cast<int>(n);
  // Compacted in place; a descriptor buffer shared with someone else is copied first (not the case right after
  // extraction).
  if (has_descriptors && features->descriptors.u != nullptr && features->descriptors.u->refcount > 1)
    features->descriptors = features->descriptors.clone();
  std::size_t kept = 0;
  for (std::size_t i = 0; i < n; ++i) {
    const cv::Point2f& pt = features->keypoints_px[i].pt;
    if (FlaggedOn(mask, level, pt.x, pt.y)) continue;
    if (kept != i) {
      features->keypoints_px[kept] = features->keypoints_px[i];
      if (has_points) features->points_cam_mm[kept] = features->points_cam_mm[i];
      if (has_descriptors)
        std::memcpy(features->descriptors.ptr(static_cast<int>(kept)), features->descriptors.ptr(static_cast<int>(i)),
                    static_cast<std::size_t>(features->descriptors.cols * features->descriptors.elemSize()));
    }
    ++kept;
  }
  if (kept == n) return;
  features->keypoints_px.resize(kept);
  if (has_points) features->points_cam_mm.resize(kept);
  if (has_descriptors) features->descriptors = features->descriptors.rowRange(0, static_cast<int>(kept));
}

}  // namespace optix::detail
