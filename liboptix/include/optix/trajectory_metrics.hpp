// Trajectory metrics: how far an estimated base trajectory is from the truth.
//
// The measures follow the thesis's evaluation (section 2.3.4; results section 3.4, Table 10, Figs. 50-56):
// translation error as a function of the distance travelled (Fig. 51, 0.75 % envelope), rotation error as a
// function of the cumulative rotation (Fig. 52, 5 % envelope), and repositioning error at saved positions
// (Figs. 53-56). On top of that: KITTI-style relative pose error per segment length, and every error series
// summarised the way surgical-navigation accuracy is reported (ASTM F2554: bias = mean, precision = standard
// deviation, with RMS, 95th percentile, maximum and the sample count).
//
// Frames: both trajectories give T_world_base (p_world = T_world_base * p_base), millimetres and radians.
// The truth's and the estimate's world frames may differ by a rigid motion; by default both are expressed
// relative to their first associated sample (thesis eq. 50) before comparing. Only Eigen is needed.
#pragma once

#include "optix/types.hpp"

#include <cstddef>
#include <cstdint>
#include <string>
#include <vector>

namespace optix {

/// One pose of a trajectory: the input frame index it belongs to, its time and the base pose.
struct TrajectorySample {
  std::int64_t frame = 0;  ///< 0-based input frame index (the association key)
  double t_s = 0.0;        ///< time of the frame, seconds
  SE2 T_world_base;        ///< base pose in the trajectory's world frame (mm, rad)
};

/// One line of an events file (`FRAME COMMAND [NAME]`, the optix-track format): a user action applied before
/// frame `frame` is tracked. Commands: save, target, untarget, delete, reset, quit.
struct TrajectoryEvent {
  std::int64_t frame = 0;
  std::string command;  ///< lower-case command word
  std::string name;     ///< saved-position name for save / target / delete; empty otherwise
};

/// Summary of one error series, as ASTM F2554 asks for: bias (mean) and precision (standard deviation) with the
/// number of samples. Values are NaN when n == 0; sd is 0 when n == 1.
struct ErrorStats {
  std::size_t n = 0;
  double mean = 0.0;  ///< signed mean (bias)
  double sd = 0.0;    ///< sample standard deviation (divisor n - 1): precision
  double rms = 0.0;   ///< root mean square of the values
  double p95 = 0.0;   ///< 95th percentile of |value| (linear interpolation between order statistics)
  double max = 0.0;   ///< largest |value|
};

/// Computes ErrorStats of `values` (any sign; non-finite values are a precondition violation and throw
/// std::invalid_argument).
ErrorStats ComputeErrorStats(const std::vector<double>& values);

/// A truth and an estimate pose for the same frame, with how far the truth had travelled to get there.
struct AssociatedPose {
  std::int64_t frame = 0;
  double t_s = 0.0;                        ///< truth time
  SE2 T_world_base_truth;                  ///< truth pose (truth world frame)
  SE2 T_world_base_estimate;               ///< estimated pose (estimate world frame)
  double distance_mm = 0.0;                ///< truth path length from the first truth sample to this one
  double cumulative_rotation_rad = 0.0;    ///< truth sum of |yaw increments| from the first truth sample
};

/// Result of pairing an estimate with the truth.
struct Association {
  std::vector<AssociatedPose> pairs;  ///< in increasing frame order
  std::size_t truth_unmatched = 0;    ///< truth samples with no estimate (lost or dropped frames)
  std::size_t estimate_unmatched = 0; ///< estimate samples with no truth
};

/// Pairs samples with equal frame index. Both inputs may be in any order; a frame index appearing twice in one
/// input throws std::invalid_argument. Distances are accumulated along the whole truth, so frames missing from
/// the estimate do not shorten the distance travelled.
Association AssociateByFrame(const std::vector<TrajectorySample>& truth,
                             const std::vector<TrajectorySample>& estimate);

/// Pairs each estimate sample with the truth sample nearest in time if within max_dt_s (for inputs without
/// frame indices, such as TUM files). Each truth sample is used at most once (the nearest estimate wins).
/// The pair takes the truth's frame index. Precondition: max_dt_s > 0.
Association AssociateByTime(const std::vector<TrajectorySample>& truth,
                            const std::vector<TrajectorySample>& estimate, double max_dt_s);

/// Path length: sum of the translation increments between consecutive samples (in the given order), mm.
double PathLengthMm(const std::vector<TrajectorySample>& trajectory);

/// Cumulative rotation: sum of |wrapped yaw increments| between consecutive samples, rad.
double CumulativeRotationRad(const std::vector<TrajectorySample>& trajectory);

/// Options of EvaluateTrajectory.
struct EvaluationOptions {
  /// KITTI-style relative pose error segment lengths, mm of truth path (each > 0).
  std::vector<double> rpe_segment_lengths_mm = {100.0, 200.0, 500.0, 1000.0};
  /// An RPE segment starts at every rpe_start_step-th associated sample (>= 1; KITTI uses 10 frames).
  int rpe_start_step = 1;
  /// Express truth and estimate relative to their first associated sample (thesis eq. 50) before comparing.
  /// Off: compare them in their own world frames as they are.
  bool align_start = true;
  /// error / distance ratios (the envelope that the thesis's 0.75 % line bounds) only count once the truth has
  /// travelled this far, mm (>= 0); near the start the ratio is meaningless.
  double envelope_min_distance_mm = 100.0;
  /// A truth frame within this distance of a saved position counts as a return to it, mm (> 0).
  double reposition_radius_mm = 1.0;
  /// After saving, the truth must first move farther than this from the saved position before frames within
  /// reposition_radius_mm count as returns, mm (> reposition_radius_mm).
  double reposition_leave_mm = 10.0;

