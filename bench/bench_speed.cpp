// bench_speed: FrameTracker speed, optix mode against the thesis baseline, in one run (issue 8, issue 7 "Speed").
//
// For each image size it renders a simulator sequence into memory first (optix_sim: a thesis motion pattern at a
// C-arm's speed, realistic disturbances, motion blur), then times, on exactly those frames and for both modes:
//   - single thread: per frame Track (optix: rectified straight into half resolution, full resolution only for
//     feature-path frames) or Rectify (remap) into a reused buffer + TrackRectified (thesis), PoseAccumulator and the
//     LoopCloser's per-frame Process on the tracker's output; per-stage milliseconds from TrackResult::timing;
//   - pipelined on two threads: a rectify thread hands frames to a track thread (tracker + loop closer) through a
//     ring of three buffers (offline: no frame is dropped, the rectify thread waits for a free buffer); optix:
//     FrameTracker::PrepareHalf on the rectify thread (half-resolution rectification and the photometric pyramid
//     on it), TrackHalf on the track thread (bit-identical to Track).
// Frame-to-pose latency is remap + track (single thread: the processing time of the frame; pipelined: from the
// start of its remap to its pose, queueing included). frames/s counts remap + track, not the loop closer, whose
// time is listed separately. "CPU" columns use the thread CPU clock, which a loaded machine does not inflate.
//
// OpenCV threading: cv::setNumThreads(1) for every measurement. The pipeline's own two threads already occupy both
// cores, OpenCV's pool would only oversubscribe them, and single-thread figures must really use one core.
//
// Usage: bench_speed [--frames N] [--speed MM_S] [--fps F] [--sizes "1288x964 644x482"] [--pattern NAME]
//                    [--modes "optix thesis every-frame"] [--cache DIR] [--deferred L] [--dump FILE]
// Defaults: 90 frames per size, the thesis "oblique" pattern at 150 mm/s, 30 fps (about 2 minutes on 2 cores).
// --modes: which runs to time (every-frame: optix with direct_tracking off). --cache DIR: rendered frames are
// written there as PNG (lossless) on the first run and read back on later runs with the same arguments (rendering
// is most of the benchmark's time; the frames are identical either way). --deferred L: optix runs with
// FrameTrackerOptions::deferred_keyframe_frames = L (default 0, the library default: synchronous switches); the
// pipelined run then does the deferred switches' work on the tracker's keyframe worker. --dump FILE: one line per
// frame of each single-thread run (status, path, motions, floor estimates, accumulated pose; numbers at %.17g), to
// show that a speed change leaves every result bit-identical (diff two builds' files).
#include "thesis_camera.hpp"
#include "optix/frame_tracker.hpp"
#include "optix/loop_closer.hpp"
#include "optix/pose_accumulator.hpp"
#include "optix/sim/disturbances.hpp"
#include "optix/sim/floor_texture.hpp"
#include "optix/sim/renderer.hpp"
#include "optix/sim/trajectory.hpp"

#include <opencv2/core.hpp>
#include <opencv2/imgcodecs.hpp>

#include <algorithm>
#include <chrono>
#include <condition_variable>
#include <cstdio>
#include <cstdlib>
#include <ctime>
#include <filesystem>
#include <fstream>
#include <iostream>
#include <mutex>
#include <sstream>
#include <stdexcept>
#include <string>
#include <thread>
#include <vector>

using namespace optix;

