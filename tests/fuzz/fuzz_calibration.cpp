// libFuzzer target: the calibration file parser (OpenCV YAML) and the ROS camera_info parser.
// Only the documented CalibrationError may escape; anything else (or a crash) is a finding.
#include "fuzz_input_file.hpp"
#include "optix/calibration_file.hpp"

extern "C" int LLVMFuzzerTestOneInput(const std::uint8_t* data, std::size_t size) {
  const std::string path = optix::fuzz::WriteInputFile(data, size, ".yaml");
  try {
    const optix::CameraCalibration calibration = optix::LoadCalibrationFile(path);
    optix::FloorCamera camera(calibration);  // a loaded calibration must be usable
  } catch (const optix::CalibrationError&) {
  }
  try {
    optix::FloorMounting mounting;
    mounting.floor_distance_mm = 170.0;
    optix::LoadRosCameraInfo(path, mounting);
  } catch (const optix::CalibrationError&) {
  }
  return 0;
}
