// make_demo_frames: writes a small synthetic recording for trying the other examples without a camera: a
// calibration file, 41 grey PGM frames of a terrazzo floor seen by a 320 x 240 camera that drives out 40 mm
// (and turns 5 degrees) and back the same way, and the true poses.
//
//   make_demo_frames <out-dir>
//
// Writes <out-dir>/calib.yaml, <out-dir>/frames/frame_0000.pgm ... frame_0040.pgm and <out-dir>/truth.csv
// (frame,t_s,x_mm,y_mm,yaw_deg: the base pose in the world frame of frame 0). Uses the installed simulator
// library optix::optix_sim. Exit codes: 0 success, 1 usage error, 2 cannot write.
#include <optix/calibration_file.hpp>
#include <optix/sim/floor_texture.hpp>
#include <optix/sim/renderer.hpp>

#include <opencv2/imgcodecs.hpp>

#include <cstdio>
#include <cstring>
#include <exception>
#include <filesystem>
#include <fstream>
#include <string>

int main(int argc, char** argv) {
  if (argc != 2 || std::strcmp(argv[1], "--help") == 0) {
    std::fprintf(argc == 2 ? stdout : stderr,
                 "usage: %s <out-dir>\nWrites calib.yaml, frames/frame_NNNN.pgm (41 frames, out 40 mm and back) "
                 "and truth.csv.\nExit codes: 0 success, 1 usage error, 2 cannot write.\n",
                 argv[0]);
    return argc == 2 ? 0 : 1;
  }
  try {
    const std::filesystem::path out(argv[1]);
    std::filesystem::create_directories(out / "frames");

    optix::CameraCalibration camera;  // straight down, 0.85 mm per pixel, camera frame = base frame
    camera.image_width = 320;
    camera.image_height = 240;
    camera.camera_matrix << 200.0, 0.0, 160.0, 0.0, 200.0, 120.0, 0.0, 0.0, 1.0;
    camera.distortion_coefficients = {-0.05, 0.01, 0.0, 0.0, 0.0};
    camera.floor_distance_mm = 170.0;
    optix::SaveCalibrationFile((out / "calib.yaml").string(), camera);

    optix::sim::TextureOptions texture_options;
    texture_options.kind = optix::sim::TextureKind::kTerrazzo;
    texture_options.seed = 7;
    const auto texture = optix::sim::MakeFloorTexture(texture_options);
    optix::sim::RenderOptions render;
    render.max_time_samples = 1;
    render.supersampling = 2;

    std::ofstream truth(out / "truth.csv");
    truth << "frame,t_s,x_mm,y_mm,yaw_deg\n";
    for (int k = 0; k <= 40; ++k) {
      const int step = k <= 20 ? k : 40 - k;
      const optix::SE2 T_world_base(2.0 * step, 0.5 * step, optix::DegToRad(0.25 * step));
      const cv::Mat frame = optix::sim::RenderFrame(*texture, camera, T_world_base, T_world_base, render, 1000 + k);
      char name[32];
      std::snprintf(name, sizeof name, "frame_%04d.pgm", k);
      const std::string path = (out / "frames" / name).string();
      if (!cv::imwrite(path, frame)) {
        std::fprintf(stderr, "%s: cannot write\n", path.c_str());
        return 2;
      }
      char line[128];
      std::snprintf(line, sizeof line, "%d,%.6f,%.4f,%.4f,%.6f\n", k, k / 30.0, T_world_base.x_mm(),
                    T_world_base.y_mm(), T_world_base.yaw_deg());
      truth << line;
    }
    if (!truth) {
      std::fprintf(stderr, "%s: cannot write\n", (out / "truth.csv").string().c_str());
      return 2;
    }
    std::fprintf(stderr, "wrote %s/calib.yaml, 41 frames in %s/frames, truth.csv\n", argv[1], argv[1]);
    return 0;
  } catch (const std::exception& e) {
    std::fprintf(stderr, "%s\n", e.what());
    return 2;
  }
}
