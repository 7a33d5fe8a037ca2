// Calibrator on simulated calibration scenes with known truth (issue "Calibrator and optix-calibrate").
#include "optix/calibrator.hpp"
#include "optix/sim/calibration_scenes.hpp"

#include <catch2/catch.hpp>

#include <Eigen/Geometry>

#include <algorithm>
#include <cmath>

using namespace optix;

namespace {

// A 640x480 camera with strong barrel distortion and slightly non-square pixels (the thesis camera at half
// resolution has the same character).
CameraCalibration TrueCamera() {
  CameraCalibration camera;
  camera.image_width = 640;
  camera.image_height = 480;
  camera.camera_matrix << 520.0, 0.0, 322.4, 0.0, 521.5, 238.1, 0.0, 0.0, 1.0;
  camera.distortion_coefficients = {-0.28, 0.09, 0.0006, -0.0004, -0.012};
  camera.floor_distance_mm = 100.0;
  return camera;
}

// Camera tilted by angle_deg about an axis in the image plane at axis_deg from +u.
Eigen::Vector3d TiltedNormal(double angle_deg, double axis_deg) {
  const Eigen::Vector3d axis(std::cos(DegToRad(axis_deg)), std::sin(DegToRad(axis_deg)), 0.0);
  return Eigen::AngleAxisd(DegToRad(angle_deg), axis) * Eigen::Vector3d::UnitZ();
}

std::vector<CalibrationImage> ToImages(const std::vector<sim::CheckerboardView>& views) {
  std::vector<CalibrationImage> images;
  for (size_t i = 0; i < views.size(); ++i) images.push_back({"view" + std::to_string(i) + ".png", views[i].image});
  return images;
}

IntrinsicsOptions BoardOptions(const sim::CheckerboardSpec& board) {
  IntrinsicsOptions options;
  options.detection.cols = board.cols;
  options.detection.rows = board.rows;
  options.square_mm = board.square_mm;
  return options;
}

double AngleBetweenDeg(const Eigen::Vector3d& a, const Eigen::Vector3d& b) {
  return RadToDeg(std::acos(std::min(1.0, a.normalized().dot(b.normalized()))));
}

// Largest pixel difference between the true and the estimated distortion over ideal normalized points up to
// max_radius (the covered region): |K_true * (D_estimate(x) - D_true(x))|.
double MaxDistortionDifferencePx(const CameraCalibration& truth, const CameraCalibration& estimate, double max_radius) {
  CameraCalibration a = truth, b = estimate;
  a.floor_distance_mm = b.floor_distance_mm = 1.0;
  const FloorCamera true_camera(a), estimated_camera(b);
  const Eigen::Matrix2d K = truth.camera_matrix.topLeftCorner<2, 2>();
  double worst = 0.0;
  for (double y = -max_radius; y <= max_radius; y += max_radius / 40.0) {
    for (double x = -max_radius; x <= max_radius; x += max_radius / 40.0) {
      const Eigen::Vector2d xy(x, y);
      if (xy.norm() > max_radius) continue;
      const Eigen::Vector2d d = true_camera.DistortNormalized(xy) - estimated_camera.DistortNormalized(xy);
      worst = std::max(worst, (K * d).norm());
    }
  }
  return worst;
}

}  // namespace

TEST_CASE("Rendered checkerboard corners are detected at their true pixels", "[calibrator][sim]") {
  const CameraCalibration camera = TrueCamera();
  sim::CheckerboardSetOptions set;
  set.board = {9, 6, 20.0, -1.0};
  set.num_views = 3;
  const std::vector<sim::CheckerboardView> views = sim::RenderCheckerboardSet(camera, set);
  ChessboardDetectionOptions detection;
  detection.cols = 9;
  detection.rows = 6;
  for (const sim::CheckerboardView& view : views) {
    const ChessboardDetection found = DetectChessboard(view.image, detection);
    REQUIRE(found.found);
    double sum_sq = 0.0;
    for (const cv::Point2f& p : found.corners_px) {
      double best = 1e9;  // the detector may start at either end of the board
      for (const Eigen::Vector2d& truth : view.corners_px) best = std::min(best, (truth - Eigen::Vector2d(p.x, p.y)).norm());
      sum_sq += best * best;
    }
    CHECK(std::sqrt(sum_sq / found.corners_px.size()) < 0.1);
  }
}

