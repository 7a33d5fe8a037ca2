// LoopCloser per-frame cost by frame kind (issue #8: "loop closure and relocalization frames no slower than 2x a
// relative frame"), on one core, thread CPU time.
//
// Part 1, real features: the simulator renders a drive at 1288x964 and at 644x482 (thesis camera): out 200 mm and
// back (keyframes, a loop closure, a pose-graph solve), a dwell on the saved start "A" while targeted (absolute
// fixes), 3 black frames (lost) and the dwell again (relocalization), then out again over mapped floor. The
// FrameTracker runs --repeats times over the frames (a fresh tracker each time, identical results): each frame's
// Track time (thread CPU and wall) is the median of the runs, its features and relative pose the first run's; the
// LoopCloser then replays them --repeats times from a fresh state, and each frame's LoopCloser::Process time is
// filed under what the frame did. A second table gives the whole frame on the caller's thread (Track + Process) per
// kind and its ratio to the median ordinary relative frame (issue #8: loop closure and relocalization frames no
// slower than 2x a relative frame).
//
// Part 2, map size: a procedural floor (features on a jittered lattice, descriptors hashed from the lattice cell:
// unbounded, no storage) and a square loop of N keyframes (21 mm apart) with a drifting odometry; the frame that
// closes the loop starts the pose-graph solve over the whole chain. For N = 100, 1000, 10000, 11000 and three
// application policies: the closing frame's cost, the solver's time, the frames until the result is applied, the
// applying frame's cost and the slowest frame meanwhile; and the map's bytes per keyframe.
//
// Usage: bench_loop_closer [--repeats N] [--max-keyframes N] [--skip-render] [--cache DIR]
// (--cache: rendered frames are kept there as PNG for the next run; --max-keyframes below 100 skips part 2)
// Output: markdown tables, the first line of each "<!-- bench_loop -->".
#include "optix/frame_tracker.hpp"
#include "optix/loop_closer.hpp"
#include "optix/pose_accumulator.hpp"
#include "optix/sim/floor_texture.hpp"
#include "optix/sim/renderer.hpp"

#include <opencv2/imgcodecs.hpp>

#include "../tests/loop_test_floor.hpp"
#include "../tests/thesis_calibration.hpp"

#include <algorithm>
#include <array>
#include <chrono>
#include <cmath>
#include <cstdio>
#include <cstdlib>
#include <cstring>
#include <fstream>
#include <map>
#include <random>
#include <string>
#include <thread>
#include <time.h>
#include <vector>

using namespace optix;

