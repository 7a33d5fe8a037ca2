// Absolute consistency checks of a keyframe -> frame alignment (alignment_checks.hpp).
#include "detail/alignment_checks.hpp"

#include "detail/binomial5.hpp"

#include <Eigen/Dense>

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

void SmoothForCheck(const cv::Mat& src, cv::Mat* dst, cv::Mat* tmp) { Binomial5(src, dst, tmp); }

WarpAgreement MeasureWarpAgreement(const cv::Mat& key, const cv::Mat& cur, const cv::Mat& valid_mask,
                                   const Eigen::Matrix3d& H_cur_key, const Eigen::Vector2d& center_px,
                                   double focal_px, const WarpAgreementOptions& options,
                                   WarpAgreementWorkspace* workspace) {
  WarpAgreement out;
  WarpAgreementWorkspace local;
  WarpAgreementWorkspace& ws = workspace ? *workspace : local;
  ws.blocks.clear();
  if (key.empty() || cur.empty() || key.size() != cur.size() || valid_mask.size() != key.size() ||
      key.type() != CV_8UC1 || cur.type() != CV_8UC1 || valid_mask.type() != CV_8UC1 || !(focal_px > 0.0))
    return out;
  const int block = options.block_px, step = options.sample_step_px;
  const std::size_t max_blocks =
      static_cast<std::size_t>(key.rows / block) * static_cast<std::size_t>(key.cols / block);
  if (ws.blocks.capacity() < max_blocks) ws.blocks.reserve(max_blocks);
  const double min_var = options.min_block_std * options.min_block_std;
  double zncc_sum = 0.0, contrast_sum = 0.0;
  int agreeing = 0;
  // Residual shift fit: normal equations of (t_u, t_v, omega) over the agreeing blocks (alignment_checks.hpp).
  Eigen::Matrix3d shift_normal = Eigen::Matrix3d::Zero();
  Eigen::Vector3d shift_rhs = Eigen::Vector3d::Zero();
  double max_radius_px = 0.0;
  for (int by = 0; by + block <= key.rows; by += block) {
    for (int bx = 0; bx + block <= key.cols; bx += block) {
      double sk = 0.0, sc = 0.0, skk = 0.0, scc = 0.0, skc = 0.0;
      // Per-block Lucas-Kanade step: c = a k + b + (a d_u) g_u + (a d_v) g_v, rows J = (k, 1, g_u, g_v). Its normal
      // equations are summed entry by entry (the (k, 1) block is sk, skk, n above): an Eigen 4x4 rankUpdate per
      // sample cost more than the whole photometric alignment of a direct frame.
      double sku = 0.0, skv = 0.0, su = 0.0, sv = 0.0, suu = 0.0, suv = 0.0, svv = 0.0, scu = 0.0, scv = 0.0;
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
          if (u < 1 || v < 1 || u + 1 >= key.cols || v + 1 >= key.rows) {  // the gradient's neighbours
            complete = false;
            break;
          }
          const double k = kp[u];
          const double gu = 0.5 * (kp[u + 1] - kp[u - 1]);
          const double gv = 0.5 * (key.ptr<unsigned char>(v + 1)[u] - key.ptr<unsigned char>(v - 1)[u]);
          sku += gu * k;
          skv += gv * k;
          su += gu;
          sv += gv;
          suu += gu * gu;
          suv += gv * gu;
          svv += gv * gv;
          scu += c * gu;
          scv += c * gv;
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
      if (zncc < options.agree_zncc) continue;
      ++agreeing;
      // The block's shift and its information (Schur complement of gain/offset, times a^2).
      Eigen::Matrix4d lk_normal;
      lk_normal << skk, sk, sku, skv,  //
          sk, static_cast<double>(n), su, sv,  //
          sku, su, suu, suv,  //
          skv, sv, suv, svv;
      const Eigen::Vector4d lk_rhs(skc, sc, scu, scv);
      const Eigen::Matrix2d Aaa = lk_normal.topLeftCorner<2, 2>();
      if (std::abs(Aaa.determinant()) < 1e-9) continue;
      const Eigen::Matrix2d Aaa_inv = Aaa.inverse();
      const Eigen::Matrix2d Aga = lk_normal.bottomLeftCorner<2, 2>();  // gradient x (gain, offset)
      const Eigen::Matrix2d S = lk_normal.bottomRightCorner<2, 2>() - Aga * Aaa_inv * Aga.transpose();
      const Eigen::Vector2d S_rhs = lk_rhs.tail<2>() - Aga * Aaa_inv * lk_rhs.head<2>();
      // Textured in both directions: the smaller eigenvalue of the gradient tensor per sample.
      const double tr = S.trace(), det = S.determinant();
      const double lambda_min = 0.5 * (tr - std::sqrt(std::max(tr * tr - 4.0 * det, 0.0)));
      if (!(lambda_min >= options.min_shift_gradient * options.min_shift_gradient * n)) continue;
      const Eigen::Vector2d ad = S.inverse() * S_rhs;  // (a d_u, a d_v)
      const Eigen::Vector2d ab = Aaa_inv * (lk_rhs.head<2>() - Aga.transpose() * ad);
      const double gain = ab(0);
      if (!(gain > 0.2)) continue;
      const Eigen::Vector2d d = ad / gain;
      if (!(d.norm() <= options.max_block_shift_px)) continue;
      const Eigen::Matrix2d H = gain * gain * S;
      // Noise of the block's fit: residual variance of the 4-parameter least squares; the stored information is
      // that of the shift in units of this noise.
      const double rss = scc - (ab(0) * lk_rhs(0) + ab(1) * lk_rhs(1) + ad.dot(lk_rhs.tail<2>()));
      const double sigma2 = std::max(rss, 1e-6) / std::max(n - 4, 1);
      const double ru = bx + 0.5 * block - center_px.x(), rv = by + 0.5 * block - center_px.y();
      Eigen::Matrix<double, 2, 3> Jb;
      Jb << 1.0, 0.0, -rv, 0.0, 1.0, ru;
      shift_normal += Jb.transpose() * H * Jb;
      shift_rhs += Jb.transpose() * H * d;
      max_radius_px = std::max(max_radius_px, std::hypot(ru, rv));
      ws.blocks.push_back({d.x(), d.y(), ru, rv, H(0, 0) / sigma2, H(0, 1) / sigma2, H(1, 1) / sigma2});
      ++out.shift_blocks;
    }
  }
  if (out.shift_blocks >= 3) {
    const Eigen::Vector3d theta = shift_normal.ldlt().solve(shift_rhs);
    if (theta.allFinite()) {
      out.shift_px = theta.head<2>();
      out.shift_rotation_rad = theta(2);
      out.residual_shift_px = out.shift_px.norm() + std::abs(out.shift_rotation_rad) * max_radius_px;
      // Consistency: the share of the blocks whose own shift leaves the fitted correction beyond their noise
      // (chi-square of 2 degrees of freedom above outlier_chi2) and by more than outlier_shift_px.
      int outliers = 0;
      for (const WarpAgreementWorkspace::Block& b : ws.blocks) {
        const double eu = b.du - (out.shift_px.x() - out.shift_rotation_rad * b.rv);
        const double ev = b.dv - (out.shift_px.y() + out.shift_rotation_rad * b.ru);
        const double chi2 = b.h00 * eu * eu + 2.0 * b.h01 * eu * ev + b.h11 * ev * ev;
        if (chi2 > options.outlier_chi2 && eu * eu + ev * ev > options.outlier_shift_px * options.outlier_shift_px)
          ++outliers;
      }
      out.inconsistent_fraction = static_cast<double>(outliers) / out.shift_blocks;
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
  if (agreement.residual_shift_px > rule.max_residual_shift_px) return false;
  if (agreement.inconsistent_fraction > rule.max_inconsistent_fraction) return false;
  return agreement.agreeing_fraction >= rule.min_agreeing_fraction;
}

}  // namespace optix::detail
