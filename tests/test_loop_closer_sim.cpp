// End-to-end: simulator frames -> FrameTracker -> PoseAccumulator -> LoopCloser on the thesis repositioning
// patterns. Measures the repositioning error at every return to a saved point (thesis section 2.3.4: the pose
// estimated at a return relative to the saved estimate, against the true relative pose).
#include "optix/frame_tracker.hpp"
#include "optix/loop_closer.hpp"
#include "optix/pose_accumulator.hpp"
#include "optix/sim/floor_texture.hpp"
#include "optix/sim/renderer.hpp"
#include "optix/sim/trajectory.hpp"

#include <catch2/catch.hpp>

#include <cstdio>
#include <cmath>
#include <map>

using namespace optix;

namespace {

// The pose-graph result applied exactly graph_apply_delay_frames after the closure (the frame waits for the
// worker if needed), so the figures never depend on timing.
LoopCloserOptions DeterministicOptions() {
  LoopCloserOptions options;
  options.graph_apply_max_wait_frames = 0;
  return options;
}


CameraCalibration SimCalibration() {
  CameraCalibration c;
  c.image_width = 320;
  c.image_height = 240;
  c.camera_matrix << 500.0, 0.0, 159.5, 0.0, 500.0, 119.5, 0.0, 0.0, 1.0;
  c.floor_distance_mm = 100.0;  // 0.2 mm per pixel: a 64 x 48 mm view
  c.T_base_cam = SE2(0.0, 200.0, 0.0);
  c.isocentre_in_base_mm = Eigen::Vector2d(0.0, 800.0);
  return c;
}

struct ReturnError {
  std::string name;
  double position_mm = 0.0;
  double yaw_deg = 0.0;
  bool absolute = false;
  bool on_target = false;
};

// Runs one pattern; returns the errors at the returns (last frame of each dwell on a targeted saved point).
std::vector<ReturnError> RunPattern(sim::TrajectoryKind kind, std::uint64_t seed, int* absolute_frames) {
  const CameraCalibration calibration = SimCalibration();
  sim::TextureOptions texture_options;
  texture_options.kind = sim::TextureKind::kTerrazzo;
  texture_options.seed = seed;
  const auto texture = sim::MakeFloorTexture(texture_options);
  sim::TrajectoryOptions trajectory_options;
  trajectory_options.kind = kind;
  trajectory_options.length_mm = 200.0;
  trajectory_options.region_mm = 200.0;
  trajectory_options.rotation_deg = 20.0;
  trajectory_options.speed_mm_s = 120.0;
  trajectory_options.yaw_rate_deg_s = 20.0;
  trajectory_options.repetitions = 2;
  trajectory_options.dwell_s = 0.3;
  trajectory_options.seed = seed;
  const sim::Trajectory trajectory = sim::MakeTrajectory(trajectory_options);
  sim::RenderOptions render;
  render.supersampling = 2;
  render.max_time_samples = 1;

  FrameTracker tracker(calibration, FrameTrackerOptions());
  PoseAccumulatorOptions accumulator_options;
  accumulator_options.T_base_cam = calibration.T_base_cam;
  PoseAccumulator accumulator(accumulator_options);
  LoopCloser closer(calibration, DeterministicOptions());

  const double fps = 15.0;
  const int frames = static_cast<int>(trajectory.duration_s() * fps) + 1;
  std::size_t next_event = 0;
  std::map<std::string, std::pair<SE2, SE2>> saved;  // name -> (true pose, estimate) when saved
  std::vector<ReturnError> returns;
  ReturnError pending;
  bool have_pending = false;
  for (int i = 0; i < frames; ++i) {
    const double t_s = i / fps;
    const SE2 truth = trajectory.PoseAt(t_s);
    const SE2 T_world_cam = truth * calibration.T_base_cam;
    const cv::Mat frame = sim::RenderFrame(*texture, calibration, T_world_cam, T_world_cam, render, 1000 + i);
    const TimestampNs t_ns = static_cast<TimestampNs>(t_s * 1e9);
    const TrackResult track = tracker.Track(frame, t_ns);
    if (track.status != TrackStatus::kLost) accumulator.AddCameraMotion(track.T_prev_cur);
    const LoopCloserResult r = closer.Process(tracker.current_features(), accumulator.T_world_base(), track.status, t_ns);
    if (r.mode == LocalizationMode::kAbsolute) ++*absolute_frames;
    // Events apply after the frame at their time (the user presses the button while the base rests there).
    while (next_event < trajectory.events().size() && trajectory.events()[next_event].t_s <= t_s) {
      const sim::TrajectoryEvent& e = trajectory.events()[next_event++];
      if (e.command == "save") {
        saved[e.name] = {truth, closer.SavePosition(e.name)};
      } else if (e.command == "target") {
        closer.SetTarget(e.name);
      } else if (e.command == "untarget") {
        closer.ClearTarget();
      }
    }
    // At rest on the active target's true place: a return. Keep the last frame of the dwell.
    const bool at_target = !closer.target().empty() && saved.count(closer.target()) &&
                           (saved[closer.target()].first.translation_mm() - truth.translation_mm()).norm() < 1e-6;
    if (at_target) {
      const auto& [saved_truth, saved_estimate_at_save] = saved[closer.target()];
      (void)saved_estimate_at_save;
      const SE2 saved_now = closer.FindPosition(closer.target())->T_world_base;
      const SE2 estimated = saved_now.inverse() * r.T_world_base;
      const SE2 true_offset = saved_truth.inverse() * truth;
      pending.name = closer.target();
      pending.position_mm = (estimated.translation_mm() - true_offset.translation_mm()).norm();
      pending.yaw_deg = std::abs(RadToDeg(WrapAngleRad(estimated.yaw_rad() - true_offset.yaw_rad())));
      pending.absolute = r.mode == LocalizationMode::kAbsolute;
      pending.on_target = r.guidance.on_target;
      have_pending = true;
    } else if (have_pending) {
      returns.push_back(pending);
      have_pending = false;
    }
  }
  if (have_pending) returns.push_back(pending);
  return returns;
}

}  // namespace

