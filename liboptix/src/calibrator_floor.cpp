// Calibrator, part 3: floor distance and camera tilt from a checkerboard lying on the floor.
#include "optix/calibrator.hpp"

#include "detail/calibrator_common.hpp"

#include <cmath>
#include <iomanip>
#include <sstream>

namespace optix {

bool FloorBoardOptions::IsValid(std::string* error) const {
  if (!detection.IsValid(error)) return false;
  if (!(square_mm > 0.0) || !std::isfinite(square_mm)) {
    if (error) *error = "square_mm must be > 0";
    return false;
  }
  if (!(board_thickness_mm >= 0.0)) {
    if (error) *error = "board_thickness_mm must be >= 0";
    return false;
  }
  return true;
}

FloorBoardResult CalibrateFloorBoard(const std::vector<CalibrationImage>& images, const CameraCalibration& camera,
                                     const FloorBoardOptions& options) {
  FloorBoardResult result;
  if (!detail::CheckStepInputs(options, images, camera, &result)) return result;
  const FloorCamera lens = detail::LensCamera(camera);
  std::vector<Eigen::Vector3d> model;
  for (int j = 0; j < options.detection.rows; ++j) {
    for (int i = 0; i < options.detection.cols; ++i) model.emplace_back(i * options.square_mm, j * options.square_mm, 0);
  }
  std::vector<double> distances;
  std::vector<Eigen::Vector3d> normals;
  for (const CalibrationImage& image : images) {
    FloorBoardImageReport report;
    report.name = image.name;
    const ChessboardDetection detection = DetectChessboard(image.image, options.detection);
    report.found = detection.found;
    report.detector = detection.detector;
    if (detection.found) {
      std::vector<Eigen::Vector2d> pixels;
      for (const cv::Point2f& p : detection.corners_px) pixels.emplace_back(p.x, p.y);
      Eigen::Matrix3d R;
      Eigen::Vector3d t;
      if (detail::EstimatePlanePose(lens, model, pixels, &R, &t, &report.reprojection_rms_px)) {
        detail::FloorFromPlanePose(R, t, options.board_thickness_mm, &report.floor_distance_mm,
                                   &report.floor_normal_cam);
        report.tilt_deg = detail::TiltDeg(report.floor_normal_cam);
        distances.push_back(report.floor_distance_mm);
        normals.push_back(report.floor_normal_cam);
      } else {
        report.found = false;
      }
    }
    result.images.push_back(report);
  }
  const std::string board_name = std::to_string(options.detection.cols) + "x" + std::to_string(options.detection.rows);
  if (distances.empty()) {
    result.status = CalibrationStatus::kNoTargetFound;
    result.message = "no " + board_name + " checkerboard found on the floor in any of the " +
                     std::to_string(images.size()) + " image(s)";
    return result;
  }
  detail::AggregateFloor(distances, normals, &result);
  result.mm_per_px = result.floor_distance_mm / std::sqrt(camera.camera_matrix(0, 0) * camera.camera_matrix(1, 1));
  result.thesis_floor_distance_mm = result.floor_distance_mm;
  for (const FloorBoardImageReport& report : result.images) {
    if (!report.found) result.warnings.push_back("'" + report.name + "' skipped: no " + board_name + " checkerboard found");
  }
  std::ostringstream message;
  message << std::fixed << std::setprecision(3) << "floor distance " << result.floor_distance_mm << " mm, tilt "
          << result.tilt_deg << " deg from " << distances.size() << " image(s)";
  if (result.tilt_deg > 30.0) {
    result.status = CalibrationStatus::kFailed;
    result.message = message.str() + ": not a floor-facing mount";
    return result;
  }
  result.status = CalibrationStatus::kOk;
  result.message = message.str();
  return result;
}

}  // namespace optix
