// Joint keyframe / frame tilt fit at the keyframe switch (keyframe_tilt.hpp).
#include "detail/keyframe_tilt.hpp"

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

JointTiltFit FitPlanarMotionJointTilt(const Eigen::Matrix3d& H_key_cur, const Eigen::Vector2d& tilt_key_prior_rad,
                                      double tilt_key_sigma_rad, const PlanarMotion& init,
                                      const Eigen::Vector2d& half_extent, double focal_px, double homography_noise_px,
                                      bool estimate_scale, bool estimate_relative_tilt) {
  constexpr int m = kHomographyGridSize * kHomographyGridSize;
  constexpr int n = 2 * m + 2;  // grid residuals (in noise units) and the prior on w_key
  using Residuals = Eigen::Matrix<double, n, 1>;
  HomographyGrid samples, targets;
  SampleHomographyGrid(H_key_cur, half_extent, &samples, &targets);
  const double data_scale = focal_px / homography_noise_px;
  const double prior_scale = 1.0 / tilt_key_sigma_rad;
  auto residuals = [&](const Params& p) {
    const PlanarMotion motion = MotionOf(p);
    const Eigen::Matrix3d H = TiltHomography(p.segment<2>(6)) * SimilarityHomography(motion) *
                              TiltHomography(motion.tilt_cur_rad).transpose();
    Residuals r;
    for (int k = 0; k < m; ++k) r.segment<2>(2 * k) = data_scale * (ApplyHomography(H, samples[k]) - targets[k]);
    r.tail<2>() = prior_scale * (p.segment<2>(6) - tilt_key_prior_rad);
    return r;
  };
  Params p;
  const Eigen::Vector2d relative = init.tilt_cur_rad - tilt_key_prior_rad;
  p << init.theta_rad, std::log(init.sigma), init.t.x(), init.t.y(), relative.x(), relative.y(),
      tilt_key_prior_rad.x(), tilt_key_prior_rad.y();
  bool free[8] = {true, estimate_scale, true, true, estimate_relative_tilt, estimate_relative_tilt, true, true};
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
  const Eigen::Matrix2d cov_key = covariance.block<2, 2>(6, 6);
  const Eigen::Matrix2d cov_cur = cov_key + covariance.block<2, 2>(4, 4) + covariance.block<2, 2>(4, 6) +
                                  covariance.block<2, 2>(6, 4);
  out.tilt_cur_sigma_rad = std::sqrt(0.5 * cov_cur.trace());
  out.tilt_key_sigma_rad = std::sqrt(0.5 * cov_key.trace());
  out.success = std::isfinite(out.tilt_cur_sigma_rad) && std::isfinite(out.tilt_key_sigma_rad);
  return out;
}

}  // namespace optix::detail
