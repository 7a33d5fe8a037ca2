// Soak benchmark: many simulated frames through the Tracker facade (rectification, frame tracking, keyframe map,
// loop closing, saved positions) with occlusions, losses and returns to visited places, printing resident memory
// and per-frame time per window so that growth shows (docs/reliability.md). Not a test: it prints numbers.
//
//   bench_soak [--frames N] [--size WxH]   (defaults: 100000 frames of 160x120, 0.85 mm per pixel)
//
// The base drives out 100 frames and back (1.5 mm, 0.5 mm, 0.1 deg per frame), again and again, so every return
// revisits mapped floor (loop closures). Every 500 frames 5 black frames (tracking lost, relocalization after);
// every 300 frames 20 frames with a dark drape over 40 % of the image (occlusion). Position "A" is saved at frame
// 5 and targeted/untargeted every 1000 frames; every 2000 frames (at 100 mod 2000, after a tracked frame) one of 5
// names is re-saved (replacing).
#include "optix/sim/floor_texture.hpp"
#include "optix/sim/renderer.hpp"
#include "optix/tracker.hpp"

#include <opencv2/core.hpp>
#include <opencv2/imgproc.hpp>

#include <algorithm>
#include <chrono>
#include <cstdio>
#include <cstdlib>
#include <cstring>
#include <fstream>
#include <string>
#include <vector>

using namespace optix;

namespace {

CameraCalibration SmallCamera(int width, int height) {
  CameraCalibration c;
  c.image_width = width;
  c.image_height = height;
  c.camera_matrix << 200.0, 0.0, width / 2.0, 0.0, 200.0, height / 2.0, 0.0, 0.0, 1.0;
  c.distortion_coefficients = {-0.05, 0.01, 0.0, 0.0, 0.0};
  c.floor_distance_mm = 170.0;  // 0.85 mm per pixel
  return c;
}

constexpr int kCycle = 200;
SE2 TruePose(long k) {
  const int phase = static_cast<int>(k % kCycle);
  const int step = phase <= kCycle / 2 ? phase : kCycle - phase;
  return SE2(1.5 * step, 0.5 * step, DegToRad(0.1 * step));
}

// Resident set size from /proc/self/status, MiB (0 when unavailable).
double RssMiB() {
  std::ifstream status("/proc/self/status");
  std::string key;
  while (status >> key) {
    if (key == "VmRSS:") {
      double kib = 0.0;
      status >> kib;
      return kib / 1024.0;
    }
    std::getline(status, key);
  }
  return 0.0;
}

struct Window {
  long first = 0, frames = 0, lost = 0, degraded = 0, loops = 0, relocalized = 0;
  std::vector<double> ms;
};

void PrintWindow(const Window& w, double rss) {
  std::vector<double> ms = w.ms;
  std::sort(ms.begin(), ms.end());
  double sum = 0.0;
  for (double m : ms) sum += m;
  const double p99 = ms.empty() ? 0.0 : ms[std::min(ms.size() - 1, ms.size() * 99 / 100)];
  std::printf("%9ld %8ld %10.3f %9.3f %9.1f %6ld %8ld %6ld %7ld\n", w.first, w.frames,
              ms.empty() ? 0.0 : sum / static_cast<double>(ms.size()), p99, rss, w.lost, w.degraded, w.loops,
              w.relocalized);
  std::fflush(stdout);
}

}  // namespace

