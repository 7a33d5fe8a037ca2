// Calibration accuracy on simulated scenes with known truth: intrinsics, scale target (thesis pipeline and the
// refined pose), floor checkerboard, straight-line check. Prints one table; --images DIR also writes one example
// image of each scene (the pictures of docs/calibration.md).
//
//   bench_calibration [--trials N] [--images DIR]
#include "optix/calibrator.hpp"
#include "optix/sim/calibration_scenes.hpp"

#include <Eigen/Geometry>
#include <opencv2/imgcodecs.hpp>

#include <algorithm>
#include <cmath>
#include <cstdio>
#include <cstdlib>
#include <string>
#include <vector>

using namespace optix;

namespace {

CameraCalibration TrueCamera() {
  CameraCalibration camera;
  camera.image_width = 640;
  camera.image_height = 480;
  camera.camera_matrix << 520.0, 0.0, 322.4, 0.0, 521.5, 238.1, 0.0, 0.0, 1.0;
  camera.distortion_coefficients = {-0.28, 0.09, 0.0006, -0.0004, -0.012};
  camera.floor_distance_mm = 100.0;
  return camera;
}

double MaxDistortionDifferencePx(const CameraCalibration& truth, const CameraCalibration& estimate, double radius) {
  CameraCalibration a = truth, b = estimate;
  a.floor_distance_mm = b.floor_distance_mm = 1.0;
  const FloorCamera ta(a), tb(b);
  const Eigen::Matrix2d K = truth.camera_matrix.topLeftCorner<2, 2>();
  double worst = 0.0;
  for (double y = -radius; y <= radius; y += radius / 40.0) {
    for (double x = -radius; x <= radius; x += radius / 40.0) {
      if (std::hypot(x, y) > radius) continue;
      worst = std::max(worst, (K * (ta.DistortNormalized({x, y}) - tb.DistortNormalized({x, y}))).norm());
    }
  }
  return worst;
}

}  // namespace