namespace {

struct Args {
  int frames = 90;
  double speed_mm_s = 150.0;
  double fps = 30.0;
  std::vector<std::pair<int, int>> sizes = {{1288, 964}, {644, 482}};
  std::string pattern = "oblique";
  bool optix = true, thesis = true, every_frame = true;
  std::string cache_dir;
  int deferred_frames = 0;  // FrameTrackerOptions::deferred_keyframe_frames of the optix runs
  std::string dump_path;     // per-frame results of the single-thread runs (%.17g), empty: none
};

bool Parse(int argc, char** argv, Args* args) {
  for (int i = 1; i < argc; ++i) {
    const std::string flag = argv[i];
    if (flag == "-h" || flag == "--help") return false;
    if (i + 1 >= argc) {
      std::cerr << "bench_speed: " << flag << " needs a value\n";
      return false;
    }
    const std::string value = argv[++i];
    if (flag == "--frames") {
      args->frames = std::atoi(value.c_str());
    } else if (flag == "--speed") {
      args->speed_mm_s = std::atof(value.c_str());
    } else if (flag == "--fps") {
      args->fps = std::atof(value.c_str());
    } else if (flag == "--pattern") {
      args->pattern = value;
    } else if (flag == "--cache") {
      args->cache_dir = value;
    } else if (flag == "--deferred") {
      args->deferred_frames = std::atoi(value.c_str());
    } else if (flag == "--dump") {
      args->dump_path = value;
    } else if (flag == "--modes") {
      args->optix = args->thesis = args->every_frame = false;
      std::istringstream in(value);
      for (std::string word; in >> word;) {
        if (word == "optix") {
          args->optix = true;
        } else if (word == "thesis") {
          args->thesis = true;
        } else if (word == "every-frame") {
          args->every_frame = true;
        } else {
          std::cerr << "bench_speed: --modes wants words from \"optix thesis every-frame\"\n";
          return false;
        }
      }
    } else if (flag == "--sizes") {
      args->sizes.clear();
      std::istringstream in(value);
      for (std::string word; in >> word;) {
        int w = 0, h = 0;
        if (std::sscanf(word.c_str(), "%dx%d", &w, &h) != 2 || w < 64 || h < 48) {
          std::cerr << "bench_speed: --sizes wants WxH words, e.g. \"1288x964 644x482\"\n";
          return false;
        }
        args->sizes.emplace_back(w, h);
      }
    } else {
      std::cerr << "bench_speed: unknown flag " << flag << "\n";
      return false;
    }
  }
  if (args->frames < 10 || !(args->speed_mm_s > 0.0) || !(args->fps > 0.0) || args->sizes.empty()) {
    std::cerr << "bench_speed: --frames must be >= 10, --speed and --fps positive, --sizes non-empty\n";
    return false;
  }
  return true;
}


std::string CpuModel() {
  std::ifstream in("/proc/cpuinfo");
  for (std::string line; std::getline(in, line);) {
    if (line.rfind("model name", 0) == 0) {
      const std::size_t colon = line.find(':');
      if (colon != std::string::npos) return line.substr(line.find_first_not_of(' ', colon + 1));
    }
  }
  return "unknown CPU";
}

double ThreadCpuSeconds() {
  timespec ts{};
  clock_gettime(CLOCK_THREAD_CPUTIME_ID, &ts);
  return ts.tv_sec + 1e-9 * ts.tv_nsec;
}

double Seconds(std::chrono::steady_clock::time_point a, std::chrono::steady_clock::time_point b) {
  return std::chrono::duration<double>(b - a).count();
}

double Percentile(std::vector<double> values, double q) {
  if (values.empty()) return 0.0;
  std::sort(values.begin(), values.end());
  const std::size_t i = std::min(values.size() - 1, static_cast<std::size_t>(q * (values.size() - 1) + 0.5));
  return values[i];
}

// A table cell "n, median / max" of per-frame times (ms), "0" when there are none.
std::string CountMedianMax(const std::vector<double>& v) {
  if (v.empty()) return "0";
  char b[64];
  std::snprintf(b, sizeof(b), "%zu, %.2f / %.2f", v.size(), Percentile(v, 0.5), Percentile(v, 1.0));
  return b;
}

struct Sequence {
  CameraCalibration calibration;
  std::vector<cv::Mat> frames;
  std::vector<SE2> truth;  // base poses in the world
  std::vector<TimestampNs> t_ns;
};

Sequence Render(const Args& args, int width, int height) {
  const CameraCalibration nominal = bench::ThesisCamera(width, height, bench::MildBarrelDistortion());
  sim::TrajectoryOptions to;
  if (!sim::ParseTrajectoryKind(args.pattern, &to.kind)) throw std::invalid_argument("unknown pattern " + args.pattern);
  to.speed_mm_s = args.speed_mm_s;
  to.acceleration_mm_s2 = 500.0;
  to.yaw_rate_deg_s = 20.0;
  to.length_mm = 600.0;
  to.region_mm = 600.0;
  to.rotation_deg = 30.0;
  to.repetitions = 1;
  to.dwell_s = 0.2;
  to.events = false;
  const sim::Trajectory trajectory = sim::MakeTrajectory(to);
  std::vector<Eigen::Vector2d> path;
  for (int k = 0; k < args.frames; ++k)
    path.push_back((trajectory.PoseAt(k / args.fps) * nominal.T_base_cam).translation_mm());
  sim::TextureOptions tex_options;
  tex_options.kind = sim::TextureKind::kTerrazzo;
  tex_options.seed = 11;
  const auto texture = sim::MakeFloorTexture(tex_options);
  // "realistic" of bench_drift: floor wave, static tilt (calibrated) and wobble (not), 3 ms motion blur, flicker,
  // two specular hot spots, sensor noise.
  sim::DisturbanceOptions dist_options;
  dist_options.floor.wave_amplitude_mm = 0.8;
  dist_options.tilt.static_tilt_deg = 0.7;
  dist_options.tilt.wobble_amplitude_deg = 0.15;
  dist_options.lighting.flicker_amplitude = 0.05;
  dist_options.lighting.hot_spots = 2;
  const double exposure_s = 0.003;
  const sim::Disturbances disturbances(dist_options, nominal, path, *texture);
  Sequence seq;
  seq.calibration = disturbances.static_calibration();
  sim::RenderOptions render;
  render.threads = std::max(1u, std::thread::hardware_concurrency());
  // Rendering is not what is measured: one spatial sample per pixel and two time samples keep the rendering of the
  // whole run to about a minute on 2 cores (the texture, blur and disturbances are still there).
  render.supersampling = 1;
  render.max_time_samples = 2;
  // Frame cache: one folder per argument set, frame_NNNN.png.
  std::string cache;
  if (!args.cache_dir.empty()) {
    char name[160];
    std::snprintf(name, sizeof(name), "/bench_speed_%dx%d_%s_%d_%.3f_%.3f", width, height, args.pattern.c_str(),
                  args.frames, args.speed_mm_s, args.fps);
    cache = args.cache_dir + name;
    std::filesystem::create_directories(cache);
  }
  for (int k = 0; k < args.frames; ++k) {
    const double t_s = k / args.fps;
    const SE2 T_world_base = trajectory.PoseAt(t_s);
    char file[32];
    std::snprintf(file, sizeof(file), "/frame_%04d.png", k);
    if (!cache.empty() && std::filesystem::exists(cache + file)) {
      cv::Mat cached = cv::imread(cache + file, cv::IMREAD_GRAYSCALE);
      if (cached.cols == width && cached.rows == height) {
        seq.frames.push_back(cached);
        seq.truth.push_back(T_world_base);
        seq.t_ns.push_back(static_cast<TimestampNs>(t_s * 1e9));
        continue;
      }
    }
    sim::RenderOptions frame_render = render;
    disturbances.ApplyTo(k, t_s, &frame_render);
    const SE2 start = trajectory.PoseAt(t_s - 0.5 * exposure_s) * seq.calibration.T_base_cam;
    const SE2 end = trajectory.PoseAt(t_s + 0.5 * exposure_s) * seq.calibration.T_base_cam;
    seq.frames.push_back(sim::RenderFrame(*texture, disturbances.CalibrationAt(T_world_base), start, end,
                                          frame_render, 1000 + static_cast<std::uint64_t>(k)));
    if (!cache.empty() && !cv::imwrite(cache + file, seq.frames.back()))
      throw std::runtime_error("cannot write " + cache + file);
    seq.truth.push_back(T_world_base);
    seq.t_ns.push_back(static_cast<TimestampNs>(t_s * 1e9));
  }
  return seq;
}

struct RunStats {
  // Sums over frames, ms.
  double remap = 0, detect = 0, match = 0, fit = 0, photometric = 0, keyframe = 0, track = 0;
  std::vector<double> loop_ms, latency_ms;
  // Single thread: thread CPU ms of remap + track per frame, by kind of frame.
  std::vector<double> cpu_direct_ms, cpu_features_ms, cpu_switch_ms;
  std::vector<double> cpu_frame_ms;  // all frames (the CPU frame-to-pose latency)
  // Pipelined: thread CPU ms per frame of the rectify stage (optix: PrepareHalf; thesis: Rectify) and of the track
  // stage's tracker call on direct frames (loop closer excluded).
  std::vector<double> cpu_stage1_ms, cpu_stage2_direct_ms;
  int frames = 0, direct = 0, lost = 0, keyframes = 0;
  double wall_s = 0.0, cpu_s = 0.0;  // remap + track only (single thread); whole run (pipelined)
  double worker_cpu_s = 0.0;  // pipelined: the tracker's keyframe worker (TrackTiming::keyframe_worker_cpu_ms)
  double final_error_mm = 0.0;
};

// Per-frame consumer shared by both runs: track one rectified frame, accumulate, loop closer.
struct Consumer {
  FrameTracker tracker;
  PoseAccumulator accumulator;
  LoopCloser closer;
  Consumer(const CameraCalibration& calibration, TrackerMode mode, bool direct, int deferred_frames,
           bool keyframe_worker)
      : tracker(calibration, [mode, direct, deferred_frames, keyframe_worker] {
          FrameTrackerOptions o;
          o.mode = mode;
          o.direct_tracking = direct;
          o.deferred_keyframe_frames = mode == TrackerMode::kOptix ? deferred_frames : 0;
          o.keyframe_worker = keyframe_worker;
          return o;
        }()),
        accumulator([&] {
          PoseAccumulatorOptions o;
          o.T_base_cam = calibration.T_base_cam;
          return o;
        }()),
        closer(calibration, LoopCloserOptions{}) {}

