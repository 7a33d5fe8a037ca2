// Calibration files: load and save a CameraCalibration.
//
// Native format: OpenCV FileStorage YAML with the keys OpenCV's calibration sample writes (image_width,
// image_height, camera_matrix, distortion_coefficients, avg_reprojection_error; others such as nframes or
// per_view_reprojection_errors are ignored) plus the floor keys:
//   floor_distance_mm      real, > 0: perpendicular distance optical centre -> floor (mm)
//   mm_per_px              real, > 0: alternative to floor_distance_mm, the thesis scale lambda (section 2.2.3.2);
//                          then floor_distance_mm = lambda * sqrt(fx * fy) and the camera looks straight down
//   floor_normal_cam       optional [nx, ny, nz]: floor normal in the optical frame, toward the floor (nz > 0);
//                          normalized on load; default [0, 0, 1]
//   T_base_cam             optional map { x_mm, y_mm, yaw_deg }: camera floor frame in the base frame
//   isocentre_in_base_mm   optional [x, y]: imaging centre on the floor in the base frame (mm)
//
//   format_version         integer written by SaveCalibrationFile (kCalibrationFormatVersion); a file without it
//                          is version 1, a newer version is refused
//
// ROS camera_info YAML (camera_calibration_parsers format) can be imported and exported. It holds only the
// intrinsics, so the floor keys come from a side file (LoadFloorMountingFile) or from flags.
//
// Every load error is a CalibrationError whose message names the file and the key.
#pragma once

#include "optix/camera.hpp"

#include <Eigen/Core>

#include <stdexcept>
#include <string>
#include <utility>
#include <vector>

namespace optix {

/// Thrown by every loader and saver here. what() is one line: "<file>: key '<key>': <problem>" (or
/// "<file>: <problem>" when the file itself cannot be read or parsed).
class CalibrationError : public std::runtime_error {
 public:
  using std::runtime_error::runtime_error;
};

/// Version of the native calibration format that SaveCalibrationFile writes and the newest LoadCalibrationFile
/// reads (key format_version; absent means 1).
constexpr int kCalibrationFormatVersion = 1;

/// Loads an OpenCV FileStorage YAML (or XML/JSON) calibration file. The result satisfies IsValid().
CameraCalibration LoadCalibrationFile(const std::string& path);

/// Saves atomically as OpenCV FileStorage YAML (format chosen by the extension: .yaml/.yml, .xml, .json).
/// Writes floor_distance_mm (never mm_per_px). Throws CalibrationError when !calibration.IsValid() or on I/O.
void SaveCalibrationFile(const std::string& path, const CameraCalibration& calibration);

/// Keys written after the calibration's own ones, in the same atomic write (e.g. the calibrator's one-sigma
/// uncertainties); LoadCalibrationFile ignores them. Keys: letters, digits and '_', starting with a letter, none
/// of the native keys above, no key twice.
struct CalibrationFileExtras {
  /// A map of named reals, written as "key: { name: value, ... }" in the order given.
  struct RealMap {
    std::string key;
    std::vector<std::pair<std::string, double>> entries;
  };
  std::vector<RealMap> real_maps;
  /// Integers, written as "key: value".
  std::vector<std::pair<std::string, int>> integers;
};

/// SaveCalibrationFile with extra keys, all in one atomic write. Throws CalibrationError (naming the key) for a
/// key that breaks the rules of CalibrationFileExtras.
void SaveCalibrationFile(const std::string& path, const CameraCalibration& calibration,
                         const CalibrationFileExtras& extras);

/// The floor and mounting part of a calibration, for formats that hold only intrinsics (ROS camera_info).
struct FloorMounting {
  /// Perpendicular distance optical centre -> floor, mm. 0: use mm_per_px instead.
  double floor_distance_mm = 0.0;
  /// Thesis scale lambda, mm per pixel; used only when floor_distance_mm is 0 (then no tilt is allowed).
  double mm_per_px = 0.0;
  /// Floor normal in the optical frame, toward the floor; normalized when applied.
  Eigen::Vector3d floor_normal_cam = Eigen::Vector3d(0.0, 0.0, 1.0);
  /// Camera floor frame in the base frame.
  SE2 T_base_cam;
  /// Imaging centre on the floor in the base frame, mm.
  Eigen::Vector2d isocentre_in_base_mm = CameraCalibration().isocentre_in_base_mm;
};

/// Reads only the floor keys (floor_distance_mm or mm_per_px, floor_normal_cam, T_base_cam,
/// isocentre_in_base_mm) from an OpenCV FileStorage file, e.g. a side file next to a ROS camera_info.
FloorMounting LoadFloorMountingFile(const std::string& path);

/// Fills the floor fields of *calibration from mounting (mm_per_px converted with the calibration's fx, fy).
/// Throws CalibrationError (naming source_name and the field) when the mounting is unusable.
void ApplyFloorMounting(const FloorMounting& mounting, const std::string& source_name,
                        CameraCalibration* calibration);

/// Imports a ROS camera_info YAML (distortion_model plumb_bob or rational_polynomial) and completes it with
/// the given floor mounting. The result satisfies IsValid().
CameraCalibration LoadRosCameraInfo(const std::string& path, const FloorMounting& mounting);

/// Exports the intrinsics as ROS camera_info YAML, atomically. The floor keys are not part of that format
/// (save them with SaveCalibrationFile). 4 distortion coefficients are written as plumb_bob with k3 = 0.
void SaveRosCameraInfo(const std::string& path, const CameraCalibration& calibration,
                       const std::string& camera_name = "optix");

}  // namespace optix
