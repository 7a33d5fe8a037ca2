// FrameTracker: motion recovery on rendered frame pairs (optix and thesis modes), status on blank and occluded
// frames, features and the robust rigid fit, option validation.
#include "optix/features.hpp"
#include "optix/frame_tracker.hpp"
#include "optix/sim/floor_texture.hpp"
#include "optix/sim/renderer.hpp"

#include "sim_test_cameras.hpp"

#include <catch2/catch.hpp>

#include <cmath>
#include <random>

using namespace optix;

namespace {

std::unique_ptr<sim::FloorTexture> Texture(sim::TextureKind kind, std::uint64_t seed) {
  sim::TextureOptions t;
  t.kind = kind;
  t.seed = seed;
  return sim::MakeFloorTexture(t);
}

sim::RenderOptions CleanRender() {
  sim::RenderOptions r;
  r.max_time_samples = 1;
  return r;
}

}  // namespace

TEST_CASE("Optix mode recovers random frame-pair motions to 0.02 px / 0.002 deg", "[frame_tracker][accuracy]") {
  const CameraCalibration calib = sim::testing::TrackerTestCamera(0.7);
  FrameTrackerOptions options;
  std::mt19937_64 rng(20261213);
  std::uniform_real_distribution<double> unit(-1.0, 1.0);
  const auto texture = Texture(sim::TextureKind::kTerrazzo, 3);
  double worst_px = 0.0, worst_deg = 0.0;
  for (int trial = 0; trial < 6; ++trial) {
    FrameTracker tracker(calib, options);
    const double mm_per_px = tracker.mm_per_px();
    // Across the valid range of one keyframe step: up to 35 % of the view width and 25 degrees.
    const double reach_mm = 0.35 * calib.image_height * mm_per_px;
    const SE2 T_world_cam0(1000.0 * unit(rng), 1000.0 * unit(rng), kPi * unit(rng));
    const SE2 T_cam0_cam1(reach_mm * unit(rng), reach_mm * unit(rng), DegToRad(25.0) * unit(rng));
    const SE2 T_world_cam1 = T_world_cam0 * T_cam0_cam1;
    const sim::RenderOptions render = CleanRender();
    const cv::Mat f0 = sim::RenderFrame(*texture, calib, T_world_cam0, T_world_cam0, render, 2 * trial + 1);
    const cv::Mat f1 = sim::RenderFrame(*texture, calib, T_world_cam1, T_world_cam1, render, 2 * trial + 2);
    const TrackResult r0 = tracker.Track(f0, 0);
    REQUIRE(r0.status == TrackStatus::kOk);
    REQUIRE(r0.keyframe_changed);
    const TrackResult r1 = tracker.Track(f1, 33333333);
    INFO("trial " << trial << ": " << TrackStatusName(r1.status) << " " << r1.reason);
    REQUIRE(r1.status != TrackStatus::kLost);
    const SE2 error = T_cam0_cam1.inverse() * r1.T_prev_cur;
    const double error_px = error.translation_mm().norm() / mm_per_px;
    const double error_deg = std::abs(error.yaw_deg());
    worst_px = std::max(worst_px, error_px);
    worst_deg = std::max(worst_deg, error_deg);
    CHECK(error_px < 0.02);
    CHECK(error_deg < 0.002);
  }
  WARN("worst pair error " << worst_px << " px, " << worst_deg << " deg");
}

