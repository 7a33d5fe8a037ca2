// calibration_info: loads an OPTIX calibration file and prints what the camera sees of the floor.
//
//   calibration_info <calibration.yaml>
//
// Prints the floor sampling (mm per pixel) at the image centre and the floor point of the image centre in the
// camera floor frame and in the base frame. Exit codes: 0 success, 1 usage error, 2 unusable calibration.
#include <optix/calibration_file.hpp>
#include <optix/camera.hpp>

#include <algorithm>
#include <cmath>
#include <cstdio>
#include <cstring>
#include <exception>

int main(int argc, char** argv) {
  if (argc != 2 || std::strcmp(argv[1], "--help") == 0 || std::strcmp(argv[1], "-h") == 0) {
    std::fprintf(argc == 2 ? stdout : stderr,
                 "usage: %s <calibration.yaml>\n"
                 "Prints the floor mm per pixel and the floor point of the image centre.\n"
                 "Exit codes: 0 success, 1 usage error, 2 unusable calibration.\n",
                 argv[0]);
    return argc == 2 ? 0 : 1;
  }
  try {
    const optix::CameraCalibration calibration = optix::LoadCalibrationFile(argv[1]);
    const optix::FloorCamera camera(calibration);
    const double fx = calibration.camera_matrix(0, 0), fy = calibration.camera_matrix(1, 1);
    const Eigen::Vector2d centre_px(0.5 * (calibration.image_width - 1), 0.5 * (calibration.image_height - 1));
    Eigen::Vector2d centre_mm, right_mm, down_mm;
    if (!camera.PixelToFloor(centre_px, &centre_mm) ||
        !camera.PixelToFloor(centre_px + Eigen::Vector2d(1.0, 0.0), &right_mm) ||
        !camera.PixelToFloor(centre_px + Eigen::Vector2d(0.0, 1.0), &down_mm)) {
      std::fprintf(stderr, "%s: the image centre is outside the valid lens region\n", argv[1]);
      return 2;
    }
    const Eigen::Vector2d centre_in_base_mm = calibration.T_base_cam * centre_mm;
    std::printf("image: %d x %d px, fx %.3f px, fy %.3f px\n", calibration.image_width, calibration.image_height,
                fx, fy);
    std::printf("floor distance: %.3f mm, tilt %.3f deg\n", calibration.floor_distance_mm,
                optix::RadToDeg(std::acos(std::min(1.0, calibration.floor_normal_cam.z()))));
    std::printf("floor mm/px at centre: %.5f along u, %.5f along v (nominal %.5f)\n", (right_mm - centre_mm).norm(),
                (down_mm - centre_mm).norm(), calibration.floor_distance_mm / std::sqrt(fx * fy));
    std::printf("image centre (%.1f, %.1f) px on the floor: (%.3f, %.3f) mm in cam frame, (%.3f, %.3f) mm in base\n",
                centre_px.x(), centre_px.y(), centre_mm.x(), centre_mm.y(), centre_in_base_mm.x(),
                centre_in_base_mm.y());
    return 0;
  } catch (const std::exception& e) {
    std::fprintf(stderr, "%s\n", e.what());
    return 2;
  }
}
