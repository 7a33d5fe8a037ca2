// A drape that appears over 40 % of the view while the base rolls (bench_soak's occlusion, issue 9's rule: a frame
// reported ok never carries a wrong pose). The first occluded frame is degraded and, with few inliers left, becomes
// the keyframe: keyframe and following frames then share the drape's edge at the same pixels. The direct alignment
// of such a frame against that keyframe alone can settle on a zoom plus a shift that keeps the edge fixed and still
// matches the visible floor (every check block agrees), with the translation off by about 2 px and the floor
// distance 3 % off the previous frame's. FrameTrackerOptions::direct_max_floor_distance_step sends those frames on
// to the feature path. Without it (the option at 1.0) this sequence had ok frames 2.4-2.6 px off (frames 22, 30, 33).
#include "optix/frame_tracker.hpp"
#include "optix/sim/floor_texture.hpp"
#include "optix/sim/renderer.hpp"

#include <catch2/catch.hpp>
#include <opencv2/core.hpp>
#include <opencv2/imgproc.hpp>

#include <algorithm>

using namespace optix;

namespace {

// bench_soak's camera: 160x120, 0.85 mm per px.
CameraCalibration SoakCamera() {
  CameraCalibration c;
  c.image_width = 160;
  c.image_height = 120;
  c.camera_matrix << 200.0, 0.0, 80.0, 0.0, 200.0, 60.0, 0.0, 0.0, 1.0;
  c.distortion_coefficients = {-0.05, 0.01, 0.0, 0.0, 0.0};
  c.floor_distance_mm = 170.0;
  return c;
}

// 1.5 mm, 0.5 mm and 0.1 deg per frame (bench_soak's outward leg).
SE2 TruePose(int k) { return SE2(1.5 * k, 0.5 * k, DegToRad(0.1 * k)); }

struct Run {
  int ok_frames_occluded = 0;
  int ok_frames_after = 0;  // ok frames once the drape is gone
  double worst_ok_error_px = 0.0;
};

Run TrackDrapeSequence(const FrameTrackerOptions& options) {
  const CameraCalibration camera = SoakCamera();
  sim::TextureOptions texture_options;
  texture_options.kind = sim::TextureKind::kTerrazzo;
  texture_options.seed = 5;
  const auto texture = sim::MakeFloorTexture(texture_options);
  sim::RenderOptions render;
  render.supersampling = 1;
  render.max_time_samples = 1;
  FrameTracker tracker(camera, options);
  cv::RNG rng(2026);
  cv::Mat noise(camera.image_height, camera.image_width, CV_16S);
  Run run;
  // The drape covers the left 40 % from frame 20 to frame 39 (bench_soak: frames 280-299 of every 300).
  for (int k = 0; k < 45; ++k) {
    const cv::Mat clean = sim::RenderFrame(*texture, camera, TruePose(k), TruePose(k), render, 100 + k);
    cv::Mat grey;
    rng.fill(noise, cv::RNG::NORMAL, 0, 2);
    cv::add(clean, noise, grey, cv::noArray(), CV_8U);
    const bool occluded = k >= 20 && k < 40;
    if (occluded) cv::rectangle(grey, cv::Rect(0, 0, 64, 120), cv::Scalar(20), cv::FILLED);
    const TrackResult result = tracker.Track(grey, k * 33333333LL);
    if (k == 0 || result.status != TrackStatus::kOk) continue;
    const SE2 true_step = TruePose(k - 1).inverse() * TruePose(k);
    const double error_px = (true_step.inverse() * result.T_prev_cur).translation_mm().norm() / tracker.mm_per_px();
    run.worst_ok_error_px = std::max(run.worst_ok_error_px, error_px);
    if (occluded) ++run.ok_frames_occluded;
    if (k >= 40) ++run.ok_frames_after;
  }
  return run;
}

}  // namespace

TEST_CASE("A drape appearing over 40 % of the view leaves no ok frame with a wrong step", "[frame_tracker][safety]") {
  const Run run = TrackDrapeSequence(FrameTrackerOptions());
  INFO("ok frames under the drape: " << run.ok_frames_occluded << ", after it: " << run.ok_frames_after
                                     << ", worst ok step error " << run.worst_ok_error_px << " px");
  // The safety test's tolerance (tests/test_tracker_safety.cpp): 1.25 px; 1 % of a 1.6 mm step is 0.02 px here.
  CHECK(run.worst_ok_error_px <= 1.25);
  // Tracking is not given up: ok again once the drape is gone (frames 40-44).
  CHECK(run.ok_frames_after >= 3);
}
