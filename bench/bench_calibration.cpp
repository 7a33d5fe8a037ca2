// Calibration accuracy on simulated scenes with known truth: intrinsics, scale target (thesis pipeline and the
// refined pose), floor checkerboard, straight-line check. Prints a summary table, then one markdown row per trial
// (a block starting with "<!-- bench_calibration -->") with the worst case; --images DIR also writes one example
// image of each scene (the pictures of docs/calibration.md).
//
// Two intrinsics view sets are measured on the same seeds: "technician" (the procedure of docs/calibration.md:
// 20 views, the board close enough to fill 80-100 % of the image width, tilted 15-45 deg) and "distant" (14 views
// filling 45-75 %, the set of the first version), to show what close views buy.
//
//   bench_calibration [--trials N] [--images DIR]
#include "optix/calibrator.hpp"
#include "optix/sim/calibration_scenes.hpp"

#include <Eigen/Geometry>
#include <opencv2/imgcodecs.hpp>
#include <opencv2/imgproc.hpp>

#include <algorithm>
#include <cmath>
#include <cstdio>
#include <cstdlib>
#include <limits>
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

constexpr double kFailed = std::numeric_limits<double>::quiet_NaN();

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

// The same difference over the covered region proper: every 4th pixel inside the convex hull of the used
// corners (where the distortion model is supported by data), at the pixel's true ideal normalized point.
double CoveredDistortionDifferencePx(const CameraCalibration& truth, const IntrinsicsResult& result) {
  std::vector<cv::Point2f> corners;
  for (const ViewReport& view : result.views) {
    if (view.used) corners.insert(corners.end(), view.corners_px.begin(), view.corners_px.end());
  }
  std::vector<cv::Point2f> hull;
  cv::convexHull(corners, hull);
  CameraCalibration a = truth, b = result.calibration;
  a.floor_distance_mm = b.floor_distance_mm = 1.0;
  const FloorCamera ta(a), tb(b);
  const Eigen::Matrix2d K = truth.camera_matrix.topLeftCorner<2, 2>();
  double worst = 0.0;
  for (int v = 0; v < truth.image_height; v += 4) {
    for (int u = 0; u < truth.image_width; u += 4) {
      if (cv::pointPolygonTest(hull, cv::Point2f(static_cast<float>(u), static_cast<float>(v)), false) < 0) continue;
      Eigen::Vector3d ray;
      if (!ta.PixelToRay(Eigen::Vector2d(u, v), &ray)) continue;
      const Eigen::Vector2d xy = ray.head<2>();
      worst = std::max(worst, (K * (ta.DistortNormalized(xy) - tb.DistortNormalized(xy))).norm());
    }
  }
  return worst;
}

struct IntrinsicsTrial {
  bool ok = false;
  double fx_pct = 0, fy_pct = 0, cx_px = 0, cy_px = 0, std_cx_px = 0, std_cy_px = 0, dist_px = 0, dist_disc_px = 0,
         rms_px = 0;
  int close_views = 0;
  bool warned = false;
};

IntrinsicsTrial RunIntrinsicsTrial(const CameraCalibration& truth, int trial, bool technician, const std::string& image_dir) {
  sim::CheckerboardSetOptions set;
  set.board = {9, 6, 20.0, -1.0};
  if (technician) {
    set.num_views = 20;
    set.min_width_fraction = 0.8;
    set.max_width_fraction = 1.0;
    set.max_tilt_deg = 45.0;
  } else {
    set.num_views = 14;
  }
  set.seed = 1000 + trial;
  set.render.seed = 500 + trial;
  const std::vector<sim::CheckerboardView> views = sim::RenderCheckerboardSet(truth, set);
  if (trial == 0 && technician && !image_dir.empty()) cv::imwrite(image_dir + "/checkerboard_view.png", views[1].image);
  std::vector<CalibrationImage> images;
  for (size_t i = 0; i < views.size(); ++i) images.push_back({"view" + std::to_string(i), views[i].image});
  IntrinsicsOptions options;
  options.detection.cols = 9;
  options.detection.rows = 6;
  options.square_mm = 20.0;
  const IntrinsicsResult result = CalibrateIntrinsics(images, options);
  IntrinsicsTrial out;
  if (!result.ok()) {
    std::fprintf(stderr, "intrinsics trial %d failed: %s\n", trial, result.message.c_str());
    return out;
  }
  const Eigen::Matrix3d& K = result.calibration.camera_matrix;
  out.ok = true;
  out.fx_pct = 100.0 * (K(0, 0) / truth.camera_matrix(0, 0) - 1.0);
  out.fy_pct = 100.0 * (K(1, 1) / truth.camera_matrix(1, 1) - 1.0);
  out.cx_px = K(0, 2) - truth.camera_matrix(0, 2);
  out.cy_px = K(1, 2) - truth.camera_matrix(1, 2);
  out.std_cx_px = result.std_dev[2];
  out.std_cy_px = result.std_dev[3];
  out.dist_px = CoveredDistortionDifferencePx(truth, result);
  out.dist_disc_px = MaxDistortionDifferencePx(truth, result.calibration, result.coverage.max_corner_radius);
  out.rms_px = result.rms_px;
  out.close_views = result.coverage.num_close_views;
  out.warned = !result.principal_point_constrained;
  return out;
}

}  // namespace

