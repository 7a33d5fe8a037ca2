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
  /// the motion is unknown, e.g. on re-acquisition). Returns the new keyframe's distance, mm.
  double AddKeyframe(double chained_distance_mm, double travelled_mm);

  /// Distance of the current keyframe, mm (the calibration before Start()).
  double key_distance_mm() const { return key_distance_mm_; }
  /// The chain's log distance of the current keyframe relative to the first keyframe.
  double chain_log() const { return chain_log_; }
  /// Path length that the current reference averages over (after forgetting), mm.
  double averaged_path_mm() const { return weight_mm_; }

 private:
  FloorScaleEstimatorOptions options_;
  bool started_ = false;
  double chain_log_ = 0.0;     // l of the current keyframe
  double offset_log_ = 0.0;    // b: log d_k = l_k + b
  double weighted_sum_ = 0.0;  // forgetting integral of l over the path, mm
  double weight_mm_ = 0.0;     // forgetting path length, mm
  double key_distance_mm_ = 0.0;
};

}  // namespace optix::detail