namespace {

double ThreadCpuMs() {
  timespec ts{};
  clock_gettime(CLOCK_THREAD_CPUTIME_ID, &ts);
  return ts.tv_sec * 1e3 + ts.tv_nsec * 1e-6;
}

double Quantile(std::vector<double> v, double p) {
  if (v.empty()) return 0.0;
  std::sort(v.begin(), v.end());
  return v[std::min(v.size() - 1, static_cast<std::size_t>(p * (v.size() - 1) + 0.5))];
}

// ---------------------------------------------------------------- Part 1: rendered drive, real features

struct RecordedFrame {
  FrameFeatures features;
  SE2 T_odom_base;
  TrackStatus status = TrackStatus::kOk;
  TrackPath path = TrackPath::kNone;  // the FrameTracker's path this frame (direct / features)
  TrackTiming timing;                 // the FrameTracker's stage times this frame (wall ms)
  bool keyframe_switched = false;     // the FrameTracker took this frame as its new keyframe
  TimestampNs t_ns = 0;
  std::string command;  // applied after the frame: "save", "target"
};

SE2 DrivePose(int k, bool* black) {
  *black = false;
  constexpr double kStep = 4.0;  // mm per frame (120 mm/s at 30 fps)
  if (k <= 50) return SE2(kStep * k, 0.0, 0.0);
  if (k <= 100) return SE2(kStep * (100 - k), 0.0, 0.0);
  if (k < 110) return SE2(0.0, 0.0, 0.0);
  if (k < 113) {
    *black = true;
    return SE2(0.0, 0.0, 0.0);
  }
  if (k < 123) return SE2(0.0, 0.0, 0.0);
  return SE2(kStep * (k - 122), 0.0, 0.0);
}
constexpr int kDriveFrames = 150;

CameraCalibration HalfResolution(const CameraCalibration& full) {
  CameraCalibration c = full;
  c.image_width = full.image_width / 2;
  c.image_height = full.image_height / 2;
  c.camera_matrix(0, 0) *= 0.5;
  c.camera_matrix(1, 1) *= 0.5;
  c.camera_matrix(0, 2) = (full.camera_matrix(0, 2) + 0.5) * 0.5 - 0.5;
  c.camera_matrix(1, 2) = (full.camera_matrix(1, 2) + 0.5) * 0.5 - 0.5;
  return c;
}

double WallMs() {
  return std::chrono::duration<double, std::milli>(std::chrono::steady_clock::now().time_since_epoch()).count();
}

// track_ms / track_wall_ms: FrameTracker::Track's thread CPU and wall time of each frame, the median over
// `repeats` runs of a fresh tracker on the same frames (the runs' results are identical: the first run's are kept).
// cache_dir (may be empty): rendered frames are read from / written to it as PNG (rendering dominates the run).
std::vector<RecordedFrame> RecordDrive(const CameraCalibration& calibration, const std::string& cache_dir, int repeats,
                                       std::vector<double>* track_ms, std::vector<double>* track_wall_ms) {
  sim::TextureOptions texture_options;
  texture_options.kind = sim::TextureKind::kTerrazzo;
  texture_options.seed = 11;
  const auto texture = sim::MakeFloorTexture(texture_options);
  sim::RenderOptions render;
  render.supersampling = 1;
  render.max_time_samples = 1;
  std::vector<cv::Mat> images;
  for (int k = 0; k < kDriveFrames; ++k) {
    bool black = false;
    const SE2 T_world_cam = DrivePose(k, &black) * calibration.T_base_cam;
    cv::Mat image;
    const std::string cached = cache_dir.empty() ? std::string()
                                                 : cache_dir + "/loop_drive_" + std::to_string(calibration.image_width) +
                                                       "_" + std::to_string(k) + ".png";
    if (black) {
      image = cv::Mat::zeros(calibration.image_height, calibration.image_width, CV_8U);
    } else {
      if (!cached.empty() && std::ifstream(cached).good()) image = cv::imread(cached, cv::IMREAD_GRAYSCALE);
      if (image.empty()) {
        image = sim::RenderFrame(*texture, calibration, T_world_cam, T_world_cam, render, 500 + k);
        if (!cached.empty()) cv::imwrite(cached, image);
      }
    }
    images.push_back(image);
  }
  std::vector<std::vector<double>> cpu(kDriveFrames), wall(kDriveFrames);
  std::vector<RecordedFrame> frames;
  for (int r = 0; r < repeats; ++r) {
    FrameTracker tracker(calibration, FrameTrackerOptions());
    PoseAccumulatorOptions accumulator_options;
    accumulator_options.T_base_cam = calibration.T_base_cam;
    PoseAccumulator accumulator(accumulator_options);
    for (int k = 0; k < kDriveFrames; ++k) {
      const TimestampNs t_ns = static_cast<TimestampNs>(k) * 33333333LL;
      const double start = ThreadCpuMs(), wall_start = WallMs();
      const TrackResult track = tracker.Track(images[k], t_ns);
      cpu[k].push_back(ThreadCpuMs() - start);
      wall[k].push_back(WallMs() - wall_start);
      if (r > 0) continue;
      if (track.status != TrackStatus::kLost) accumulator.AddCameraMotion(track.T_prev_cur);
      RecordedFrame f;
      f.features = tracker.current_features();
      f.features.descriptors = f.features.descriptors.clone();
      f.T_odom_base = accumulator.T_world_base();
      f.status = track.status;
      f.path = track.timing.path;
      f.timing = track.timing;
      f.keyframe_switched = track.keyframe_changed;
      f.t_ns = t_ns;
      if (k == 2) f.command = "save";
      if (k == 60) f.command = "target";
      frames.push_back(std::move(f));
    }
  }
  for (int k = 0; k < kDriveFrames; ++k) {
    track_ms->push_back(Quantile(cpu[k], 0.5));
    track_wall_ms->push_back(Quantile(wall[k], 0.5));
  }
  return frames;
}

const char* const kKinds[] = {"ordinary (relative)",      "loop check",
                              "keyframe insertion",       "absolute fix",
                              "loop closure, no solve",   "loop closure, graph solve started",
                              "graph result applied",     "relocalization (found)",
                              "relocalization (not yet)", "lost"};
constexpr int kNumKinds = sizeof(kKinds) / sizeof(kKinds[0]);

// Per frame kind: LoopCloser::Process thread CPU ms, and the whole frame on the caller's thread (Track + Process),
// thread CPU and wall ms.
struct KindTimes {
  std::vector<double> closer_ms, frame_cpu_ms, frame_wall_ms;
  std::vector<double> feature_path_cpu_ms, feature_path_wall_ms;  // ordinary frames only: those on the feature path
  std::vector<std::size_t> frames;  // the drive's frames of this kind (first replay)
};

void ReplayDrive(const CameraCalibration& calibration, const std::vector<RecordedFrame>& frames,
                 const std::vector<double>& track_ms, const std::vector<double>& track_wall_ms, int repeats,
                 std::vector<KindTimes>* by_kind) {
  by_kind->assign(kNumKinds, {});
  for (int r = 0; r < repeats; ++r) {
    LoopCloser closer(calibration, LoopCloserOptions());
    for (std::size_t i = 0; i < frames.size(); ++i) {
      const RecordedFrame& f = frames[i];
      const std::size_t map_before = closer.map().size();
      const double start = ThreadCpuMs(), wall_start = WallMs();
      const LoopCloserResult result = closer.Process(f.features, f.T_odom_base, f.status, f.t_ns);
      const double ms = ThreadCpuMs() - start, wall_ms = WallMs() - wall_start;
      int kind = 0;
      if (result.relocalized) kind = 7;
      else if (!result.localized && f.features.size() >= 30) kind = 8;
      else if (f.status == TrackStatus::kLost) kind = 9;
      else if (result.graph_optimized) kind = 6;
      else if (result.graph_solve_started) kind = 5;
      else if (result.loop_closed) kind = 4;
      else if (result.mode == LocalizationMode::kAbsolute) kind = 3;
      else if (closer.map().size() > map_before) kind = 2;
      else if ((i + 1) % static_cast<std::size_t>(closer.options().loop_check_interval_frames) == 0) kind = 1;
      (*by_kind)[kind].closer_ms.push_back(ms);
      if (r == 0) (*by_kind)[kind].frames.push_back(i);
      (*by_kind)[kind].frame_cpu_ms.push_back(track_ms[i] + ms);
      (*by_kind)[kind].frame_wall_ms.push_back(track_wall_ms[i] + wall_ms);
      if (kind == 0 && f.path == TrackPath::kFeatures) {
        (*by_kind)[kind].feature_path_cpu_ms.push_back(track_ms[i] + ms);
        (*by_kind)[kind].feature_path_wall_ms.push_back(track_wall_ms[i] + wall_ms);
      }
      if (f.command == "save") closer.SavePosition("A");
      if (f.command == "target") closer.SetTarget("A");
    }
  }
}

// ---------------------------------------------------------------- Part 2: map size, procedural floor

std::uint64_t SplitMix(std::uint64_t x) {
  x += 0x9e3779b97f4a7c15ull;
  x = (x ^ (x >> 30)) * 0xbf58476d1ce4e5b9ull;
  x = (x ^ (x >> 27)) * 0x94d049bb133111ebull;
  return x ^ (x >> 31);
}

// Unbounded floor: one feature per lattice cell of pitch_mm, jittered, with a descriptor hashed from the cell.
FrameFeatures ProceduralView(const SE2& T_world_cam, std::uint64_t view_seed, double half_width_mm = 32.0,
                             double half_height_mm = 24.0, double pitch_mm = 2.2) {
  std::mt19937_64 rng(view_seed);
  std::normal_distribution<double> noise(0.0, 0.01);
  std::uniform_int_distribution<int> bit(0, 255);
  std::uniform_real_distribution<float> unit(0.0f, 1.0f);
  FrameFeatures f;
  const SE2 T_cam_world = T_world_cam.inverse();
  const double r = std::hypot(half_width_mm, half_height_mm);
  const Eigen::Vector2d c = T_world_cam.translation_mm();
  const long x0 = static_cast<long>(std::floor((c.x() - r) / pitch_mm)), x1 = static_cast<long>(std::floor((c.x() + r) / pitch_mm));
  const long y0 = static_cast<long>(std::floor((c.y() - r) / pitch_mm)), y1 = static_cast<long>(std::floor((c.y() + r) / pitch_mm));
  std::vector<std::array<std::uint64_t, 4>> rows;
  for (long cy = y0; cy <= y1; ++cy) {
    for (long cx = x0; cx <= x1; ++cx) {
      const std::uint64_t h = SplitMix(static_cast<std::uint64_t>(cx) * 0x100000001b3ull ^ static_cast<std::uint64_t>(cy));
      const Eigen::Vector2d p_world((cx + (h & 0xffff) / 65536.0) * pitch_mm, (cy + ((h >> 16) & 0xffff) / 65536.0) * pitch_mm);
      const Eigen::Vector2d p_cam = T_cam_world * p_world;
      if (std::abs(p_cam.x()) > half_width_mm || std::abs(p_cam.y()) > half_height_mm) continue;
      std::array<std::uint64_t, 4> d = {SplitMix(h + 1), SplitMix(h + 2), SplitMix(h + 3), SplitMix(h + 4)};
      for (int k = 0; k < 12; ++k) {
        const int b = bit(rng);
        d[b / 64] ^= 1ull << (b % 64);
      }
      rows.push_back(d);
      f.points_cam_mm.push_back(p_cam + Eigen::Vector2d(noise(rng), noise(rng)));
      f.keypoints_px.emplace_back(cv::Point2f(static_cast<float>(p_cam.x()), static_cast<float>(p_cam.y())), 31.0f, -1.0f,
                                  unit(rng));
    }
  }
  f.descriptors = cv::Mat(static_cast<int>(rows.size()), 32, CV_8U);
  for (std::size_t i = 0; i < rows.size(); ++i) std::memcpy(f.descriptors.ptr(static_cast<int>(i)), rows[i].data(), 32);
  return f;
}

struct LoopRun {
  std::size_t keyframes = 0, map_bytes = 0;
  double ordinary_median_ms = 0.0, insertion_median_ms = 0.0;
  double closing_frame_ms = 0.0;      // thread CPU of the frame that closed the loop (solve started or run there)
  double applied_frame_ms = 0.0;      // thread CPU of the frame that applied the solve
  double applied_frame_wall_ms = 0.0; // ... and its wall time (includes any wait for the solve)
  double max_after_wall_ms = 0.0;     // largest wall time of a frame between the closure and the application
  double solve_ms = 0.0;              // the solver's time (worker thread, or the closing frame at delay 0)
  int solve_frames = 0;               // frames from the closure to the application
  bool optimized = false;
  double error_after_mm = 0.0;
};

// A square loop of about n keyframes 21 mm apart; the odometry has a 0.02 % scale error and a yaw drift that puts
// the return about 5 mm off (whatever the loop size), so the closing frame must correct it with a graph solve.
// Frames after the closing one are paced at 30 fps (as a camera delivers them), so a solve on the worker thread
// has the time it would have; the run goes on until the solve is applied (or 400 frames).
LoopRun RunSquareLoop(int n, int graph_apply_delay_frames, int graph_apply_max_wait_frames) {
  const CameraCalibration calibration = test::TestCalibration();
  LoopCloserOptions options;
  options.graph_apply_delay_frames = graph_apply_delay_frames;
  options.graph_apply_max_wait_frames = graph_apply_max_wait_frames;
  options.max_keyframes = std::max(options.max_keyframes, n + 10);
  LoopCloser closer(calibration, options);
  const double step = 21.0;
  const int side = std::max(4, n / 4);
  const int total = 4 * side + 12 + 400;
  bool closed = false;
  int frames_after_applied = -1;
  const double yaw_drift_rad = 5.0 / (side * step) / (4.0 * side);
  SE2 truth, odom;
  LoopRun run;
  auto paced = std::chrono::steady_clock::now();
  std::vector<double> ordinary, insertion;
  for (int k = 0; k < total && frames_after_applied < 5; ++k) {
    const SE2 T_world_cam = truth * calibration.T_base_cam;
    const FrameFeatures view = ProceduralView(T_world_cam, 7000 + static_cast<std::uint64_t>(k));
    const std::size_t map_before = closer.map().size();
    if (closed) std::this_thread::sleep_until(paced);
    paced = std::chrono::steady_clock::now() + std::chrono::microseconds(33333);
    const auto wall_start = std::chrono::steady_clock::now();
    const double start = ThreadCpuMs();
    const LoopCloserResult r = closer.Process(view, odom, TrackStatus::kOk, static_cast<TimestampNs>(k) * 33333333LL);
    const double ms = ThreadCpuMs() - start;
    const double wall_ms = std::chrono::duration<double, std::milli>(std::chrono::steady_clock::now() - wall_start).count();
    if (frames_after_applied >= 0) ++frames_after_applied;
    if (r.loop_closed && k >= 4 * side && !closed) {
      closed = true;
      run.closing_frame_ms = ms;
    } else if (closed && !run.optimized) {
      run.max_after_wall_ms = std::max(run.max_after_wall_ms, wall_ms);
    }
    if (r.graph_optimized && !run.optimized) {
      run.optimized = true;
      frames_after_applied = 0;
      run.applied_frame_ms = ms;
      run.applied_frame_wall_ms = wall_ms;
      run.solve_ms = r.graph_solve_ms;
      run.solve_frames = r.graph_solve_frames;
      run.error_after_mm = (r.T_world_base.translation_mm() - truth.translation_mm()).norm();
    } else if (closer.map().size() > map_before) {
      insertion.push_back(ms);
    } else if (!closed) {
      ordinary.push_back(ms);
    }
    // Next pose: along the leg; a 90 degree turn at each corner.
    const SE2 motion = (k + 1) % side == 0 ? SE2(step, 0.0, kPi / 2.0) : SE2(step, 0.0, 0.0);
    truth = truth * motion;
    odom = odom * SE2(motion.x_mm() * 1.0002, motion.y_mm(), motion.yaw_rad() + yaw_drift_rad);
  }
  run.keyframes = closer.map().size();
  run.map_bytes = closer.map().MemoryBytes();
  run.ordinary_median_ms = Quantile(ordinary, 0.5);
  run.insertion_median_ms = Quantile(insertion, 0.5);
  return run;
}

// Resident set size, MiB (0 when /proc is unavailable).
double RssMiB() {
  std::FILE* status = std::fopen("/proc/self/status", "r");
  if (status == nullptr) return 0.0;
  char line[256];
  double kib = 0.0;
  while (std::fgets(line, sizeof(line), status) != nullptr)
    if (std::sscanf(line, "VmRSS: %lf", &kib) == 1) break;
  std::fclose(status);
  return kib / 1024.0;
}

// A 2-hour session's map: continuous driving over new floor (a straight line on the procedural floor, one keyframe
// per 20.5 mm) for travel_mm; prints the map's bytes and the process RSS growth.
void RunSessionMap(const char* label, double travel_mm) {
  const CameraCalibration calibration = test::TestCalibration();
  const double rss_before = RssMiB();
  LoopCloser closer(calibration, LoopCloserOptions());
  const double step = 20.5;
  const int frames = static_cast<int>(travel_mm / step) + 1;
  for (int k = 0; k < frames; ++k) {
    const SE2 pose(step * k, 0.0, 0.0);
    closer.Process(ProceduralView(pose * calibration.T_base_cam, 90000 + static_cast<std::uint64_t>(k)), pose,
                   TrackStatus::kOk, static_cast<TimestampNs>(k) * 33333333LL);
  }
  const std::size_t n = closer.map().size();
  std::printf("| %s | %.0f | %d | %zu | %.1f | %.0f | %.1f |\n", label, travel_mm / 1000.0, frames, n,
              closer.map().MemoryBytes() / 1048576.0, n ? static_cast<double>(closer.map().MemoryBytes()) / n : 0.0,
              RssMiB() - rss_before);
  std::fflush(stdout);
}

}  // namespace