  // raw: the frame the image came from (optix mode: image is its half-resolution rectification, TrackHalf); null:
  // image is the full-resolution rectification (TrackRectified).
  void Track(const cv::Mat& image, const cv::Mat* raw, TimestampNs t_ns, RunStats* stats) {
    const double c0 = ThreadCpuSeconds();
    const TrackResult r = raw ? tracker.TrackHalf(*raw, image, t_ns) : tracker.TrackRectified(image, t_ns);
    if (r.timing.path == TrackPath::kDirect) stats->cpu_stage2_direct_ms.push_back(1e3 * (ThreadCpuSeconds() - c0));
    Record(r, t_ns, stats);
  }
  // Optix pipelined: frame prepared by FrameTracker::PrepareHalf on the rectify thread.
  void Track(FrameTracker::PreparedFrame* frame, const cv::Mat& raw, TimestampNs t_ns, RunStats* stats) {
    const double c0 = ThreadCpuSeconds();
    const TrackResult r = tracker.TrackHalf(raw, frame, t_ns);
    if (r.timing.path == TrackPath::kDirect) stats->cpu_stage2_direct_ms.push_back(1e3 * (ThreadCpuSeconds() - c0));
    Record(r, t_ns, stats);
  }
  void Record(const TrackResult& r, TimestampNs t_ns, RunStats* stats) {
    stats->detect += r.timing.detect_ms;
    stats->match += r.timing.match_ms;
    stats->fit += r.timing.fit_ms;
    stats->photometric += r.timing.photometric_ms;
    stats->keyframe += r.timing.keyframe_ms;
    stats->worker_cpu_s += 1e-3 * r.timing.keyframe_worker_cpu_ms;
    stats->track += r.timing.total_ms;
    ++stats->frames;
    if (r.timing.path == TrackPath::kDirect) ++stats->direct;
    if (r.status == TrackStatus::kLost) ++stats->lost;
    if (r.keyframe_changed) ++stats->keyframes;
    if (stats->frames > 1) accumulator.AddCameraMotion(r.T_prev_cur);
    const auto t0 = std::chrono::steady_clock::now();
    closer.Process(tracker.current_features(), accumulator.T_world_base(), r.status, t_ns);
    stats->loop_ms.push_back(1e3 * Seconds(t0, std::chrono::steady_clock::now()));
  }

