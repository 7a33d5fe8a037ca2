// Calibrator on simulated calibration scenes with known truth (issue "Calibrator and optix-calibrate").
#include "optix/calibrator.hpp"
#include "optix/sim/calibration_scenes.hpp"

#include <catch2/catch.hpp>

#include <Eigen/Geometry>
#include <opencv2/core/persistence.hpp>
#include <opencv2/imgcodecs.hpp>
#include <opencv2/imgproc.hpp>

#include <algorithm>
#include <cmath>
#include <cstdint>
#include <string>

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

// The same over the covered region proper: every 4th pixel inside the convex hull of the used corners, at the
// pixel's ideal normalized point under the `reference` model (the truth, or a published calibration).
double CoveredDistortionDifferencePx(const CameraCalibration& reference, const IntrinsicsResult& result) {
  std::vector<cv::Point2f> corners;
  for (const ViewReport& view : result.views) {
    if (view.used) corners.insert(corners.end(), view.corners_px.begin(), view.corners_px.end());
  }
  std::vector<cv::Point2f> hull;
  cv::convexHull(corners, hull);
  CameraCalibration a = reference, b = result.calibration;
  a.floor_distance_mm = b.floor_distance_mm = 1.0;
  const FloorCamera ta(a), tb(b);
  const Eigen::Matrix2d K = reference.camera_matrix.topLeftCorner<2, 2>();
  double worst = 0.0;
  for (int v = 0; v < reference.image_height; v += 4) {
    for (int u = 0; u < reference.image_width; u += 4) {
      if (cv::pointPolygonTest(hull, cv::Point2f(static_cast<float>(u), static_cast<float>(v)), false) < 0) continue;
      Eigen::Vector3d ray;
      if (!ta.PixelToRay(Eigen::Vector2d(u, v), &ray)) continue;
      worst = std::max(worst, (K * (ta.DistortNormalized(ray.head<2>()) - tb.DistortNormalized(ray.head<2>()))).norm());
    }
  }
  return worst;
}