int main(int argc, char** argv) {
  int repeats = 5, max_keyframes = 11000;
  bool skip_render = false;
  std::string cache_dir;
  for (int i = 1; i < argc; ++i) {
    if (std::strcmp(argv[i], "--repeats") == 0 && i + 1 < argc) {
      repeats = std::atoi(argv[++i]);
    } else if (std::strcmp(argv[i], "--max-keyframes") == 0 && i + 1 < argc) {
      max_keyframes = std::atoi(argv[++i]);
    } else if (std::strcmp(argv[i], "--skip-render") == 0) {
      skip_render = true;
    } else if (std::strcmp(argv[i], "--cache") == 0 && i + 1 < argc) {
      cache_dir = argv[++i];
    } else {
      std::fprintf(stderr, "usage: %s [--repeats N] [--max-keyframes N] [--skip-render] [--cache DIR]\n", argv[0]);
      return 2;
    }
  }
  if (repeats < 1) {
    std::fprintf(stderr, "bench_loop_closer: --repeats must be >= 1\n");
    return 2;
  }

  if (!skip_render) {
    const CameraCalibration full = testing::ThesisCalibration();
    const CameraCalibration calibrations[] = {full, HalfResolution(full)};
    std::vector<std::vector<KindTimes>> results;
    std::vector<std::vector<double>> track_ms(2), track_wall_ms(2);
    std::vector<double> features(2);
    std::vector<std::string> relocalization_breakdown;
    for (int c = 0; c < 2; ++c) {
      std::fprintf(stderr, "rendering and tracking %d frames at %dx%d...\n", kDriveFrames, calibrations[c].image_width,
                   calibrations[c].image_height);
      const std::vector<RecordedFrame> frames = RecordDrive(calibrations[c], cache_dir, repeats, &track_ms[c], &track_wall_ms[c]);
      std::vector<double> counts;
      for (const RecordedFrame& f : frames)
        if (f.status != TrackStatus::kLost) counts.push_back(static_cast<double>(f.features.size()));
      features[c] = Quantile(counts, 0.5);
      std::vector<KindTimes> by_kind;
      ReplayDrive(calibrations[c], frames, track_ms[c], track_wall_ms[c], repeats, &by_kind);
      results.push_back(by_kind);
      // Where a relocalization frame's time goes: the FrameTracker's stages on it (wall ms, the first run's).
      std::string line = std::to_string(calibrations[c].image_width) + "x" + std::to_string(calibrations[c].image_height) + ":";
      for (std::size_t i : by_kind[7].frames) {
        const TrackTiming& t = frames[i].timing;
        char cell[256];
        std::snprintf(cell, sizeof(cell),
                      " frame %zu: Track %.2f = detect %.2f + match %.2f + fit %.2f + photometric %.2f + keyframe %.2f + "
                      "rest %.2f%s;",
                      i, t.total_ms, t.detect_ms, t.match_ms, t.fit_ms, t.photometric_ms, t.keyframe_ms,
                      t.total_ms - t.detect_ms - t.match_ms - t.fit_ms - t.photometric_ms - t.keyframe_ms,
                      frames[i].keyframe_switched ? " (keyframe switch)" : "");
        line += cell;
      }
      relocalization_breakdown.push_back(line);
    }
    std::printf("<!-- bench_loop -->\n");
    std::printf("LoopCloser::Process per frame kind, thread CPU ms (median / max, count over %d replays of a %d-frame "
                "drive); features per frame: %.0f at 1288x964, %.0f at 644x482\n\n",
                repeats, kDriveFrames, features[0], features[1]);
    std::printf("| frame kind | 1288x964 median | max | n | 644x482 median | max | n |\n|---|---:|---:|---:|---:|---:|---:|\n");
    std::printf("| FrameTracker::Track (the relative frame, for scale) | %.2f | %.2f | %zu | %.2f | %.2f | %zu |\n",
                Quantile(track_ms[0], 0.5), Quantile(track_ms[0], 1.0), track_ms[0].size(), Quantile(track_ms[1], 0.5),
                Quantile(track_ms[1], 1.0), track_ms[1].size());
    for (int k = 0; k < kNumKinds; ++k) {
      const std::vector<double>& a = results[0][k].closer_ms;
      const std::vector<double>& b = results[1][k].closer_ms;
      std::printf("| %s | %.3f | %.3f | %zu | %.3f | %.3f | %zu |\n", kKinds[k], Quantile(a, 0.5), Quantile(a, 1.0),
                  a.size(), Quantile(b, 0.5), Quantile(b, 1.0), b.size());
    }
    // Issue #8: "loop closure and relocalization frames no slower than 2x a relative frame". The whole frame on the
    // caller's thread (FrameTracker::Track + LoopCloser::Process) of each kind against the median of the ordinary
    // relative frames, thread CPU and wall.
    for (int clock = 0; clock < 2; ++clock) {
      std::printf("\n<!-- bench_loop -->\n");
      std::printf("Whole frame on the caller's thread (Track + Process), %s ms, and its ratio to the median ordinary "
                  "relative frame (target <= 2.0)\n\n",
                  clock == 0 ? "thread CPU" : "wall");
      double reference[2];
      for (int c = 0; c < 2; ++c)
        reference[c] = Quantile(clock == 0 ? results[c][0].frame_cpu_ms : results[c][0].frame_wall_ms, 0.5);
      // For scale: the ordinary relative frames' mean (the periodic and keyframe-switch feature-path frames
      // included) and the median of those on the FrameTracker's feature path (a relocalization needs features).
      for (int c = 0; c < 2; ++c) {
        const std::vector<double>& all = clock == 0 ? results[c][0].frame_cpu_ms : results[c][0].frame_wall_ms;
        const std::vector<double>& feat =
            clock == 0 ? results[c][0].feature_path_cpu_ms : results[c][0].feature_path_wall_ms;
        double mean = 0.0;
        for (double v : all) mean += v / static_cast<double>(all.size());
        std::printf("%s: ordinary relative frame median %.2f ms, mean %.2f ms (x%.2f); on the feature path (n %zu) median "
                    "%.2f ms (x%.2f)\n",
                    c == 0 ? "1288x964" : "644x482", reference[c], mean, mean / reference[c], feat.size(),
                    Quantile(feat, 0.5), Quantile(feat, 0.5) / reference[c]);
      }
      std::printf("\n");
      std::printf("| frame kind | 1288x964 median | max | ratio median | ratio max | 644x482 median | max | ratio median "
                  "| ratio max |\n|---|---:|---:|---:|---:|---:|---:|---:|---:|\n");
      for (int k = 0; k < kNumKinds; ++k) {
        std::printf("| %s |", kKinds[k]);
        for (int c = 0; c < 2; ++c) {
          const std::vector<double>& v = clock == 0 ? results[c][k].frame_cpu_ms : results[c][k].frame_wall_ms;
          if (v.empty() || reference[c] <= 0.0) {
            std::printf(" - | - | - | - |");
            continue;
          }
          std::printf(" %.2f | %.2f | %.2f | %.2f |", Quantile(v, 0.5), Quantile(v, 1.0), Quantile(v, 0.5) / reference[c],
                      Quantile(v, 1.0) / reference[c]);
        }
        std::printf("\n");
      }
    }
    std::printf("\nRelocalization frames, FrameTracker::Track stages (wall ms, TrackResult::timing; the rest of the "
                "frame is LoopCloser::Process, table above):\n");
    for (const std::string& line : relocalization_breakdown) std::printf("- %s\n", line.c_str());
    std::printf("\n");
    std::fflush(stdout);
  }

  if (max_keyframes < 100) return 0;
  std::printf("<!-- bench_loop -->\n");
  std::printf("Pose-graph loop closure against map size (procedural floor, square loop, 640x480 test camera), ms\n\n");
  std::printf("Policies: delay 0 is the solve in the closing frame; delay 15 / max wait 0 is the solve on the worker "
              "thread with the 15th frame waiting for it (deterministic, the session-2 default); delay 15 / max wait "
              "300 (the default) applies it in the first frame from the 15th that finds it finished, never waiting. "
              "Frames after the closure paced at 30 fps. solve ms: the solver's time (worker thread); frames: closure "
              "to application; max frame wall ms: the slowest frame between closure and application.\n\n");
  std::printf("| keyframes | map MiB | bytes per keyframe | ordinary frame median | keyframe insertion median | "
              "delay / max wait | closing frame CPU ms | solve ms | frames | applying frame CPU ms | applying frame "
              "wall ms | max frame wall ms meanwhile | solved | pose error after mm |\n"
              "|---:|---:|---:|---:|---:|---|---:|---:|---:|---:|---:|---:|---|---:|\n");
  const std::pair<int, int> policies[] = {{0, 0}, {15, 0}, {15, LoopCloserOptions().graph_apply_max_wait_frames}};
  for (int n : {100, 1000, 10000, 11000}) {
    if (n > max_keyframes) break;
    for (const auto& [delay, max_wait] : policies) {
      const LoopRun run = RunSquareLoop(n, delay, max_wait);
      std::printf("| %zu | %.1f | %.0f | %.3f | %.3f | %d / %d | %.2f | %.1f | %d | %.2f | %.2f | %.2f | %s | %.3f |\n",
                  run.keyframes, run.map_bytes / 1048576.0,
                  run.keyframes ? static_cast<double>(run.map_bytes) / run.keyframes : 0.0, run.ordinary_median_ms,
                  run.insertion_median_ms, delay, max_wait, run.closing_frame_ms, run.solve_ms, run.solve_frames,
                  run.applied_frame_ms, run.applied_frame_wall_ms, run.max_after_wall_ms, run.optimized ? "yes" : "no",
                  run.error_after_mm);
      std::fflush(stdout);
    }
  }

  if (max_keyframes < 100) return 0;
  std::printf("\n<!-- bench_loop -->\n");
  std::printf("Map memory of a 2-hour session (keyframes every 20 mm of new floor, %d features each; "
              "LoopCloserOptions::max_keyframes = %d)\n\n",
              LoopCloserOptions().keyframe_max_features, LoopCloserOptions().max_keyframes);
  std::printf("| session | travel m | frames | keyframes | map MiB | bytes per keyframe | RSS growth MiB |\n"
              "|---|---:|---:|---:|---:|---:|---:|\n");
  RunSessionMap("moving 5 % of 2 h at 40 mm/s", 0.05 * 7200.0 * 40.0);
  if (max_keyframes >= 10000) RunSessionMap("moving all of 2 h at 40 mm/s, never over mapped floor", 7200.0 * 40.0);
  return 0;
}