  double FinalErrorMm(const Sequence& seq) const {
    const SE2 truth = seq.truth.front().inverse() * seq.truth.back();
    return (truth.inverse() * accumulator.T_world_base()).translation_mm().norm();
  }
};

// One line per frame of a single-thread run, every number at %.17g, so two builds can be compared bit for bit.
void DumpFrame(std::FILE* out, const char* run, std::size_t k, const TrackResult& r, const SE2& T_world_base) {
  std::fprintf(out, "%s %zu status %d path %d key %d in %d feat %d match %d prev %.17g %.17g %.17g key_cur %.17g %.17g "
               "%.17g rms %.17g res %.17g d %.17g n %.17g %.17g %.17g world %.17g %.17g %.17g\n",
               run, k, static_cast<int>(r.status), static_cast<int>(r.timing.path), r.keyframe_changed ? 1 : 0,
               r.num_inliers, r.num_features, r.num_matches, r.T_prev_cur.translation_mm().x(),
               r.T_prev_cur.translation_mm().y(), r.T_prev_cur.yaw_rad(), r.T_key_cur.translation_mm().x(),
               r.T_key_cur.translation_mm().y(), r.T_key_cur.yaw_rad(), r.photometric_rms, r.residual_mm,
               r.floor_distance_mm, r.floor_normal_cam.x(), r.floor_normal_cam.y(), r.floor_normal_cam.z(),
               T_world_base.translation_mm().x(), T_world_base.translation_mm().y(), T_world_base.yaw_rad());
}

RunStats RunSingle(const Sequence& seq, TrackerMode mode, int deferred_frames, bool direct = true,
                   std::FILE* dump = nullptr, const char* dump_run = "") {
  Consumer consumer(seq.calibration, mode, direct, deferred_frames, /*keyframe_worker=*/false);
  RunStats stats;
  cv::Mat rectified;
  for (std::size_t k = 0; k < seq.frames.size(); ++k) {
    const auto t0 = std::chrono::steady_clock::now();
    const double c0 = ThreadCpuSeconds();
    // The loop closer runs after the timed span (listed separately). Optix mode: FrameTracker::Track, which
    // rectifies straight into half resolution and at full resolution only for feature-path frames (its
    // timing.rectify_ms); thesis mode: Rectify into a reused buffer, then TrackRectified.
    TrackResult r;
    double remap_ms = 0.0;
    if (mode == TrackerMode::kOptix) {
      r = consumer.tracker.Track(seq.frames[k], seq.t_ns[k]);
      remap_ms = r.timing.rectify_ms;
    } else {
      consumer.tracker.Rectify(seq.frames[k], &rectified);
      remap_ms = 1e3 * Seconds(t0, std::chrono::steady_clock::now());
      r = consumer.tracker.TrackRectified(rectified, seq.t_ns[k]);
    }
    const auto t2 = std::chrono::steady_clock::now();
    const double c2 = ThreadCpuSeconds();
    stats.remap += remap_ms;
    stats.detect += r.timing.detect_ms;
    stats.match += r.timing.match_ms;
    stats.fit += r.timing.fit_ms;
    stats.photometric += r.timing.photometric_ms;
    stats.keyframe += r.timing.keyframe_ms;
    stats.track += 1e3 * Seconds(t0, t2) - remap_ms;
    stats.latency_ms.push_back(1e3 * Seconds(t0, t2));
    stats.wall_s += Seconds(t0, t2);
    stats.cpu_s += c2 - c0;
    (r.keyframe_changed ? stats.cpu_switch_ms
                        : r.timing.path == TrackPath::kDirect ? stats.cpu_direct_ms : stats.cpu_features_ms)
        .push_back(1e3 * (c2 - c0));
    stats.cpu_frame_ms.push_back(1e3 * (c2 - c0));
    ++stats.frames;
    if (r.timing.path == TrackPath::kDirect) ++stats.direct;
    if (r.status == TrackStatus::kLost) ++stats.lost;
    if (r.keyframe_changed) ++stats.keyframes;
    if (k > 0) consumer.accumulator.AddCameraMotion(r.T_prev_cur);
    if (dump) DumpFrame(dump, dump_run, k, r, consumer.accumulator.T_world_base());
    const auto t3 = std::chrono::steady_clock::now();
    consumer.closer.Process(consumer.tracker.current_features(), consumer.accumulator.T_world_base(), r.status,
                            seq.t_ns[k]);
    stats.loop_ms.push_back(1e3 * Seconds(t3, std::chrono::steady_clock::now()));
  }
  stats.final_error_mm = consumer.FinalErrorMm(seq);
  return stats;
}

RunStats RunPipelined(const Sequence& seq, TrackerMode mode, int deferred_frames) {
  // With deferred_frames > 0 the deferred keyframe switches' work runs on the tracker's worker thread
  // (FrameTrackerOptions::keyframe_worker; the same results as inline), its CPU time counted on the rectify
  // thread's core below. With 0 (the library default) every switch runs on the track thread.
  Consumer consumer(seq.calibration, mode, /*direct=*/true, deferred_frames, /*keyframe_worker=*/true);
  RunStats stats;
  constexpr int kSlots = 3;
  std::vector<cv::Mat> slots(kSlots);
  std::vector<std::chrono::steady_clock::time_point> started(seq.frames.size());
  std::mutex mutex;
  std::condition_variable changed;
  std::size_t produced = 0, consumed = 0;  // frames rectified / tracked
  const int n = static_cast<int>(seq.frames.size());
  const auto t_start = std::chrono::steady_clock::now();
  double producer_cpu = 0.0;
  // Optix mode: the rectify thread rectifies straight into half resolution and builds the frame's photometric
  // pyramid on it (FrameTracker::PrepareHalf), the track thread runs TrackHalf on it (full resolution only for
  // feature-path frames); thesis: Rectify, TrackRectified.
  const bool half = mode == TrackerMode::kOptix;
  std::vector<FrameTracker::PreparedFrame> prepared(kSlots);
  std::vector<double> stage1_ms;  // written by the producer, read after join
  std::thread producer([&] {
    const double c0 = ThreadCpuSeconds();
    for (int k = 0; k < n; ++k) {
      {
        std::unique_lock<std::mutex> lock(mutex);
        changed.wait(lock, [&] { return produced - consumed < static_cast<std::size_t>(kSlots); });
      }
      started[static_cast<std::size_t>(k)] = std::chrono::steady_clock::now();
      const double s0 = ThreadCpuSeconds();
      cv::Mat* slot = &slots[static_cast<std::size_t>(k % kSlots)];
      if (half) {
        consumer.tracker.PrepareHalf(seq.frames[static_cast<std::size_t>(k)],
                                     &prepared[static_cast<std::size_t>(k % kSlots)]);
      } else {
        consumer.tracker.Rectify(seq.frames[static_cast<std::size_t>(k)], slot);
      }
      stage1_ms.push_back(1e3 * (ThreadCpuSeconds() - s0));
      {
        std::lock_guard<std::mutex> lock(mutex);
        ++produced;
      }
      changed.notify_all();
    }
    producer_cpu = ThreadCpuSeconds() - c0;
  });
  const double c0 = ThreadCpuSeconds();
  for (int k = 0; k < n; ++k) {
    {
      std::unique_lock<std::mutex> lock(mutex);
      changed.wait(lock, [&] { return produced > static_cast<std::size_t>(k); });
    }
    if (half) {
      consumer.Track(&prepared[static_cast<std::size_t>(k % kSlots)], seq.frames[static_cast<std::size_t>(k)],
                     seq.t_ns[static_cast<std::size_t>(k)], &stats);
    } else {
      consumer.Track(slots[static_cast<std::size_t>(k % kSlots)], nullptr, seq.t_ns[static_cast<std::size_t>(k)],
                     &stats);
    }
    stats.latency_ms.push_back(1e3 * Seconds(started[static_cast<std::size_t>(k)], std::chrono::steady_clock::now()));
    {
      std::lock_guard<std::mutex> lock(mutex);
      ++consumed;
    }
    changed.notify_all();
  }
  const double consumer_cpu = ThreadCpuSeconds() - c0;
  producer.join();
  stats.cpu_stage1_ms = stage1_ms;
  stats.wall_s = Seconds(t_start, std::chrono::steady_clock::now());
  // The busier core bounds the throughput: the track thread, or the rectify thread plus the keyframe worker.
  stats.cpu_s = std::max(producer_cpu + stats.worker_cpu_s, consumer_cpu);
  stats.final_error_mm = consumer.FinalErrorMm(seq);
  return stats;
}

double Mean(double sum, int n) { return n > 0 ? sum / n : 0.0; }

}  // namespace