// The technician's view set of docs/calibration.md: 20 views, the board close enough to fill 80-100 % of the
// image width, tilted 15-45 degrees.
sim::CheckerboardSetOptions TechnicianSet(std::uint64_t seed) {
  sim::CheckerboardSetOptions set;
  set.board = {9, 6, 20.0, -1.0};
  set.num_views = 20;
  set.min_width_fraction = 0.8;
  set.max_width_fraction = 1.0;
  set.max_tilt_deg = 45.0;
  set.seed = seed;
  return set;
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
  const sim::CheckerboardSetOptions set = TechnicianSet(11);
  const std::vector<sim::CheckerboardView> views = sim::RenderCheckerboardSet(truth, set);
  const IntrinsicsResult result = CalibrateIntrinsics(ToImages(views), BoardOptions(set.board));
  INFO(result.message);
  REQUIRE(result.ok());
  CHECK(result.num_used_views == 20);
  CHECK(result.rms_px < 0.2);
  const Eigen::Matrix3d& K = result.calibration.camera_matrix;
  // Targets of the issue: focal length within 0.1 %, principal point within 0.5 px, distortion within 0.1 px
  // over the covered region.
  CHECK(std::abs(K(0, 0) / truth.camera_matrix(0, 0) - 1.0) < 1e-3);
  CHECK(std::abs(K(1, 1) / truth.camera_matrix(1, 1) - 1.0) < 1e-3);
  CHECK(std::abs(K(0, 2) - truth.camera_matrix(0, 2)) < 0.5);
  CHECK(std::abs(K(1, 2) - truth.camera_matrix(1, 2)) < 0.5);
  CHECK(CoveredDistortionDifferencePx(truth, result) < 0.1);
  CHECK(MaxDistortionDifferencePx(truth, result.calibration, result.coverage.max_corner_radius) < 0.2);
  CHECK(result.coverage.covered_fraction > 0.6);
  CHECK(result.whole_image_valid);
  // Close views pin the principal point: its standard deviation is small, and no warning is given.
  REQUIRE(result.std_dev.size() == 9);
  CHECK(result.principal_point_constrained);
  CHECK(result.std_dev[2] < 0.25);
  CHECK(result.std_dev[3] < 0.25);
  CHECK(result.coverage.num_close_views >= 12);
  CHECK(result.coverage.num_tilted_views >= 10);
  for (const std::string& warning : result.warnings) CHECK(warning.find("principal point") == std::string::npos);
  CHECK(IntrinsicsParameterNames(5) ==
        std::vector<std::string>{"fx", "fy", "cx", "cy", "k1", "k2", "p1", "p2", "k3"});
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

TEST_CASE("A scale-target symbol at the image border is rejected, not mis-refined", "[calibrator][scale][errors]") {
  // Found by bench_calibration: a symbol cut by the image edge was refined 2 px off (clamped samples) and
  // tilted the measured floor normal by 1 degree.
  CameraCalibration truth = TrueCamera();
  truth.floor_normal_cam = TiltedNormal(0.7, 280.0);
  sim::ScaleTargetSpec target;
  target.side_mm = 58.0;
  target.symbol_radius_mm = 13.0;
  sim::SceneRenderOptions render;
  render.seed = 702;
  const sim::ScaleTargetImage scene = sim::RenderScaleTarget(truth, target, SE2::FromMmDeg(3.0, 12.0, 17.0), render);
  ScaleTargetOptions options;
  options.target_side_mm = target.side_mm;
  const ScaleTargetDetection detection = DetectScaleTarget(scene.image, options);
  CHECK_FALSE(detection.found);
  CHECK(detection.message.find("border") != std::string::npos);
  options.max_centre_fit_rms_px = 0.0;
  CHECK_FALSE(options.IsValid(nullptr));
}

// OpenCV's sample chessboard photographs (samples/data/left01..14.jpg, 9x6 inner corners, 640x480, another
// camera than ours) against OpenCV's published calibration of them (samples/data/left_intrinsics.yml, written by
// its calibration sample with a fixed aspect ratio). See testdata/README.md.
TEST_CASE("Real photographs: agrees with OpenCV's published calibration of its sample images", "[calibrator][real]") {
  const std::string dir = std::string(OPTIX_TESTDATA_DIR) + "/opencv_left/";
  std::vector<CalibrationImage> images;
  for (const char* name : {"left01", "left02", "left03", "left04", "left05", "left06", "left07", "left08", "left09",
                           "left11", "left12", "left13", "left14"}) {
    const std::string path = dir + name + ".jpg";
    images.push_back({path, cv::imread(path, cv::IMREAD_GRAYSCALE)});
    REQUIRE_FALSE(images.back().image.empty());
  }
  cv::FileStorage fs(dir + "left_intrinsics.yml", cv::FileStorage::READ);
  REQUIRE(fs.isOpened());
  cv::Mat K_ref, D_ref;
  fs["camera_matrix"] >> K_ref;
  fs["distortion_coefficients"] >> D_ref;
  const double ref_rms = static_cast<double>(fs["avg_reprojection_error"]);
  REQUIRE(K_ref.rows == 3);
  REQUIRE(D_ref.total() == 5);

  IntrinsicsOptions options;
  options.detection.cols = 9;
  options.detection.rows = 6;
  options.square_mm = 25.0;
  const IntrinsicsResult result = CalibrateIntrinsics(images, options);
  INFO(result.message);
  REQUIRE(result.ok());
  CHECK(result.num_used_views == 13);
  // Our corners fit better than the reference's (0.39 px: its 23x23 cornerSubPix window puts left02 at 1.18 px).
  CHECK(result.rms_px < ref_rms);
  const Eigen::Matrix3d& K = result.calibration.camera_matrix;
  const double f_ref = K_ref.at<double>(0, 0);
  // Tolerances from the reference's own uncertainty: leaving one view out of OpenCV's pipeline moves f over
  // 534.0..536.5 px and cy over 233.7..236.2 px (left02 alone moves f by 1.9 px and cy by 1.9 px). Measured:
  // f 532.8 / 532.9 (-0.6 %), cx +0.2 px, cy -1.8 px.
  CHECK(std::abs(K(0, 0) / f_ref - 1.0) < 0.01);
  CHECK(std::abs(K(1, 1) / f_ref - 1.0) < 0.01);
  CHECK(std::abs(K(0, 1)) < 1e-9);
  CHECK(std::abs(K(0, 2) - K_ref.at<double>(0, 2)) < 1.5);
  CHECK(std::abs(K(1, 2) - K_ref.at<double>(1, 2)) < 3.0);
  // The lens models agree where the corners were (same K, distortion difference), to a pixel.
  CameraCalibration reference = result.calibration;
  for (int r = 0; r < 3; ++r) {
    for (int c = 0; c < 3; ++c) reference.camera_matrix(r, c) = K_ref.at<double>(r, c);
  }
  reference.distortion_coefficients.assign(D_ref.begin<double>(), D_ref.end<double>());
  CHECK(CoveredDistortionDifferencePx(reference, result) < 1.0);
  // A hand-held set without close views: the tool must say that the principal point is weakly pinned.
  CHECK_FALSE(result.principal_point_constrained);
  CHECK(result.std_dev[2] > 0.25);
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
