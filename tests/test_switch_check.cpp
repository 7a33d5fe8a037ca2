// The feature path's warp check on keyframe switches (issue 8 / 9): a right alignment under a floor wobble must
// pass it. The check ran on the refined motion's planar homography, which (the frame's tilt not estimated) leaves
// the wobble's perspective as a non-rigid residual; the check's residual-shift fit counted it as inconsistent
// blocks and degraded every keyframe switch of bench_speed 1288x964 (49-64 % of blocks). It now runs on the refined
// alignment itself, as the direct path checks its own. With the per-frame relative tilt (on by default) the
// keyframe's tilt follows the wobble, and the switch frame's refinement was compared with the feature fit through
// that tilt while the features sit on the calibrated floor: 2 px apart on a right alignment (frame 43 rejected,
// its step 1.04 mm off); the comparison now runs in the features' geometry (FeatureGeometryMotion).
#include "optix/frame_tracker.hpp"
#include "optix/sim/disturbances.hpp"
#include "optix/sim/floor_texture.hpp"
#include "optix/sim/renderer.hpp"
#include "optix/sim/trajectory.hpp"

#include <catch2/catch.hpp>

#include "sim_test_cameras.hpp"

#include <algorithm>
#include <string>
#include <vector>

using namespace optix;

TEST_CASE("Keyframe switches of a right alignment under a floor wobble are ok", "[frame_tracker][switch_check]") {
  const CameraCalibration nominal = sim::testing::TrackerTestCamera();
  sim::TrajectoryOptions to;
  to.kind = sim::TrajectoryKind::kStraight;
  to.speed_mm_s = 150.0;
  to.acceleration_mm_s2 = 500.0;
  to.length_mm = 400.0;
  to.repetitions = 1;
  to.dwell_s = 0.2;
  to.events = false;
  const sim::Trajectory trajectory = sim::MakeTrajectory(to);
  constexpr int kFrames = 70;
  constexpr double kFps = 30.0;
  std::vector<Eigen::Vector2d> path;
  for (int k = 0; k < kFrames; ++k) path.push_back((trajectory.PoseAt(k / kFps) * nominal.T_base_cam).translation_mm());
  sim::TextureOptions texture_options;
  texture_options.kind = sim::TextureKind::kTerrazzo;
  texture_options.seed = 5;
  const auto texture = sim::MakeFloorTexture(texture_options);
  // A wobble whose perspective at this size is what 0.15 deg is at 1288x964 and beyond (the residual grows with
  // the tilt change over a keyframe step and the view's extent in px).
  sim::DisturbanceOptions dist_options;
  dist_options.tilt.wobble_amplitude_deg = 0.4;
  dist_options.tilt.wobble_length_mm = 200.0;
  const sim::Disturbances disturbances(dist_options, nominal, path, *texture);
  FrameTracker tracker(disturbances.static_calibration(), FrameTrackerOptions());
  sim::RenderOptions render;
  render.supersampling = 1;
  render.max_time_samples = 1;
  int switches = 0, degraded = 0;
  double worst_step_error_mm = 0.0;  // switch frames against the truth (the alignment is right)
  std::string reasons;
  SE2 prev_T_world_cam;
  for (int k = 0; k < kFrames; ++k) {
    const double t_s = k / kFps;
    const SE2 T_world_base = trajectory.PoseAt(t_s);
    sim::RenderOptions frame_render = render;
    disturbances.ApplyTo(k, t_s, &frame_render);
    const SE2 T_world_cam = T_world_base * disturbances.static_calibration().T_base_cam;
    const cv::Mat frame = sim::RenderFrame(*texture, disturbances.CalibrationAt(T_world_base), T_world_cam,
                                           T_world_cam, frame_render, 600 + static_cast<std::uint64_t>(k));
    const TrackResult r = tracker.Track(frame, static_cast<TimestampNs>(t_s * 1e9));
    const SE2 true_step = prev_T_world_cam.inverse() * T_world_cam;
    prev_T_world_cam = T_world_cam;
    if (k == 0 || !r.keyframe_changed) continue;
    ++switches;
    worst_step_error_mm =
        std::max(worst_step_error_mm, (r.T_prev_cur.translation_mm() - true_step.translation_mm()).norm());
    if (r.status != TrackStatus::kOk) {
      ++degraded;
      reasons += "frame " + std::to_string(k) + ": " + r.reason + "\n";
    }
  }
  INFO(reasons);
  CHECK(switches >= 3);
  // The wobble moves the view itself (d x tilt change, ~0.1 mm over a switch step here, where the relative tilt
  // does not take it out), so the bound is 0.6 px of this camera: a wrong alignment is off by a pixel or more.
  CHECK(worst_step_error_mm < 0.3);
  CHECK(degraded == 0);
}
