// Absolute consistency checks of a keyframe -> frame alignment (alignment_checks.hpp).
#include "detail/alignment_checks.hpp"

#include "detail/binomial5.hpp"

#include <Eigen/Dense>

#include <algorithm>
#include <cmath>
#include <cstdint>
#include <cstring>

namespace optix::detail {

namespace {

bool SameContent(const cv::Mat& a, const cv::Mat& b) {
  if (a.size() != b.size() || a.type() != b.type()) return false;
  const std::size_t row_bytes = static_cast<std::size_t>(a.cols) * a.elemSize();
  for (int v = 0; v < a.rows; ++v)
    if (std::memcmp(a.ptr(v), b.ptr(v), row_bytes) != 0) return false;
  return true;
}

// The keyframe side of MeasureWarpAgreement (alignment_checks.hpp, WarpAgreementWorkspace): the same sample loops
// as the per-frame pass, over the keyframe only. A block is kept when every sample is valid in the keyframe and has
// its gradient neighbours, and its keyframe variance reaches min_var (other blocks never count).
void BuildKeyCache(const cv::Mat& key, const cv::Mat& valid_mask, const Eigen::Vector2d& center_px, double focal_px,
                   int block, int step, int subsample_min, double min_var, WarpAgreementWorkspace::KeyCache* cache) {
  key.copyTo(cache->key);
  valid_mask.copyTo(cache->mask);
  cache->cx = center_px.x();
  cache->cy = center_px.y();
  cache->focal = focal_px;
  cache->block = block;
  cache->step = step;
  cache->subsample_min = subsample_min;
  cache->min_var = min_var;
  cache->xn.resize(static_cast<std::size_t>(key.cols));
  cache->yn.resize(static_cast<std::size_t>(key.rows));
  for (int u = 0; u < key.cols; ++u) cache->xn[static_cast<std::size_t>(u)] = (u - center_px.x()) / focal_px;
  for (int v = 0; v < key.rows; ++v) cache->yn[static_cast<std::size_t>(v)] = (v - center_px.y()) / focal_px;
  cache->support.create(valid_mask.size(), CV_8UC1);
  for (int v = 0; v < valid_mask.rows; ++v) {
    const unsigned char* m0 = valid_mask.ptr<unsigned char>(v);
    const unsigned char* m1 = valid_mask.ptr<unsigned char>(std::min(v + 1, valid_mask.rows - 1));
    unsigned char* out = cache->support.ptr<unsigned char>(v);
    for (int u = 0; u + 1 < valid_mask.cols; ++u)
      out[u] = (m0[u] && m0[u + 1] && m1[u] && m1[u + 1] && v + 1 < valid_mask.rows) ? 1 : 0;
    out[valid_mask.cols - 1] = 0;
  }
  // The support rows as intervals where they are one (lo = -1: look the row up).
  cache->support_lo.assign(static_cast<std::size_t>(valid_mask.rows), -1);
  cache->support_hi.assign(static_cast<std::size_t>(valid_mask.rows), -1);
  for (int v = 0; v < valid_mask.rows; ++v) {
    const unsigned char* m = cache->support.ptr<unsigned char>(v);
    int first = -1, last = -1, runs = 0;
    for (int u = 0; u < valid_mask.cols; ++u) {
      if (!m[u]) continue;
      if (first < 0 || last != u - 1) ++runs;
      if (first < 0) first = u;
      last = u;
    }
    if (runs <= 1) {
      cache->support_lo[static_cast<std::size_t>(v)] = runs == 0 ? 1 : first;
      cache->support_hi[static_cast<std::size_t>(v)] = runs == 0 ? 0 : last;
    }
  }
  cache->key_blocks.clear();
  const std::size_t max_blocks =
      static_cast<std::size_t>(key.rows / block) * static_cast<std::size_t>(key.cols / block);
  if (cache->key_blocks.capacity() < max_blocks) cache->key_blocks.reserve(max_blocks);
  for (int by = 0; by + block <= key.rows; by += block) {
    for (int bx = 0; bx + block <= key.cols; bx += block) {
      WarpAgreementWorkspace::KeyBlock kb{bx, by, 0, 0, 0, 0, 0, 0, 0, 0, 0, 0, 0};
      bool complete = true;
      for (int v = by + step / 2; v < by + block && complete; v += step) {
        const unsigned char* km = valid_mask.ptr<unsigned char>(v);
        const unsigned char* kp = key.ptr<unsigned char>(v);
        for (int u = bx + step / 2; u < bx + block; u += step) {
          if (!km[u] || u < 1 || v < 1 || u + 1 >= key.cols || v + 1 >= key.rows) {
            complete = false;
            break;
          }
          const double k = kp[u];
          const double gu = 0.5 * (kp[u + 1] - kp[u - 1]);
          const double gv = 0.5 * (key.ptr<unsigned char>(v + 1)[u] - key.ptr<unsigned char>(v - 1)[u]);
          kb.sku += gu * k;
          kb.skv += gv * k;
          kb.su += gu;
          kb.sv += gv;
          kb.suu += gu * gu;
          kb.suv += gv * gu;
          kb.svv += gv * gv;
          kb.sk += k;
          kb.skk += k * k;
          ++kb.n;
        }
      }
      if (!complete || kb.n < 4) continue;
      const int n = kb.n;
      kb.var_k = kb.skk / n - (kb.sk / n) * (kb.sk / n);
      if (kb.var_k < min_var) continue;
      cache->key_blocks.push_back(kb);
    }
  }
  // One block in s of the grid where enough stay (WarpAgreementOptions::subsample_min_blocks), in the same order.
  cache->stride = 1;
  auto kept = [block](const WarpAgreementWorkspace::KeyBlock& kb, int s) {
    return (kb.bx / block + (s / 2) * (kb.by / block)) % s == 0;
  };
  if (subsample_min > 0 && static_cast<int>(cache->key_blocks.size()) > subsample_min) {
    for (int s : {4, 2}) {
      const auto n = std::count_if(cache->key_blocks.begin(), cache->key_blocks.end(),
                                   [&](const WarpAgreementWorkspace::KeyBlock& kb) { return kept(kb, s); });
      if (n >= subsample_min) {
        cache->stride = s;
        break;
      }
    }
  }
  if (cache->stride > 1) {
    const int s = cache->stride;
    cache->key_blocks.erase(std::remove_if(cache->key_blocks.begin(), cache->key_blocks.end(),
                                           [&](const WarpAgreementWorkspace::KeyBlock& kb) { return !kept(kb, s); }),
                            cache->key_blocks.end());
  }
  cache->valid = true;
}

// The workspace's cache for these inputs, built when none matches (the least recently used one is replaced).
const WarpAgreementWorkspace::KeyCache& KeyCacheFor(const cv::Mat& key, const cv::Mat& valid_mask,
                                                    const Eigen::Vector2d& center_px, double focal_px, int block,
                                                    int step, int subsample_min, double min_var,
                                                    WarpAgreementWorkspace* ws) {
  ++ws->uses;
  for (WarpAgreementWorkspace::KeyCache& c : ws->caches) {
    if (c.valid && c.block == block && c.step == step && c.subsample_min == subsample_min && c.min_var == min_var &&
        c.cx == center_px.x() && c.cy == center_px.y() && c.focal == focal_px && SameContent(c.key, key) &&
        SameContent(c.mask, valid_mask)) {
      c.last_use = ws->uses;
      return c;
    }
  }
  // Replace a cache of the same size first (no reallocation), else the least recently used one.
  WarpAgreementWorkspace::KeyCache* target = nullptr;
  for (WarpAgreementWorkspace::KeyCache& c : ws->caches)
    if (c.valid && c.key.size() == key.size() && (target == nullptr || c.last_use < target->last_use)) target = &c;
  if (target == nullptr) {
    target = &ws->caches[0];
    for (WarpAgreementWorkspace::KeyCache& c : ws->caches)
      if (!c.valid || c.last_use < target->last_use) target = &c;
  }
  BuildKeyCache(key, valid_mask, center_px, focal_px, block, step, subsample_min, min_var, target);
  target->last_use = ws->uses;
  return *target;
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
  const int block = options.block_px, step = options.sample_step_px, first = step / 2;
  const std::size_t max_blocks =
      static_cast<std::size_t>(key.rows / block) * static_cast<std::size_t>(key.cols / block);
  if (ws.blocks.capacity() < max_blocks) ws.blocks.reserve(max_blocks);
  const double min_var = options.min_block_std * options.min_block_std;
  // The keyframe side (blocks complete and textured in the keyframe, their sums): once per keyframe.
  const WarpAgreementWorkspace::KeyCache& cache =
      KeyCacheFor(key, valid_mask, center_px, focal_px, block, step, std::max(0, options.subsample_min_blocks), min_var,
                  &ws);
  const double h00 = H_cur_key(0, 0), h01 = H_cur_key(0, 1), h02 = H_cur_key(0, 2);
  const double h10 = H_cur_key(1, 0), h11 = H_cur_key(1, 1), h12 = H_cur_key(1, 2);
  const double h20 = H_cur_key(2, 0), h21 = H_cur_key(2, 1), h22 = H_cur_key(2, 2);
  const double cx = center_px.x(), cy = center_px.y();
  const int cols = cur.cols, rows = cur.rows;
  // The homography's column terms h_r0 * xn of every column: the products the per-sample warp below would form,
  // formed once per call.
  const std::size_t ncols = static_cast<std::size_t>(cols);
  ws.column_terms.resize(3 * ncols);
  double* const col_x = ws.column_terms.data();
  double* const col_y = col_x + ncols;
  double* const col_z = col_y + ncols;
  for (std::size_t u = 0; u < ncols; ++u) {
    const double xn = cache.xn[u];
    col_x[u] = h00 * xn;
    col_y[u] = h10 * xn;
    col_z[u] = h20 * xn;
  }
  double zncc_sum = 0.0, contrast_sum = 0.0;
  int agreeing = 0;
  // Residual shift fit: normal equations of (t_u, t_v, omega) over the agreeing blocks (alignment_checks.hpp).
  Eigen::Matrix3d shift_normal = Eigen::Matrix3d::Zero();
  Eigen::Vector3d shift_rhs = Eigen::Vector3d::Zero();
  double max_radius_px = 0.0;
  // A block row's samples in chunks: first the warp of all of them (no branches: it vectorizes), then the
  // validity tests, bilinear samples and sums in sample order (bit-identical to one sample at a time).
  const int* const support_lo = cache.support_lo.data();
  const int* const support_hi = cache.support_hi.data();
  constexpr int kChunk = 16;
  alignas(16) double warp_z[kChunk], warp_u[kChunk], warp_v[kChunk];
  for (const WarpAgreementWorkspace::KeyBlock& kb : cache.key_blocks) {
    const int bx = kb.bx, by = kb.by, n = kb.n;
    const double sk = kb.sk, skk = kb.skk;
    // Per-block Lucas-Kanade step: c = a k + b + (a d_u) g_u + (a d_v) g_v, rows J = (k, 1, g_u, g_v). Its normal
    // equations are summed entry by entry (the (k, 1) block is sk, skk, n); the keyframe's entries come from the
    // cache, the frame's here.
    const double sku = kb.sku, skv = kb.skv, su = kb.su, sv = kb.sv, suu = kb.suu, suv = kb.suv, svv = kb.svv;
    double sc = 0.0, scc = 0.0, skc = 0.0, scu = 0.0, scv = 0.0;
    bool complete = true;
    const int u_begin = bx + first;
    const int row_samples = (block - first + step - 1) / step;
    for (int v = by + first; v < by + block && complete; v += step) {
      const unsigned char* kp = key.ptr<unsigned char>(v);
      const unsigned char* kp_up = key.ptr<unsigned char>(v - 1);
      const unsigned char* kp_down = key.ptr<unsigned char>(v + 1);
      const double yn = cache.yn[static_cast<std::size_t>(v)];
      const double row_x = h01 * yn, row_y = h11 * yn, row_z = h21 * yn;
      for (int j0 = 0; j0 < row_samples && complete; j0 += kChunk) {
        const int len = std::min(kChunk, row_samples - j0);
        const int u0 = u_begin + j0 * step;
        for (int j = 0; j < len; ++j) {
          const int u = u0 + j * step;
          const double wz = col_z[u] + row_z + h22;
          const double wx = col_x[u] + row_x + h02;
          const double wy = col_y[u] + row_y + h12;
          warp_z[j] = wz;
          warp_u[j] = cx + focal_px * wx / wz;
          warp_v[j] = cy + focal_px * wy / wz;
        }
        for (int j = 0; j < len; ++j) {
          const int u = u0 + j * step;
          if (!(warp_z[j] > 1e-9)) {
            complete = false;
            break;
          }
          // Bilinear grey value of the frame; every neighbour in the valid view (cache.support).
          const double cu = warp_u[j], cv_ = warp_v[j];
          if (!(cu >= 0.0 && cv_ >= 0.0)) {
            complete = false;
            break;
          }
          const int iu = static_cast<int>(cu), iv = static_cast<int>(cv_);
          if (iu + 1 >= cols || iv + 1 >= rows) {
            complete = false;
            break;
          }
          const int lo = support_lo[iv];
          if (lo >= 0 ? iu < lo || iu > support_hi[iv] : !cache.support.ptr<unsigned char>(iv)[iu]) {
            complete = false;
            break;
          }
          const unsigned char* p0 = cur.ptr<unsigned char>(iv);
          const unsigned char* p1 = cur.ptr<unsigned char>(iv + 1);
          const double fu = cu - iu, fv = cv_ - iv;
          const double c =
              (1.0 - fv) * ((1.0 - fu) * p0[iu] + fu * p0[iu + 1]) + fv * ((1.0 - fu) * p1[iu] + fu * p1[iu + 1]);
          const double k = kp[u];
          const double gu = 0.5 * (kp[u + 1] - kp[u - 1]);
          const double gv = 0.5 * (kp_down[u] - kp_up[u]);
          scu += c * gu;
          scv += c * gv;
          sc += c;
          scc += c * c;
          skc += k * c;
        }
      }
    }
    if (!complete) continue;
    const double var_k = kb.var_k;
    const double var_c = scc / n - (sc / n) * (sc / n);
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
