// The thesis camera (section 2.2.3.1: K and D exactly as printed, 1288 x 964) 170 mm above the floor, looking
// straight down; the same values as testdata/thesis_calib.yaml. Header-only, tests only.
#pragma once

#include "optix/camera.hpp"

namespace optix::testing {

inline CameraCalibration ThesisCalibration() {
  CameraCalibration c;
  c.image_width = 1288;
  c.image_height = 964;
  c.camera_matrix << 722.473, 0.0, 666.673, 0.0, 724.568, 439.090, 0.0, 0.0, 1.0;
  c.distortion_coefficients = {-0.385, 0.227, 0.00110, -0.000491, -0.0848};
  c.floor_distance_mm = 170.0;
  return c;
}

}  // namespace optix::testing
