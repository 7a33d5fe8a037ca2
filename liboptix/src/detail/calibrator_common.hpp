// Private helpers shared by the Calibrator's parts (calibrator_*.cpp).
#pragma once

#include "optix/calibrator.hpp"
#include "optix/camera.hpp"

#include <Eigen/Core>
#include <opencv2/core.hpp>

#include <string>
#include <vector>

namespace optix {
namespace detail {

/// 8-bit single-channel copy (or view) of an 8-bit grey / BGR / BGRA image; empty when unsupported.
cv::Mat ToGrey8(const cv::Mat& image);

/// Checks that every image is non-empty, 8-bit and of one size; on failure writes a one-line message naming
/// the image. *size receives the common size.
bool CheckImages(const std::vector<CalibrationImage>& images, cv::Size* size, std::string* message);

/// A FloorCamera for lens computations only (floor fields replaced by a straight-down plane at 1 mm).
/// Throws std::invalid_argument when the intrinsics are unusable.
FloorCamera LensCamera(const CameraCalibration& camera);

/// Checks that the intrinsics are usable (image size, K, distortion); message names the problem.
bool CheckIntrinsics(const CameraCalibration& camera, std::string* message);

/// The input checks shared by the floor-geometry steps (scale target, floor board, line check): usable
/// intrinsics, at least one image, readable 8-bit images of one size, and that size equal to the calibration's.
/// Writes a one-line reason and returns false otherwise.
bool CheckCalibratedImages(const std::vector<CalibrationImage>& images, const CameraCalibration& camera,
                           std::string* message);

/// The checks that open every floor-geometry step: options.IsValid (message "invalid options: ...") and then
/// CheckCalibratedImages. On failure sets result->status = kInvalidInput and result->message, returns false.
template <typename Options, typename Result>
bool CheckStepInputs(const Options& options, const std::vector<CalibrationImage>& images,
                     const CameraCalibration& camera, Result* result) {
  std::string error;
  if (!options.IsValid(&error)) {
    result->status = CalibrationStatus::kInvalidInput;
    result->message = "invalid options: " + error;
    return false;
  }
  if (!CheckCalibratedImages(images, camera, &result->message)) {
    result->status = CalibrationStatus::kInvalidInput;
    return false;
  }
  return true;
}

/// Pose of a plane (model points with z = 0, mm) from their distorted pixels: rays through the exact inverse
/// lens model, cv::solvePnP (IPPE, then Levenberg-Marquardt). Writes R_optical_model, t_optical_model_mm and the
/// pixel RMS of the reprojection. False when a pixel is outside the invertible lens region or the solve fails.
bool EstimatePlanePose(const FloorCamera& lens, const std::vector<Eigen::Vector3d>& model_mm,
                       const std::vector<Eigen::Vector2d>& pixels, Eigen::Matrix3d* R_optical_model,
                       Eigen::Vector3d* t_optical_model_mm, double* rms_px);

/// Floor plane from the pose of a flat target lying on it: normal = the target's z axis oriented away from the
/// camera, distance = normal . t - thickness.
void FloorFromPlanePose(const Eigen::Matrix3d& R_optical_model, const Eigen::Vector3d& t_optical_model_mm,
                        double thickness_mm, double* floor_distance_mm, Eigen::Vector3d* floor_normal_cam);

/// Tilt of the camera: angle between the optical axis and the floor normal, degrees.
double TiltDeg(const Eigen::Vector3d& floor_normal_cam);

/// Fills the mean / spread fields of *result from per-image distances and normals (at least one).
void AggregateFloor(const std::vector<double>& distances_mm, const std::vector<Eigen::Vector3d>& normals,
                    FloorGeometryResult* result);

/// Sample mean and standard deviation (0 for fewer than two values).
void MeanStd(const std::vector<double>& values, double* mean, double* std_dev);

}  // namespace detail
}  // namespace optix