TEST_CASE("Optix mode follows a fast sequence with the motion prior", "[frame_tracker][sequence]") {
  const CameraCalibration calib = sim::testing::TrackerTestCamera(0.7);
  FrameTracker tracker(calib, FrameTrackerOptions{});
  const auto texture = Texture(sim::TextureKind::kSpeckle, 5);
  // 500 mm/s and 40 deg/s at 30 fps, with motion blur over a 4 ms exposure.
  const double dt_s = 1.0 / 30.0;
  const SE2 step(0.0, 500.0 * dt_s, DegToRad(40.0) * dt_s);
  SE2 T_world_cam(0.0, 0.0, 0.3);
  SE2 T_world_est = T_world_cam;
  sim::RenderOptions render;
  int lost = 0, keyframes = 0;
  for (int k = 0; k < 20; ++k) {
    const SE2 start = T_world_cam * SE2::Exp(-0.06 * step.Log());
    const SE2 end = T_world_cam * SE2::Exp(0.06 * step.Log());
    const cv::Mat frame = sim::RenderFrame(*texture, calib, start, end, render, 100 + k);
    const TrackResult r = tracker.Track(frame, static_cast<TimestampNs>(k * dt_s * 1e9));
    if (r.status == TrackStatus::kLost) ++lost;
    if (r.keyframe_changed) ++keyframes;
    if (k > 0) T_world_est = T_world_est * r.T_prev_cur;
    T_world_cam = T_world_cam * step;
  }
  const SE2 T_world_last = T_world_cam * step.inverse();
  const SE2 error = T_world_last.inverse() * T_world_est;
  CHECK(lost == 0);
  CHECK(keyframes >= 3);  // the view moves by ~70 px a frame: keyframes must switch
  // 316 mm travelled: stay well inside 0.1 % of the distance.
  CHECK(error.translation_mm().norm() < 0.3);
  CHECK(std::abs(error.yaw_deg()) < 0.05);
}

TEST_CASE("Optix mode over an uneven floor: the distance chain follows the floor, referenced to its mean",
          "[frame_tracker][sequence][floor]") {
  // A floor-height wave of +-0.8 mm and 300 mm wavelength (zero mean: the calibration is the mean distance), the
  // start point 0.6 mm above the mean, 600 mm straight at 30 mm a frame. Anchoring the chain to the calibration at
  // the start would scale the whole path by 0.6 / 169.4 (2.1 mm); referenced to the floor's mean the error stays
  // well below that, and the measured height ratios follow the true ones.
  const CameraCalibration calib = sim::testing::TrackerTestCamera(0.7);
  const auto texture = Texture(sim::TextureKind::kTerrazzo, 7);
  const double phase = std::asin(0.6 / 0.8);
  auto height_mm = [&](double y_mm) { return 0.8 * std::sin(2.0 * kPi * y_mm / 300.0 + phase); };
  FrameTrackerOptions anchored_options;
  anchored_options.floor_mean_window_mm = 0.0;
  FrameTracker tracker(calib, FrameTrackerOptions{}), anchored(calib, anchored_options);
  const SE2 T_world_cam0(0.0, 0.0, 0.2);
  SE2 T_est = T_world_cam0, T_anchored = T_world_cam0;
  double d_est0 = 0.0, worst_ratio_error = 0.0;
  int lost = 0;
  constexpr int kFrames = 21;
  for (int k = 0; k < kFrames; ++k) {
    const double y_mm = 30.0 * k;
    const SE2 T_world_cam = T_world_cam0 * SE2(0.0, y_mm, 0.0);
    CameraCalibration truth = calib;
    truth.floor_distance_mm = calib.floor_distance_mm - height_mm(y_mm);
    const cv::Mat frame = sim::RenderFrame(*texture, truth, T_world_cam, T_world_cam, CleanRender(), 300 + k);
    const TimestampNs t_ns = static_cast<TimestampNs>(k * 1e8);
    const TrackResult r = tracker.Track(frame, t_ns);
    const TrackResult ra = anchored.Track(frame, t_ns);
    lost += (r.status == TrackStatus::kLost) + (ra.status == TrackStatus::kLost);
    if (k == 0) {
      d_est0 = r.floor_distance_mm;
      continue;
    }
    T_est = T_est * r.T_prev_cur;
    T_anchored = T_anchored * ra.T_prev_cur;
    // The chain: the anchored tracker's distance ratios against the first frame follow the true ones.
    const double true_ratio = truth.floor_distance_mm / (calib.floor_distance_mm - height_mm(0.0));
    worst_ratio_error = std::max(worst_ratio_error, std::abs(ra.floor_distance_mm / d_est0 - true_ratio));
  }
  const SE2 T_world_last = T_world_cam0 * SE2(0.0, 30.0 * (kFrames - 1), 0.0);
  const double error_mm = (T_world_last.inverse() * T_est).translation_mm().norm();
  const double anchored_error_mm = (T_world_last.inverse() * T_anchored).translation_mm().norm();
  INFO("referenced " << error_mm << " mm, anchored " << anchored_error_mm << " mm, worst ratio error "
                     << worst_ratio_error);
  CHECK(lost == 0);
  // Chain error over ~8 keyframes (measured 6e-4); a chain blind to the height changes would be off by 9e-3.
  CHECK(worst_ratio_error < 1e-3);
  CHECK(anchored_error_mm > 1.5);  // the start-height offset the estimator removes
  CHECK(error_mm < 0.5 * anchored_error_mm);
  CHECK(error_mm < 0.9);  // 0.15 % of 600 mm
}

