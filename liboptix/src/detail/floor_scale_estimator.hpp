// Online floor distance of the keyframe chain (frame_tracker.cpp), referenced to the calibration as the floor's mean.
//
// Each keyframe-to-frame homography measures the height ratio sigma = d_cur / d_key (planar_motion.hpp), so the
// chain of keyframes measures the floor distance relative to the first keyframe, l_k = log d_k - log d_0, without
// accumulating scale error from bumps and waves. Its absolute level is not observable from floor images: the only
// absolute reference is the calibration, which gives the camera's distance above the floor's mean height (the
// calibrator averages over the floor it sees; the simulator's floor wave has zero mean). Anchoring the chain to
// the calibration at the first keyframe (d_0 = d_cal) leaves a constant scale error of h_0 / d (h_0: the floor's
// height under the start point, up to +-0.8 mm in the realistic simulator, 0.47 % at 170 mm). Instead this
// estimator takes the calibration as the mean of the true distance along the travelled floor:
//   log d_k = l_k + b,   b = log d_cal - <l>,
// where <l> is the mean of l over the path travelled so far (trapezoidal along the path length between keyframes,
// so turning on the spot adds nothing), forgetting exponentially over mean_window_mm so that a slow random walk of
// the chain is still pulled back to the calibration. Each keyframe's distance is fixed for the keyframe's life (the
// motions measured against one keyframe stay consistent); the next keyframe gets the updated reference.
//
// The chain's steps are filtered (filter_chain): the true relative log distance l(s) is modelled as a random walk
// in the path length s travelled, l(s + ds) = l(s) + n, n ~ N(0, q^2 ds), and each switch measures the step as
// z = log(d_chained / d_key) = n + e with e ~ N(0, r) (r: the fit's variance of log sigma). The step enters the
// chain as l += k z with the gain k = q^2 ds / (q^2 ds + r): measured to within its noise where the floor height
// changes by more than that noise over the step (a floor wave: k ~ 1, as chained raw), held where it does not (a
// flat floor: without the filter each switch's ratio noise, ~3e-5 at 644x482, random-walked the distance by
// ~0.02 mm over 1750 mm, the clean floor's largest drift term). The rate q^2 is measured online from the steps
// beyond their noise (covariance matching, E[z^2] = q^2 ds + r, forgotten over rate_forget_mm of travel; the
// current step included, so a floor that starts to change is followed from its first switch): ~0 on a flat floor,
// the floor's own rate where it undulates. Turning on the spot (ds = 0) changes no height: k = 0. A step whose
// variance is unknown (r < 0: no covariance, e.g. a re-acquisition after a loss) is chained as measured.
#pragma once

namespace optix::detail {

struct FloorScaleEstimatorOptions {
  /// Calibrated floor distance (the distance above the floor's mean height), mm; > 0.
  double calibrated_distance_mm = 170.0;
  /// Path length over which the chain's mean is taken as the calibration, mm. Longer than the floor's height
  /// correlation length (a wave's wavelength), shorter than the distance over which the chain's noise random-walks;
  /// 0: no re-referencing, the chain stays anchored at the first keyframe.
  double mean_window_mm = 3000.0;
  /// Largest accepted deviation of a keyframe distance from the calibration, mm (the estimate is clamped).
  double max_change_mm = 10.0;
  /// Filter the chain's steps by their variance against the floor's measured rate of change (above); false: each
  /// step chained as measured.
  bool filter_chain = true;
  /// Random walk of the floor height used before the first switch has measured it, mm per sqrt(m) travelled; > 0.
  /// A +-0.8 mm floor wave of 600 mm wavelength changes by about its amplitude over a quarter wavelength: 2.
  double nominal_walk_mm_per_sqrt_m = 2.0;
  /// Path length over which the measured rate's statistics are forgotten, mm; > 0 (enough switches for a variance,
  /// short enough to notice a floor that starts to undulate).
  double rate_forget_mm = 1000.0;

  /// True when usable; otherwise a one-line reason naming the field.
  bool IsValid(const char** error) const;
};

class FloorScaleEstimator {
 public:
  explicit FloorScaleEstimator(const FloorScaleEstimatorOptions& options);

  /// Forgets the chain: the next Start() begins afresh at the calibration.
  void Reset();
  /// The first keyframe: its distance is the calibration (nothing else is known yet). Returns it, mm.
  double Start();
  /// A new keyframe. chained_distance_mm: its distance measured through the chain, sigma * key_distance_mm() of the
  /// keyframe it was measured against; travelled_mm: floor path length of the camera since that keyframe (0 when
  /// the motion is unknown, e.g. on re-acquisition); log_ratio_variance: variance of log(chained / key distance) as
  /// measured (the fit's), < 0 or non-finite: unknown (the step is chained as measured). Returns the new keyframe's
  /// distance, mm.
  double AddKeyframe(double chained_distance_mm, double travelled_mm, double log_ratio_variance = -1.0);

  /// Distance of the current keyframe, mm (the calibration before Start()).
  double key_distance_mm() const { return key_distance_mm_; }
  /// The chain's log distance of the current keyframe relative to the first keyframe.
  double chain_log() const { return chain_log_; }
  /// Path length that the current reference averages over (after forgetting), mm.
  double averaged_path_mm() const { return weight_mm_; }
  /// The chain's current rate of change q^2, (log distance)^2 per mm travelled (nominal until a filtered step).
  double walk_rate_per_mm() const { return walk_var_per_mm_; }
  /// Gain k of the last step (1: chained as measured, 0: held).
  double last_gain() const { return last_gain_; }

 private:
  FloorScaleEstimatorOptions options_;
  bool started_ = false;
  double chain_log_ = 0.0;     // l of the current keyframe
  double offset_log_ = 0.0;    // b: log d_k = l_k + b
  double weighted_sum_ = 0.0;  // forgetting integral of l over the path, mm
  double weight_mm_ = 0.0;     // forgetting path length, mm
  double key_distance_mm_ = 0.0;
  double nominal_walk_var_per_mm_ = 0.0;  // nominal q^2 in log units
  double walk_var_per_mm_ = 0.0;          // q^2
  double excess_sum_ = 0.0;               // forgetting sum of z^2 - r
  double rate_travel_mm_ = 0.0;           // forgetting travel of that sum, mm
  double last_gain_ = 1.0;
};

}  // namespace optix::detail