  /// True when every field is in range; otherwise false with the reason in *error (if given).
  bool IsValid(std::string* error) const;
};

/// Errors of one associated frame.
struct SampleError {
  std::int64_t frame = 0;
  double t_s = 0.0;
  double distance_mm = 0.0;               ///< truth distance travelled so far
  double cumulative_rotation_deg = 0.0;   ///< truth cumulative rotation so far
  double translation_error_mm = 0.0;      ///< |t_estimate - t_truth| (after alignment)
  double displacement_error_mm = 0.0;     ///< signed d_estimate - d_truth, d = |t| from the start (thesis eq. 52,
                                          ///< Fig. 51: positive = overestimated displacement)
  double rotation_error_deg = 0.0;        ///< signed wrap(yaw_estimate - yaw_truth) (Fig. 52)
  SE2 T_start_base_truth;                 ///< truth pose as compared (after start alignment)
  SE2 T_start_base_estimate;              ///< estimate pose as compared (after start alignment and resets)
};

/// Relative pose error for one segment length.
struct RpeResult {
  double segment_length_mm = 0.0;
  /// Per segment: |translation error of the relative motion| / truth segment path length x 100.
  ErrorStats translation_pct;
  /// Per segment: |yaw error of the relative motion| in degrees / truth segment path length in metres.
  ErrorStats rotation_deg_per_m;
};

/// Repositioning error at one frame where the truth is back at a saved position.
struct RepositioningSample {
  std::int64_t frame = 0;
  std::string name;             ///< saved position
  int visit = 0;                ///< 1 for the first return to this position after saving, 2 for the next, ...
  bool targeted = false;        ///< a `target NAME` for this position was active at this frame
  double truth_offset_mm = 0.0; ///< how far the truth is from the saved position (<= reposition_radius_mm)
  /// Error of the estimated pose relative to the saved position: the pose of the base in the saved base frame as
  /// the estimate sees it, compared with the truth's. This is what return guidance gets wrong.
  double error_mm = 0.0;
  double error_deg = 0.0;       ///< signed yaw part of the same error
};

/// Everything EvaluateTrajectory measures. Ratios are NaN where the denominator is 0 (for example rotation drift
/// on a straight line).
struct TrajectoryEvaluation {
  std::size_t truth_samples = 0;
  std::size_t estimate_samples = 0;
  std::size_t associated_samples = 0;
  std::size_t truth_unmatched = 0;  ///< truth frames without an estimate (lost / dropped)

  double path_length_mm = 0.0;           ///< truth distance up to the last associated frame
  double cumulative_rotation_deg = 0.0;  ///< truth cumulative rotation up to the last associated frame

  double final_translation_error_mm = 0.0;
  double translation_drift_pct = 0.0;     ///< final translation error / path length x 100
  double max_translation_error_mm = 0.0;
  double max_translation_error_pct = 0.0; ///< max translation error / path length x 100
  double translation_envelope_pct = 0.0;  ///< max over frames past envelope_min_distance_mm of error/distance x 100
  double final_rotation_error_deg = 0.0;  ///< signed
  double rotation_drift_pct = 0.0;        ///< |final rotation error| / cumulative rotation x 100
  double max_rotation_error_deg = 0.0;    ///< largest |rotation error|
  double rotation_envelope_pct = 0.0;     ///< max over frames with rotation > 1 deg of |error| / rotation x 100

  ErrorStats translation_error_mm;   ///< over all associated frames
  ErrorStats displacement_error_mm;  ///< signed, over all associated frames
  ErrorStats rotation_error_deg;     ///< signed, over all associated frames

  std::vector<SampleError> samples;
  std::vector<RpeResult> rpe;  ///< one per segment length, segments that fit in the trajectory only

  std::vector<RepositioningSample> repositioning;
  ErrorStats repositioning_error_mm;
  ErrorStats repositioning_error_deg;
};

/// Evaluates an association (see AssociateByFrame). `events` may be empty; `save NAME` events define saved
/// positions at the truth pose of that frame (the first evaluated frame at or after it), `target NAME` /
/// `untarget` mark returns as targeted, `delete NAME` forgets a position, and `reset` (the tracker restarts at
/// the origin) re-anchors the estimate onto the truth at that frame so drift is measured since the reset.
/// Throws std::invalid_argument when options are invalid or the association is empty.
TrajectoryEvaluation EvaluateTrajectory(const Association& association, const std::vector<TrajectoryEvent>& events,
                                        const EvaluationOptions& options);

/// Statistics of repositioning errors grouped by saved-position name (in order of first appearance).
struct RepositioningGroup {
  std::string name;
  ErrorStats error_mm;
  ErrorStats error_deg;
};
std::vector<RepositioningGroup> GroupRepositioning(const std::vector<RepositioningSample>& samples);

}  // namespace optix
