// optix::Tracker: the one object an integrator needs. It owns the chain FrameTracker -> PoseAccumulator ->
// LoopCloser (saved positions, absolute mode, keyframe map) -> guidance, takes frames (grey image + timestamp) and
// returns, per frame, the pose of the C-arm base, the tracking status and mode, and the guidance to the active
// target (thesis sections 2.2.4.2-2.2.4.4).
//
// THREADING (thesis section 2.2.4.5: camera, tracking and user interface run concurrently)
//   - Process() is called by one thread at a time (typically the tracking thread fed by a capture thread through
//     LatestFrameSource). Concurrent calls are serialized, never undefined.
//   - Commands (Save, Target, Untarget, Delete, Reset, Submit) may be called from any thread, e.g. a UI thread,
//     at any time. They are queued and applied by the processing thread *between frames*: at the start of the
//     next Process(), before that frame is tracked. A command therefore never sees a half-updated state, and its
//     outcome is reported in the TrackerResult of that frame (TrackerResult::commands). ApplyPendingCommands()
//     applies them at once when no frames come (before the camera starts, after it stopped).
//   - Queries (latest_result, saved_positions, active_target) may be called from any thread; they return
//     copies taken under a lock.
//   - LoadPoints / SavePoints may be called from any thread; they take the state lock (and wait for a frame in
//     progress to finish).
#pragma once

#include "optix/camera.hpp"
#include "optix/events.hpp"
#include "optix/frame_source.hpp"
#include "optix/frame_tracker.hpp"
#include "optix/guidance.hpp"
#include "optix/loop_closer.hpp"
#include "optix/types.hpp"

#include <cstdint>
#include <memory>
#include <string>
#include <vector>

namespace optix {

struct TrackerOptions {
  /// Frame-to-frame tracking (mode optix or thesis, features, robust fit).
  FrameTrackerOptions frame_tracker;
  /// Saved positions, absolute mode, keyframe map and pose graph; loop_closer.guidance holds the on_target
  /// tolerances (thesis: 5 mm, 3.1 degrees).
  LoopCloserOptions loop_closer;
  /// Points file kept up to date: when not empty, every change of the saved positions (save, delete, target,
  /// untarget) is written there atomically (with the keyframe map), so a crash or restart loses nothing.
  /// Loading it at start is the caller's choice (LoadPoints), so a foreign file is reported, not silently used.
  std::string points_path;

  /// True when every field is usable; otherwise a one-line reason naming the field.
  bool IsValid(std::string* error) const;
};

/// What happened to one command.
struct CommandOutcome {
  Command command;
  bool ok = false;
  /// One line: "saved 'bed' at x=12.0 y=-3.5 yaw=1.2 deg", "no saved position 'foo'", ...
  std::string message;
};

/// A saved position as the facade reports it (poses in the world frame, mm and rad).
struct SavedPositionInfo {
  std::string name;
  SE2 T_world_base;
  TimestampNs t_ns = 0;
  /// Floor features stored with it (used by absolute mode to fix the pose against it).
  int num_features = 0;
};

/// The result of one Process() call.
struct TrackerResult {
  /// Frame::index and Frame::t_ns of the processed frame.
  std::int64_t frame_index = -1;
  TimestampNs t_ns = 0;
  /// Pose of the base in the world frame (origin where tracking started or was last reset: Reset()).
  SE2 T_world_base;
  /// Tracking quality of this frame (FrameTracker). On kLost the pose is held.
  TrackStatus status = TrackStatus::kLost;
  /// Why the status is not ok (empty when ok).
  std::string reason;
  /// relative (accumulated motion) or absolute (fixed against the target's stored view this frame).
  LocalizationMode mode = LocalizationMode::kRelative;
  /// False after a loss or a restart with a loaded map, until the loop closer relocalizes the pose in the world.
  bool localized = true;
  /// This frame closed a loop / relocalized / ran the pose-graph optimization (LoopCloserResult).
  bool loop_closed = false;
  bool relocalized = false;
  bool graph_optimized = false;
  /// FrameTracker inliers of this frame, and the loop closer's (absolute fix) inliers when it matched a stored view.
  int num_inliers = 0;
  int loop_inliers = 0;
  int num_features = 0;
  /// Guidance to the active target (has_target false when none).
  Guidance guidance;
  /// Loop closer's note on this frame (e.g. "absolute fix on 'A'"), empty when nothing happened.
  std::string loop_message;
  /// Path length and rotation travelled since the start / last reset (mm, rad).
  double distance_mm = 0.0;
  double rotation_rad = 0.0;
  /// Commands applied before this frame, in order.
  std::vector<CommandOutcome> commands;
  /// A quit command was applied (before this frame, which was still tracked). The caller stops feeding frames.
  bool quit_requested = false;
  /// Time spent in Process() on this frame (commands, rectification, tracking), ms.
  double processing_ms = 0.0;
};

class Tracker {
 public:
  /// Throws std::invalid_argument when the calibration or the options are invalid (the message names the field).
  Tracker(const CameraCalibration& calibration, const TrackerOptions& options);
  ~Tracker();
  Tracker(const Tracker&) = delete;
  Tracker& operator=(const Tracker&) = delete;

