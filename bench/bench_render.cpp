// Render speed of the floor simulator: ms per 1288x964 frame on one core (thread CPU time and wall time), for
// two textures, at rest and in motion (motion blur adds time samples), plus the one-off lens ray table.
//
//   bench_render [frames_per_case]
#include "optix/sim/floor_texture.hpp"
#include "optix/sim/renderer.hpp"

#include <chrono>
#include <algorithm>
#include <cmath>
#include <cstdio>
#include <cstdlib>
#include <ctime>
#include <string>

namespace {

double ThreadCpuMs() {
  timespec ts{};
  clock_gettime(CLOCK_THREAD_CPUTIME_ID, &ts);
  return ts.tv_sec * 1e3 + ts.tv_nsec * 1e-6;
}

double WallMs() {
  return std::chrono::duration<double, std::milli>(std::chrono::steady_clock::now().time_since_epoch()).count();
}

optix::CameraCalibration ThesisCamera() {
  optix::CameraCalibration c;
  c.image_width = 1288;
  c.image_height = 964;
  c.camera_matrix << 722.473, 0, 666.673, 0, 724.568, 439.090, 0, 0, 1;
  c.distortion_coefficients = {-0.385, 0.227, 0.00110, -0.000491, -0.0848};
  c.floor_distance_mm = 0.137 * std::sqrt(722.473 * 724.568);
  return c;
}

}  // namespace

int main(int argc, char** argv) {
  using namespace optix::sim;
  const int frames = argc > 1 ? std::max(1, std::atoi(argv[1])) : 4;
  const optix::CameraCalibration calib = ThesisCamera();
  RenderOptions options;  // defaults: 3x3 supersampling, optics blur, vignetting, shot + read noise, one thread

  double cpu0 = ThreadCpuMs(), wall0 = WallMs();
  RenderValidMask(calib, options.supersampling);
  std::printf("bench_render: 1288x964 thesis lens, supersampling %dx%d, one thread\n", options.supersampling,
              options.supersampling);
  std::printf("lens ray table (once per lens): %.0f ms CPU, %.0f ms wall\n\n", ThreadCpuMs() - cpu0, WallMs() - wall0);
  std::printf("%-10s %-28s %12s %12s\n", "texture", "motion", "CPU ms/frame", "wall ms/frame");

  struct Motion {
    const char* name;
    double speed_mm_s, fps, exposure_s;
  };
  const Motion motions[] = {{"at rest", 0.0, 8.0, 0.003},
                            {"40 mm/s, 3 ms exposure", 40.0, 8.0, 0.003},
                            {"500 mm/s, 3 ms exposure", 500.0, 30.0, 0.003}};
  for (TextureKind kind : {TextureKind::kTerrazzo, TextureKind::kSpeckle}) {
    TextureOptions texture_options;
    texture_options.kind = kind;
    const auto texture = MakeFloorTexture(texture_options);
    for (const Motion& m : motions) {
      // Warm the tile cache with the first frame (tile generation is amortized over a sequence).
      double x_mm = 0.0;
      const double step_mm = m.speed_mm_s / m.fps, blur_mm = m.speed_mm_s * m.exposure_s;
      RenderFrame(*texture, calib, optix::SE2(0.0, x_mm, 0.0), optix::SE2(0.0, x_mm + blur_mm, 0.0), options, 0);
      cpu0 = ThreadCpuMs();
      wall0 = WallMs();
      for (int k = 1; k <= frames; ++k) {
        x_mm = k * step_mm;
        RenderFrame(*texture, calib, optix::SE2(0.0, x_mm, 0.0), optix::SE2(0.0, x_mm + blur_mm, 0.0), options,
                    static_cast<std::uint64_t>(k));
      }
      std::printf("%-10s %-28s %12.0f %12.0f\n", TextureKindName(kind), m.name, (ThreadCpuMs() - cpu0) / frames,
                  (WallMs() - wall0) / frames);
    }
  }
  return 0;
}
