// Small cameras for the simulator tests (header-only, tests only).
#pragma once

#include "optix/camera.hpp"
#include "optix/types.hpp"

#include <cmath>

namespace optix::sim::testing {

/// The thesis lens (K, D of thesis section 2.2.3.1) on a sensor scaled to width x height (same normalized model).
inline CameraCalibration ThesisLens(int width, int height) {
  CameraCalibration c;
  const double sx = width / 1288.0, sy = height / 964.0;
  c.image_width = width;
  c.image_height = height;
  c.camera_matrix << 722.473 * sx, 0, (666.673 + 0.5) * sx - 0.5, 0, 724.568 * sy, (439.090 + 0.5) * sy - 0.5, 0, 0, 1;
  c.distortion_coefficients = {-0.385, 0.227, 0.00110, -0.000491, -0.0848};
  c.floor_distance_mm = 99.12;
  return c;
}

/// The tracker tests' camera: the thesis camera (CM3-U3-13S2M, 2.8-8 mm lens, 170 mm above the floor) at half
/// resolution, 644x482, so the tests stay fast (mm per px doubles; tolerances are in px), mounted with tilt_deg of
/// tilt (the floor normal tipped towards (0.6, 0.8) in the image).
inline CameraCalibration TrackerTestCamera(double tilt_deg = 0.0) {
  CameraCalibration c;
  c.image_width = 644;
  c.image_height = 482;
  c.camera_matrix << 361.2, 0.0, 333.3, 0.0, 362.3, 219.5, 0.0, 0.0, 1.0;
  c.distortion_coefficients = {-0.30, 0.12, 0.0008, -0.0004, -0.02};
  c.floor_distance_mm = 170.0;
  const double t = DegToRad(tilt_deg);
  c.floor_normal_cam = Eigen::Vector3d(std::sin(t) * 0.6, std::sin(t) * 0.8, std::cos(t)).normalized();
  return c;
}

/// A pinhole camera without distortion.
inline CameraCalibration Pinhole(int width, int height, double f_px, double floor_distance_mm) {
  CameraCalibration c;
  c.image_width = width;
  c.image_height = height;
  c.camera_matrix << f_px, 0, (width - 1) / 2.0, 0, f_px, (height - 1) / 2.0, 0, 0, 1;
  c.floor_distance_mm = floor_distance_mm;
  return c;
}

}  // namespace optix::sim::testing