  /// Applies the queued commands, then tracks one frame and returns the pose. Frames must come in time order.
  /// Precondition: frame.grey is CV_8UC1 of the calibrated size (throws std::invalid_argument otherwise; the
  /// frame sources in capture.hpp deliver exactly that).
  TrackerResult Process(const Frame& frame);

  // ---- Commands: any thread; queued and applied between frames (see THREADING above) ----

  /// Saves the pose and floor view of the last processed frame under name, replacing an older one of that name.
  /// Fails (outcome not ok) before a frame with enough features was processed.
  void Save(const std::string& name);
  /// Guides to saved position name; within LoopCloserOptions::activation_radius_mm of it the pose is fixed
  /// absolutely against its stored view (thesis section 2.2.4.3).
  void Target(const std::string& name);
  void Untarget();
  void Delete(const std::string& name);
  /// Re-zeroes the pose where the base stands (what an operator expects of "reset"): from the next frame on
  /// T_world_base reads (0, 0, 0) there and the distance travelled restarts at 0. Frame-to-frame tracking goes on,
  /// so no motion is lost.
  /// Saved positions, the keyframe map and the target are kept, moved into the new frame (they are the same
  /// places on the floor), so guidance to them continues; localization is kept (LoopCloser::Rezero). With
  /// points_path set the file is rewritten in the new frame.
  void Reset();
  /// Any command; quit only sets TrackerResult::quit_requested.
  void Submit(const Command& command);
  /// Applies queued commands now (for when no frames arrive, e.g. before the camera starts). Returns outcomes.
  std::vector<CommandOutcome> ApplyPendingCommands();
  /// Commands queued and not applied yet.
  std::size_t pending_commands() const;

  // ---- Queries: any thread ----

  /// The result of the last Process() (frame_index -1 before the first).
  TrackerResult latest_result() const;
  std::vector<SavedPositionInfo> saved_positions() const;
  /// Active target name, empty when none.
  std::string active_target() const;
  /// Guidance from the last processed pose to the active target (e.g. after ApplyPendingCommands changed the
  /// target between frames). Takes the state lock.
  Guidance current_guidance() const;

  // ---- Persistence: any thread ----

  /// Replaces saved positions, map and target with those of a points file (points_file.hpp); the pose is then
  /// relocalized against the restored map. Returns false with a one-line reason naming the file (unreadable,
  /// corrupt, another calibration) and changes nothing.
  bool LoadPoints(const std::string& path, std::string* error);
  /// Writes saved positions, map and target to a points file atomically. Returns false with a reason.
  bool SavePoints(const std::string& path, std::string* error) const;

  const CameraCalibration& calibration() const;
  const TrackerOptions& options() const;

 private:
  struct Impl;
  std::unique_ptr<Impl> impl_;
};

}  // namespace optix
