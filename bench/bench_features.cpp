// bench_features: the thesis's feature-pipeline comparison (thesis sections 2.3.2.2, 3.2.3-3.2.4, Figs. 46-48),
// repeated on simulated floor sequences and carried through to the drift it causes.
//
// Pipelines: ORB, BRISK and AKAZE (OpenCV detector + descriptor, defaults; ORB capped at --features; BRISK has no
// feature count, so the --brisk-cap strongest responses are kept, since uncapped it finds ~9000 corners on a
// 644x482 terrazzo frame and brute-force matching them takes ~1 s; AKAZE at its default threshold, ~2000) x
// brute-force Hamming and FLANN-LSH (cv::FlannBasedMatcher with
// cv::flann::LshIndexParams(6, 12, 1), the values of OpenCV's own LSH example, which the thesis's Python followed),
// two nearest neighbours + Lowe ratio 0.8 (thesis eq. 18), cv::estimateAffinePartial2D (RANSAC, scale ignored,
// thesis eq. 22-23) frame to frame on the plainly undistorted image (the thesis baseline's FrameTracker::Rectify),
// lambda-scaled motions accumulated with optix::PoseAccumulator (thesis eq. 22-30) and evaluated against the
// simulator's truth with optix/trajectory_metrics.hpp. A last row runs OPTIX's own FrameTracker (mode optix) on the
// same frames for reference.
//
// Sequences are rendered once, in memory, before anything is timed (optix_sim: thesis motion patterns, textures,
// "realistic" disturbances: floor wave +-0.8 mm, 0.7 deg mount tilt, +-0.15 deg wobble, 3 ms motion blur, 5 %
// flicker, 2 hot spots, sensor noise; seeded). Timing is thread CPU time with OpenCV limited to one thread, so the
// figures hold on a shared machine; every pipeline sees every frame in the same loop, so ratios are fair.
// Per frame, ORB and AKAZE run detectAndCompute (AKAZE's compute() alone would rebuild its scale space); detect()
// alone is timed in an extra call (not part of the loop) to split it: describe = detectAndCompute - detect. BRISK
// runs detect, retainBest, compute, each timed. Both matchers of a detector
// share its features, so their rows differ only in matching and fitting.
//
// Usage: bench_features [--size WxH] [--fps F] [--speed MM_S] [--length MM] [--patterns "straight rotation"]
//                       [--textures "terrazzo speckle"] [--conditions "clean realistic"] [--features N]
//                       [--brisk-cap N] [--supersampling N] [--threads N] [--seed S]
// Prints a markdown table after the line "<!-- bench_features -->" (for bench/update_results.sh). Exit codes:
// 0 done, 2 bad arguments.
#include "thesis_camera.hpp"
#include "optix/frame_tracker.hpp"
#include "optix/pose_accumulator.hpp"
#include "optix/sim/disturbances.hpp"
#include "optix/sim/floor_texture.hpp"
#include "optix/sim/renderer.hpp"
#include "optix/sim/trajectory.hpp"
#include "optix/trajectory_metrics.hpp"

#include <opencv2/calib3d.hpp>
#include <opencv2/core/utility.hpp>
#include <opencv2/features2d.hpp>
#include <opencv2/flann.hpp>

#include <algorithm>
#include <chrono>
#include <cmath>
#include <cstdio>
#include <cstdlib>
#include <ctime>
#include <iostream>
#include <limits>
#include <map>
#include <memory>
#include <sstream>
#include <string>
#include <vector>

using namespace optix;

