// Test scene for test_c_api.c (see c_api_test_scene.h): the simulator behind a C interface.
#include "c_api_test_scene.h"

#include "optix/calibration_file.hpp"
#include "optix/sim/floor_texture.hpp"
#include "optix/sim/renderer.hpp"

#include <cstring>
#include <exception>
#include <filesystem>
#include <memory>
#include <string>
#include <unistd.h>

namespace {

optix::CameraCalibration SceneCamera() {
  optix::CameraCalibration c;
  c.image_width = SCENE_WIDTH;
  c.image_height = SCENE_HEIGHT;
  c.camera_matrix << 200.0, 0.0, 160.0, 0.0, 200.0, 120.0, 0.0, 0.0, 1.0;
  c.distortion_coefficients = {-0.05, 0.01, 0.0, 0.0, 0.0};
  c.floor_distance_mm = 170.0;  // 0.85 mm per pixel
  return c;
}

optix::SE2 TruePose(int k) {
  const int step = k <= 20 ? k : 40 - k;
  return optix::SE2(2.0 * step, 0.5 * step, optix::DegToRad(0.25 * step));
}

const optix::sim::FloorTexture& Texture() {
  static const auto texture = [] {
    optix::sim::TextureOptions options;
    options.kind = optix::sim::TextureKind::kTerrazzo;
    options.seed = 7;
    return optix::sim::MakeFloorTexture(options);
  }();
  return *texture;
}

std::filesystem::path& TempDir() {
  static std::filesystem::path dir;
  return dir;
}

}  // namespace

extern "C" {

int scene_temp_path(const char* name, char* path, size_t capacity) {
  try {
    if (TempDir().empty()) {
      TempDir() = std::filesystem::temp_directory_path() / ("optix_c_api_" + std::to_string(::getpid()));
      std::filesystem::create_directories(TempDir());
    }
    const std::string full = (TempDir() / name).string();
    if (full.size() + 1 > capacity) return 1;
    std::memcpy(path, full.c_str(), full.size() + 1);
    return 0;
  } catch (const std::exception&) {
    return 1;
  }
}

int scene_write_calibration(const char* path) {
  try {
    optix::SaveCalibrationFile(path, SceneCamera());
    return 0;
  } catch (const std::exception&) {
    return 1;
  }
}

void scene_true_pose(int k, double* x_mm, double* y_mm, double* yaw_deg) {
  const optix::SE2 pose = TruePose(k);
  *x_mm = pose.x_mm();
  *y_mm = pose.y_mm();
  *yaw_deg = pose.yaw_deg();
}

int scene_render_frame(int k, unsigned char* pixels, int stride_bytes) {
  try {
    optix::sim::RenderOptions render;
    render.max_time_samples = 1;
    render.supersampling = 2;
    const cv::Mat frame =
        optix::sim::RenderFrame(Texture(), SceneCamera(), TruePose(k), TruePose(k), render, 1000 + k);
    cv::Mat out(SCENE_HEIGHT, SCENE_WIDTH, CV_8UC1, pixels, static_cast<std::size_t>(stride_bytes));
    frame.copyTo(out);
    return 0;
  } catch (const std::exception&) {
    return 1;
  }
}

void scene_cleanup(void) {
  if (TempDir().empty()) return;
  std::error_code ignored;
  std::filesystem::remove_all(TempDir(), ignored);
}

}  // extern "C"