namespace {

void CheckPattern(sim::TrajectoryKind kind) {
  {
    {
      int absolute_frames = 0;
      const std::vector<ReturnError> returns = RunPattern(kind, 5, &absolute_frames);
      REQUIRE(returns.size() >= 2);
      double worst_mm = 0.0, worst_deg = 0.0;
      for (const ReturnError& e : returns) {
        INFO("return to " << e.name << ": " << e.position_mm << " mm, " << e.yaw_deg << " deg");
        CHECK(e.absolute);
        CHECK(e.on_target);
        worst_mm = std::max(worst_mm, e.position_mm);
        worst_deg = std::max(worst_deg, e.yaw_deg);
      }
      // Printed for the README's repositioning table (tests must not print elsewhere; this is a measurement).
      std::printf("repositioning %-13s returns %2zu  worst %.4f mm  %.4f deg  absolute frames %d\n",
                  sim::TrajectoryKindName(kind), returns.size(), worst_mm, worst_deg, absolute_frames);
      CHECK(worst_mm <= 0.2);
      CHECK(worst_deg <= 0.02);
    }
  }
}

}  // namespace

TEST_CASE("LoopCloser on the simulated side-to-side pattern: returns within 0.2 mm and 0.02 deg", "[loop_closer][sim]") {
  CheckPattern(sim::TrajectoryKind::kSideToSide);
}

// The other three thesis patterns take about 15 s of CPU together: run with "[.slow]" or by name.
TEST_CASE("LoopCloser on the in-and-out, oblique and four-points patterns", "[loop_closer][sim][.slow]") {
  CheckPattern(sim::TrajectoryKind::kInAndOut);
  CheckPattern(sim::TrajectoryKind::kOblique);
  CheckPattern(sim::TrajectoryKind::kFourPoints);
}