namespace {

struct Args {
  int width = 644, height = 482;
  double fps = 8.0;
  double speed_mm_s = 80.0;
  double length_mm = 300.0;
  std::vector<std::string> patterns = {"straight", "rotation"};
  std::vector<std::string> textures = {"terrazzo", "speckle"};
  std::vector<std::string> conditions = {"realistic"};
  int features = 1000;
  int brisk_cap = 1000;  // BRISK has no feature count: keep the strongest N (0: all it finds)
  int threads = 2;
  int supersampling = 2;  // renderer samples per pixel and axis (3 is the simulator's default; 2 renders 2x faster)
  std::uint64_t seed = 1;
};

const char* kUsage =
    "usage: bench_features [--size WxH] [--fps F] [--speed MM_S] [--length MM] [--patterns \"straight rotation\"]\n"
    "                      [--textures \"terrazzo speckle\"] [--conditions \"clean realistic\"] [--features N]\n"
    "                      [--brisk-cap N] [--supersampling N] [--threads N] [--seed S]\n"
    "Feature pipelines (ORB, BRISK, AKAZE x brute force, FLANN-LSH) frame to frame on simulated floor sequences:\n"
    "loop time split, features, matches, lost frames and drift; OPTIX's FrameTracker for reference.\n"
    "Defaults: 644x482, 8 fps, 80 mm/s, 300 mm, straight + rotation, terrazzo + speckle, realistic, 1000 ORB\n"
    "features, BRISK capped at its 1000 strongest (0: uncapped), 2x2 render supersampling, 2 render threads,\n"
    "seed 1. Exit codes: 0 done, 2 bad arguments.\n";

std::vector<std::string> Split(const std::string& text) {
  std::istringstream in(text);
  std::vector<std::string> out;
  for (std::string word; in >> word;) out.push_back(word);
  return out;
}

bool ParsePositive(const std::string& flag, const std::string& value, double* out) {
  char* end = nullptr;
  const double v = std::strtod(value.c_str(), &end);
  if (end == value.c_str() || *end != '\0' || !std::isfinite(v) || v <= 0.0) {
    std::cerr << "bench_features: " << flag << " wants a positive number, got '" << value << "'\n";
    return false;
  }
  *out = v;
  return true;
}

bool Parse(int argc, char** argv, Args* args) {
  for (int i = 1; i < argc; ++i) {
    const std::string flag = argv[i];
    if (flag == "-h" || flag == "--help") {
      std::cout << kUsage;
      std::exit(0);
    }
    if (i + 1 >= argc) {
      std::cerr << "bench_features: " << flag << " needs a value\n";
      return false;
    }
    const std::string value = argv[++i];
    double number = 0.0;
    if (flag == "--size") {
      char tail = 0;
      if (std::sscanf(value.c_str(), "%dx%d%c", &args->width, &args->height, &tail) != 2 || args->width < 64 ||
          args->height < 48 || args->width > 8000 || args->height > 8000) {
        std::cerr << "bench_features: --size wants WxH (64x48..8000x8000), e.g. 1288x964, got '" << value << "'\n";
        return false;
      }
    } else if (flag == "--fps") {
      if (!ParsePositive(flag, value, &args->fps)) return false;
    } else if (flag == "--speed") {
      if (!ParsePositive(flag, value, &args->speed_mm_s)) return false;
    } else if (flag == "--length") {
      if (!ParsePositive(flag, value, &args->length_mm)) return false;
    } else if (flag == "--patterns") {
      args->patterns = Split(value);
    } else if (flag == "--textures") {
      args->textures = Split(value);
    } else if (flag == "--conditions") {
      args->conditions = Split(value);
    } else if (flag == "--features") {
      if (!ParsePositive(flag, value, &number) || number > 100000) return false;
      args->features = static_cast<int>(number);
    } else if (flag == "--brisk-cap") {
      if (value == "0") {
        args->brisk_cap = 0;
      } else {
        if (!ParsePositive(flag, value, &number) || number > 100000) return false;
        args->brisk_cap = static_cast<int>(number);
      }
    } else if (flag == "--supersampling") {
      if (!ParsePositive(flag, value, &number) || number > 8) return false;
      args->supersampling = static_cast<int>(number);
    } else if (flag == "--threads") {
      if (!ParsePositive(flag, value, &number) || number > 256) return false;
      args->threads = static_cast<int>(number);
    } else if (flag == "--seed") {
      if (!ParsePositive(flag, value, &number)) return false;
      args->seed = static_cast<std::uint64_t>(number);
    } else {
      std::cerr << "bench_features: unknown flag " << flag << "\n";
      return false;
    }
  }
  if (args->patterns.empty() || args->textures.empty() || args->conditions.empty()) {
    std::cerr << "bench_features: --patterns, --textures and --conditions need at least one name\n";
    return false;
  }
  return true;
}


double ThreadCpuMs() {
  timespec ts{};
  clock_gettime(CLOCK_THREAD_CPUTIME_ID, &ts);
  return ts.tv_sec * 1e3 + ts.tv_nsec * 1e-6;
}

// One simulated sequence, rendered once.
struct Sequence {
  std::string pattern, texture, condition;
  CameraCalibration calibration;  // what the trackers are given (static tilt included)
  std::vector<cv::Mat> frames;
  std::vector<TrajectorySample> truth;
};

bool RenderSequence(const Args& args, const std::string& pattern, const std::string& texture_name,
                    const std::string& condition, Sequence* out) {
  sim::TrajectoryOptions to;
  if (!sim::ParseTrajectoryKind(pattern, &to.kind)) {
    std::cerr << "bench_features: unknown pattern '" << pattern << "'\n";
    return false;
  }
  to.speed_mm_s = args.speed_mm_s;
  to.yaw_rate_deg_s = 15.0;
  to.length_mm = args.length_mm;
  to.region_mm = args.length_mm;
  to.rotation_deg = 20.0;
  to.repetitions = 1;
  to.dwell_s = 0.25;
  to.events = false;
  to.seed = args.seed;
  sim::TextureOptions tex_options;
  if (!sim::ParseTextureKind(texture_name, &tex_options.kind)) {
    std::cerr << "bench_features: unknown texture '" << texture_name << "'\n";
    return false;
  }
  tex_options.seed = args.seed * 1000 + 11;
  sim::DisturbanceOptions dist_options;
  dist_options.seed = args.seed * 1000 + 12;
  sim::RenderOptions render;
  render.threads = args.threads;
  render.supersampling = args.supersampling;
  double exposure_s = 0.0;
  if (condition == "clean") {
    render.max_time_samples = 1;
  } else if (condition == "realistic") {
    dist_options.floor.wave_amplitude_mm = 0.8;
    dist_options.tilt.static_tilt_deg = 0.7;
    dist_options.tilt.wobble_amplitude_deg = 0.15;
    dist_options.lighting.flicker_amplitude = 0.05;
    dist_options.lighting.hot_spots = 2;
    exposure_s = 0.003;
  } else {
    std::cerr << "bench_features: unknown condition '" << condition << "' (clean or realistic)\n";
    return false;
  }
  const sim::Trajectory trajectory = sim::MakeTrajectory(to);
  const auto texture = sim::MakeFloorTexture(tex_options);
  const CameraCalibration nominal = bench::ThesisCamera(args.width, args.height, bench::ThesisDistortion());
  const int num_frames = static_cast<int>(trajectory.duration_s() * args.fps) + 1;
  std::vector<Eigen::Vector2d> path;
  for (int k = 0; k < num_frames; ++k)
    path.push_back((trajectory.PoseAt(k / args.fps) * nominal.T_base_cam).translation_mm());
  const sim::Disturbances disturbances(dist_options, nominal, path, *texture);

  out->pattern = pattern;
  out->texture = texture_name;
  out->condition = condition;
  out->calibration = disturbances.static_calibration();
  const SE2& T_base_cam = out->calibration.T_base_cam;
  for (int k = 0; k < num_frames; ++k) {
    const double t_s = k / args.fps;
    const SE2 T_world_base = trajectory.PoseAt(t_s);
    out->truth.push_back(TrajectorySample{k, t_s, T_world_base});
    sim::RenderOptions frame_render = render;
    disturbances.ApplyTo(k, t_s, &frame_render);
    const SE2 start = trajectory.PoseAt(t_s - 0.5 * exposure_s) * T_base_cam;
    const SE2 end = trajectory.PoseAt(t_s + 0.5 * exposure_s) * T_base_cam;
    out->frames.push_back(sim::RenderFrame(*texture, disturbances.CalibrationAt(T_world_base), start, end,
                                           frame_render, args.seed * 100000 + static_cast<std::uint64_t>(k)));
  }
  return true;
}

enum class MatcherKind { kBruteForce, kFlannLsh };

// Running sums of one pipeline over all frames of the sequences of one floor texture.
struct Totals {
  long long frames = 0;  // frames with a predecessor (timed pairs)
  double detect_ms = 0.0, describe_ms = 0.0, match_ms = 0.0, fit_ms = 0.0, loop_ms = 0.0;
  double features = 0.0, matches = 0.0, inliers = 0.0;
  int lost = 0;
  std::vector<double> trans_drift_pct;  // one per sequence with a drift figure (DriftPct::valid)
  std::vector<double> rot_drift_pct;    // the same sequences; NaN below 5 deg cumulative rotation
  int sequences_lost = 0;               // sequences without a drift figure (too many lost frames)
};

// Drift of one sequence. A sequence where a pipeline lost more than kMaxLostFraction of the frames has no drift
// figure: its pose stood still while the truth moved, and on the out-and-back patterns the final error of a
// tracker that never moved is zero.
struct DriftPct {
  double translation = 0.0, rotation = 0.0;  // rotation NaN below 5 deg of cumulative rotation
  int lost = 0, frames = 0;
  bool valid = true;
};
constexpr double kMaxLostFraction = 0.1;

struct Pipeline {
  std::string detector_name;
  int detector = 0;  // index into the detector list
  MatcherKind matcher = MatcherKind::kBruteForce;
  std::string name;
  const char* thesis = "";  // the thesis's finding for this pipeline
  std::map<std::string, Totals> by_texture;
  std::vector<DriftPct> by_sequence;
  int sequence_lost = 0, sequence_frames = 0;  // of the current sequence
  // Per sequence state.
  std::unique_ptr<PoseAccumulator> accumulator;
  std::vector<TrajectorySample> estimate;
};

// Features of one detector in the previous and current frame.
struct DetectorState {
  std::string name;
  cv::Ptr<cv::Feature2D> feature2d;
  std::vector<cv::KeyPoint> prev_keypoints, keypoints;
  cv::Mat prev_descriptors, descriptors;
  /// > 0: detect, keep the strongest retain_best responses (cv::KeyPointsFilter::retainBest), then describe.
  /// 0: detectAndCompute, split by an extra detect() call.
  int retain_best = 0;
  double detect_ms = 0.0, describe_ms = 0.0;
};

// 2-NN + ratio test of the current descriptors (query) against the previous ones (train).
void MatchRatio(MatcherKind kind, const cv::Mat& query, const cv::Mat& train, double ratio,
                std::vector<cv::DMatch>* good) {
  good->clear();
  if (query.empty() || train.rows < 2) return;
  std::vector<std::vector<cv::DMatch>> knn;
  if (kind == MatcherKind::kBruteForce) {
    cv::BFMatcher matcher(cv::NORM_HAMMING);
    matcher.knnMatch(query, train, knn, 2);
  } else {
    cv::FlannBasedMatcher matcher(cv::makePtr<cv::flann::LshIndexParams>(6, 12, 1));
    matcher.knnMatch(query, train, knn, 2);
  }
  for (const auto& pair : knn)
    if (pair.size() >= 2 && pair[0].distance < ratio * pair[1].distance) good->push_back(pair[0]);
}

std::string Fmt(const char* format, double value) {
  if (!std::isfinite(value)) return "n/a";
  char buffer[64];
  std::snprintf(buffer, sizeof(buffer), format, value);
  return buffer;
}

double Mean(const std::vector<double>& v) {
  double sum = 0.0;
  int n = 0;
  for (double x : v)
    if (std::isfinite(x)) sum += x, ++n;
  return n > 0 ? sum / n : std::numeric_limits<double>::quiet_NaN();
}

double Max(const std::vector<double>& v) {
  double m = std::numeric_limits<double>::quiet_NaN();
  for (double x : v)
    if (std::isfinite(x)) m = std::isfinite(m) ? std::max(m, x) : x;
  return m;
}

}  // namespace