int main(int argc, char** argv) {
  Args args;
  if (!Parse(argc, argv, &args)) {
    std::cerr << "usage: bench_speed [--frames N] [--speed MM_S] [--fps F] [--sizes \"1288x964 644x482\"] "
                 "[--pattern NAME] [--modes \"optix thesis every-frame\"] [--cache DIR] [--deferred L] [--dump FILE]\n";
    return 2;
  }
  char date[64];
  const std::time_t now = std::time(nullptr);
  std::strftime(date, sizeof(date), "%Y-%m-%d %H:%M UTC", std::gmtime(&now));
  std::printf("# bench_speed: %s; %s, %u cores; %d frames per size, %s pattern at %.0f mm/s, %.0f fps, terrazzo, "
              "realistic disturbances (1x supersampling); OpenCV threads 1 (cv::setNumThreads), Release\n\n",
              date, CpuModel().c_str(), std::thread::hardware_concurrency(), args.frames, args.pattern.c_str(),
              args.speed_mm_s, args.fps);
  std::fflush(stdout);

  struct Row {
    std::string size;
    TrackerMode mode;
    RunStats single, pipelined;
    RunStats every_frame;  // optix only: direct_tracking off (features + dense refinement on every frame)
  };
  std::vector<Row> rows;
  std::FILE* dump = nullptr;
  if (!args.dump_path.empty() && !(dump = std::fopen(args.dump_path.c_str(), "w"))) {
    std::cerr << "bench_speed: cannot write " << args.dump_path << "\n";
    return 1;
  }
  for (const auto& [width, height] : args.sizes) {
    const auto r0 = std::chrono::steady_clock::now();
    const Sequence seq = Render(args, width, height);
    std::fprintf(stderr, "bench_speed: rendered %dx%d in %.1f s\n", width, height,
                 Seconds(r0, std::chrono::steady_clock::now()));
    cv::setNumThreads(1);
    for (TrackerMode mode : {TrackerMode::kOptix, TrackerMode::kThesis}) {
      if (!(mode == TrackerMode::kOptix ? args.optix : args.thesis)) continue;
      Row row;
      row.size = std::to_string(width) + "x" + std::to_string(height);
      row.mode = mode;
      const std::string run = row.size + (mode == TrackerMode::kOptix ? "_optix" : "_thesis");
      row.single = RunSingle(seq, mode, args.deferred_frames, /*direct=*/true, dump, run.c_str());
      row.pipelined = RunPipelined(seq, mode, args.deferred_frames);
      if (mode == TrackerMode::kOptix && args.every_frame)
        row.every_frame = RunSingle(seq, mode, args.deferred_frames, false);
      rows.push_back(std::move(row));
    }
    cv::setNumThreads(-1);
  }
  if (dump) std::fclose(dump);

  std::printf("<!-- bench_speed -->\n");
  std::printf("Per stage, single thread: mean ms per frame over all frames (a stage that runs on some frames only "
              "is averaged over all); loop closure: LoopCloser::Process per frame. \"direct_tracking off\": the same "
              "optix tracker running features and the dense refinement on every frame (the session-1 pipeline), for "
              "speed and final error on the same frames.\n\n");
  std::printf("| size | mode | direct frames | keyframes | lost | remap | detect | match | fit | photometric | "
              "keyframe | track | loop closure median / p99 | final error mm |\n");
  std::printf("|---|---|---:|---:|---:|---:|---:|---:|---:|---:|---:|---:|---:|---:|\n");
  for (const Row& row : rows) {
    const RunStats& s = row.single;
    std::printf("| %s | %s | %d %% | %d | %d | %.2f | %.2f | %.2f | %.2f | %.2f | %.2f | %.2f | %.2f / %.2f | %.2f |\n",
                row.size.c_str(), TrackerModeName(row.mode), s.frames ? 100 * s.direct / s.frames : 0, s.keyframes,
                s.lost, Mean(s.remap, s.frames), Mean(s.detect, s.frames), Mean(s.match, s.frames),
                Mean(s.fit, s.frames), Mean(s.photometric, s.frames), Mean(s.keyframe, s.frames),
                Mean(s.track, s.frames), Percentile(s.loop_ms, 0.5), Percentile(s.loop_ms, 0.99),
                s.final_error_mm);
    const RunStats& e = row.every_frame;
    if (row.mode == TrackerMode::kOptix && e.frames > 0)
      std::printf("| %s | optix, direct_tracking off | %d %% | %d | %d | %.2f | %.2f | %.2f | %.2f | %.2f | %.2f | "
                  "%.2f | %.2f / %.2f | %.2f |\n",
                  row.size.c_str(), 100 * e.direct / e.frames, e.keyframes, e.lost, Mean(e.remap, e.frames),
                  Mean(e.detect, e.frames), Mean(e.match, e.frames), Mean(e.fit, e.frames),
                  Mean(e.photometric, e.frames), Mean(e.keyframe, e.frames), Mean(e.track, e.frames),
                  Percentile(e.loop_ms, 0.5), Percentile(e.loop_ms, 0.99), e.final_error_mm);
  }
  std::printf("\nEnd to end (remap + track; decode and loop closure excluded): frames/s on one thread (wall clock "
              "and thread CPU time) and pipelined on two threads (rectify thread -> track thread, which also runs "
              "the loop closer; optix with --deferred L > 0: the deferred keyframe switches' work on the tracker's keyframe "
              "worker; CPU: the busier core, the track thread or the rectify thread plus the keyframe worker), frame-to-pose latency, and "
              "optix / thesis frames/s.\n\n");
  std::printf("| size | mode | frames/s 1 thread | frames/s 1 thread CPU | frames/s 2 threads | frames/s 2 threads "
              "CPU | latency median ms | latency p99 ms | pipelined latency median ms | optix / thesis 1 thread | "
              "optix / thesis 2 threads |\n");
  std::printf("|---|---|---:|---:|---:|---:|---:|---:|---:|---:|---:|\n");
  for (const Row& row : rows) {
    const RunStats& s = row.single;
    const RunStats& p = row.pipelined;
    const double fps = s.frames / s.wall_s, fps_cpu = s.frames / s.cpu_s;
    const double pfps = p.frames / p.wall_s, pfps_cpu = p.frames / p.cpu_s;
    std::string ratio1 = "", ratio2 = "";
    if (row.mode == TrackerMode::kOptix) {
      for (const Row& other : rows) {
        if (other.size != row.size || other.mode != TrackerMode::kThesis) continue;
        char b1[64], b2[64];
        std::snprintf(b1, sizeof(b1), "%.1fx (CPU %.1fx)", fps / (other.single.frames / other.single.wall_s),
                      fps_cpu / (other.single.frames / other.single.cpu_s));
        std::snprintf(b2, sizeof(b2), "%.1fx (CPU %.1fx)", pfps / (other.pipelined.frames / other.pipelined.wall_s),
                      pfps_cpu / (other.pipelined.frames / other.pipelined.cpu_s));
        ratio1 = b1;
        ratio2 = b2;
      }
    }
    std::printf("| %s | %s | %.1f | %.1f | %.1f | %.1f | %.2f | %.2f | %.2f | %s | %s |\n", row.size.c_str(),
                TrackerModeName(row.mode), fps, fps_cpu, pfps, pfps_cpu, Percentile(s.latency_ms, 0.5),
                Percentile(s.latency_ms, 0.99), Percentile(p.latency_ms, 0.5), ratio1.c_str(), ratio2.c_str());
  }
  std::printf("\nThread CPU time of remap + track per frame (single thread), by kind of frame: direct (photometric "
              "alignment only), features (feature path without a keyframe switch: the periodic check, a failed "
              "direct check) and keyframe switch (features, dense refinement and a new template); median / max ms, "
              "and the switch median over the direct median (target <= 2).\n\n");
  std::printf("| size | mode | direct frames n, median / max ms | feature frames n, median / max ms | keyframe switches n, "
              "median / max ms | switch / direct |\n");
  std::printf("|---|---|---:|---:|---:|---:|\n");
  for (const Row& row : rows) {
    const RunStats& s = row.single;
    const double direct = Percentile(s.cpu_direct_ms, 0.5), sw = Percentile(s.cpu_switch_ms, 0.5);
    char ratio[32] = "";
    if (direct > 0.0 && sw > 0.0) std::snprintf(ratio, sizeof(ratio), "%.1fx", sw / direct);
    std::printf("| %s | %s | %s | %s | %s | %s |\n", row.size.c_str(), TrackerModeName(row.mode),
                CountMedianMax(s.cpu_direct_ms).c_str(), CountMedianMax(s.cpu_features_ms).c_str(), CountMedianMax(s.cpu_switch_ms).c_str(), ratio);
  }
  std::printf("\nPipelined split, thread CPU per frame: rectify stage (optix: FrameTracker::PrepareHalf, the half-"
              "resolution rectification and the photometric pyramid; thesis: Rectify) over all frames, and the track "
              "stage's tracker call on direct frames (loop closer excluded); median / max ms, and the direct-frame "
              "rate the slower stage allows (frames/s, CPU).\n\n");
  std::printf("| size | mode | rectify stage n, median / max ms | track stage direct n, median / max ms | direct "
              "frames/s 2 threads CPU |\n");
  std::printf("|---|---|---:|---:|---:|\n");
  for (const Row& row : rows) {
    const RunStats& p = row.pipelined;
    const double slower = std::max(Percentile(p.cpu_stage1_ms, 0.5), Percentile(p.cpu_stage2_direct_ms, 0.5));
    char rate[32] = "-";
    if (slower > 0.0 && !p.cpu_stage2_direct_ms.empty()) std::snprintf(rate, sizeof(rate), "%.1f", 1e3 / slower);
    std::printf("| %s | %s | %s | %s | %s |\n", row.size.c_str(), TrackerModeName(row.mode),
                CountMedianMax(p.cpu_stage1_ms).c_str(), CountMedianMax(p.cpu_stage2_direct_ms).c_str(), rate);
  }
  // Issue 8's targets, each against its figure from the tables above (thread CPU time: what the machine's load
  // does not inflate). The targets are stated for 1288x964; other sizes are listed for comparison. Allocation-free
  // steady state: tests/test_hot_path_alloc; memory over a long run: bench_soak; relocalization: bench_loop_closer.
  std::printf("\nIssue 8 targets (stated for 1288x964; thread CPU): optix frames/s one thread >= 120 and two threads >= "
              "240, median frame-to-pose latency < 5 ms (remap + track per frame, one thread), >= 8x thesis frames/s "
              "in this run, keyframe switch and loop-closure p99 <= 2x a direct frame (medians).\n\n");
  std::printf("| size | frames/s 1 thread CPU (>= 120) | frames/s 2 threads CPU (>= 240) | latency median CPU ms (< 5) | "
              "latency median wall ms | optix / thesis 1 thread CPU (>= 8x) | optix / thesis 2 threads CPU (>= 8x) | "
              "switch / direct (<= 2) | loop closure p99 / direct (<= 2) |\n");
  std::printf("|---|---:|---:|---:|---:|---:|---:|---:|---:|\n");
  auto mark = [](bool met) { return met ? "met" : "not met"; };
  for (const Row& row : rows) {
    if (row.mode != TrackerMode::kOptix) continue;
    const Row* thesis = nullptr;
    for (const Row& other : rows)
      if (other.size == row.size && other.mode == TrackerMode::kThesis) thesis = &other;
    const RunStats& s = row.single;
    const RunStats& p = row.pipelined;
    const double fps1 = s.frames / s.cpu_s, fps2 = p.frames / p.cpu_s;
    const double latency = Percentile(s.cpu_frame_ms, 0.5);
    const double direct = Percentile(s.cpu_direct_ms, 0.5), sw = Percentile(s.cpu_switch_ms, 0.5);
    const double loop = Percentile(s.loop_ms, 0.99);
    char r1[48] = "-", r2[48] = "-", rs[48] = "-", rl[48] = "-";
    if (thesis != nullptr) {
      const double t1 = fps1 / (thesis->single.frames / thesis->single.cpu_s);
      const double t2 = fps2 / (thesis->pipelined.frames / thesis->pipelined.cpu_s);
      std::snprintf(r1, sizeof(r1), "%.1fx %s", t1, mark(t1 >= 8.0));
      std::snprintf(r2, sizeof(r2), "%.1fx %s", t2, mark(t2 >= 8.0));
    }
    if (direct > 0.0 && sw > 0.0) std::snprintf(rs, sizeof(rs), "%.1fx %s", sw / direct, mark(sw / direct <= 2.0));
    if (direct > 0.0) std::snprintf(rl, sizeof(rl), "%.2fx %s", loop / direct, mark(loop / direct <= 2.0));
    std::printf("| %s | %.1f %s | %.1f %s | %.2f %s | %.2f | %s | %s | %s | %s |\n", row.size.c_str(), fps1,
                mark(fps1 >= 120.0), fps2, mark(fps2 >= 240.0), latency, mark(latency < 5.0),
                Percentile(s.latency_ms, 0.5), r1, r2, rs, rl);
  }
  return 0;
}
