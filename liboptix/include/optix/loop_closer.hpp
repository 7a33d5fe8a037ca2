// LoopCloser: saved positions, absolute position recovery near a target (thesis section 2.2.4.3, eq. 31-37),
// return guidance (section 2.2.4.4), and beyond the thesis: a keyframe map of all floor travelled for
// relocalization after a loss, a jump or a restart, and SE(2) pose-graph optimization when a loop closes.
//
// Use: once per frame, after the FrameTracker and the PoseAccumulator, call
//   Process(tracker.current_features(), accumulator.T_world_base(), track_result.status, t_ns)
// and use the returned T_world_base instead of the relative one. Commands (save, target, ...) act on the last
// processed frame.
//
// Frames. "odom" is the frame of the relative estimate the caller passes in (T_odom_base: where relative tracking
// started, possibly restarted). "world" is the frame of the map and of the saved positions. The loop closer keeps
// a correction T_world_odom so that T_world_base = T_world_odom * T_odom_base; an absolute fix or a loop closure
// replaces the correction, which is how the accumulated error is reset. A fresh LoopCloser has world = odom.
//
// Absolute mode (thesis): with a target active and the estimate within activation_radius_mm of it, every frame is
// matched against the saved appearance; the rigid fit T_saved_cur (eq. 31-32) gives the pose directly,
// yaw = yaw_target + yaw_d (eq. 33) and X, Y = X_target + R(theta) * (Tx, Ty) (eq. 34-37), here composed as
// T_world_base = T_world_saved_base * T_base_cam * T_savedcam_curcam * T_cam_base. Leaving the radius (or a failed
// match) returns to relative tracking, now with the corrected offset.
//
// Safety: a match is accepted only after geometric verification (min inliers, inlier ratio, RMS residual) and,
// while the relative estimate is trusted, consistency with it (a gate that grows with the distance travelled since
// the last fix). Relocalization without a trusted estimate requires stricter verification.
#pragma once

#include "optix/camera.hpp"
#include "optix/features.hpp"
#include "optix/frame_tracker.hpp"
#include "optix/guidance.hpp"
#include "optix/keyframe_map.hpp"
#include "optix/points_file.hpp"
#include "optix/pose_graph.hpp"
#include "optix/types.hpp"

#include <map>
#include <memory>
#include <string>
#include <vector>

namespace optix {

struct LoopCloserOptions {
  // ---- Saved positions and absolute mode (thesis section 2.2.4.3) ----
  /// Absolute mode starts when the estimate is within this distance of the active target, mm (thesis: 30 mm,
  /// about half the field of view, so the views overlap enough). > 0.
  double activation_radius_mm = 30.0;
  /// Tolerances of on_target (thesis: 5 mm and 3.1 degrees).
  GuidanceOptions guidance;

  // ---- Matching and verification (shared by absolute mode, loop closure and relocalization) ----
  /// Descriptor matching (features.hpp). The ratio test and the Hamming cap reject ambiguous matches.
  MatchOptions match = [] {
    MatchOptions m;
    m.ratio = 0.8;
    m.max_hamming = 64;
    return m;
  }();
  /// Robust rigid fit of stored view to current view (features.hpp). Threshold in floor mm.
  RigidFitOptions fit = [] {
    RigidFitOptions f;
    f.inlier_threshold_mm = 0.3;
    f.max_iterations = 400;
    f.min_inliers = 8;
    return f;
  }();
  /// Minimal verified inliers for a fix while the relative estimate is trusted (>= fit.min_inliers).
  int min_inliers = 20;
  /// Minimal inliers / matches for a fix (0..1). A different floor gives near-random matches: a low ratio.
  double min_inlier_ratio = 0.25;
  /// Largest RMS transfer residual of the inliers, mm (> 0).
  double max_residual_mm = 0.25;
  /// Consistency gate between a fix and the relative estimate: the fix may differ from the prediction by at most
  /// gate_translation_mm + gate_translation_fraction * (distance travelled since the last fix), and by
  /// gate_yaw_deg + gate_yaw_deg_per_m * distance_m in yaw. Guided matching searches within the same radius.
  double gate_translation_mm = 6.0;
  double gate_translation_fraction = 0.02;
  double gate_yaw_deg = 2.0;
  double gate_yaw_deg_per_m = 2.0;

  // ---- Relocalization (no trusted estimate: after a loss, or a restart with a loaded map) ----
  /// Stricter verification without the consistency gate.
  int relocalization_min_inliers = 30;
  double relocalization_min_inlier_ratio = 0.35;
  /// Appearance candidates verified geometrically per frame (>= 1), and votes needed to be one (>= 1).
  int relocalization_candidates = 4;
  int relocalization_min_votes = 6;
  /// Map keyframes verified geometrically per frame while relocalizing (>= 1): bounds the cost of a frame over
  /// unmapped floor or with a poor view (each verification is a full unguided match); the next frame tries again.
  int relocalization_max_verifications = 3;

