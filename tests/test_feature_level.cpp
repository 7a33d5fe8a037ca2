// FrameTrackerOptions::feature_max_mm_per_px (issue 8): where the rectified image samples the floor at half that or
// finer, features are detected and described on its half-resolution level (keypoints in rectified px), so a feature
// frame that needs no dense level-0 refinement (here the re-acquisition after a loss) runs without the
// full-resolution rectification, and measures the motion as well as features on the rectified image do.
#include "optix/frame_tracker.hpp"
#include "sim_test_sequences.hpp"
#include "thesis_calibration.hpp"

#include <catch2/catch.hpp>
#include <opencv2/core.hpp>

#include <algorithm>
#include <vector>

using namespace optix;

namespace {

TimestampNs FrameTime(int k) { return static_cast<TimestampNs>(k * 33333333LL); }

// Frames kBlackFirst..kBlackLast are black (the view lost); the camera moves on meanwhile.
constexpr int kBlackFirst = 4, kBlackLast = 6, kFrames = 9;

struct Run {
  std::vector<TrackResult> results;
  std::vector<float> max_keypoint_x_px;  // largest keypoint column of each frame's features
  double mm_per_px = 0.0;
  int rectified_width = 0;
};

Run Track(const std::vector<cv::Mat>& frames, const CameraCalibration& calib, double feature_max_mm_per_px) {
  FrameTrackerOptions options;
  options.feature_max_mm_per_px = feature_max_mm_per_px;
  FrameTracker tracker(calib, options);
  Run run;
  run.mm_per_px = tracker.mm_per_px();
  run.rectified_width = tracker.valid_mask().cols;
  cv::Mat half, scratch;
  for (int k = 0; k < kFrames; ++k) {
    // RectifyHalf + TrackHalf (what Track does), whose rectify_ms is the full-resolution rectification alone.
    tracker.RectifyHalf(frames[static_cast<std::size_t>(k)], &half, &scratch);
    run.results.push_back(tracker.TrackHalf(frames[static_cast<std::size_t>(k)], half, FrameTime(k)));
    float max_x = 0.0f;
    for (const cv::KeyPoint& kp : tracker.current_features().keypoints_px) max_x = std::max(max_x, kp.pt.x);
    run.max_keypoint_x_px.push_back(max_x);
  }
  return run;
}

}  // namespace

TEST_CASE("Features on the half-resolution level: a re-acquisition without the full-resolution image",
          "[frame_tracker][features]") {
  const CameraCalibration calib = testing::ThesisCalibration();  // 1288x964, 0.235 mm/px at 170 mm
  // 1.6 mm and 0.1 deg a frame: the re-acquired frame overlaps the keyframe by far more than a switch needs.
  sim::testing::SteppedSequence s = sim::testing::RenderSteppedTerrazzo(calib, kFrames, SE2(0.5, 1.5, DegToRad(0.1)));
  for (int k = kBlackFirst; k <= kBlackLast; ++k)
    s.frames[static_cast<std::size_t>(k)] = cv::Mat::zeros(calib.image_height, calib.image_width, CV_8UC1);
  const Run level1 = Track(s.frames, calib, 0.5);  // 2 x 0.235 <= 0.5: features on level 1
  const Run level0 = Track(s.frames, calib, 0.0);  // features on the rectified image
  REQUIRE(level1.mm_per_px == Approx(0.235).epsilon(0.01));
  const int reacquired = kBlackLast + 1, before = kBlackFirst - 1;
  // The motion since the last frame before the loss, true and as measured.
  const SE2 truth =
      s.T_world_cam[static_cast<std::size_t>(before)].inverse() * s.T_world_cam[static_cast<std::size_t>(reacquired)];
  for (const Run* run : {&level1, &level0}) {
    const TrackResult& r = run->results[static_cast<std::size_t>(reacquired)];
    INFO((run == &level1 ? "level 1" : "level 0")
         << ": " << TrackPathName(r.timing.path) << " " << TrackStatusName(r.status) << " " << r.reason);
    REQUIRE(r.status != TrackStatus::kLost);
    CHECK(r.timing.path == TrackPath::kFeatures);
    CHECK_FALSE(r.keyframe_changed);
    CHECK(r.num_inliers >= 100);
    // Keypoints in rectified px over the whole view (not the half-resolution level's half).
    CHECK(run->max_keypoint_x_px[static_cast<std::size_t>(reacquired)] >
          0.75f * static_cast<float>(run->rectified_width));
    const SE2 error = truth.inverse() * r.T_prev_cur;
    WARN((run == &level1 ? "level 1" : "level 0")
         << " re-acquisition error " << error.translation_mm().norm() / run->mm_per_px << " px, " << error.yaw_deg()
         << " deg, " << r.num_inliers << " inliers");
    CHECK(error.translation_mm().norm() / run->mm_per_px < 0.1);
    CHECK(std::abs(error.yaw_deg()) < 0.01);
  }
  // Features on level 1: no full-resolution rectification on the re-acquisition frame (nor on the lost ones); the
  // first frame (a new keyframe: its dense template) still has one.
  CHECK(level1.results[static_cast<std::size_t>(reacquired)].timing.rectify_ms == 0.0);
  for (int k = kBlackFirst; k <= kBlackLast; ++k)
    CHECK(level1.results[static_cast<std::size_t>(k)].timing.rectify_ms == 0.0);
  CHECK(level1.results[0].timing.rectify_ms > 0.0);
  CHECK(level0.results[static_cast<std::size_t>(reacquired)].timing.rectify_ms > 0.0);
}
