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
// The wobble is a smooth function of the base's position on the floor (normal: +-0.15 deg, wavelength of the order of
// 300-400 mm), so between two keyframes the tilt changes by an amount that depends on the distance travelled. The
// chain models it as a mean-reverting random walk (Ornstein-Uhlenbeck process in the distance s travelled):
//   w(s + ds) = a w(s) + n,  a = exp(-ds / L),  n ~ N(0, wobble^2 (1 - a^2) I),  L = 2 wobble^2 / q^2,
// with q the random walk per sqrt(mm) (for ds << L the change has sigma q sqrt(ds)) and wobble the stationary spread
// about the calibrated mount (tilt 0 in the rectified frame). At a switch the joint fit carries this transition as a
// prior on w_cur given w_key, so the relative tilt w_cur - w_key (measured by the perspective row, ~1e-4 rad of
// noise) is weighed against the wobble change expected over the step instead of entering the chain raw; the chain
// then holds the fit's posterior of w_cur (mean and 2x2 covariance, from the fit's normal matrix). Keyframes made
// without a tilt fit (a re-acquisition, an implausible fit) take the transition alone.
#pragma once

#include "detail/planar_motion.hpp"

#include <Eigen/Core>

#include <algorithm>
#include <cmath>
#include <limits>

namespace optix::detail {

struct JointTiltFit {
  PlanarMotion motion;                                   ///< theta, sigma, t and w_cur of the joint fit
  Eigen::Vector2d tilt_key_rad = Eigen::Vector2d::Zero();  ///< posterior keyframe tilt
  Eigen::Matrix2d tilt_key_cov = Eigen::Matrix2d::Zero();  ///< its covariance, rad^2
  Eigen::Matrix2d tilt_cur_cov = Eigen::Matrix2d::Zero();  ///< covariance of motion.tilt_cur_rad, rad^2
  double tilt_key_sigma_rad = 0.0;                       ///< sqrt(trace(tilt_key_cov) / 2) (per axis, rad)
  double tilt_cur_sigma_rad = 0.0;                       ///< sqrt(trace(tilt_cur_cov) / 2)
  Eigen::Vector2d tilt_relative_rad = Eigen::Vector2d::Zero();  ///< w_cur - w_key
  Eigen::Matrix2d tilt_relative_cov = Eigen::Matrix2d::Zero();  ///< its covariance, rad^2
  double tilt_relative_sigma_rad = 0.0;                  ///< sqrt(trace(tilt_relative_cov) / 2)
  double log_sigma_var = 0.0;                            ///< variance of log(motion.sigma) (0: sigma held)
  bool success = false;                                  ///< false: non-finite result (inputs unchanged)
};

/// The tilt prior of the joint fit: w_key ~ N(key_rad, key_cov) (the chain), and the new frame's tilt given it,
/// w_cur ~ N(decay * w_key, change_sigma_rad^2 I) (the wobble's transition over the step, KeyframeTiltChain).
/// change_sigma_rad <= 0 holds w_cur - w_key at its initial value (only the common absolute tilt is fitted);
/// +infinity leaves it free (the data alone).
struct JointTiltPrior {
  Eigen::Vector2d key_rad = Eigen::Vector2d::Zero();
  Eigen::Matrix2d key_cov = Eigen::Matrix2d::Identity();  ///< symmetric positive definite, rad^2
  double decay = 1.0;                                      ///< 0 < decay <= 1
  double change_sigma_rad = 0.0;
};

/// Joint least-squares fit of the planar-motion model to H_key_cur over a 5x5 grid covering +-half_extent
/// (normalized), both tilts under `prior`. init gives the starting motion (its tilt_cur_rad included). focal_px
/// and homography_noise_px (> 0) scale the grid residuals to the prior's units; estimate_scale false holds
/// init.sigma. The relative tilt w_cur - w_key comes from the perspective row (~1e-4 rad of noise per pair, d * 1e-4
/// of translation): where that noise is below the expected wobble change the data decide, where the floor does not
/// wobble the prior holds it near decay-adjusted zero. The covariances are the inverse of the fit's normal matrix
/// (grid residuals in noise units plus the priors) at the solution.
JointTiltFit FitPlanarMotionJointTilt(const Eigen::Matrix3d& H_key_cur, const JointTiltPrior& prior,
                                      const PlanarMotion& init, const Eigen::Vector2d& half_extent, double focal_px,
                                      double homography_noise_px, bool estimate_scale);

/// The chain of keyframe tilts: mean and covariance of the current keyframe's tilt (rad), propagated between
/// keyframes with the mean-reverting random walk above. The walk's rate q^2 (rad^2 per mm) starts at the nominal
/// rate and is then estimated from the switches' innovations (covariance matching): the data-only relative tilt
/// nu = w_cur - decay w_key measured at a switch has E[nu nu^T] = R + Q(travel), R its measurement covariance, so
/// q^2 = sum(|nu|^2 - tr R) / (2 sum travel) over the recent travel (forgotten over forget_mm). On a floor that
/// does not wobble the innovations are noise alone, q^2 goes to ~0 and the prior holds the relative tilt near
/// zero (its noise, ~1e-4 rad per switch, no longer accumulates); where the floor wobbles they exceed the noise by
/// far and the tilt is followed from the first switch on.
class KeyframeTiltChain {
 public:
  /// wobble_sigma_rad: stationary spread of the true tilt about the calibrated mount (> 0); walk_rad_per_sqrt_mm:
  /// the nominal random walk of the tilt per sqrt(mm) travelled (> 0), used until a switch has measured it. The
  /// measured rate's statistics are forgotten over four nominal correlation lengths (~700 mm at the defaults:
  /// enough switches for a variance, short enough to notice a floor that starts to wobble).
  explicit KeyframeTiltChain(double wobble_sigma_rad = 0.0026, double walk_rad_per_sqrt_mm = 2.8e-4)
      : wobble_sigma_rad_(wobble_sigma_rad),
        nominal_walk_var_(walk_rad_per_sqrt_mm * walk_rad_per_sqrt_mm),
        forget_mm_(4.0 * 2.0 * wobble_sigma_rad * wobble_sigma_rad / nominal_walk_var_) {
    Reset();
  }