int main(int argc, char** argv) {
  long frames = 100000;
  int width = 160, height = 120;
  for (int i = 1; i < argc; ++i) {
    if (std::strcmp(argv[i], "--frames") == 0 && i + 1 < argc) {
      char* end = nullptr;
      frames = std::strtol(argv[++i], &end, 10);
      if (*end != '\0' || frames < 1) {
        std::fprintf(stderr, "bench_soak: --frames wants a positive integer, got '%s'\n", argv[i]);
        return 2;
      }
    } else if (std::strcmp(argv[i], "--size") == 0 && i + 1 < argc) {
      if (std::sscanf(argv[++i], "%dx%d", &width, &height) != 2 || width < 64 || height < 48 || width > 4096 ||
          height > 4096) {
        std::fprintf(stderr, "bench_soak: --size wants WxH between 64x48 and 4096x4096, got '%s'\n", argv[i]);
        return 2;
      }
    } else {
      std::fprintf(stderr, "usage: bench_soak [--frames N] [--size WxH]\n");
      return 2;
    }
  }
  const CameraCalibration calibration = SmallCamera(width, height);
  sim::TextureOptions texture_options;
  texture_options.kind = sim::TextureKind::kTerrazzo;
  texture_options.seed = 5;
  texture_options.max_cached_tiles = 400;  // the simulator's tile cache as measured before; not what the soak measures
  const auto texture = sim::MakeFloorTexture(texture_options);
  sim::RenderOptions render;
  render.supersampling = 1;
  render.max_time_samples = 1;
  // One cycle is rendered once; every frame gets fresh seeded sensor noise on top.
  std::vector<cv::Mat> cycle;
  for (int k = 0; k < kCycle; ++k)
    cycle.push_back(sim::RenderFrame(*texture, calibration, TruePose(k), TruePose(k), render, 100 + k));

  Tracker tracker(calibration, TrackerOptions());
  cv::RNG rng(2026);
  const long window_size = std::max(1L, std::min(1000L, frames / 10));
  std::printf("bench_soak: %ld frames of %dx%d, windows of %ld frames\n", frames, calibration.image_width,
              calibration.image_height, window_size);
  std::printf("%9s %8s %10s %9s %9s %6s %8s %6s %7s\n", "first", "frames", "mean_ms", "p99_ms", "rss_MiB", "lost",
              "degraded", "loops", "reloc");
  Window window, first_window, last_window;
  double first_rss = 0.0;
  long total_lost = 0, total_loops = 0, total_reloc = 0, failed_commands = 0;
  double max_ok_error_mm = 0.0, max_degraded_error_mm = 0.0, max_fix_step_mm = 0.0;
  long max_ok_error_frame = -1;
  SE2 previous;
  bool previous_ok = false;
  cv::Mat noise(calibration.image_height, calibration.image_width, CV_16S);
  for (long k = 0; k < frames; ++k) {
    Frame frame;
    frame.index = k;
    frame.t_ns = k * 33333333LL;
    if (k % 500 >= 495) {
      frame.grey = cv::Mat::zeros(calibration.image_height, calibration.image_width, CV_8U);
    } else {
      cv::Mat grey;
      rng.fill(noise, cv::RNG::NORMAL, 0, 2);
      cv::add(cycle[static_cast<std::size_t>(k % kCycle)], noise, grey, cv::noArray(), CV_8U);
      if (k % 300 >= 280) {
        const cv::Rect drape(0, 0, calibration.image_width * 2 / 5, calibration.image_height);
        cv::rectangle(grey, drape, cv::Scalar(20), cv::FILLED);
      }
      frame.grey = grey;
    }
    if (k == 5) tracker.Save("A");
    if (k % 2000 == 100) tracker.Save("P" + std::to_string((k / 2000) % 5));
    if (k > 5 && k % 1000 == 0) tracker.Target("A");
    if (k > 5 && k % 1000 == 500) tracker.Untarget();

    const auto t0 = std::chrono::steady_clock::now();
    const TrackerResult result = tracker.Process(frame);
    const double ms = std::chrono::duration<double, std::milli>(std::chrono::steady_clock::now() - t0).count();

    for (const CommandOutcome& outcome : result.commands) {
      if (!outcome.ok && failed_commands++ < 5) {
        std::printf("frame %ld: command failed: %s\n", k, outcome.message.c_str());
      }
    }
    if (window.frames == 0) window.first = k;
    ++window.frames;
    window.ms.push_back(ms);
    if (result.status == TrackStatus::kLost) ++window.lost;
    if (result.status == TrackStatus::kDegraded) ++window.degraded;
    if (result.loop_closed) ++window.loops;
    if (result.relocalized) ++window.relocalized;
    // Frame-to-frame motion against the truth's, split by status: an ok frame's step must be right (the safety
    // rule), a degraded frame's may be a held or predicted pose. Frames fixed against a stored view (loop_inliers
    // > 0) and frames of a relocalization, loop closure or graph update are corrections: their step is counted apart.
    if (result.status != TrackStatus::kLost && previous_ok && !result.relocalized && !result.loop_closed &&
        !result.graph_optimized && result.mode == LocalizationMode::kRelative) {
      const double step_mm = (result.T_world_base.translation_mm() - previous.translation_mm()).norm();
      const SE2 true_step = TruePose(k - 1).inverse() * TruePose(k);
      const SE2 step = previous.inverse() * result.T_world_base;
      const double error_mm = (true_step.inverse() * step).translation_mm().norm();
      if (result.loop_inliers > 0) {
        max_fix_step_mm = std::max(max_fix_step_mm, step_mm);
      } else if (result.status == TrackStatus::kOk) {
        if (error_mm > max_ok_error_mm) max_ok_error_frame = k;
        max_ok_error_mm = std::max(max_ok_error_mm, error_mm);
      } else {
        max_degraded_error_mm = std::max(max_degraded_error_mm, error_mm);
      }
    }
    previous = result.T_world_base;
    previous_ok = result.status != TrackStatus::kLost;
    if (window.frames == window_size || k == frames - 1) {
      const double rss = RssMiB();
      PrintWindow(window, rss);
      if (first_window.frames == 0) {
        first_window = window;
        first_rss = rss;
      }
      last_window = window;
      total_lost += window.lost;
      total_loops += window.loops;
      total_reloc += window.relocalized;
      window = Window();
    }
  }
  auto mean = [](const std::vector<double>& v) {
    double sum = 0.0;
    for (double x : v) sum += x;
    return v.empty() ? 0.0 : sum / static_cast<double>(v.size());
  };
  std::printf("start: %.1f MiB; end: %.1f MiB; per-frame mean %.3f ms in the first %ld frames, %.3f ms in the last "
              "%ld; lost frames %ld, loop closures %ld, relocalizations %ld, saved positions %zu, failed commands %ld, "
              "largest step error against the truth on ok frames %.2f mm (frame %ld), on degraded frames %.2f mm, largest "
              "step on a loop fix %.2f mm\n",
              first_rss, RssMiB(), mean(first_window.ms), first_window.frames, mean(last_window.ms), last_window.frames,
              total_lost, total_loops, total_reloc, tracker.saved_positions().size(), failed_commands, max_ok_error_mm,
              max_ok_error_frame, max_degraded_error_mm, max_fix_step_mm);
  return 0;
}
