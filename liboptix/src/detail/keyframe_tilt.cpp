// Joint keyframe / frame tilt fit at the keyframe switch (keyframe_tilt.hpp).
#include "detail/keyframe_tilt.hpp"

#include <Eigen/Cholesky>
#include <Eigen/Dense>

#include <array>
#include <cmath>

namespace optix::detail {

namespace {

// theta, log sigma, tx, ty, w_cur - w_key (2), w_key (2)
using Params = Eigen::Matrix<double, 8, 1>;

PlanarMotion MotionOf(const Params& p) {
  PlanarMotion m;
  m.theta_rad = p(0);
  m.sigma = std::exp(p(1));
  m.t = Eigen::Vector2d(p(2), p(3));
  m.tilt_cur_rad = p.segment<2>(4) + p.segment<2>(6);
  return m;
}

}  // namespace

JointTiltFit FitPlanarMotionJointTilt(const Eigen::Matrix3d& H_key_cur, const JointTiltPrior& prior,
                                      const PlanarMotion& init, const Eigen::Vector2d& half_extent, double focal_px,
                                      double homography_noise_px, bool estimate_scale) {
  constexpr int m = kHomographyGridSize * kHomographyGridSize;
  // Grid residuals (in noise units), the chain's prior on w_key and the transition prior on w_cur given w_key.
  constexpr int n = 2 * m + 4;
  using Residuals = Eigen::Matrix<double, n, 1>;
  HomographyGrid samples, targets;
  SampleHomographyGrid(H_key_cur, half_extent, &samples, &targets);
  const double data_scale = focal_px / homography_noise_px;
  // Whitening of the keyframe prior: r = L^-1 (w_key - mean) with key_cov = L L^T.
  const Eigen::Matrix2d key_whiten = prior.key_cov.llt().matrixL().solve(Eigen::Matrix2d::Identity());
  const bool estimate_relative = prior.change_sigma_rad > 0.0;
  const double change_scale = estimate_relative ? 1.0 / prior.change_sigma_rad : 0.0;  // 1 / inf = 0: free
  auto residuals = [&](const Params& p) {
    const PlanarMotion motion = MotionOf(p);
    const Eigen::Matrix3d H = TiltHomography(p.segment<2>(6)) * SimilarityHomography(motion) *
                              TiltHomography(motion.tilt_cur_rad).transpose();
    Residuals r;
    for (int k = 0; k < m; ++k) r.segment<2>(2 * k) = data_scale * (ApplyHomography(H, samples[k]) - targets[k]);
    r.segment<2>(2 * m) = key_whiten * (p.segment<2>(6) - prior.key_rad);
    // w_cur - decay w_key = (w_cur - w_key) + (1 - decay) w_key.
    r.tail<2>() = change_scale * (p.segment<2>(4) + (1.0 - prior.decay) * p.segment<2>(6));
    return r;
  };
  Params p;
  const Eigen::Vector2d relative = init.tilt_cur_rad - prior.key_rad;
  p << init.theta_rad, std::log(init.sigma), init.t.x(), init.t.y(), relative.x(), relative.y(), prior.key_rad.x(),
      prior.key_rad.y();
  bool free[8] = {true, estimate_scale, true, true, estimate_relative, estimate_relative, true, true};
  const Eigen::Matrix<double, 8, 8> A = GaussNewtonFixedSize(residuals, free, 1e-7, 15, 1e-13, &p);
  JointTiltFit out;
  if (!p.allFinite()) return out;
  out.motion = MotionOf(p);
  const Residuals r = residuals(p);
  out.motion.rms_px = homography_noise_px * std::sqrt(r.head<2 * m>().squaredNorm() / m);
  out.tilt_key_rad = p.segment<2>(6);
  // Covariance of (w_cur - w_key, w_key) (a held parameter has none); w_cur = sum of the two.
  Eigen::Matrix<double, 8, 8> covariance = A.inverse();
  for (int c = 0; c < 8; ++c) {
    if (free[c]) continue;
    covariance.row(c).setZero();
    covariance.col(c).setZero();
  }
  const Eigen::Matrix2d cov_rel = covariance.block<2, 2>(4, 4);
  out.tilt_relative_rad = p.segment<2>(4);
  out.tilt_relative_cov = cov_rel;
  out.tilt_key_cov = covariance.block<2, 2>(6, 6);
  out.tilt_cur_cov = out.tilt_key_cov + cov_rel + covariance.block<2, 2>(4, 6) + covariance.block<2, 2>(6, 4);
  out.tilt_cur_sigma_rad = std::sqrt(0.5 * out.tilt_cur_cov.trace());
  out.tilt_key_sigma_rad = std::sqrt(0.5 * out.tilt_key_cov.trace());
  out.tilt_relative_sigma_rad = std::sqrt(0.5 * cov_rel.trace());
  out.log_sigma_var = covariance(1, 1);
  out.success = std::isfinite(out.tilt_cur_sigma_rad) && std::isfinite(out.tilt_key_sigma_rad) &&
                out.tilt_cur_cov.allFinite();
  return out;
}

}  // namespace optix::detail
