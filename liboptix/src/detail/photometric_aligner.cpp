// Inverse-compositional photometric homography alignment (photometric_aligner.hpp).
#include "detail/photometric_aligner.hpp"

#include <opencv2/imgproc.hpp>

#include <Eigen/Dense>

#include <algorithm>
#include <cmath>
#include <limits>
#include <vector>

namespace optix::detail {

namespace {

// Smoothed image divided by its local mean (normalized convolution inside the valid mask), times 100. The
// illumination of a ring light falls off smoothly over the image (vignetting) and is fixed to the camera, not the
// floor; after the division each pixel depends on the floor's reflectance pattern only, so the photometric error
// of a correct alignment is zero again. Lighting flicker (a global gain) cancels as well.
cv::Mat Normalize(const cv::Mat& image, const cv::Mat& valid_mask, double sigma, int radius_px) {
  cv::Mat as_float;
  image.convertTo(as_float, CV_32F);
  cv::Mat smooth = as_float;
  if (sigma > 0.0) {
    const int r = std::max(1, static_cast<int>(std::ceil(3.0 * sigma)));
    cv::GaussianBlur(as_float, smooth, cv::Size(2 * r + 1, 2 * r + 1), sigma, sigma, cv::BORDER_REPLICATE);
  }
  if (radius_px <= 0) return smooth;
  cv::Mat mask_f;
  valid_mask.convertTo(mask_f, CV_32F, 1.0 / 255.0);
  cv::Mat num = as_float.mul(mask_f), den = mask_f.clone();
  const cv::Size box(2 * radius_px + 1, 2 * radius_px + 1);
  for (int pass = 0; pass < 2; ++pass) {  // two box passes: a smooth (triangular) window
    cv::boxFilter(num, num, CV_32F, box, cv::Point(-1, -1), true, cv::BORDER_CONSTANT);
    cv::boxFilter(den, den, CV_32F, box, cv::Point(-1, -1), true, cv::BORDER_CONSTANT);
  }
  cv::Mat local(smooth.size(), CV_32F);
  std::vector<float> levels;
  levels.reserve(static_cast<std::size_t>(local.total() / 64 + 1));
  for (int v = 0; v < local.rows; ++v) {
    const float* pn = num.ptr<float>(v);
    const float* pd = den.ptr<float>(v);
    const unsigned char* pm = valid_mask.ptr<unsigned char>(v);
    float* pl = local.ptr<float>(v);
    for (int u = 0; u < local.cols; ++u) {
      pl[u] = pd[u] > 0.05f ? pn[u] / pd[u] : 0.0f;
      if (pm[u] && (u % 8) == 0 && (v % 8) == 0) levels.push_back(pl[u]);
    }
  }
  // Specular hot spots of the light are fixed in the image and far brighter than the floor around them: their
  // pixels (local mean well above the image's typical level) are marked unusable (-1) instead of being aligned.
  float bright = std::numeric_limits<float>::max();
  if (!levels.empty()) {
    std::nth_element(levels.begin(), levels.begin() + levels.size() / 2, levels.end());
    bright = 1.35f * levels[levels.size() / 2];
  }
  cv::Mat out(smooth.size(), CV_32F);
  for (int v = 0; v < out.rows; ++v) {
    const float* ps = smooth.ptr<float>(v);
    const float* pl = local.ptr<float>(v);
    float* po = out.ptr<float>(v);
    for (int u = 0; u < out.cols; ++u) po[u] = pl[u] > 1.0f && pl[u] < bright ? 100.0f * ps[u] / pl[u] : -1.0f;
  }
  return out;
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

}  // namespace

void PhotometricAligner::SetTemplate(const cv::Mat& key_rectified, const cv::Mat& valid_mask,
                                     const Eigen::Vector2d& center_px, double focal_px) {
  center_px_ = center_px;
  focal_px_ = focal_px;
  points_.clear();
  values_.clear();
  jacobians_.clear();
  const cv::Mat smooth = Normalize(key_rectified, valid_mask, options_.blur_sigma_px, options_.normalization_radius_px);
  cv::Mat gx, gy;
  // Central differences: d/du I = (I(u+1) - I(u-1)) / 2.
  cv::Sobel(smooth, gx, CV_32F, 1, 0, 1, 0.5);
  cv::Sobel(smooth, gy, CV_32F, 0, 1, 1, 0.5);
  const int block = options_.block_px;
  const float min_g2 = static_cast<float>(options_.min_gradient * options_.min_gradient);
  const int sat = options_.saturation_level;
  std::vector<std::pair<float, cv::Point>> candidates;
  for (int by = 1; by + 1 < key_rectified.rows; by += block) {
    for (int bx = 1; bx + 1 < key_rectified.cols; bx += block) {
      candidates.clear();
      const int y_end = std::min(by + block, key_rectified.rows - 1);
      const int x_end = std::min(bx + block, key_rectified.cols - 1);
      for (int v = by; v < y_end; ++v) {
        const unsigned char* m = valid_mask.ptr<unsigned char>(v);
        const float* pgx = gx.ptr<float>(v);
        const float* pgy = gy.ptr<float>(v);
        for (int u = bx; u < x_end; ++u) {
          if (m[u] == 0) continue;
          const float g2 = pgx[u] * pgx[u] + pgy[u] * pgy[u];
          if (g2 < min_g2) continue;
          bool saturated = false;
          for (int dv = -1; dv <= 1 && !saturated; ++dv)
            for (int du = -1; du <= 1; ++du)
              if (key_rectified.at<unsigned char>(v + dv, u + du) >= sat || smooth.at<float>(v + dv, u + du) < 0.0f)
                saturated = true;
          if (!saturated) candidates.emplace_back(g2, cv::Point(u, v));
        }
      }
      const int keep = std::min<int>(options_.pixels_per_block, static_cast<int>(candidates.size()));
      std::partial_sort(candidates.begin(), candidates.begin() + keep, candidates.end(),
                        [](const auto& a, const auto& b) { return a.first > b.first; });
      for (int k = 0; k < keep; ++k) {
        const cv::Point p = candidates[k].second;
        const Eigen::Vector2d x((p.x - center_px_.x()) / focal_px_, (p.y - center_px_.y()) / focal_px_);
        // Gradient with respect to normalized coordinates.
        const double gu = gx.at<float>(p) * focal_px_, gv = gy.at<float>(p) * focal_px_;
        Eigen::Matrix<double, 8, 1> j;
        j << gu * x.x(), gu * x.y(), gu, gv * x.x(), gv * x.y(), gv,
            -(gu * x.x() + gv * x.y()) * x.x(), -(gu * x.x() + gv * x.y()) * x.y();
        points_.push_back(x);
        values_.push_back(smooth.at<float>(p));
        jacobians_.push_back(j);
      }
    }
  }
}

PhotometricAligner::Result PhotometricAligner::Align(const cv::Mat& cur_rectified, const cv::Mat& valid_mask,
                                                     const Eigen::Matrix3d& H_init) const {
  Result result;
  result.H_cur_key = H_init / H_init(2, 2);
  if (points_.empty()) return result;
  const cv::Mat smooth = Normalize(cur_rectified, valid_mask, options_.blur_sigma_px, options_.normalization_radius_px);
  const int n = static_cast<int>(points_.size());
  const int cols = smooth.cols, rows = smooth.rows;
  const int sat = options_.saturation_level;
  const Eigen::Matrix<double, 8, 4> basis = SimilarityBasis();
  const int dof = options_.full_homography ? 8 : 4;

  std::vector<double> residual(n), weight(n, 1.0);
  std::vector<float> sampled(n);
  std::vector<unsigned char> used(n);
  std::vector<double> abs_residual;
  abs_residual.reserve(n);
  double gain = 1.0, offset = 0.0;
  Eigen::Matrix3d H = result.H_cur_key;
  const double corner_x = 0.5 * cols / focal_px_, corner_y = 0.5 * rows / focal_px_;

  for (int it = 0; it < options_.max_iterations; ++it) {
    result.iterations = it + 1;
    // Sample the current frame at the warped template points.
    int count = 0;
    for (int i = 0; i < n; ++i) {
      used[i] = 0;
      const Eigen::Vector3d w = H * Eigen::Vector3d(points_[i].x(), points_[i].y(), 1.0);
      if (!(w.z() > 1e-9)) continue;
      const double u = center_px_.x() + focal_px_ * w.x() / w.z();
      const double v = center_px_.y() + focal_px_ * w.y() / w.z();
      const int u0 = static_cast<int>(std::floor(u)), v0 = static_cast<int>(std::floor(v));
      if (u0 < 0 || v0 < 0 || u0 + 1 >= cols || v0 + 1 >= rows) continue;
      const unsigned char* m0 = valid_mask.ptr<unsigned char>(v0);
      const unsigned char* m1 = valid_mask.ptr<unsigned char>(v0 + 1);
      if (!m0[u0] || !m0[u0 + 1] || !m1[u0] || !m1[u0 + 1]) continue;
      const unsigned char* r0 = cur_rectified.ptr<unsigned char>(v0);
      const unsigned char* r1 = cur_rectified.ptr<unsigned char>(v0 + 1);
      if (r0[u0] >= sat || r0[u0 + 1] >= sat || r1[u0] >= sat || r1[u0 + 1] >= sat) continue;
      const double fu = u - u0, fv = v - v0;
      const float* s0 = smooth.ptr<float>(v0);
      const float* s1 = smooth.ptr<float>(v0 + 1);
      if (s0[u0] < 0.0f || s0[u0 + 1] < 0.0f || s1[u0] < 0.0f || s1[u0 + 1] < 0.0f) continue;  // hot spot
      sampled[i] = static_cast<float>((1.0 - fv) * ((1.0 - fu) * s0[u0] + fu * s0[u0 + 1]) +
                                      fv * ((1.0 - fu) * s1[u0] + fu * s1[u0 + 1]));
      used[i] = 1;
      ++count;
    }
    result.num_pixels = count;
    if (count < 8 * dof) return result;

    // Photometric gain and offset: weighted least squares of sampled = gain * template + offset.
    {
      double sw = 0, st = 0, si = 0, stt = 0, sti = 0;
      for (int i = 0; i < n; ++i) {
        if (!used[i]) continue;
        const double w = weight[i], t = values_[i], s = sampled[i];
        sw += w, st += w * t, si += w * s, stt += w * t * t, sti += w * t * s;
      }
      const double det = sw * stt - st * st;
      if (det > 1e-9 * sw * sw) {
        gain = (sw * sti - st * si) / det;
        offset = (si - gain * st) / sw;
      }
      if (!(gain > 0.2 && gain < 5.0)) {
        gain = 1.0;
        offset = 0.0;
      }
    }
    abs_residual.clear();
    for (int i = 0; i < n; ++i) {
      if (!used[i]) continue;
      residual[i] = (sampled[i] - offset) / gain - values_[i];
      abs_residual.push_back(std::abs(residual[i]));
    }
    const std::size_t mid = abs_residual.size() / 2;
    std::nth_element(abs_residual.begin(), abs_residual.begin() + mid, abs_residual.end());
    const double scale = std::max(0.5, 1.4826 * abs_residual[mid]);
    const double k = options_.huber_scale * scale;

    Eigen::Matrix<double, 8, 8> A = Eigen::Matrix<double, 8, 8>::Zero();
    Eigen::Matrix<double, 8, 1> b = Eigen::Matrix<double, 8, 1>::Zero();
    double sum2 = 0.0;
    int inliers = 0;
    for (int i = 0; i < n; ++i) {
      if (!used[i]) continue;
      const double e = residual[i], ae = std::abs(e);
      const double w = ae <= k ? 1.0 : k / ae;
      weight[i] = w;
      if (ae <= k) ++inliers;
      sum2 += e * e;
      A.selfadjointView<Eigen::Upper>().rankUpdate(jacobians_[i], w);
      b += (w * e) * jacobians_[i];
    }
    A = A.selfadjointView<Eigen::Upper>();
    result.rms = std::sqrt(sum2 / count);
    result.inlier_fraction = static_cast<double>(inliers) / count;
    Eigen::Matrix<double, 8, 1> delta;
    if (dof == 8) {
      delta = A.ldlt().solve(b);
    } else {
      const Eigen::Matrix4d A4 = basis.transpose() * A * basis;
      const Eigen::Vector4d b4 = basis.transpose() * b;
      delta = basis * A4.ldlt().solve(b4);
    }
    if (!delta.allFinite()) return result;
    const Eigen::Matrix3d step = Eigen::Matrix3d::Identity() + Generator(delta);
    H = H * step.inverse();
    H /= H(2, 2);
    // Largest displacement of the image corners caused by this step, px.
    double moved = 0.0;
    for (double sx : {-corner_x, corner_x}) {
      for (double sy : {-corner_y, corner_y}) {
        const Eigen::Vector3d c(sx, sy, 1.0);
        const Eigen::Vector3d d = step * c;
        moved = std::max(moved, focal_px_ * (d.head<2>() / d.z() - c.head<2>()).norm());
      }
    }
    result.H_cur_key = H;
    result.gain = gain;
    result.offset = offset;
    if (moved < options_.epsilon_px) break;
  }
  result.success = result.H_cur_key.allFinite();
  return result;
}

}  // namespace optix::detail