  /// The first keyframe (or a restart): tilt unknown within the wobble about the calibrated mount, the walk's
  /// rate nominal.
  void Reset() {
    tilt_rad_.setZero();
    cov_ = wobble_sigma_rad_ * wobble_sigma_rad_ * Eigen::Matrix2d::Identity();
    walk_var_ = nominal_walk_var_;
    excess_sum_ = 0.0;
    travel_sum_ = 0.0;
  }
  /// Correlation length of the walk, L = 2 wobble^2 / q^2, mm (q^2 floored at 1e-12 of the nominal rate).
  double length_mm() const {
    return 2.0 * wobble_sigma_rad_ * wobble_sigma_rad_ / std::max(walk_var_, 1e-12 * nominal_walk_var_);
  }
  /// Mean reversion over travel_mm (>= 0) of travel: exp(-travel / L).
  double Decay(double travel_mm) const { return std::exp(-std::max(travel_mm, 0.0) / length_mm()); }
  /// Sigma (per axis) of the tilt change over travel_mm not explained by the mean reversion:
  /// wobble sqrt(1 - decay^2), ~ q sqrt(travel) for travel << L.
  double ChangeSigma(double travel_mm) const {
    const double a = Decay(travel_mm);
    return wobble_sigma_rad_ * std::sqrt(std::max(1.0 - a * a, 0.0));
  }
  /// ChangeSigma with the walk's rate at most the nominal one: the per-frame relative tilt's prior and plausibility
  /// gate (frame_tracker.cpp FrameMotion). The rate measured at the switches can only narrow it (a floor that
  /// wobbles less), never widen it: whatever else pulls the switches' perspective rows (an object sliding through
  /// the view with its own motion, resampling error on a coarse, aliased image) also inflates the measured rate
  /// (tests/test_tracker_safety's two-motion case: 2.8e-4 -> 1.2e-3 rad / sqrt(mm) within two switches on a floor
  /// that does not tilt), and a rate inflated that way let the wobble prior pass the sheet's pull as a relative
  /// tilt, jumping frame to frame.
  double BoundedChangeSigma(double travel_mm) const {
    const double length_mm =
        2.0 * wobble_sigma_rad_ * wobble_sigma_rad_ / std::clamp(walk_var_, 1e-12 * nominal_walk_var_, nominal_walk_var_);
    const double a = std::exp(-std::max(travel_mm, 0.0) / length_mm);
    return wobble_sigma_rad_ * std::sqrt(std::max(1.0 - a * a, 0.0));
  }
  /// The joint fit's prior for a keyframe switch after travel_mm from the current keyframe; data_only: the
  /// relative tilt left free (the innovation's fit, AddInnovation).
  JointTiltPrior PriorFor(double travel_mm, bool data_only = false) const {
    JointTiltPrior prior;
    prior.key_rad = tilt_rad_;
    prior.key_cov = cov_;
    prior.decay = Decay(travel_mm);
    prior.change_sigma_rad = data_only ? std::numeric_limits<double>::infinity() : ChangeSigma(travel_mm);
    return prior;
  }
  /// A switch's data-only fit (PriorFor(travel_mm, true)) updates the walk's rate from its innovation.
  void AddInnovation(const JointTiltFit& data_only_fit, double travel_mm) {
    travel_mm = std::max(travel_mm, 0.0);
    const Eigen::Vector2d nu =
        data_only_fit.tilt_relative_rad + (1.0 - Decay(travel_mm)) * data_only_fit.tilt_key_rad;
    const double keep = std::exp(-travel_mm / forget_mm_);
    excess_sum_ = keep * excess_sum_ + 0.5 * (nu.squaredNorm() - data_only_fit.tilt_relative_cov.trace());
    travel_sum_ = keep * travel_sum_ + travel_mm;
    if (travel_sum_ > 0.0) walk_var_ = std::max(excess_sum_, 0.0) / travel_sum_;
  }
  /// A new keyframe travel_mm on, its tilt not measured: the transition alone (mean decays toward the mount,
  /// covariance grows by ChangeSigma^2).
  void Predict(double travel_mm) {
    const double a = Decay(travel_mm), c = ChangeSigma(travel_mm);
    tilt_rad_ *= a;
    cov_ = a * a * cov_ + c * c * Eigen::Matrix2d::Identity();
  }
  /// A new keyframe whose tilt was fitted under PriorFor (the posterior already holds the chain and the
  /// transition): it becomes the chain's state.
  void Update(const Eigen::Vector2d& tilt_rad, const Eigen::Matrix2d& cov) {
    tilt_rad_ = tilt_rad;
    cov_ = 0.5 * (cov + cov.transpose());
    constexpr double kMinVariance = 1e-18;  // keeps the covariance invertible for the next fit's prior
    cov_.diagonal() = cov_.diagonal().cwiseMax(kMinVariance);
  }
  const Eigen::Vector2d& tilt_rad() const { return tilt_rad_; }
  const Eigen::Matrix2d& cov() const { return cov_; }
  double sigma_rad() const { return std::sqrt(0.5 * cov_.trace()); }
  /// The walk's current rate q (rad per sqrt(mm)).
  double walk_rad_per_sqrt_mm() const { return std::sqrt(walk_var_); }

 private:
  double wobble_sigma_rad_;
  double nominal_walk_var_;
  double forget_mm_;
  double walk_var_ = 0.0;
  double excess_sum_ = 0.0, travel_sum_ = 0.0;
  Eigen::Vector2d tilt_rad_ = Eigen::Vector2d::Zero();
  Eigen::Matrix2d cov_ = Eigen::Matrix2d::Zero();
};

}  // namespace optix::detail
