// Absolute tilt of each keyframe, estimated at the keyframe switch (frame_tracker.cpp).
//
// The planar-motion model (planar_motion.hpp) H_key_cur = G(w_key) S(sigma, theta, t) G(w_cur)^-1 is fitted per
// frame with the keyframe's tilt w_key held fixed. A wrong w_key (error e) does not show up as a misfit the frame
// fit can see; it biases the motion instead. To first order, G(e) S G(e)^-1 for a nadir-view translation t adds
// the rank-one term t (e_y, -e_x)^T to the affine block and (-e_y, e_x) . t to H33, so with e = 0.15 deg (the
// wobble) and a keyframe step of half the view (|t| ~ 0.4) each keyframe gets a scale error and a yaw error of
// about |t| |e| ~ 1e-3 (0.1 %, 0.05 deg), and these add up along the keyframe chain.
//
// The same rank-one term makes the absolute tilt observable: its anisotropic and shear parts (magnitude |t| |w|
// across the view, ~0.3 px at 0.15 deg) are not a similarity, and the perspective row fixes w_key - w_cur. So at
// a keyframe switch, where |t| is largest, all 8 parameters (theta, log sigma, t, w_cur, w_key) are fitted to the
// 8-DOF homography jointly, w_key under a Gaussian prior from the chain (the previous switch's w_cur estimate).
// The homography's noise (homography_noise_px on each of the 5x5 grid points of the view) weighs the data against
// the prior; for small |t| (turning on the spot) the prior dominates and the estimate simply chains.
// The new keyframe starts from the fitted w_cur, pulled toward the calibrated mount (tilt 0 in the rectified
// frame) with the wobble prior: the wobble has zero mean about the calibrated mount, so this bounds a random walk.
#pragma once

#include "detail/planar_motion.hpp"

#include <Eigen/Core>

#include <algorithm>
#include <cmath>

namespace optix::detail {

struct JointTiltFit {
  PlanarMotion motion;                                   ///< theta, sigma, t and w_cur of the joint fit
  Eigen::Vector2d tilt_key_rad = Eigen::Vector2d::Zero();  ///< posterior keyframe tilt
  double tilt_key_sigma_rad = 0.0;                       ///< its standard deviation (per axis, rad)
  double tilt_cur_sigma_rad = 0.0;                       ///< standard deviation of motion.tilt_cur_rad (per axis)
  bool success = false;                                  ///< false: non-finite result (inputs unchanged)
};

/// Joint least-squares fit of the planar-motion model to H_key_cur over a 5x5 grid covering +-half_extent
/// (normalized), the keyframe tilt under the prior N(tilt_key_prior_rad, tilt_key_sigma_rad^2 I). init gives the
/// starting motion (its tilt_cur_rad included). focal_px and homography_noise_px (> 0) scale the grid residuals to
/// the prior's units; estimate_scale false holds init.sigma. estimate_relative_tilt false holds w_cur - w_key at
/// its initial value (init.tilt_cur_rad - tilt_key_prior_rad): only the common absolute tilt is fitted, which
/// leaves the translation unchanged to first order (the relative tilt, from the perspective row, is the noisy
/// part: ~1e-4 rad per pair, d * 1e-4 of translation) and removes the scale / yaw bias of a wrong absolute tilt.
JointTiltFit FitPlanarMotionJointTilt(const Eigen::Matrix3d& H_key_cur, const Eigen::Vector2d& tilt_key_prior_rad,
                                      double tilt_key_sigma_rad, const PlanarMotion& init,
                                      const Eigen::Vector2d& half_extent, double focal_px, double homography_noise_px,
                                      bool estimate_scale, bool estimate_relative_tilt);

/// The chain of keyframe tilts (mean and standard deviation of the current keyframe's tilt, rad).
class KeyframeTiltChain {
 public:
  /// wobble_sigma_rad: spread of the true tilt about the calibrated mount (> 0).
  explicit KeyframeTiltChain(double wobble_sigma_rad = 0.0026) : wobble_sigma_rad_(wobble_sigma_rad) { Reset(); }

  /// The first keyframe (or a restart): tilt unknown within the wobble about the calibrated mount.
  void Reset() {
    tilt_rad_.setZero();
    sigma_rad_ = wobble_sigma_rad_;
  }
  /// A new keyframe whose tilt was measured as tilt_rad +- sigma_rad: fused with the wobble prior N(0, wobble^2).
  void Next(const Eigen::Vector2d& tilt_rad, double sigma_rad) {
    sigma_rad = std::max(sigma_rad, 1e-9);
    const double a = 1.0 / (sigma_rad * sigma_rad), b = 1.0 / (wobble_sigma_rad_ * wobble_sigma_rad_);
    tilt_rad_ = (a / (a + b)) * tilt_rad;
    sigma_rad_ = 1.0 / std::sqrt(a + b);
  }
  const Eigen::Vector2d& tilt_rad() const { return tilt_rad_; }
  double sigma_rad() const { return sigma_rad_; }

 private:
  double wobble_sigma_rad_;
  Eigen::Vector2d tilt_rad_ = Eigen::Vector2d::Zero();
  double sigma_rad_ = 0.0;
};

}  // namespace optix::detail