int main(int argc, char** argv) {
  int trials = 3;
  std::string image_dir;
  for (int i = 1; i < argc; ++i) {
    const std::string arg = argv[i];
    if (arg == "--trials" && i + 1 < argc) {
      trials = std::max(1, std::atoi(argv[++i]));
    } else if (arg == "--images" && i + 1 < argc) {
      image_dir = argv[++i];
    } else {
      std::fprintf(stderr, "usage: bench_calibration [--trials N] [--images DIR]\n");
      return 2;
    }
  }
  const CameraCalibration truth = TrueCamera();
  std::printf("camera 640x480, fx 520 fy 521.5, D = [-0.28 0.09 0.0006 -0.0004 -0.012]; %d trials each\n\n", trials);
  std::printf("%-34s %12s %12s %12s\n", "quantity", "mean |err|", "max |err|", "target");

  auto row = [](const char* name, const std::vector<double>& values, const char* target) {
    double sum = 0.0, worst = 0.0;
    for (double v : values) {
      sum += std::abs(v);
      worst = std::max(worst, std::abs(v));
    }
    std::printf("%-34s %12.4f %12.4f %12s\n", name, values.empty() ? 0.0 : sum / values.size(), worst, target);
  };

  // 1. Intrinsics: 14 views of a 9x6 board, 20 mm squares.
  std::vector<double> fx_pct, fy_pct, cx_px, cy_px, dist_px, rms_px;
  for (int trial = 0; trial < trials; ++trial) {
    sim::CheckerboardSetOptions set;
    set.board = {9, 6, 20.0, -1.0};
    set.num_views = 14;
    set.seed = 1000 + trial;
    set.render.seed = 500 + trial;
    const std::vector<sim::CheckerboardView> views = sim::RenderCheckerboardSet(truth, set);
    if (trial == 0 && !image_dir.empty()) cv::imwrite(image_dir + "/checkerboard_view.png", views[1].image);
    std::vector<CalibrationImage> images;
    for (size_t i = 0; i < views.size(); ++i) images.push_back({"view" + std::to_string(i), views[i].image});
    IntrinsicsOptions options;
    options.detection.cols = 9;
    options.detection.rows = 6;
    options.square_mm = 20.0;
    const IntrinsicsResult result = CalibrateIntrinsics(images, options);
    if (!result.ok()) {
      std::fprintf(stderr, "intrinsics trial %d failed: %s\n", trial, result.message.c_str());
      continue;
    }
    const Eigen::Matrix3d& K = result.calibration.camera_matrix;
    fx_pct.push_back(100.0 * (K(0, 0) / truth.camera_matrix(0, 0) - 1.0));
    fy_pct.push_back(100.0 * (K(1, 1) / truth.camera_matrix(1, 1) - 1.0));
    cx_px.push_back(K(0, 2) - truth.camera_matrix(0, 2));
    cy_px.push_back(K(1, 2) - truth.camera_matrix(1, 2));
    dist_px.push_back(MaxDistortionDifferencePx(truth, result.calibration, result.coverage.max_corner_radius));
    rms_px.push_back(result.rms_px);
  }
  row("intrinsics fx error (%)", fx_pct, "0.1");
  row("intrinsics fy error (%)", fy_pct, "0.1");
  row("intrinsics cx error (px)", cx_px, "0.5");
  row("intrinsics cy error (px)", cy_px, "0.5");
  row("distortion, covered region (px)", dist_px, "0.1");
  row("reprojection RMS (px)", rms_px, "-");

  // 2. Scale target: 3 images per trial, camera tilted 0.7 deg, 100 mm above the floor.
  std::vector<double> distance_pct, tilt_deg, lambda_pct, thesis_distance_pct;
  for (int trial = 0; trial < trials; ++trial) {
    CameraCalibration camera = truth;
    const double axis = DegToRad(40.0 * trial);
    camera.floor_normal_cam =
        Eigen::AngleAxisd(DegToRad(0.7), Eigen::Vector3d(std::cos(axis), std::sin(axis), 0.0)) * Eigen::Vector3d::UnitZ();
    sim::ScaleTargetSpec target;
    target.side_mm = 58.0;
    target.symbol_radius_mm = 13.0;
    std::vector<CalibrationImage> images;
    for (int i = 0; i < 3; ++i) {
      sim::SceneRenderOptions render;
      render.seed = 100 * trial + i;
      const SE2 placement = SE2::FromMmDeg(3.0 * i - 3.0, 2.0 * trial - 2.0, 10.0 * i - 10.0 + trial);
      const sim::ScaleTargetImage scene = sim::RenderScaleTarget(camera, target, placement, render);
      if (trial == 0 && i == 0 && !image_dir.empty()) cv::imwrite(image_dir + "/scale_target.png", scene.image);
      images.push_back({"target" + std::to_string(i), scene.image});
    }
    ScaleTargetOptions options;
    options.target_side_mm = target.side_mm;
    const ScaleResult result = CalibrateScale(images, camera, options);
    if (!result.ok()) {
      std::fprintf(stderr, "scale trial %d failed: %s\n", trial, result.message.c_str());
      continue;
    }
    const double true_lambda = camera.floor_distance_mm / std::sqrt(camera.camera_matrix(0, 0) * camera.camera_matrix(1, 1));
    distance_pct.push_back(100.0 * (result.floor_distance_mm / camera.floor_distance_mm - 1.0));
    tilt_deg.push_back(RadToDeg(std::acos(std::min(1.0, result.floor_normal_cam.dot(camera.floor_normal_cam)))));
    lambda_pct.push_back(100.0 * (result.mm_per_px / true_lambda - 1.0));
    thesis_distance_pct.push_back(100.0 * (result.thesis_floor_distance_mm / camera.floor_distance_mm - 1.0));
  }
  row("scale: floor distance error (%)", distance_pct, "0.2");
  row("scale: floor normal error (deg)", tilt_deg, "0.1");
  row("scale: thesis lambda error (%)", lambda_pct, "7 (thesis)");

  // 3. Floor checkerboard: 7x5 inner corners, 10 mm squares, 110 mm, tilt 0.8 deg.
  std::vector<double> board_distance_pct, board_tilt_deg;
  for (int trial = 0; trial < trials; ++trial) {
    CameraCalibration camera = truth;
    camera.floor_distance_mm = 110.0;
    const double axis = DegToRad(-60.0 + 50.0 * trial);
    camera.floor_normal_cam =
        Eigen::AngleAxisd(DegToRad(0.8), Eigen::Vector3d(std::cos(axis), std::sin(axis), 0.0)) * Eigen::Vector3d::UnitZ();
    sim::SceneRenderOptions render;
    render.seed = 700 + trial;
    const sim::FloorCheckerboardImage scene =
        sim::RenderFloorCheckerboard(camera, {7, 5, 10.0, 8.0}, SE2::FromMmDeg(2.0 * trial, -1.0, 8.0 * trial), render);
    if (trial == 0 && !image_dir.empty()) cv::imwrite(image_dir + "/floor_checkerboard.png", scene.image);
    FloorBoardOptions options;
    options.detection.cols = 7;
    options.detection.rows = 5;
    options.square_mm = 10.0;
    const FloorBoardResult result = CalibrateFloorBoard({{"board", scene.image}}, camera, options);
    if (!result.ok()) {
      std::fprintf(stderr, "floor trial %d failed: %s\n", trial, result.message.c_str());
      continue;
    }
    board_distance_pct.push_back(100.0 * (result.floor_distance_mm / camera.floor_distance_mm - 1.0));
    board_tilt_deg.push_back(RadToDeg(std::acos(std::min(1.0, result.floor_normal_cam.dot(camera.floor_normal_cam)))));
  }
  row("floor board: distance error (%)", board_distance_pct, "0.2");
  row("floor board: normal error (deg)", board_tilt_deg, "0.1");

  // 4. Straight-line check with the true calibration.
  std::vector<CalibrationImage> lines;
  for (int i = 0; i < 6; ++i) {
    sim::SceneRenderOptions render;
    render.seed = 900 + i;
    const sim::StraightEdgeImage scene = sim::RenderStraightEdge(truth, DegToRad(30.0 * i + 5.0), 25.0 - 9.0 * i, render);
    if (i == 0 && !image_dir.empty()) cv::imwrite(image_dir + "/straight_edge.png", scene.image);
    lines.push_back({"line" + std::to_string(i), scene.image});
  }
  const LineCheckResult line_result = CheckStraightLines(lines, truth, LineCheckOptions());
  std::printf("\nline check (thesis eq. 38, %d images): RMSE before %.3f +- %.3f px, after %.3f +- %.3f px\n",
              line_result.num_used_images, line_result.mean_rmse_before_px, line_result.std_rmse_before_px,
              line_result.mean_rmse_after_px, line_result.std_rmse_after_px);
  return 0;
}