TEST_CASE("Intrinsics recover the true K and distortion", "[calibrator][intrinsics]") {
  const CameraCalibration truth = TrueCamera();
  sim::CheckerboardSetOptions set;
  set.board = {9, 6, 20.0, -1.0};
  set.num_views = 14;
  set.seed = 11;
  const std::vector<sim::CheckerboardView> views = sim::RenderCheckerboardSet(truth, set);
  const IntrinsicsResult result = CalibrateIntrinsics(ToImages(views), BoardOptions(set.board));
  INFO(result.message);
  REQUIRE(result.ok());
  CHECK(result.num_used_views == 14);
  CHECK(result.rms_px < 0.2);
  const Eigen::Matrix3d& K = result.calibration.camera_matrix;
  // Targets of the issue: focal length within 0.1 %, principal point within 0.5 px, distortion within 0.1 px
  // over the covered region.
  CHECK(std::abs(K(0, 0) / truth.camera_matrix(0, 0) - 1.0) < 1e-3);
  CHECK(std::abs(K(1, 1) / truth.camera_matrix(1, 1) - 1.0) < 1e-3);
  CHECK(std::abs(K(0, 2) - truth.camera_matrix(0, 2)) < 0.5);
  CHECK(std::abs(K(1, 2) - truth.camera_matrix(1, 2)) < 0.5);
  CHECK(MaxDistortionDifferencePx(truth, result.calibration, result.coverage.max_corner_radius) < 0.1);
  CHECK(result.coverage.covered_fraction > 0.6);
  CHECK(result.whole_image_valid);
  CHECK(result.std_dev.size() == 9);
  CHECK_FALSE(result.calibration.IsValid(nullptr));  // floor distance still unknown
}

TEST_CASE("An outlier view is rejected with its reason", "[calibrator][intrinsics]") {
  const CameraCalibration truth = TrueCamera();
  sim::CheckerboardSetOptions set;
  set.board = {9, 6, 20.0, -1.0};
  set.num_views = 9;
  set.seed = 21;
  std::vector<CalibrationImage> images = ToImages(sim::RenderCheckerboardSet(truth, set));
  // One view taken after the focus ring was turned: another focal length and distortion.
  CameraCalibration moved = truth;
  moved.camera_matrix(0, 0) *= 1.10;
  moved.camera_matrix(1, 1) *= 1.10;
  moved.camera_matrix(0, 2) += 12.0;
  moved.distortion_coefficients = {-0.10, 0.0, 0.0, 0.0, 0.0};
  set.num_views = 2;
  set.seed = 99;
  const std::vector<sim::CheckerboardView> odd = sim::RenderCheckerboardSet(moved, set);
  images.insert(images.begin() + 4, CalibrationImage{"refocused.png", odd[1].image});
  const IntrinsicsResult result = CalibrateIntrinsics(images, BoardOptions(set.board));
  INFO(result.message);
  REQUIRE(result.ok());
  REQUIRE(result.views.size() == 10);
  CHECK(result.views[4].found);
  CHECK_FALSE(result.views[4].used);
  CHECK(result.views[4].reason.find("outlier") != std::string::npos);
  CHECK(result.num_used_views == 9);
  CHECK(result.rms_px < 0.2);
  CHECK(std::abs(result.calibration.camera_matrix(0, 0) / truth.camera_matrix(0, 0) - 1.0) < 2e-3);
}

