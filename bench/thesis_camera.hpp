// The benchmarks' camera: the thesis camera (CM3-U3-13S2M, 2.8-8 mm lens, K of section 2.2.3.1 for 1288 x 964)
// 170 mm above the floor, K scaled to another image size (the same lens on a sensor of another resolution).
// Header-only, benchmarks only.
#pragma once

#include "optix/camera.hpp"

#include <utility>
#include <vector>

namespace optix::bench {

/// D exactly as printed in the thesis (section 2.2.3.1).
inline std::vector<double> ThesisDistortion() { return {-0.385, 0.227, 0.00110, -0.000491, -0.0848}; }

/// A milder barrel lens of the same kind, valid over the whole image (the thesis D folds back near the corners).
inline std::vector<double> MildBarrelDistortion() { return {-0.30, 0.12, 0.0008, -0.0004, -0.02}; }

inline CameraCalibration ThesisCamera(int width, int height, std::vector<double> distortion) {
  CameraCalibration c;
  c.image_width = width;
  c.image_height = height;
  const double sx = width / 1288.0, sy = height / 964.0;
  c.camera_matrix << 722.473 * sx, 0.0, 666.673 * sx, 0.0, 724.568 * sy, 439.090 * sy, 0.0, 0.0, 1.0;
  c.distortion_coefficients = std::move(distortion);
  c.floor_distance_mm = 170.0;
  return c;
}

}  // namespace optix::bench
