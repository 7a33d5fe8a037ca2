#include "optix/tracker.hpp"

#include "optix/points_file.hpp"
#include "optix/pose_accumulator.hpp"

#include <algorithm>
#include <chrono>
#include <cstdio>
#include <deque>
#include <mutex>
#include <stdexcept>
#include <utility>

namespace optix {
namespace {

std::string FormatPose(const SE2& T_world_base) {
  char text[96];
  std::snprintf(text, sizeof(text), "x=%.1f mm y=%.1f mm yaw=%.2f deg", T_world_base.x_mm(), T_world_base.y_mm(),
                T_world_base.yaw_deg());
  return text;
}

}  // namespace

bool TrackerOptions::IsValid(std::string* error) const {
  std::string reason;
  if (!frame_tracker.IsValid(&reason)) {
    if (error) *error = "frame_tracker: " + reason;
    return false;
  }
  if (!loop_closer.IsValid(&reason)) {
    if (error) *error = "loop_closer: " + reason;
    return false;
  }
  return true;
}

struct Tracker::Impl {
  Impl(const CameraCalibration& calibration_in, const TrackerOptions& options_in)
      : calibration(calibration_in),
        options(options_in),
        frame_tracker(calibration_in, options_in.frame_tracker),
        accumulator(PoseAccumulatorOptions{calibration_in.T_base_cam}),
        loop_closer(calibration_in, options_in.loop_closer) {}

  const CameraCalibration calibration;
  const TrackerOptions options;

  // Tracking state, guarded by state_mutex (held for a whole Process() call and while commands are applied).
  mutable std::mutex state_mutex;
  FrameTracker frame_tracker;
  PoseAccumulator accumulator;  // the relative ("odom") estimate
  LoopCloser loop_closer;       // world frame, saved positions, absolute mode

  // Command queue, guarded by queue_mutex. Lock order: state_mutex before queue_mutex, never the reverse.
  mutable std::mutex queue_mutex;
  std::deque<Command> queue;

  // Snapshots for queries from other threads, guarded by snapshot_mutex (innermost lock).
  mutable std::mutex snapshot_mutex;
  TrackerResult latest;
  std::vector<SavedPositionInfo> saved_snapshot;
  std::string target_snapshot;

  void Enqueue(Command command) {
    std::lock_guard<std::mutex> lock(queue_mutex);
    queue.push_back(std::move(command));
  }

  // Precondition: state_mutex held.
  std::vector<CommandOutcome> ApplyQueued(bool* quit) {
    std::deque<Command> batch;
    {
      std::lock_guard<std::mutex> lock(queue_mutex);
      batch.swap(queue);
    }
    std::vector<CommandOutcome> outcomes;
    bool positions_changed = false;
    for (const Command& command : batch) {
      outcomes.push_back(Apply(command, &positions_changed));
      if (command.type == CommandType::kQuit && quit) *quit = true;
    }
    if (positions_changed) {
      PublishPositions();
      if (!options.points_path.empty()) {
        std::string error;
        if (!WritePoints(options.points_path, &error)) {
          CommandOutcome failure;
          failure.command = batch.back();
          failure.message = error;
          outcomes.push_back(failure);
        }
      }
    }
    return outcomes;
  }

  // Precondition: state_mutex held.
  CommandOutcome Apply(const Command& command, bool* positions_changed) {
    CommandOutcome outcome;
    outcome.command = command;
    outcome.ok = true;
    try {
      switch (command.type) {
        case CommandType::kSave: {
          if (!IsValidPositionName(command.name)) throw std::invalid_argument("invalid name '" + command.name + "'");
          const bool replaced = loop_closer.FindPosition(command.name) != nullptr;
          const SE2 T_world_saved = loop_closer.SavePosition(command.name);
          *positions_changed = true;
          outcome.message =
              std::string(replaced ? "replaced" : "saved") + " '" + command.name + "' at " + FormatPose(T_world_saved);
          break;
        }
        case CommandType::kTarget:
          loop_closer.SetTarget(command.name);
          *positions_changed = true;
          outcome.message = "target '" + command.name + "'";
          break;
        case CommandType::kUntarget:
          outcome.message =
              loop_closer.target().empty() ? "no target was active" : "untargeted '" + loop_closer.target() + "'";
          loop_closer.ClearTarget();
          *positions_changed = true;
          break;
        case CommandType::kDelete:
          if (!loop_closer.DeletePosition(command.name)) {
            throw std::invalid_argument("no saved position '" + command.name + "'");
          }
          *positions_changed = true;
          outcome.message = "deleted '" + command.name + "'";
          break;
        case CommandType::kReset:
          // Re-zero here: the pose reads (0, 0, 0) from the next frame on; saved positions and map move into the
          // new frame (same floor), so nothing saved is lost and guidance keeps working.
          // The frame tracker goes on (no motion is lost); the relative estimate restarts at identity.
          accumulator.Reset();
          loop_closer.Rezero();
          *positions_changed = true;
          outcome.message = "reset: pose re-zeroed here; saved positions kept";
          break;
        case CommandType::kQuit:
          outcome.message = "quit";
          break;
      }
    } catch (const std::exception& e) {  // invalid_argument (unknown name), logic_error (nothing to save yet)
      outcome.ok = false;
      outcome.message = e.what();
    }
    return outcome;
  }