TEST_CASE("Intrinsics failure paths give a status and a message", "[calibrator][intrinsics][errors]") {
  const CameraCalibration truth = TrueCamera();
  sim::CheckerboardSetOptions set;
  set.board = {9, 6, 20.0, -1.0};
  set.num_views = 4;
  const std::vector<CalibrationImage> images = ToImages(sim::RenderCheckerboardSet(truth, set));

  SECTION("wrong board size: no board found") {
    IntrinsicsOptions options = BoardOptions(set.board);
    options.detection.use_sector_based = false;  // the sector-based search for an absent board takes seconds
    options.detection.cols = 10;
    options.detection.rows = 7;
    const IntrinsicsResult result = CalibrateIntrinsics(images, options);
    CHECK(result.status == CalibrationStatus::kNoTargetFound);
    CHECK(result.message.find("10x7") != std::string::npos);
  }
  SECTION("too few views") {
    const IntrinsicsResult result = CalibrateIntrinsics(images, BoardOptions(set.board));
    CHECK(result.status == CalibrationStatus::kTooFewViews);
    CHECK(result.message.find("4 of 4") != std::string::npos);
  }
  SECTION("blank images") {
    std::vector<CalibrationImage> blank(6, CalibrationImage{"blank.png", cv::Mat(480, 640, CV_8UC1, cv::Scalar(128))});
    CHECK(CalibrateIntrinsics(blank, BoardOptions(set.board)).status == CalibrationStatus::kNoTargetFound);
  }
  SECTION("mixed image sizes") {
    std::vector<CalibrationImage> mixed = images;
    mixed.push_back({"small.png", cv::Mat(240, 320, CV_8UC1, cv::Scalar(0))});
    const IntrinsicsResult result = CalibrateIntrinsics(mixed, BoardOptions(set.board));
    CHECK(result.status == CalibrationStatus::kInvalidInput);
    CHECK(result.message.find("small.png") != std::string::npos);
  }
  SECTION("unreadable (empty) image") {
    std::vector<CalibrationImage> broken = images;
    broken.push_back({"broken.png", cv::Mat()});
    const IntrinsicsResult result = CalibrateIntrinsics(broken, BoardOptions(set.board));
    CHECK(result.status == CalibrationStatus::kInvalidInput);
    CHECK(result.message.find("broken.png") != std::string::npos);
  }
  SECTION("invalid options") {
    IntrinsicsOptions options = BoardOptions(set.board);
    options.square_mm = 0.0;
    std::string error;
    CHECK_FALSE(options.IsValid(&error));
    CHECK(CalibrateIntrinsics(images, options).status == CalibrationStatus::kInvalidInput);
    CHECK(CalibrateIntrinsics({}, BoardOptions(set.board)).status == CalibrationStatus::kInvalidInput);
  }
}

TEST_CASE("Scale target gives floor distance and tilt", "[calibrator][scale]") {
  CameraCalibration truth = TrueCamera();
  truth.floor_normal_cam = TiltedNormal(0.7, 30.0);
  sim::ScaleTargetSpec target;
  target.side_mm = 58.0;
  target.symbol_radius_mm = 13.0;
  std::vector<CalibrationImage> images;
  std::vector<std::array<Eigen::Vector2d, 4>> centres;
  const SE2 placements[3] = {SE2::FromMmDeg(0.0, 0.0, 0.0), SE2::FromMmDeg(3.0, -2.0, 12.0),
                             SE2::FromMmDeg(-4.0, 3.0, -20.0)};
  for (int i = 0; i < 3; ++i) {
    sim::SceneRenderOptions render;
    render.seed = 100 + i;
    const sim::ScaleTargetImage scene = sim::RenderScaleTarget(truth, target, placements[i], render);
    images.push_back({"target" + std::to_string(i) + ".png", scene.image});
    centres.push_back(scene.centres_px);
  }
  ScaleTargetOptions options;
  options.target_side_mm = target.side_mm;
  const ScaleResult result = CalibrateScale(images, truth, options);
  INFO(result.message);
  REQUIRE(result.ok());
  REQUIRE(result.num_used_images == 3);
  // Refined centres sit on the true ones.
  for (int i = 0; i < 3; ++i) {
    for (const Eigen::Vector2d& found : result.images[i].detection.centres_px) {
      double best = 1e9;
      for (const Eigen::Vector2d& c : centres[i]) best = std::min(best, (c - found).norm());
      CHECK(best < 0.1);
    }
  }
  // Targets: floor distance within 0.2 %, tilt within 0.1 degree.
  CHECK(std::abs(result.floor_distance_mm / truth.floor_distance_mm - 1.0) < 2e-3);
  CHECK(AngleBetweenDeg(result.floor_normal_cam, truth.floor_normal_cam) < 0.1);
  CHECK(result.floor_distance_uncertainty_mm < 0.2);
  // The thesis pipeline's lambda: the thesis claims +-0.01 mm/px (about 7 %).
  const double true_lambda = truth.floor_distance_mm / std::sqrt(truth.camera_matrix(0, 0) * truth.camera_matrix(1, 1));
  CHECK(std::abs(result.mm_per_px / true_lambda - 1.0) < 0.07);
}

