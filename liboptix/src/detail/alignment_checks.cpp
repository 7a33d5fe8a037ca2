// Absolute consistency checks of a keyframe -> frame alignment (alignment_checks.hpp).
#include "detail/alignment_checks.hpp"

#include <algorithm>
#include <cmath>
#include <cstdint>

namespace optix::detail {

namespace {

// Bilinear grey value at (u, v); false when any of the four neighbours is outside the valid mask.
bool SampleValid(const cv::Mat& image, const cv::Mat& mask, double u, double v, double* value) {
  if (!(u >= 0.0 && v >= 0.0)) return false;
  const int iu = static_cast<int>(u), iv = static_cast<int>(v);
  if (iu + 1 >= image.cols || iv + 1 >= image.rows) return false;
  const unsigned char* m0 = mask.ptr<unsigned char>(iv);
  const unsigned char* m1 = mask.ptr<unsigned char>(iv + 1);
  if (!m0[iu] || !m0[iu + 1] || !m1[iu] || !m1[iu + 1]) return false;
  const unsigned char* p0 = image.ptr<unsigned char>(iv);
  const unsigned char* p1 = image.ptr<unsigned char>(iv + 1);
  const double fu = u - iu, fv = v - iv;
  *value = (1.0 - fv) * ((1.0 - fu) * p0[iu] + fu * p0[iu + 1]) + fv * ((1.0 - fu) * p1[iu] + fu * p1[iu + 1]);
  return true;
}

}  // namespace

void SmoothForCheck(const cv::Mat& src, cv::Mat* dst, cv::Mat* tmp) {
  dst->create(src.size(), CV_8UC1);
  tmp->create(src.size(), CV_16UC1);
  const int w = src.cols, h = src.rows;
  for (int v = 0; v < h; ++v) {
    const unsigned char* s = src.ptr<unsigned char>(v);
    std::uint16_t* t = tmp->ptr<std::uint16_t>(v);
    for (int u = 0; u < w; ++u) {
      const int a = s[std::max(u - 2, 0)], b = s[std::max(u - 1, 0)], c = s[u], d = s[std::min(u + 1, w - 1)],
                e = s[std::min(u + 2, w - 1)];
      t[u] = static_cast<std::uint16_t>(a + 4 * b + 6 * c + 4 * d + e);
    }
  }
  for (int v = 0; v < h; ++v) {
    const std::uint16_t* r0 = tmp->ptr<std::uint16_t>(std::max(v - 2, 0));
    const std::uint16_t* r1 = tmp->ptr<std::uint16_t>(std::max(v - 1, 0));
    const std::uint16_t* r2 = tmp->ptr<std::uint16_t>(v);
    const std::uint16_t* r3 = tmp->ptr<std::uint16_t>(std::min(v + 1, h - 1));
    const std::uint16_t* r4 = tmp->ptr<std::uint16_t>(std::min(v + 2, h - 1));
    unsigned char* out = dst->ptr<unsigned char>(v);
    for (int u = 0; u < w; ++u)
      out[u] = static_cast<unsigned char>((r0[u] + 4 * r1[u] + 6 * r2[u] + 4 * r3[u] + r4[u] + 128) >> 8);
  }
}

WarpAgreement MeasureWarpAgreement(const cv::Mat& key, const cv::Mat& cur, const cv::Mat& valid_mask,
                                   const Eigen::Matrix3d& H_cur_key, const Eigen::Vector2d& center_px,
                                   double focal_px, const WarpAgreementOptions& options) {
  WarpAgreement out;
  if (key.empty() || cur.empty() || key.size() != cur.size() || valid_mask.size() != key.size() ||
      key.type() != CV_8UC1 || cur.type() != CV_8UC1 || valid_mask.type() != CV_8UC1 || !(focal_px > 0.0))
    return out;
  const int block = options.block_px, step = options.sample_step_px;
  const double min_var = options.min_block_std * options.min_block_std;
  double zncc_sum = 0.0, contrast_sum = 0.0;
  int agreeing = 0;
  for (int by = 0; by + block <= key.rows; by += block) {
    for (int bx = 0; bx + block <= key.cols; bx += block) {
      double sk = 0.0, sc = 0.0, skk = 0.0, scc = 0.0, skc = 0.0;
      int n = 0;
      bool complete = true;
      for (int v = by + step / 2; v < by + block && complete; v += step) {
        const unsigned char* km = valid_mask.ptr<unsigned char>(v);
        const unsigned char* kp = key.ptr<unsigned char>(v);
        for (int u = bx + step / 2; u < bx + block; u += step) {
          if (!km[u]) {
            complete = false;
            break;
          }
          const double xn = (u - center_px.x()) / focal_px, yn = (v - center_px.y()) / focal_px;
          const double wz = H_cur_key(2, 0) * xn + H_cur_key(2, 1) * yn + H_cur_key(2, 2);
          if (!(wz > 1e-9)) {
            complete = false;
            break;
          }
          const double wx = H_cur_key(0, 0) * xn + H_cur_key(0, 1) * yn + H_cur_key(0, 2);
          const double wy = H_cur_key(1, 0) * xn + H_cur_key(1, 1) * yn + H_cur_key(1, 2);
          double c = 0.0;
          if (!SampleValid(cur, valid_mask, center_px.x() + focal_px * wx / wz, center_px.y() + focal_px * wy / wz,
                           &c)) {
            complete = false;
            break;
          }
          const double k = kp[u];
          sk += k;
          sc += c;
          skk += k * k;
          scc += c * c;
          skc += k * c;
          ++n;
        }
      }
      if (!complete || n < 4) continue;
      const double var_k = skk / n - (sk / n) * (sk / n);
      const double var_c = scc / n - (sc / n) * (sc / n);
      if (var_k < min_var) continue;
      const double cov = skc / n - (sk / n) * (sc / n);
      const double zncc = var_c > 1e-9 ? cov / std::sqrt(var_k * var_c) : 0.0;
      ++out.blocks;
      zncc_sum += zncc;
      contrast_sum += std::sqrt(std::max(var_c, 0.0) / var_k);
      if (zncc >= options.agree_zncc) ++agreeing;
    }
  }
  if (out.blocks > 0) {
    out.mean_zncc = zncc_sum / out.blocks;
    out.agreeing_fraction = static_cast<double>(agreeing) / out.blocks;
    out.contrast_ratio = contrast_sum / out.blocks;
  }
  return out;
}

bool WarpAgrees(const WarpAgreement& agreement, double reference_zncc, const WarpAgreementRule& rule) {
  if (agreement.blocks < rule.min_blocks) return false;
  if (agreement.mean_zncc < rule.min_zncc) return false;
  if (reference_zncc > 0.0 && agreement.mean_zncc < rule.min_zncc_ratio * reference_zncc) return false;
  if (agreement.contrast_ratio < rule.min_contrast_ratio) return false;
  return agreement.agreeing_fraction >= rule.min_agreeing_fraction;
}

}  // namespace optix::detail