  // Precondition: state_mutex held.
  void PublishPositions() {
    std::vector<SavedPositionInfo> infos;
    for (const SavedPosition& s : loop_closer.saved_positions()) {
      SavedPositionInfo info;
      info.name = s.name;
      info.T_world_base = s.T_world_base;
      info.t_ns = s.t_ns;
      info.num_features = static_cast<int>(s.points_cam_mm.size());
      infos.push_back(std::move(info));
    }
    std::lock_guard<std::mutex> lock(snapshot_mutex);
    saved_snapshot = std::move(infos);
    target_snapshot = loop_closer.target();
  }

  // Precondition: state_mutex held.
  bool WritePoints(const std::string& path, std::string* error) const {
    try {
      loop_closer.SaveToFile(path);
    } catch (const std::exception& e) {
      if (error) *error = e.what();
      return false;
    }
    return true;
  }
};

Tracker::Tracker(const CameraCalibration& calibration, const TrackerOptions& options) {
  std::string error;
  if (!calibration.IsValid(&error)) throw std::invalid_argument("Tracker: calibration: " + error);
  if (!options.IsValid(&error)) throw std::invalid_argument("Tracker: " + error);
  impl_ = std::make_unique<Impl>(calibration, options);
}

Tracker::~Tracker() = default;

TrackerResult Tracker::Process(const Frame& frame) {
  const auto start = std::chrono::steady_clock::now();
  Impl& impl = *impl_;
  std::lock_guard<std::mutex> lock(impl.state_mutex);
  TrackerResult result;
  result.commands = impl.ApplyQueued(&result.quit_requested);

  // Relative motion (thesis 2.2.4.2), accumulated as the odom estimate (eq. 24-30) ...
  const TrackResult track = impl.frame_tracker.Track(frame.grey, frame.t_ns);
  if (track.status != TrackStatus::kLost) impl.accumulator.AddCameraMotion(track.T_prev_cur);
  // ... then the world pose: absolute fix near the target (2.2.4.3), loop closure, relocalization.
  const LoopCloserResult loop = impl.loop_closer.Process(impl.frame_tracker.current_features(),
                                                         impl.accumulator.T_world_base(), track.status, frame.t_ns);

  result.frame_index = frame.index;
  result.t_ns = frame.t_ns;
  result.T_world_base = loop.T_world_base;
  result.status = track.status;
  result.reason = track.reason;
  result.mode = loop.mode;
  result.localized = loop.localized;
  result.loop_closed = loop.loop_closed;
  result.relocalized = loop.relocalized;
  result.graph_optimized = loop.graph_optimized;
  result.num_inliers = track.num_inliers;
  result.loop_inliers = loop.num_inliers;
  result.num_features = track.num_features;
  result.guidance = loop.guidance;
  result.loop_message = loop.message;
  result.distance_mm = impl.accumulator.distance_mm();
  result.rotation_rad = impl.accumulator.rotation_rad();
  // Pose-graph optimization moves saved positions: keep the snapshot true.
  if (loop.graph_optimized) impl.PublishPositions();
  result.processing_ms = std::chrono::duration<double, std::milli>(std::chrono::steady_clock::now() - start).count();
  {
    std::lock_guard<std::mutex> snapshot_lock(impl.snapshot_mutex);
    impl.latest = result;
  }
  return result;
}

void Tracker::Save(const std::string& name) { impl_->Enqueue(Command{CommandType::kSave, name}); }
void Tracker::Target(const std::string& name) { impl_->Enqueue(Command{CommandType::kTarget, name}); }
void Tracker::Untarget() { impl_->Enqueue(Command{CommandType::kUntarget, std::string()}); }
void Tracker::Delete(const std::string& name) { impl_->Enqueue(Command{CommandType::kDelete, name}); }
void Tracker::Reset() { impl_->Enqueue(Command{CommandType::kReset, std::string()}); }
void Tracker::Submit(const Command& command) { impl_->Enqueue(command); }

std::vector<CommandOutcome> Tracker::ApplyPendingCommands() {
  std::lock_guard<std::mutex> lock(impl_->state_mutex);
  return impl_->ApplyQueued(nullptr);
}

std::size_t Tracker::pending_commands() const {
  std::lock_guard<std::mutex> lock(impl_->queue_mutex);
  return impl_->queue.size();
}

TrackerResult Tracker::latest_result() const {
  std::lock_guard<std::mutex> lock(impl_->snapshot_mutex);
  return impl_->latest;
}

std::vector<SavedPositionInfo> Tracker::saved_positions() const {
  std::lock_guard<std::mutex> lock(impl_->snapshot_mutex);
  return impl_->saved_snapshot;
}

std::string Tracker::active_target() const {
  std::lock_guard<std::mutex> lock(impl_->snapshot_mutex);
  return impl_->target_snapshot;
}

Guidance Tracker::current_guidance() const {
  std::lock_guard<std::mutex> lock(impl_->state_mutex);
  return impl_->loop_closer.CurrentGuidance();
}

bool Tracker::LoadPoints(const std::string& path, std::string* error) {
  std::lock_guard<std::mutex> lock(impl_->state_mutex);
  try {
    impl_->loop_closer.LoadFromFile(path);
  } catch (const std::exception& e) {
    if (error) *error = e.what();
    return false;
  }
  impl_->PublishPositions();
  return true;
}

bool Tracker::SavePoints(const std::string& path, std::string* error) const {
  std::lock_guard<std::mutex> lock(impl_->state_mutex);
  return impl_->WritePoints(path, error);
}

const CameraCalibration& Tracker::calibration() const { return impl_->calibration; }
const TrackerOptions& Tracker::options() const { return impl_->options; }

}  // namespace optix