  // ---- Keyframe map ----
  /// Build a keyframe map of the floor travelled (off: saved positions only, as in the thesis).
  bool build_map = true;
  /// A frame becomes a keyframe when no keyframe has its camera within keyframe_spacing_mm (and a yaw within
  /// keyframe_spacing_deg). Smaller: denser map, more memory. > 0.
  double keyframe_spacing_mm = 20.0;
  double keyframe_spacing_deg = 20.0;
  /// Features kept per map keyframe (spread over the view; saved positions keep all). >= 10.
  int keyframe_max_features = 200;
  /// Memory bound of the map (>= 0; 0: none). When the map holds this many keyframes, no more are added: floor
  /// already mapped keeps relocalizing and closing loops, new floor is tracked relatively only. About 14 kB per
  /// keyframe (KeyframeMap::MemoryBytes): the default keeps the map under about 180 MB (docs/reliability.md).
  int max_keyframes = 11000;
  KeyframeMapOptions map;

  // ---- Loop closure and pose graph ----
  /// Check for a loop against nearby map keyframes every this many frames (>= 1) when not in absolute mode.
  int loop_check_interval_frames = 5;
  /// Keyframes of the current segment newer than this many keyframes are the odometry chain, not a loop. >= 1.
  int loop_min_keyframe_gap = 8;
  /// Travel between two loop edges, mm (>= 0): revisiting mapped floor adds one edge per this distance.
  double loop_edge_spacing_mm = 60.0;
  /// Optimize the pose graph when a new loop edge disagrees with the graph by more than this (mm or deg);
  /// smaller disagreements only reset the current pose.
  double optimize_min_error_mm = 0.3;
  double optimize_min_error_deg = 0.03;
  /// Odometry edge standard deviation: odometry_sigma_min_mm + odometry_sigma_fraction * edge length (mm),
  /// odometry_sigma_min_deg + odometry_sigma_deg_per_m * length (deg). Loop edges: loop_sigma_mm, loop_sigma_deg.
  double odometry_sigma_min_mm = 0.05;
  double odometry_sigma_fraction = 0.002;
  double odometry_sigma_min_deg = 0.01;
  double odometry_sigma_deg_per_m = 0.2;
  double loop_sigma_mm = 0.05;
  double loop_sigma_deg = 0.01;
  PoseGraphOptions pose_graph;
  /// The pose-graph solve runs on a worker thread and its result (corrected keyframes and saved positions) is
  /// applied no earlier than this many frames after the loop closure (>= 0). The current pose is corrected at once
  /// by the loop's own measurement; only the past trajectory waits. 0: solve in the frame of the closure, on the
  /// calling thread.
  int graph_apply_delay_frames = 15;
  /// How long Process() may go on without the solve (>= 0), frames after graph_apply_delay_frames: a solve still
  /// running at the delay is applied by the first later frame that finds it finished, so Process() never waits
  /// for it (a 10,000-keyframe solve takes longer than 15 frames); only the frame at delay + this many frames
  /// waits for it (bounded by pose_graph.max_solver_time_s). 0: the frame at the delay waits, so results never
  /// depend on timing (tests, offline evaluation). Default: 10 s at 30 fps, far beyond the solver's time cap.
  int graph_apply_max_wait_frames = 300;
  /// Map keyframes whose solved pose is written into the map per frame (>= 0; 0: all in the applying frame).
  /// Bounds the applying frames' cost (about 0.3 ms per 1000 keyframes): a 10,000-keyframe solve is written over
  /// 10 frames. Saved positions, the current pose and every match use the solved poses from the applying frame on;
  /// only map().keyframes() may show older poses of the keyframes not yet written for those few frames.
  int graph_apply_keyframes_per_frame = 1000;