TEST_CASE("Scale target failure paths", "[calibrator][scale][errors]") {
  const CameraCalibration truth = TrueCamera();
  ScaleTargetOptions options;
  options.target_side_mm = 58.0;
  const std::vector<CalibrationImage> blank = {{"floor.png", cv::Mat(480, 640, CV_8UC1, cv::Scalar(90))}};
  const ScaleResult none = CalibrateScale(blank, truth, options);
  CHECK(none.status == CalibrationStatus::kNoTargetFound);
  CHECK(none.message.find("0 of 4") != std::string::npos);
  const std::vector<CalibrationImage> wrong_size = {{"big.png", cv::Mat(600, 800, CV_8UC1, cv::Scalar(90))}};
  CHECK(CalibrateScale(wrong_size, truth, options).status == CalibrationStatus::kInvalidInput);
  options.target_side_mm = -1.0;
  CHECK(CalibrateScale(blank, truth, options).status == CalibrationStatus::kInvalidInput);
}

TEST_CASE("Floor checkerboard gives floor distance and tilt", "[calibrator][floor]") {
  CameraCalibration truth = TrueCamera();
  truth.floor_distance_mm = 110.0;
  truth.floor_normal_cam = TiltedNormal(0.8, -60.0);
  const sim::CheckerboardSpec board{7, 5, 10.0, 8.0};
  sim::SceneRenderOptions render;
  const sim::FloorCheckerboardImage scene =
      sim::RenderFloorCheckerboard(truth, board, SE2::FromMmDeg(2.0, -1.0, 8.0), render);
  FloorBoardOptions options;
  options.detection.cols = board.cols;
  options.detection.rows = board.rows;
  options.square_mm = board.square_mm;
  const FloorBoardResult result = CalibrateFloorBoard({{"floor_board.png", scene.image}}, truth, options);
  INFO(result.message);
  REQUIRE(result.ok());
  CHECK(std::abs(result.floor_distance_mm / truth.floor_distance_mm - 1.0) < 2e-3);
  CHECK(AngleBetweenDeg(result.floor_normal_cam, truth.floor_normal_cam) < 0.1);
  CHECK(std::abs(result.tilt_deg - 0.8) < 0.1);
  CHECK(result.images[0].reprojection_rms_px < 0.1);

  options.detection.cols = 8;  // wrong board
  options.detection.use_sector_based = false;  // (its search for an absent board takes seconds)
  CHECK(CalibrateFloorBoard({{"floor_board.png", scene.image}}, truth, options).status ==
        CalibrationStatus::kNoTargetFound);
}

TEST_CASE("Straight-line check: curved before, straight after undistortion", "[calibrator][lines]") {
  const CameraCalibration truth = TrueCamera();
  std::vector<CalibrationImage> images;
  const double angles_deg[4] = {5.0, 50.0, 95.0, 140.0};
  const double offsets_mm[4] = {30.0, -25.0, 20.0, -15.0};
  for (int i = 0; i < 4; ++i) {
    sim::SceneRenderOptions render;
    render.seed = 300 + i;
    images.push_back({"line" + std::to_string(i) + ".png",
                      sim::RenderStraightEdge(truth, DegToRad(angles_deg[i]), offsets_mm[i], render).image});
  }
  const LineCheckResult result = CheckStraightLines(images, truth, LineCheckOptions());
  INFO(result.message);
  REQUIRE(result.ok());
  CHECK(result.num_used_images == 4);
  CHECK(result.mean_rmse_before_px > 1.0);
  CHECK(result.mean_rmse_after_px < 0.1);

  // Without the distortion model the lines stay curved.
  CameraCalibration no_distortion = truth;
  no_distortion.distortion_coefficients.clear();
  const LineCheckResult uncorrected = CheckStraightLines(images, no_distortion, LineCheckOptions());
  REQUIRE(uncorrected.ok());
  CHECK(uncorrected.mean_rmse_after_px > 1.0);

  const std::vector<CalibrationImage> blank = {{"blank.png", cv::Mat(480, 640, CV_8UC1, cv::Scalar(90))}};
  CHECK(CheckStraightLines(blank, truth, LineCheckOptions()).status == CalibrationStatus::kNoTargetFound);
}

TEST_CASE("LineFitRmse is the perpendicular RMS distance (thesis eq. 38)", "[calibrator][lines]") {
  std::vector<Eigen::Vector2d> points;
  for (int i = 0; i < 100; ++i) points.emplace_back(i, 0.5 * i + ((i % 2) ? 0.3 : -0.3));
  // Residuals +-0.3 vertically -> perpendicular 0.3 / sqrt(1 + 0.25).
  CHECK(LineFitRmse(points) == Approx(0.3 / std::sqrt(1.25)).epsilon(1e-3));
}