TEST_CASE("Blank frames are lost, the pose is held, tracking re-acquires", "[frame_tracker][status]") {
  const CameraCalibration calib = sim::testing::TrackerTestCamera();
  FrameTracker tracker(calib, FrameTrackerOptions{});
  const auto texture = Texture(sim::TextureKind::kTerrazzo, 9);
  const sim::UniformTexture blank(0.5);
  const sim::RenderOptions render = CleanRender();
  const SE2 T0(0, 0, 0), T1(2.0, 1.0, 0.01), T2(4.0, 2.0, 0.02);
  REQUIRE(tracker.Track(sim::RenderFrame(*texture, calib, T0, T0, render, 1), 0).status == TrackStatus::kOk);
  const TrackResult lost = tracker.Track(sim::RenderFrame(blank, calib, T1, T1, render, 2), 33000000);
  CHECK(lost.status == TrackStatus::kLost);
  CHECK_FALSE(lost.reason.empty());
  CHECK(lost.T_prev_cur.translation_mm().norm() == 0.0);
  // Back on the floor: the motion since the last tracked frame (T0) is measured against the held keyframe.
  const TrackResult back = tracker.Track(sim::RenderFrame(*texture, calib, T2, T2, render, 3), 66000000);
  REQUIRE(back.status != TrackStatus::kLost);
  const SE2 error = (T0.inverse() * T2).inverse() * back.T_prev_cur;
  CHECK(error.translation_mm().norm() < 0.05);
}

TEST_CASE("A largely occluded view is degraded, not ok", "[frame_tracker][status]") {
  const CameraCalibration calib = sim::testing::TrackerTestCamera();
  FrameTracker tracker(calib, FrameTrackerOptions{});
  const auto texture = Texture(sim::TextureKind::kTerrazzo, 11);
  sim::RenderOptions render = CleanRender();
  const SE2 T0(0, 0, 0), T1(1.5, -1.0, 0.005);
  REQUIRE(tracker.Track(sim::RenderFrame(*texture, calib, T0, T0, render, 1), 0).status == TrackStatus::kOk);
  // A drape over the left 60 % of the lens.
  render.occluder_alpha = cv::Mat(calib.image_height, calib.image_width, CV_32FC1, cv::Scalar(0.0f));
  render.occluder_alpha(cv::Rect(0, 0, calib.image_width * 6 / 10, calib.image_height)).setTo(1.0f);
  render.occluder_reflectance = cv::Mat(calib.image_height, calib.image_width, CV_32FC1, cv::Scalar(0.3f));
  const TrackResult r = tracker.Track(sim::RenderFrame(*texture, calib, T1, T1, render, 2), 33000000);
  INFO(r.reason);
  CHECK(r.status == TrackStatus::kDegraded);
  CHECK_FALSE(r.reason.empty());
  // Still measured from the visible part.
  const SE2 error = T1.inverse() * r.T_prev_cur;
  CHECK(error.translation_mm().norm() < 0.1);
}