  /// True when every field is in range; otherwise writes a one-line reason naming the field.
  bool IsValid(std::string* error) const;
};

/// relative: pose from accumulated relative motion (+ the last correction); absolute: computed directly against
/// a saved position's appearance this frame (thesis absolute tracking mode).
enum class LocalizationMode { kRelative, kAbsolute };
/// "relative", "absolute".
const char* LocalizationModeName(LocalizationMode mode);

struct LoopCloserResult {
  /// Best estimate of the base pose in world, mm and rad.
  SE2 T_world_base;
  LocalizationMode mode = LocalizationMode::kRelative;
  /// False after a loss, or at the start with a loaded map, until relocalized: T_world_base is then only the
  /// relative estimate continued from the last known pose (after a restart: from the restart point).
  bool localized = true;
  /// This frame re-established the world pose after a loss / restart.
  bool relocalized = false;
  /// This frame added a loop edge (to a keyframe or a saved position).
  bool loop_closed = false;
  /// This frame ran the pose-graph optimization (the trajectory and saved positions were corrected).
  bool graph_optimized = false;
  /// This frame started a pose-graph solve (on the worker thread unless graph_apply_delay_frames is 0, then it
  /// was also applied: graph_optimized).
  bool graph_solve_started = false;
  /// With graph_optimized: the solver's time for the applied solve (on the worker thread), ms, and the number of
  /// frames between its start and this frame.
  double graph_solve_ms = 0.0;
  int graph_solve_frames = 0;
  /// The stored view matched this frame (-1 / empty when none).
  int matched_keyframe_id = -1;
  std::string matched_position;
  int num_inliers = 0;
  double residual_mm = 0.0;
  /// Change of the pose estimate applied this frame by a fix (T_world_base_after = correction * before).
  SE2 correction;
  /// Guidance to the active target (has_target false when none).
  Guidance guidance;
  /// Timing of this call, ms.
  double process_ms = 0.0;
  /// Short explanation of what happened (e.g. "absolute fix on 'A'", "relocalized on keyframe 12").
  std::string message;
};

class LoopCloser {
 public:
  /// Throws std::invalid_argument when the calibration or the options are invalid.
  LoopCloser(const CameraCalibration& calibration, const LoopCloserOptions& options);
  ~LoopCloser();
  LoopCloser(LoopCloser&&) noexcept;
  LoopCloser& operator=(LoopCloser&&) noexcept;

  /// One frame. features: the frame's features (points in its cam frame, mm); T_odom_base: the relative estimate;
  /// status: the FrameTracker's status of this frame (kLost starts a new segment and clears "localized" when it
  /// follows tracked frames). Frames must come in time order.
  LoopCloserResult Process(const FrameFeatures& features, const SE2& T_odom_base, TrackStatus status,
                           TimestampNs t_ns);

  /// Saves the last processed frame under name (replacing an existing one of that name) and returns the saved
  /// pose. Throws std::invalid_argument for an empty name and std::logic_error when no frame with enough
  /// features (>= min_inliers) was processed yet.
  SE2 SavePosition(const std::string& name);
  /// Activates a saved position for return guidance and absolute mode. Throws std::invalid_argument when unknown.
  void SetTarget(const std::string& name);
  void ClearTarget();
  /// Deletes a saved position (clearing the target when it was active). Returns false when unknown.
  bool DeletePosition(const std::string& name);
  /// Call when the relative estimate restarts (e.g. the accumulator was reset): the next frame begins a new
  /// segment whose relation to the world is unknown until relocalized (when the map is empty, world restarts too).
  void ResetOdometry();
  /// The operator's "reset": re-zeroes the world frame at the last processed base pose, which becomes (0, 0, 0).
  /// Saved positions, map and pose graph are moved into the new frame, so they stay on the same floor and
  /// guidance, absolute mode, loop closure and relocalization go on; localization is kept. Precondition: the
  /// caller restarts its relative estimate at identity at that same frame (PoseAccumulator::Reset between two
  /// frames, the FrameTracker going on), so no motion is lost. A pose-graph solve in flight is not waited for: its
  /// result is moved into the new frame when it is applied.
  void Rezero();
  /// Forgets saved positions, map and pose graph; world = odom again.
  void Clear();

  const std::vector<SavedPosition>& saved_positions() const;
  /// Null when unknown.
  const SavedPosition* FindPosition(const std::string& name) const;
  const std::string& target() const;
  const KeyframeMap& map() const;
  const LoopCloserOptions& options() const;
  /// Guidance from the last pose to the active target (has_target false when none).
  Guidance CurrentGuidance() const;
  /// Number of pose-graph optimizations run so far.
  int num_optimizations() const;

  /// Persistent state (saved positions, map, pose graph, target) and restore. Restore replaces the current state;
  /// the LoopCloser then waits to relocalize against the restored map (localized = false) unless it is empty.
  /// Throws std::invalid_argument when contents are inconsistent (unknown keyframe ids).
  PointsFileContents Snapshot() const;
  void Restore(const PointsFileContents& contents);
  /// Snapshot + WritePointsFile / ReadPointsFile(fingerprint of this calibration) + Restore.
  /// Throw PointsFileError.
  void SaveToFile(const std::string& path) const;
  void LoadFromFile(const std::string& path);
  /// CalibrationFingerprint of the calibration this LoopCloser was built with.
  const std::string& calibration_fingerprint() const;

 private:
  struct Impl;
  std::unique_ptr<Impl> impl_;
};

}  // namespace optix