int main(int argc, char** argv) {
  int trials = 10;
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
  std::printf("%-40s %12s %12s %12s\n", "quantity", "mean |err|", "max |err|", "target");

  auto row = [](const char* name, const std::vector<double>& values, const char* target) {
    double sum = 0.0, worst = 0.0;
    int n = 0, failed = 0;
    for (double v : values) {
      if (!std::isfinite(v)) {
        ++failed;
        continue;
      }
      sum += std::abs(v);
      worst = std::max(worst, std::abs(v));
      ++n;
    }
    std::printf("%-40s %12.4f %12.4f %12s", name, n == 0 ? 0.0 : sum / n, worst, target);
    if (failed > 0) std::printf("  (%d trials failed)", failed);
    std::printf("\n");
  };

  // 1. Intrinsics: two view sets of a 9x6 board, 20 mm squares, on the same seeds.
  std::vector<IntrinsicsTrial> technician, distant;
  for (int trial = 0; trial < trials; ++trial) {
    technician.push_back(RunIntrinsicsTrial(truth, trial, true, image_dir));
    distant.push_back(RunIntrinsicsTrial(truth, trial, false, image_dir));
  }
  for (const auto* set : {&technician, &distant}) {
    const std::string name = set == &technician ? "technician set" : "distant set";
    std::vector<double> fx_pct, fy_pct, cx_px, cy_px, dist_px, dist_disc_px, rms_px;
    for (const IntrinsicsTrial& t : *set) {
      if (!t.ok) continue;
      fx_pct.push_back(t.fx_pct);
      fy_pct.push_back(t.fy_pct);
      cx_px.push_back(t.cx_px);
      cy_px.push_back(t.cy_px);
      dist_px.push_back(t.dist_px);
      dist_disc_px.push_back(t.dist_disc_px);
      rms_px.push_back(t.rms_px);
    }
    row((name + ": fx error (%)").c_str(), fx_pct, "0.1");
    row((name + ": fy error (%)").c_str(), fy_pct, "0.1");
    row((name + ": cx error (px)").c_str(), cx_px, "0.5");
    row((name + ": cy error (px)").c_str(), cy_px, "0.5");
    row((name + ": distortion, covered (px)").c_str(), dist_px, "0.1");
    row((name + ": distortion, disc (px)").c_str(), dist_disc_px, "-");
    row((name + ": reprojection RMS (px)").c_str(), rms_px, "-");
  }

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
      // The procedure keeps the whole target well inside the image (symbols cut by the border are refused):
      // the target is moved a few mm between images, rotated up to 20 degrees.
      const SE2 placement = SE2::FromMmDeg(3.0 * i - 3.0, 1.5 * (trial % 5) - 3.0, 10.0 * i - 10.0 + trial);
      const sim::ScaleTargetImage scene = sim::RenderScaleTarget(camera, target, placement, render);
      if (trial == 0 && i == 0 && !image_dir.empty()) cv::imwrite(image_dir + "/scale_target.png", scene.image);
      images.push_back({"target" + std::to_string(i), scene.image});
    }
    ScaleTargetOptions options;
    options.target_side_mm = target.side_mm;
    const ScaleResult result = CalibrateScale(images, camera, options);
    if (!result.ok()) {
      std::fprintf(stderr, "scale trial %d failed: %s\n", trial, result.message.c_str());
      for (auto* v : {&distance_pct, &tilt_deg, &lambda_pct, &thesis_distance_pct}) v->push_back(kFailed);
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
      board_distance_pct.push_back(kFailed);
      board_tilt_deg.push_back(kFailed);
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

  // Per trial: the technician set's intrinsics (distant set's cx/cy in brackets) and the floor geometry.
  auto cell = [](double v, const char* format) {
    char text[32];
    if (!std::isfinite(v)) return std::string("failed");
    std::snprintf(text, sizeof(text), format, v);
    return std::string(text);
  };
  std::printf("\n<!-- bench_calibration -->\n");
  std::printf("| trial | fx / fy (%%) | cx / cy (px) | std cx / cy (px) | distortion, covered (px) | RMS (px) | "
              "distant set: cx / cy (px), std, warned | scale: distance (%%) | scale: normal (deg) | "
              "floor board: distance (%%) | floor board: normal (deg) |\n");
  std::printf("|---|---|---|---|---|---|---|---|---|---|---|\n");
  IntrinsicsTrial worst_t, worst_d;
  double worst[4] = {0, 0, 0, 0};
  for (int trial = 0; trial < trials; ++trial) {
    const IntrinsicsTrial& t = technician[trial];
    const IntrinsicsTrial& d = distant[trial];
    const double floor_values[4] = {distance_pct[trial], tilt_deg[trial], board_distance_pct[trial],
                                    board_tilt_deg[trial]};
    std::printf("| %d | %s | %s | %s | %s | %s | %s | %s | %s | %s | %s |\n", trial,
                t.ok ? (cell(t.fx_pct, "%+.3f") + " / " + cell(t.fy_pct, "%+.3f")).c_str() : "failed",
                t.ok ? (cell(t.cx_px, "%+.2f") + " / " + cell(t.cy_px, "%+.2f")).c_str() : "failed",
                t.ok ? (cell(t.std_cx_px, "%.2f") + " / " + cell(t.std_cy_px, "%.2f")).c_str() : "failed",
                t.ok ? cell(t.dist_px, "%.3f").c_str() : "failed", t.ok ? cell(t.rms_px, "%.3f").c_str() : "failed",
                d.ok ? (cell(d.cx_px, "%+.2f") + " / " + cell(d.cy_px, "%+.2f") + ", " +
                        cell(std::max(d.std_cx_px, d.std_cy_px), "%.2f") + (d.warned ? ", yes" : ", no"))
                           .c_str()
                     : "failed",
                cell(floor_values[0], "%+.4f").c_str(), cell(floor_values[1], "%.3f").c_str(),
                cell(floor_values[2], "%+.4f").c_str(), cell(floor_values[3], "%.3f").c_str());
    auto keep = [](double* w, double v) { *w = std::isfinite(v) ? std::max(*w, std::abs(v)) : *w; };
    if (t.ok) {
      keep(&worst_t.fx_pct, std::max(std::abs(t.fx_pct), std::abs(t.fy_pct)));
      keep(&worst_t.cx_px, std::max(std::abs(t.cx_px), std::abs(t.cy_px)));
      keep(&worst_t.std_cx_px, std::max(t.std_cx_px, t.std_cy_px));
      keep(&worst_t.dist_px, t.dist_px);
      keep(&worst_t.rms_px, t.rms_px);
    }
    if (d.ok) {
      keep(&worst_d.cx_px, std::max(std::abs(d.cx_px), std::abs(d.cy_px)));
      keep(&worst_d.std_cx_px, std::max(d.std_cx_px, d.std_cy_px));
    }
    for (int k = 0; k < 4; ++k) keep(&worst[k], floor_values[k]);
  }
  std::printf("| **worst** | %.3f | %.2f | %.2f | %.3f | %.3f | %.2f, %.2f | %.4f | %.3f | %.4f | %.3f |\n",
              worst_t.fx_pct, worst_t.cx_px, worst_t.std_cx_px, worst_t.dist_px, worst_t.rms_px, worst_d.cx_px,
              worst_d.std_cx_px, worst[0], worst[1], worst[2], worst[3]);
  std::printf("| target | 0.1 | 0.5 | - | 0.1 | - | 0.5 | 0.2 | 0.1 | 0.2 | 0.1 |\n");
  std::printf("\nline check (thesis eq. 38, %d images): RMSE before %.3f +- %.3f px, after %.3f +- %.3f px\n",
              line_result.num_used_images, line_result.mean_rmse_before_px, line_result.std_rmse_before_px,
              line_result.mean_rmse_after_px, line_result.std_rmse_after_px);
  return 0;
}