TEST_CASE("Thesis mode measures frame-to-frame motion", "[frame_tracker][thesis]") {
  CameraCalibration calib = sim::testing::TrackerTestCamera();
  FrameTrackerOptions options;
  options.mode = TrackerMode::kThesis;
  FrameTracker tracker(calib, options);
  const auto texture = Texture(sim::TextureKind::kTerrazzo, 13);
  const sim::RenderOptions render = CleanRender();
  const SE2 T0(10.0, 20.0, 0.2), T1 = T0 * SE2(3.0, -5.0, DegToRad(2.0));
  REQUIRE(tracker.Track(sim::RenderFrame(*texture, calib, T0, T0, render, 1), 0).status == TrackStatus::kOk);
  const TrackResult r = tracker.Track(sim::RenderFrame(*texture, calib, T1, T1, render, 2), 33000000);
  REQUIRE(r.status == TrackStatus::kOk);
  CHECK(r.num_features > 300);
  CHECK(r.num_inliers > 20);
  const SE2 error = (T0.inverse() * T1).inverse() * r.T_prev_cur;
  CHECK(error.translation_mm().norm() < 0.5);
  CHECK(std::abs(error.yaw_deg()) < 0.2);
}

TEST_CASE("Robust rigid fit rejects outliers and refines on inliers", "[features][rigid_fit]") {
  std::mt19937_64 rng(7);
  std::uniform_real_distribution<double> pos(-100.0, 100.0);
  std::normal_distribution<double> noise(0.0, 0.05);
  for (int trial = 0; trial < 50; ++trial) {
    const SE2 T_a_b(pos(rng), pos(rng), 0.03 * pos(rng));
    std::vector<Eigen::Vector2d> a, b;
    for (int i = 0; i < 200; ++i) {
      const Eigen::Vector2d pb(pos(rng), pos(rng));
      b.push_back(pb);
      a.push_back(i % 3 == 0 ? Eigen::Vector2d(pos(rng), pos(rng))  // a third are outliers
                             : Eigen::Vector2d(T_a_b * pb + Eigen::Vector2d(noise(rng), noise(rng))));
    }
    RigidFitOptions options;
    options.seed = static_cast<std::uint64_t>(trial);
    const RigidFitResult fit = FitRigid2DRobust(a, b, options);
    REQUIRE(fit.success);
    CHECK(fit.inliers.size() >= 130);
    CHECK(fit.inliers.size() <= 136);
    const SE2 error = T_a_b.inverse() * fit.T_a_b;
    CHECK(error.translation_mm().norm() < 0.03);
    CHECK(std::abs(error.yaw_rad()) < 3e-4);
    CHECK(fit.rms_residual_mm < 0.1);
  }
  RigidFitOptions options;
  const std::vector<Eigen::Vector2d> few = {Eigen::Vector2d(0, 0), Eigen::Vector2d(1, 0)};
  const RigidFitResult fail = FitRigid2DRobust(few, few, options);
  CHECK_FALSE(fail.success);
  CHECK_FALSE(fail.reason.empty());
  CHECK_THROWS_AS(FitRigid2DLeastSquares(few, {Eigen::Vector2d(0, 0)}), std::invalid_argument);
}

TEST_CASE("Feature extractor spreads features over the grid inside the mask", "[features]") {
  const CameraCalibration calib = sim::testing::TrackerTestCamera();
  const auto texture = Texture(sim::TextureKind::kSpeckle, 17);
  const cv::Mat frame = sim::RenderFrame(*texture, calib, SE2(), SE2(), CleanRender(), 1);
  FeatureExtractorOptions options;
  options.max_features = 480;
  FeatureExtractor extractor(options);
  cv::Mat mask(frame.size(), CV_8UC1, cv::Scalar(255));
  mask(cv::Rect(0, 0, frame.cols / 2, frame.rows)).setTo(0);
  FrameFeatures features;
  extractor.Extract(frame, mask, &features);
  REQUIRE(features.size() > 150);
  CHECK(features.size() <= 480);
  CHECK(features.descriptors.rows == static_cast<int>(features.size()));
  CHECK(features.descriptors.cols == 32);
  int right_top = 0, right_bottom = 0;
  for (const cv::KeyPoint& kp : features.keypoints_px) {
    CHECK(kp.pt.x >= frame.cols / 2 + 15);  // the patch stays out of the masked half
    (kp.pt.y < frame.rows / 2 ? right_top : right_bottom)++;
  }
  CHECK(std::abs(right_top - right_bottom) < 0.3 * features.size());
  // Matching a frame against itself pairs every feature with itself.
  MatchOptions match;
  const std::vector<FeatureMatch> matches = MatchFeatures(features, features, match);
  int self = 0;
  for (const FeatureMatch& m : matches) self += m.query == m.train;
  CHECK(self > 0.9 * features.size());
}