// Renders the sequences, runs every pipeline, prints the tables. Exceptions are bugs or bad options.
int Run(const Args& args);

int main(int argc, char** argv) {
  Args args;
  if (!Parse(argc, argv, &args)) {
    std::cerr << kUsage;
    return 2;
  }
  try {
    return Run(args);
  } catch (const std::exception& e) {
    std::cerr << "bench_features: error: " << e.what() << "\n";
    return 1;
  }
}

int Run(const Args& args) {
  // Render everything first (the renderer may use several threads), then time on one thread.
  const auto wall_start = std::chrono::steady_clock::now();
  auto wall_s = [&] { return std::chrono::duration<double>(std::chrono::steady_clock::now() - wall_start).count(); };
  std::vector<Sequence> sequences;
  for (const std::string& pattern : args.patterns)
    for (const std::string& texture : args.textures)
      for (const std::string& condition : args.conditions) {
        std::cerr << "bench_features: rendering " << pattern << " / " << texture << " / " << condition << "\n";
        Sequence seq;
        try {
          if (!RenderSequence(args, pattern, texture, condition, &seq)) return 2;
        } catch (const std::invalid_argument& e) {
          std::cerr << "bench_features: " << e.what() << "\n";
          return 2;
        }
        sequences.push_back(std::move(seq));
      }
  std::cerr << "bench_features: rendered in " << static_cast<int>(wall_s()) << " s\n";
  cv::setNumThreads(1);

  std::vector<DetectorState> detectors(3);
  detectors[0].name = "ORB";
  detectors[0].feature2d = cv::ORB::create(args.features);
  detectors[1].name = "BRISK";
  detectors[1].feature2d = cv::BRISK::create();
  detectors[1].retain_best = args.brisk_cap;
  detectors[2].name = "AKAZE";
  detectors[2].feature2d = cv::AKAZE::create();

  std::vector<Pipeline> pipelines;
  auto add = [&](int detector, MatcherKind matcher, const char* thesis) {
    Pipeline p;
    p.detector = detector;
    p.detector_name = detectors[detector].name;
    p.matcher = matcher;
    p.name = p.detector_name + (matcher == MatcherKind::kBruteForce ? " + BF" : " + FLANN-LSH");
    p.thesis = thesis;
    pipelines.push_back(std::move(p));
  };
  add(0, MatcherKind::kBruteForce,
      "chosen (§3.2.4): most matches/s (Fig. 48); 0.14 % drift, slider, ~2 m (§3.2.1, Fig. 44)");
  add(0, MatcherKind::kFlannLsh, "same matches as BF, slightly slower (§3.2.3, Fig. 46)");
  add(1, MatcherKind::kBruteForce, "loop speed close to ORB (Fig. 47); fewer matches/s (Fig. 48)");
  add(1, MatcherKind::kFlannLsh, "same matches as BF, slightly slower (Fig. 46)");
  add(2, MatcherKind::kBruteForce, "significantly slower than ORB and BRISK (Fig. 47)");
  add(2, MatcherKind::kFlannLsh, "same matches as BF, slightly slower (Fig. 46)");

  // OPTIX's own tracker, for reference.
  Pipeline optix_row;
  optix_row.detector = -1;
  optix_row.name = "OPTIX FrameTracker (optix)";
  optix_row.thesis = "- (not in the thesis)";
  double optix_rectify_ms = 0.0, undistort_ms = 0.0;
  long long rectified_frames = 0;
  const double ratio = 0.8;  // thesis eq. 18

  for (const Sequence& seq : sequences) {
    std::cerr << "bench_features: tracking " << seq.pattern << " / " << seq.texture << " / " << seq.condition << " ("
              << seq.frames.size() << " frames)\n";
    FrameTrackerOptions thesis_options;
    thesis_options.mode = TrackerMode::kThesis;
    const FrameTracker undistorter(seq.calibration, thesis_options);  // plain undistortion maps, thesis K
    const double lambda_mm_per_px = undistorter.mm_per_px();
    const cv::Point2f principal(static_cast<float>(seq.calibration.camera_matrix(0, 2)),
                                static_cast<float>(seq.calibration.camera_matrix(1, 2)));
    FrameTrackerOptions optix_options;
    optix_options.mode = TrackerMode::kOptix;
    FrameTracker optix_tracker(seq.calibration, optix_options);
    PoseAccumulatorOptions acc_options;
    acc_options.T_base_cam = seq.calibration.T_base_cam;
    PoseAccumulator optix_accumulator(acc_options);
    std::vector<TrajectorySample> optix_estimate;
    for (Pipeline& p : pipelines) {
      p.accumulator = std::make_unique<PoseAccumulator>(acc_options);
      p.estimate.clear();
    }
    for (DetectorState& d : detectors) {
      d.prev_keypoints.clear();
      d.prev_descriptors.release();
    }

    cv::Mat undistorted, rectified;
    std::vector<cv::KeyPoint> detect_only;
    std::vector<cv::DMatch> good;
    std::vector<cv::Point2f> cur_pts, prev_pts;
    std::vector<unsigned char> inlier_mask;
    for (std::size_t k = 0; k < seq.frames.size(); ++k) {
      const TrajectorySample& truth = seq.truth[k];
      const bool timed = k > 0;  // the first frame only seeds the chain
      double t0 = ThreadCpuMs();
      undistorter.Rectify(seq.frames[k], &undistorted);
      undistort_ms += ThreadCpuMs() - t0;
      ++rectified_frames;

      for (DetectorState& d : detectors) {
        if (d.retain_best > 0) {
          t0 = ThreadCpuMs();
          d.feature2d->detect(undistorted, d.keypoints);
          cv::KeyPointsFilter::retainBest(d.keypoints, d.retain_best);
          d.detect_ms = ThreadCpuMs() - t0;
          t0 = ThreadCpuMs();
          d.feature2d->compute(undistorted, d.keypoints, d.descriptors);
          d.describe_ms = ThreadCpuMs() - t0;
          continue;
        }
        t0 = ThreadCpuMs();
        d.feature2d->detect(undistorted, detect_only);
        const double detect_ms = ThreadCpuMs() - t0;
        t0 = ThreadCpuMs();
        d.feature2d->detectAndCompute(undistorted, cv::noArray(), d.keypoints, d.descriptors);
        const double features_ms = ThreadCpuMs() - t0;
        d.detect_ms = std::min(detect_ms, features_ms);
        d.describe_ms = features_ms - d.detect_ms;
      }

      for (Pipeline& p : pipelines) {
        const DetectorState& d = detectors[p.detector];
        if (!timed) {
          p.estimate.push_back(TrajectorySample{truth.frame, truth.t_s, p.accumulator->T_world_base()});
          continue;
        }
        Totals& tot = p.by_texture[seq.texture];
        t0 = ThreadCpuMs();
        MatchRatio(p.matcher, d.descriptors, d.prev_descriptors, ratio, &good);
        const double match_ms = ThreadCpuMs() - t0;
        t0 = ThreadCpuMs();
        cur_pts.clear();
        prev_pts.clear();
        for (const cv::DMatch& m : good) {
          // About the principal point, as the thesis baseline does (FrameTracker kThesis).
          cur_pts.push_back(d.keypoints[static_cast<std::size_t>(m.queryIdx)].pt - principal);
          prev_pts.push_back(d.prev_keypoints[static_cast<std::size_t>(m.trainIdx)].pt - principal);
        }
        cv::Mat M;
        inlier_mask.clear();
        if (cur_pts.size() >= 3) M = cv::estimateAffinePartial2D(cur_pts, prev_pts, inlier_mask);
        const double fit_ms = ThreadCpuMs() - t0;
        if (M.empty() || !cv::checkRange(M)) {
          ++tot.lost;
          ++p.sequence_lost;  // no motion: the pose is held and the next frame is compared with this one (thesis)
        } else {
          // Eq. 22-23: rotation atan2(R21, R11), translation (Tx, Ty), scale ignored; image (u right, v down) to
          // cam frame (X = +u, Y = -v), lambda-scaled.
          const double yaw_image = std::atan2(M.at<double>(1, 0), M.at<double>(0, 0));
          p.accumulator->AddCameraMotion(SE2(lambda_mm_per_px * M.at<double>(0, 2),
                                             -lambda_mm_per_px * M.at<double>(1, 2), -yaw_image));
          tot.inliers += static_cast<double>(std::count(inlier_mask.begin(), inlier_mask.end(), 1));
        }
        p.estimate.push_back(TrajectorySample{truth.frame, truth.t_s, p.accumulator->T_world_base()});
        ++tot.frames;
        ++p.sequence_frames;
        tot.detect_ms += d.detect_ms;
        tot.describe_ms += d.describe_ms;
        tot.match_ms += match_ms;
        tot.fit_ms += fit_ms;
        tot.loop_ms += d.detect_ms + d.describe_ms + match_ms + fit_ms;
        tot.features += static_cast<double>(d.keypoints.size());
        tot.matches += static_cast<double>(good.size());
      }
      for (DetectorState& d : detectors) {
        std::swap(d.prev_keypoints, d.keypoints);
        std::swap(d.prev_descriptors, d.descriptors);
      }

      // OPTIX: its own rectification (timed apart, like the undistortion above), then tracking.
      t0 = ThreadCpuMs();
      optix_tracker.Rectify(seq.frames[k], &rectified);
      optix_rectify_ms += ThreadCpuMs() - t0;
      t0 = ThreadCpuMs();
      const TrackResult r = optix_tracker.TrackRectified(rectified, static_cast<TimestampNs>(truth.t_s * 1e9));
      const double track_ms = ThreadCpuMs() - t0;
      if (timed) {
        Totals& tot = optix_row.by_texture[seq.texture];
        ++tot.frames;
        ++optix_row.sequence_frames;
        tot.loop_ms += track_ms;
        tot.features += r.num_features;
        tot.matches += r.num_matches;
        tot.inliers += r.num_inliers;
        if (r.status == TrackStatus::kLost) ++tot.lost, ++optix_row.sequence_lost;
        optix_accumulator.AddCameraMotion(r.T_prev_cur);
      }
      optix_estimate.push_back(TrajectorySample{truth.frame, truth.t_s, optix_accumulator.T_world_base()});
    }

    auto evaluate = [&](const std::vector<TrajectorySample>& estimate, Pipeline* p) {
      const TrajectoryEvaluation e = EvaluateTrajectory(AssociateByFrame(seq.truth, estimate), {}, {});
      // Rotation drift is a ratio to the cumulative rotation: meaningless on (nearly) straight paths.
      DriftPct drift;
      drift.translation = e.translation_drift_pct;
      drift.rotation =
          e.cumulative_rotation_deg >= 5.0 ? e.rotation_drift_pct : std::numeric_limits<double>::quiet_NaN();
      drift.lost = p->sequence_lost;
      drift.frames = p->sequence_frames;
      drift.valid = drift.lost <= kMaxLostFraction * drift.frames;
      Totals& tot = p->by_texture[seq.texture];
      if (drift.valid) {
        tot.trans_drift_pct.push_back(drift.translation);
        tot.rot_drift_pct.push_back(drift.rotation);
      } else {
        ++tot.sequences_lost;
      }
      p->by_sequence.push_back(drift);
      p->sequence_lost = p->sequence_frames = 0;
    };
    for (Pipeline& p : pipelines) evaluate(p.estimate, &p);
    evaluate(optix_estimate, &optix_row);
  }

  std::cerr << "bench_features: done in " << static_cast<int>(wall_s()) << " s\n";

  // ---- Table ----
  std::string sequence_list;
  for (const Sequence& seq : sequences)
    sequence_list += (sequence_list.empty() ? "" : ", ") + seq.pattern + "/" + seq.texture + "/" + seq.condition +
                     " (" + std::to_string(seq.frames.size()) + " frames)";
  std::printf("<!-- bench_features -->\n");
  std::printf("Feature pipelines frame to frame (thesis §2.3.2.2, §3.2.3-3.2.4) on %zu simulated sequences: %s; "
              "%dx%d thesis lens, %.1f fps, %.0f mm/s, %.0f mm (rotation: 20 deg about a pivot 500 mm away), "
              "seed %llu. Times: thread CPU ms per frame on one OpenCV thread (undistortion excluded: %.2f ms "
              "thesis remap, %.2f ms OPTIX rectification). "
              "Lost: frames without a motion (fewer than 3 matches or no fit; the pose is held) / frames; a "
              "sequence with more than 10 %% of its frames lost has no drift figure (\"seq. lost\"). "
              "Drift: final error / path (translation), final yaw error / cumulative rotation (rotation, sequences "
              "with >= 5 deg only); mean (max) over the sequences of the floor.\n\n",
              sequences.size(), sequence_list.c_str(), args.width, args.height, args.fps, args.speed_mm_s,
              args.length_mm, static_cast<unsigned long long>(args.seed),
              rectified_frames > 0 ? undistort_ms / rectified_frames : 0.0,
              rectified_frames > 0 ? optix_rectify_ms / rectified_frames : 0.0);
  std::printf("| pipeline | floor | loop ms | fps | detect ms | describe ms | match ms | fit ms | features/frame | "
              "matches/frame | inliers/frame | matches/s | lost | transl. drift %% | rot. drift %% | thesis |\n");
  std::printf("|---|---|---:|---:|---:|---:|---:|---:|---:|---:|---:|---:|---:|---:|---:|---|\n");
  auto row = [&](const std::string& name, const std::string& floor, const Totals& t, bool split,
                 const char* thesis) {
    const double n = t.frames > 0 ? static_cast<double>(t.frames) : std::numeric_limits<double>::quiet_NaN();
    const double loop = t.loop_ms / n;
    const std::string lost_note =
        t.sequences_lost > 0 ? ", " + std::to_string(t.sequences_lost) + " seq. lost" : std::string();
    std::string trans = "lost", rot = "lost";
    if (!t.trans_drift_pct.empty()) {
      trans = Fmt("%.3f", Mean(t.trans_drift_pct)) + " (" + Fmt("%.3f", Max(t.trans_drift_pct)) + ")" + lost_note;
      rot = std::isfinite(Mean(t.rot_drift_pct))
                ? Fmt("%.2f", Mean(t.rot_drift_pct)) + " (" + Fmt("%.2f", Max(t.rot_drift_pct)) + ")" + lost_note
                : std::string("n/a") + lost_note;
    }
    std::printf("| %s | %s | %s | %s | %s | %s | %s | %s | %s | %s | %s | %s | %s | %s | %s | %s |\n",
                name.c_str(), floor.c_str(), Fmt("%.2f", loop).c_str(), Fmt("%.0f", 1000.0 / loop).c_str(),
                split ? Fmt("%.2f", t.detect_ms / n).c_str() : "-",
                split ? Fmt("%.2f", t.describe_ms / n).c_str() : "-",
                split ? Fmt("%.2f", t.match_ms / n).c_str() : "-", split ? Fmt("%.2f", t.fit_ms / n).c_str() : "-",
                Fmt("%.0f", t.features / n).c_str(), Fmt("%.0f", t.matches / n).c_str(),
                split ? Fmt("%.0f", t.inliers / n).c_str() : "-", Fmt("%.0f", t.matches / n / (loop / 1000.0)).c_str(),
                (std::to_string(t.lost) + "/" + std::to_string(t.frames)).c_str(), trans.c_str(), rot.c_str(),
                thesis);
  };
  for (std::size_t x = 0; x < args.textures.size(); ++x) {
    const std::string& floor = args.textures[x];
    for (const Pipeline& p : pipelines) {
      const auto it = p.by_texture.find(floor);
      if (it != p.by_texture.end()) row(p.name, floor, it->second, true, x == 0 ? p.thesis : "as above");
    }
    const auto it = optix_row.by_texture.find(floor);
    if (it != optix_row.by_texture.end()) row(optix_row.name, floor, it->second, false, optix_row.thesis);
  }
  std::printf("\nPer sequence, translation drift %% / rotation drift %%:\n\n| pipeline |");
  for (const Sequence& seq : sequences)
    std::printf(" %s/%s/%s |", seq.pattern.c_str(), seq.texture.c_str(), seq.condition.c_str());
  std::printf("\n|---|");
  for (std::size_t i = 0; i < sequences.size(); ++i) std::printf("---:|");
  std::printf("\n");
  auto per_sequence = [&](const Pipeline& p) {
    std::printf("| %s |", p.name.c_str());
    for (const DriftPct& d : p.by_sequence) {
      if (d.valid) {
        std::printf(" %s / %s |", Fmt("%.3f", d.translation).c_str(), Fmt("%.2f", d.rotation).c_str());
      } else {
        std::printf(" lost %d/%d |", d.lost, d.frames);
      }
    }
    std::printf("\n");
  };
  for (const Pipeline& p : pipelines) per_sequence(p);
  per_sequence(optix_row);
  std::printf("\nThesis column: the findings of §3.2.1-3.2.4 (two overlapping photos of a vinyl floor, Python 2.7, "
              "OpenCV 3.1); Figs. 46-48 are bar charts whose values the thesis text does not state. ORB: "
              "nfeatures %d, other settings OpenCV defaults; BRISK: defaults, %s; AKAZE: defaults (threshold "
              "0.001, no feature count). "
              "FLANN-LSH: LshIndexParams(6, 12, 1), default search checks. OPTIX row: FrameTracker::TrackRectified "
              "(grid ORB, keyframe, guided matching, RANSAC, photometric refinement; frames it tracks by direct "
              "photometric alignment detect no features), so its features and matches (against the keyframe) are "
              "averages over all frames and not comparable with the rows above.\n",
              args.features,
              args.brisk_cap > 0 ? ("the " + std::to_string(args.brisk_cap) + " strongest kept (retainBest)").c_str()
                                 : "all corners kept");
  return 0;
}
