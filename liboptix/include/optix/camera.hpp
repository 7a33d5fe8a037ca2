// FloorCamera: the calibrated camera looking at the floor. Maps pixels to floor points and back exactly,
// through the OpenCV plumb-bob lens model (4, 5 or 8 coefficients) and a floor plane that may be tilted.
//
// Geometry (see types.hpp for frame names):
//   optical frame: x = image u, y = image v, z = optical axis toward the floor.
//   floor plane:   { p : n . p = floor_distance_mm }, n = floor_normal_cam (unit, pointing from the camera to
//                  the floor; [0, 0, 1] means the camera looks straight down).
//   cam frame:     2-D frame on the floor; origin at the foot point d * n; X = image x-axis projected on the
//                  floor; Y = minus the image y-axis projected on the floor (image up); right-handed with Z up.
// A pixel's floor point is the intersection of its undistorted ray with the plane, so non-square pixels and a
// tilted mount are handled exactly.
#pragma once

#include "optix/types.hpp"

#include <Eigen/Core>

#include <string>
#include <vector>

namespace optix {

/// Everything the tracker needs to know about one mounted camera. Loaded from / saved to the calibration file
/// (calibration_file.hpp).
struct CameraCalibration {
  int image_width = 0;   ///< pixels
  int image_height = 0;  ///< pixels
  /// Intrinsics K = [fx s cx; 0 fy cy; 0 0 1] in pixels.
  Eigen::Matrix3d camera_matrix = Eigen::Matrix3d::Identity();
  /// OpenCV order k1 k2 p1 p2 [k3 [k4 k5 k6]]: empty, 4, 5 or 8 values.
  std::vector<double> distortion_coefficients;
  /// Perpendicular distance from the optical centre to the floor plane, mm (> 0).
  double floor_distance_mm = 0.0;
  /// Unit normal of the floor in the optical frame, pointing from the camera toward the floor.
  Eigen::Vector3d floor_normal_cam = Eigen::Vector3d(0.0, 0.0, 1.0);
  /// Camera floor frame in the base frame (mounting). Identity: image +u along base +X, image up along base +Y.
  SE2 T_base_cam;
  /// Imaging centre (isocentre) projected on the floor, in the base frame, mm.
  Eigen::Vector2d isocentre_in_base_mm = Eigen::Vector2d(0.0, 800.0);
  /// Mean reprojection error of the intrinsic calibration, px; negative when unknown.
  double avg_reprojection_error_px = -1.0;

  /// Returns true when every field is usable; otherwise writes a one-line reason naming the field.
  bool IsValid(std::string* error) const;
};

class FloorCamera {
 public:
  /// Precondition: calibration.IsValid(). Throws std::invalid_argument otherwise.
  explicit FloorCamera(const CameraCalibration& calibration);

  const CameraCalibration& calibration() const { return calibration_; }

  // ---- Lens model (normalized coordinates: x = X/Z, y = Y/Z in the optical frame) ----

  /// Ideal normalized point -> distorted normalized point (the OpenCV model, forward direction).
  Eigen::Vector2d DistortNormalized(const Eigen::Vector2d& xy) const;
  /// Distorted normalized point -> ideal normalized point. Returns false when the point lies outside the region
  /// where the lens model is invertible (it is never silently folded back).
  bool UndistortNormalized(const Eigen::Vector2d& distorted_xy, Eigen::Vector2d* xy) const;
  /// Largest ideal normalized radius up to which the radial model is monotonic (infinity when always).
  double max_valid_radius() const { return max_valid_radius_; }
  /// True when an ideal normalized point is inside the invertible region of the model.
  bool IsNormalizedValid(const Eigen::Vector2d& xy) const;

  /// 3-D point in the optical frame -> distorted pixel. False behind the camera or outside the valid region
  /// (the pixel may still lie outside the image; check with IsInImage).
  bool ProjectOptical(const Eigen::Vector3d& p_optical_mm, Eigen::Vector2d* pixel) const;
  /// Distorted pixel -> unit-free ray direction (x, y, 1) in the optical frame. False outside the valid region.
  bool PixelToRay(const Eigen::Vector2d& pixel, Eigen::Vector3d* ray) const;
  bool IsInImage(const Eigen::Vector2d& pixel) const;

  // ---- Floor plane ----

  /// Rotation whose columns are the cam floor frame's X, Y and Z(up) axes in the optical frame.
  const Eigen::Matrix3d& R_optical_floor() const { return R_optical_floor_; }
  /// Floor point in the cam frame (mm) -> 3-D point in the optical frame.
  Eigen::Vector3d FloorToOptical(const Eigen::Vector2d& p_cam_mm) const;
  /// Floor point (cam frame, mm) -> distorted pixel. False when not visible through the valid lens region or
  /// outside the image.
  bool FloorToPixel(const Eigen::Vector2d& p_cam_mm, Eigen::Vector2d* pixel) const;
  /// Distorted pixel -> floor point in the cam frame (mm). False outside the valid region or when the ray does
  /// not hit the floor.
  bool PixelToFloor(const Eigen::Vector2d& pixel, Eigen::Vector2d* p_cam_mm) const;

 private:
  CameraCalibration calibration_;
  Eigen::Matrix3d K_inv_;
  Eigen::Matrix3d R_optical_floor_;
  double max_valid_radius_ = 0.0;
};

}  // namespace optix