TEST_CASE("Feature extractor: PrepareMask changes no result, a new mask after it is honoured", "[features]") {
  const CameraCalibration calib = sim::testing::TrackerTestCamera();
  const auto texture = Texture(sim::TextureKind::kTerrazzo, 5);
  const cv::Mat frame = sim::RenderFrame(*texture, calib, SE2(), SE2(), CleanRender(), 2);
  cv::Mat left(frame.size(), CV_8UC1, cv::Scalar(255)), right = left.clone();
  left(cv::Rect(frame.cols / 2, 0, frame.cols - frame.cols / 2, frame.rows)).setTo(0);
  right(cv::Rect(0, 0, frame.cols / 2, frame.rows)).setTo(0);
  const FeatureExtractor fresh{FeatureExtractorOptions{}};
  FrameFeatures expected_left, expected_right, got;
  fresh.Extract(frame, left, &expected_left);
  fresh.Extract(frame, right, &expected_right);
  REQUIRE(expected_left.size() > 50);
  const FeatureExtractor prepared{FeatureExtractorOptions{}};
  prepared.PrepareMask(frame.size(), left);
  prepared.Extract(frame, left, &got);
  REQUIRE(got.size() == expected_left.size());
  for (std::size_t i = 0; i < got.size(); ++i) CHECK(got.keypoints_px[i].pt == expected_left.keypoints_px[i].pt);
  CHECK(cv::norm(got.descriptors, expected_left.descriptors, cv::NORM_HAMMING) == 0.0);
  prepared.Extract(frame, right, &got);  // another mask than the prepared one
  REQUIRE(got.size() == expected_right.size());
  for (const cv::KeyPoint& kp : got.keypoints_px) CHECK(kp.pt.x >= frame.cols / 2 + 15);
  CHECK_THROWS_AS(prepared.PrepareMask(cv::Size(10, 10), left), std::invalid_argument);
}

TEST_CASE("Invalid options and inputs are rejected with a reason", "[frame_tracker][options]") {
  FrameTrackerOptions options;
  std::string error;
  CHECK(options.IsValid(&error));
  options.ratio = 1.5;
  CHECK_FALSE(options.IsValid(&error));
  CHECK(error.find("ratio") != std::string::npos);
  options = FrameTrackerOptions{};
  options.ok_inliers = options.min_inliers - 1;
  CHECK_FALSE(options.IsValid(&error));
  CHECK(error.find("ok_inliers") != std::string::npos);
  options = FrameTrackerOptions{};
  options.features.grid_cols = 0;
  CHECK_FALSE(options.IsValid(&error));
  CHECK(error.find("grid") != std::string::npos);
  CHECK_THROWS_AS(FrameTracker(sim::testing::TrackerTestCamera(), options), std::invalid_argument);
  FrameTracker tracker(sim::testing::TrackerTestCamera(), FrameTrackerOptions{});
  CHECK_THROWS_AS(tracker.Track(cv::Mat(10, 10, CV_8UC1, cv::Scalar(0)), 0), std::invalid_argument);
  CHECK_THROWS_AS(tracker.Track(cv::Mat(482, 644, CV_8UC3, cv::Scalar(0)), 0), std::invalid_argument);
}
