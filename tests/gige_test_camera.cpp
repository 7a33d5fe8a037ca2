// optix_test_gige_camera: a GigE Vision camera for tests (Aravis's ArvGvFakeCamera, the engine of
// arv-fake-gv-camera-0.8) whose frames are simulator renderings of a floor along a known path, written into the
// camera's buffers by the fake camera's fill-pattern callback. optix-track reads it over real GigE Vision
// (GVCP + GVSP on UDP), so a test can compare the tracked motion with the ground truth.
//
//   optix_test_gige_camera --calib FILE [--interface 127.0.0.1] [--serial OPTIXGV1]
//                          [--from X,Y,YAW] [--to X,Y,YAW] [--hold N] [--move M] [--lifetime-s S]
//
// Path (camera = base, mm and degrees): frames 0..N-1 at --from, then M frames moving at constant speed to --to,
// then --to for ever (frame k = k-th frame filled since the process started, i.e. since acquisition started).
// --calib must be a distortion-free camera looking straight down (the frames are warps of one floor rendering).
// Prints "ready" once the camera answers on the network, "done" once the path has reached --to, both on stdout
// (flushed). Runs until SIGTERM / SIGINT or --lifetime-s (a safety net: a test that dies never leaves it behind
// for long). Exit codes: 0 stopped, 2 bad arguments, 3 the camera could not start (interface missing, port 3956
// in use).
#include "optix/calibration_file.hpp"
#include "optix/sim/floor_texture.hpp"
#include "optix/sim/renderer.hpp"

#include <arv.h>
#include <opencv2/imgproc.hpp>

#include <signal.h>

#include <algorithm>
#include <atomic>
#include <cmath>
#include <cstdio>
#include <cstdlib>
#include <cstring>
#include <ctime>
#include <string>
#include <vector>

namespace {

struct PathPose {
  double x_mm = 0.0, y_mm = 0.0, yaw_deg = 0.0;
};

bool ParsePose(const char* text, PathPose* pose) {
  return std::sscanf(text, "%lf,%lf,%lf", &pose->x_mm, &pose->y_mm, &pose->yaw_deg) == 3;
}

struct Scene {
  std::vector<cv::Mat> frames;  // frames[k] for k < size; the last one repeats
  int hold = 0;
  int move = 0;
  std::atomic<long long> filled{0};
  std::atomic<bool> done_printed{false};
};

void Fill(ArvBuffer* buffer, void* data, guint32 /*exposure_us*/, guint32 /*gain*/, ArvPixelFormat format) {
  auto* scene = static_cast<Scene*>(data);
  const long long k = scene->filled.fetch_add(1);
  if (format != ARV_PIXEL_FORMAT_MONO_8) return;
  size_t size = 0;
  auto* pixels = static_cast<unsigned char*>(const_cast<void*>(arv_buffer_get_data(buffer, &size)));
  const int width = arv_buffer_get_image_width(buffer);
  const int height = arv_buffer_get_image_height(buffer);
  if (!pixels || width <= 0 || height <= 0) return;
  const cv::Mat& source = scene->frames[static_cast<std::size_t>(
      std::min<long long>(k, static_cast<long long>(scene->frames.size()) - 1))];
  cv::Mat target(height, width, CV_8UC1, pixels);
  target.setTo(cv::Scalar(0));
  const cv::Rect common(0, 0, std::min(width, source.cols), std::min(height, source.rows));
  source(common).copyTo(target(common));
  if (k >= scene->hold + scene->move && !scene->done_printed.exchange(true)) {
    std::printf("done\n");
    std::fflush(stdout);
  }
}

int Usage(const char* message) {
  std::fprintf(stderr, "optix_test_gige_camera: error: %s\n", message);
  return 2;
}

}  // namespace