TEST_CASE("LoopCloser on simulated frames: relocalization after a forced loss and a push", "[loop_closer][sim]") {
  const CameraCalibration calibration = SimCalibration();
  sim::TextureOptions texture_options;
  texture_options.kind = sim::TextureKind::kSpeckle;
  texture_options.seed = 8;
  const auto texture = sim::MakeFloorTexture(texture_options);
  sim::RenderOptions render;
  render.supersampling = 2;
  render.max_time_samples = 1;
  FrameTracker tracker(calibration, FrameTrackerOptions());
  PoseAccumulatorOptions accumulator_options;
  accumulator_options.T_base_cam = calibration.T_base_cam;
  PoseAccumulator accumulator(accumulator_options);
  LoopCloser closer(calibration, DeterministicOptions());

  // 240 mm forward in 6 mm steps (mapping), then the lens is covered (black frames) while the base is pushed back
  // 150 mm and turned 25 degrees, then uncovered over mapped floor.
  std::vector<SE2> truth;
  for (int i = 0; i <= 40; ++i) truth.push_back(SE2(0.0, 6.0 * i, 0.0));
  const int covered_from = static_cast<int>(truth.size());
  // The camera (200 mm ahead of the base) stays over the mapped strip x = 0 while the base turns.
  for (int i = 1; i <= 6; ++i) {
    const double yaw = DegToRad(25.0 * i / 6.0);
    truth.push_back(SE2(200.0 * std::sin(yaw), 240.0 - 25.0 * i, yaw));
  }
  const int uncovered_at = static_cast<int>(truth.size());
  for (int i = 1; i <= 8; ++i) truth.push_back(truth[uncovered_at - 1] * SE2(0.0, -3.0 * i, 0.0));

  int relocalized_at = -1;
  LoopCloserResult at_relocalization;
  for (int i = 0; i < static_cast<int>(truth.size()); ++i) {
    const SE2 T_world_cam = truth[i] * calibration.T_base_cam;
    cv::Mat frame = sim::RenderFrame(*texture, calibration, T_world_cam, T_world_cam, render, 500 + i);
    if (i >= covered_from && i < uncovered_at) frame.setTo(0);
    const TimestampNs t_ns = static_cast<TimestampNs>(i) * 66000000;
    const TrackResult track = tracker.Track(frame, t_ns);
    if (track.status != TrackStatus::kLost) accumulator.AddCameraMotion(track.T_prev_cur);
    const LoopCloserResult r = closer.Process(tracker.current_features(), accumulator.T_world_base(), track.status, t_ns);
    if (i < covered_from) REQUIRE(r.localized);
    if (i >= covered_from && i < uncovered_at) {
      CHECK(track.status == TrackStatus::kLost);
      CHECK_FALSE(r.localized);
    }
    if (r.relocalized && relocalized_at < 0) {
      relocalized_at = i;
      at_relocalization = r;
      at_relocalization.T_world_base = r.T_world_base;
    }
    if (relocalized_at >= 0 && i > relocalized_at) {
      CHECK(r.localized);
      CHECK((r.T_world_base.translation_mm() - truth[i].translation_mm()).norm() < 0.5);
    }
  }
  REQUIRE(relocalized_at >= 0);
  const int frames_to_relocalize = relocalized_at - uncovered_at + 1;
  const double error_mm = (at_relocalization.T_world_base.translation_mm() - truth[relocalized_at].translation_mm()).norm();
  const double error_deg = std::abs(RadToDeg(WrapAngleRad(at_relocalization.T_world_base.yaw_rad() - truth[relocalized_at].yaw_rad())));
  std::printf("relocalization after a forced loss: frame %d after uncovering, error %.4f mm %.4f deg, %d inliers\n",
              frames_to_relocalize, error_mm, error_deg, at_relocalization.num_inliers);
  CHECK(frames_to_relocalize <= 2);
  // Against a thinned map keyframe (200 features) after a 25 degree turn; the yaw error times the 200 mm lever
  // arm of the camera dominates the base position error.
  CHECK(error_mm < 0.5);
  CHECK(error_deg < 0.15);
}