int main(int argc, char** argv) {
  // Signals are taken by sigtimedwait at the end, never by a handler; blocked before any thread starts.
  sigset_t stop_signals;
  sigemptyset(&stop_signals);
  sigaddset(&stop_signals, SIGINT);
  sigaddset(&stop_signals, SIGTERM);
  pthread_sigmask(SIG_BLOCK, &stop_signals, nullptr);

  std::string calib_path, interface_name = "127.0.0.1", serial = "OPTIXGV1";
  PathPose from, to;
  int hold = 20, move = 40;
  double lifetime_s = 120.0;
  for (int i = 1; i < argc; ++i) {
    const std::string flag = argv[i];
    if (i + 1 >= argc) return Usage(("missing value after " + flag).c_str());
    const char* value = argv[++i];
    if (flag == "--calib") {
      calib_path = value;
    } else if (flag == "--interface") {
      interface_name = value;
    } else if (flag == "--serial") {
      serial = value;
    } else if (flag == "--from") {
      if (!ParsePose(value, &from)) return Usage("--from expects X,Y,YAW");
    } else if (flag == "--to") {
      if (!ParsePose(value, &to)) return Usage("--to expects X,Y,YAW");
    } else if (flag == "--hold") {
      hold = std::atoi(value);
    } else if (flag == "--move") {
      move = std::atoi(value);
    } else if (flag == "--lifetime-s") {
      lifetime_s = std::atof(value);
    } else {
      return Usage(("unknown option " + flag).c_str());
    }
  }
  if (calib_path.empty()) return Usage("--calib is required");
  if (hold < 1 || move < 1 || !(lifetime_s > 0.0)) return Usage("--hold and --move must be >= 1, --lifetime-s > 0");

  optix::CameraCalibration calibration;
  try {
    calibration = optix::LoadCalibrationFile(calib_path);
  } catch (const std::exception& e) {
    std::fprintf(stderr, "optix_test_gige_camera: error: %s\n", e.what());
    return 2;
  }

  // Every distinct frame of the path, made before the camera starts (the callback only copies). The camera is a
  // distortion-free pinhole looking straight down, so its image is a similarity transform of the floor: one large
  // noise-free rendering of the floor around the path (at the identity pose) is warped to each pose. Pixel (u, v)
  // of a camera at T_world_cam = (x, y, yaw) sees the floor point T * ((u - cx) s, (cy - v) s) (s = Z / f mm/px,
  // the rectified-image convention of rectifier.hpp), which is canvas pixel (CX + X / s, CY - Y / s).
  const double fx = calibration.camera_matrix(0, 0), fy = calibration.camera_matrix(1, 1);
  bool distortion_free = true;
  for (double d : calibration.distortion_coefficients) distortion_free = distortion_free && d == 0.0;
  if (!distortion_free || std::abs(fx - fy) > 1e-9 || std::abs(calibration.floor_normal_cam.z() - 1.0) > 1e-12) {
    return Usage("--calib must be a distortion-free camera with square pixels looking straight down");
  }
  const double s_mm_per_px = calibration.floor_distance_mm / fx;
  const double cx = calibration.camera_matrix(0, 2), cy = calibration.camera_matrix(1, 2);
  const double reach_px =
      std::hypot(std::max(cx, calibration.image_width - cx), std::max(cy, calibration.image_height - cy)) +
      std::max(std::hypot(from.x_mm, from.y_mm), std::hypot(to.x_mm, to.y_mm)) / s_mm_per_px + 8.0;
  const int canvas_size = 2 * static_cast<int>(std::ceil(reach_px));
  optix::CameraCalibration canvas_camera = calibration;
  canvas_camera.image_width = canvas_size;
  canvas_camera.image_height = canvas_size;
  canvas_camera.camera_matrix(0, 2) = canvas_size / 2.0;
  canvas_camera.camera_matrix(1, 2) = canvas_size / 2.0;

  optix::sim::TextureOptions texture_options;
  texture_options.kind = optix::sim::TextureKind::kTerrazzo;
  texture_options.seed = 11;
  const auto texture = optix::sim::MakeFloorTexture(texture_options);
  optix::sim::RenderOptions render;
  render.max_time_samples = 1;
  render.supersampling = 2;
  render.vignetting = 0.0;  // fixed to the camera, not to the floor: it must not be warped along
  render.full_well_electrons = 0.0;
  render.read_noise_electrons = 0.0;
  const cv::Mat canvas = optix::sim::RenderFrame(*texture, canvas_camera, optix::SE2(), optix::SE2(), render, 1);

  Scene scene;
  scene.hold = hold;
  scene.move = move;
  for (int k = 0; k <= hold + move; ++k) {
    const double f = k < hold ? 0.0 : std::min(1.0, static_cast<double>(k - hold + 1) / move);
    const double x = from.x_mm + f * (to.x_mm - from.x_mm), y = from.y_mm + f * (to.y_mm - from.y_mm);
    const double yaw = optix::DegToRad(from.yaw_deg + f * (to.yaw_deg - from.yaw_deg));
    const double c = std::cos(yaw), sn = std::sin(yaw);
    const double CX = canvas_size / 2.0, CY = canvas_size / 2.0;
    // Destination (u, v) -> canvas (U, V), from the formula above.
    const cv::Matx23d to_canvas(c, sn, CX + x / s_mm_per_px - c * cx - sn * cy,  //
                                -sn, c, CY - y / s_mm_per_px + sn * cx - c * cy);
    cv::Mat image;
    cv::warpAffine(canvas, image, to_canvas, cv::Size(calibration.image_width, calibration.image_height),
                   cv::INTER_LINEAR | cv::WARP_INVERSE_MAP);
    scene.frames.push_back(image);
  }

  ArvGvFakeCamera* camera = arv_gv_fake_camera_new_full(interface_name.c_str(), serial.c_str(), nullptr);
  if (!camera || !arv_gv_fake_camera_is_running(camera)) {
    std::fprintf(stderr,
                 "optix_test_gige_camera: error: cannot start a GigE Vision camera on %s (no such interface, or "
                 "UDP port 3956 in use)\n",
                 interface_name.c_str());
    if (camera) g_object_unref(camera);
    return 3;
  }
  ArvFakeCamera* fake = arv_gv_fake_camera_get_fake_camera(camera);
  arv_fake_camera_write_register(fake, ARV_FAKE_CAMERA_REGISTER_WIDTH, static_cast<guint32>(calibration.image_width));
  arv_fake_camera_write_register(fake, ARV_FAKE_CAMERA_REGISTER_HEIGHT,
                                 static_cast<guint32>(calibration.image_height));
  arv_fake_camera_set_fill_pattern(fake, &Fill, &scene);
  std::printf("ready\n");
  std::fflush(stdout);

  timespec wait{};
  wait.tv_sec = static_cast<time_t>(lifetime_s);
  wait.tv_nsec = static_cast<long>((lifetime_s - static_cast<double>(wait.tv_sec)) * 1e9);
  sigtimedwait(&stop_signals, nullptr, &wait);
  g_object_unref(camera);
  return 0;
}
