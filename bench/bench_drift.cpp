// bench_drift: drift of the FrameTracker, optix mode against the thesis baseline, on the simulator suite.
//
// For every thesis motion pattern x floor texture x condition it renders the sequence in memory (optix_sim), feeds
// the same frames to both tracker modes, accumulates T_prev_cur into a base trajectory and evaluates it against the
// truth with optix/trajectory_metrics.hpp and prints a markdown table. Columns:
//   trans drift %  final translation error / path length (the issue-4 target metric)
//   envelope %     max over the path, past 100 mm, of translation error / distance travelled so far: the thesis's
//                  open-loop measure (section 3.4.2, Fig. 51: error at stops along the path against the distance
//                  travelled, bounded by the 0.75 % envelope); unlike the final error it does not let errors cancel
//                  on back-and-forth patterns
//   leg drift %    worst one-way leg of the path (the motion between two rests: stops, saved points, turning
//                  points; a path without rests is one leg): |error of the estimated relative motion over the leg|
//                  / the leg's length. The thesis's Fig. 51 measure applied per one-way excursion: it neither lets
//                  errors cancel when the base comes back (final error) nor divides a bounded offset near the start
//                  by a short distance (envelope). Legs under 200 mm are left out (bench/leg_drift.hpp kMinLegMm:
//                  a bounded offset such as the wobble's ~0.5 mm view shift would be over 0.25 % of them); "-"
//                  without one
//   max mm         largest translation error anywhere along the path
//   revisit mm     largest open-loop error at returns to a saved point (within 1 mm of it, relative to the pose
//                  estimated when saving): what the thesis's repositioning tasks (Figs. 53-56) would see without
//                  loop closure; "-" for patterns without saved points
//   rot drift %    |final yaw error| / cumulative rotation ("n/a" below 5 deg)
//   leg rot %      worst leg with >= 5 deg of rotation: |yaw error over the leg| / the leg's rotation (Fig. 52 per
//                  one-way excursion)
//   wave bound %   realistic / occluded only, from the simulator's truth: the error the floor-height wave alone
//                  leaves an ideal tracker on the optix run's keyframes, "estimator / fixed" (FloorWaveBound below):
//                  the absolute floor distance is unobservable from floor images, so this is the physical floor
//                  for the floor-distance estimator, and for a tracker that does not estimate the distance at all;
//                  "leg est / fixed": the same two bounds for the worst leg (LegWaveBoundPct), the floors for
//                  leg drift %
//   lost, degraded, keyframes, frames/s (tracking only, not rendering)
//
// Paths (defaults; --length L sets every pattern's length to L, "pattern@L" one pattern's). They follow the
// thesis's C-arm tests in a simulated OR (thesis section 2.3.4, results section 3.4):
//   straight      1750 mm one way, stopping every 500 mm: the open-loop translation test (Fig. 33) pushed the
//                 C-arm over "distances up to approximately 3.5 m, which is approximately twice the length of a
//                 conventional operating room table", stopping at intervals; 1750 mm is one table length.
//   straight@400  the same over 400 mm: the short-path row where the floor-height wave dominates (wave bound).
//   rotation      30 deg and back (60 deg cumulative) about a pivot off the camera (Fig. 34; "largest rotations
//                 ... approximately 30 deg in a single direction ... back-and-forth ... approximately 60 deg").
//   side-to-side  A-B-A-B along the table, 600 mm legs, 1.8 m in all (Fig. 35, "up to the full length of the
//                 patient table").
//   in-and-out    A-B-A-B away from the table, 400 mm legs, 1.2 m in all (Fig. 36, "moved fully away").
//   oblique       A-B-A-B along the table with 30 deg of yaw between the points, 600 mm legs, 1.8 m (Fig. 37).
//   four-points   four points in a 400 mm square, each visited and revisited once, about 1.8 m (Fig. 38).
//   random        a smooth random path of 1750 mm arc length parameter (about 1.35 m of base travel, 220 deg of
//                 turning; not a thesis pattern).
// So every pattern covers 1.2-1.8 m, the thesis's table length; the thesis's 3.5 m runs are left out for run
// time (the drift per distance of the optix tracker does not grow with length beyond the keyframe chain).
// Speed 60 mm/s at 8 fps (the thesis tracked at 8 fps).
//
// Conditions
//   clean      calibration exact, no disturbance, no motion blur
//   realistic  floor-distance wave +-0.8 mm, static mount tilt 0.7 deg (in the calibration), wobble +-0.15 deg
//              (unknown), motion blur (3 ms exposure), 5 % lighting flicker, 2 image-fixed specular hot spots,
//              sensor noise
//   occluded   realistic + a drape over 30 % of the view
//
// Usage: bench_drift [--size WxH] [--fps F] [--speed MM_S] [--length MM] [--patterns "a b"] [--textures "a b"]
//                    [--conditions "clean realistic occluded"] [--threads N] [--estimate-tilt on|off]
//                    [--seeds "1 2 3"] [--floor-window MM] [--trace FILE]
// --seeds: disturbance seeds (floor wave phases, wobble, hot spots, drape side); one table row per seed.
// --floor-window: FrameTrackerOptions::floor_mean_window_mm (0: the distance chain anchored at the first frame).
// --disturbances "wave tilt wobble blur flicker hotspots": the disturbances of realistic / occluded that are on
//   (default all; "none": sensor noise only), for error-budget runs; the condition is labelled e.g.
//   realistic[wobble].
// --variants "anchored tilt-on anchored+tilt-on": extra optix trackers on the same frames, rows "optix:<variant>"
//   (anchored: floor_mean_window_mm = 0; tilt-on / tilt-off: estimate_tilt; fixed-distance: estimate_floor_distance
//   off; reltilt-off / reltilt-on: estimate_relative_tilt (per-frame relative tilt, significance-gated; on by
//   default); kftilt-off:
//   estimate_keyframe_tilt off; direct-off: direct_tracking off; mask-off: mask_fixed_in_image
//   off; raw-chain: floor_chain_filter off; sync-switch: deferred_keyframe_frames = 0; bilinear-l1:
//   bspline_level1 off; full-res-features: feature_max_mm_per_px = 0, features on the rectified image).
// --trace FILE: one CSV line per frame and tracker (pattern, texture, condition, seed, mode, frame, truth x y yaw_deg,
//   estimate x y yaw_deg, keyframe switch 0/1, status ok/degraded/lost, the tracker's floor distance and the true
//   one at the camera, mm; the x and y components of the tracker's floor normal in the optical frame and of the true
//   one, static mount tilt and wobble, x 1000) for error analysis.
// Clean frames do not depend on the seed: the clean condition runs once (the first seed).
// Run time: about 0.2 s of CPU per frame (rendering most of it), ~1600 frames per texture x condition at the
// defaults; the run time is printed at the end.
// The table starts with a line <!-- bench_drift --> so a results script can splice it into docs. The last table
// gives every ratio thesis / optix side by side (final drift, envelope, leg drift, max mm): on back-and-forth
// patterns the final-error ratio compares errors that partly cancelled (mostly the thesis's), so read it with the
// leg and max columns.
#include "leg_drift.hpp"
#include "thesis_camera.hpp"
#include "optix/frame_tracker.hpp"
#include "optix/sim/disturbances.hpp"
#include "optix/sim/floor_texture.hpp"
#include "optix/sim/renderer.hpp"
#include "optix/sim/trajectory.hpp"
#include "optix/trajectory_metrics.hpp"

#include <algorithm>
#include <chrono>
#include <cmath>
#include <cstdint>
#include <cstdio>
#include <cstdlib>
#include <iostream>
#include <limits>
#include <sstream>
#include <string>
#include <vector>

using namespace optix;
using optix::bench::Leg;
using optix::bench::LegDrift;
using optix::bench::OneWayLegs;
using optix::bench::WorstLegDrift;

namespace {

struct Args {
  int width = 644, height = 482;
  double fps = 8.0;
  double speed_mm_s = 60.0;
  double length_mm = 0.0;  // --length: one length for every pattern; 0: the thesis defaults (DefaultLengthMm)
  std::vector<std::string> patterns = {"straight", "straight@400", "rotation",    "side-to-side",
                                       "in-and-out", "oblique",    "four-points", "random"};
  std::vector<std::string> textures = {"terrazzo", "speckle"};
  std::vector<std::string> conditions = {"clean", "realistic"};
  int threads = 2;
  bool estimate_tilt = false;  // optix mode: FrameTrackerOptions::estimate_tilt
  std::vector<std::uint64_t> seeds = {1};
  std::vector<std::string> variants;  // extra optix trackers on the same frames
  double floor_window_mm = FrameTrackerOptions().floor_mean_window_mm;
  // Disturbances of the realistic / occluded conditions that are on (--disturbances; error budget runs).
  std::vector<std::string> disturbances = {"wave", "tilt", "wobble", "blur", "flicker", "hotspots"};
  bool disturbances_subset = false;
  std::string trace_path;  // --trace: per-frame truth / estimates as CSV (analysis)
};

bool Has(const std::vector<std::string>& list, const std::string& word) {
  for (const std::string& w : list)
    if (w == word) return true;
  return false;
}

std::vector<std::string> Split(const std::string& text) {
  std::istringstream in(text);
  std::vector<std::string> out;
  for (std::string word; in >> word;) out.push_back(word);
  return out;
}

constexpr const char* kVariantWords =
    "anchored, tilt-on, tilt-off, reltilt-on, reltilt-off, fixed-distance, kftilt-off, direct-off, mask-off, raw-chain, sync-switch, "
    "bilinear-l1, full-res-features";

// Applies a variant ("word+word": anchored, tilt-on, tilt-off, fixed-distance, kftilt-off, direct-off) to options.
// False on an unknown word.
bool ApplyVariant(const std::string& variant, FrameTrackerOptions* options) {
  std::string words = variant;
  for (char& c : words)
    if (c == '+') c = ' ';
  for (const std::string& word : Split(words)) {
    if (word == "anchored") {
      options->floor_mean_window_mm = 0.0;  // distance chain anchored at the first keyframe
    } else if (word == "tilt-on") {
      options->estimate_tilt = true;
    } else if (word == "tilt-off") {
      options->estimate_tilt = false;
    } else if (word == "reltilt-on") {
      options->estimate_relative_tilt = true;  // per-frame relative tilt, significance-gated (detail::GatedRelativeTilt)
    } else if (word == "reltilt-off") {
      options->estimate_relative_tilt = false;  // each frame keeps its keyframe's tilt
    } else if (word == "fixed-distance") {
      options->estimate_floor_distance = false;  // the calibrated floor distance throughout
    } else if (word == "kftilt-off") {
      options->estimate_keyframe_tilt = false;
    } else if (word == "direct-off") {
      options->direct_tracking = false;  // features + dense refinement on every frame
    } else if (word == "mask-off") {
      options->mask_fixed_in_image = false;  // no fixed-in-image mask (detail/static_region_mask)
    } else if (word == "raw-chain") {
      options->floor_chain_filter = false;  // floor-distance chain: each switch's ratio as measured
    } else if (word == "sync-switch") {
      options->deferred_keyframe_frames = 0;  // every keyframe switch synchronous (no deferred candidate)
    } else if (word == "bilinear-l1") {
      options->bspline_level1 = false;  // pyramid level 1 sampled bilinearly (its sub-pixel phase bias)
    } else if (word == "full-res-features") {
      options->feature_max_mm_per_px = 0.0;  // features on the rectified image whatever its floor sampling
    } else {
      return false;
    }
  }
  return !words.empty();
}

bool Parse(int argc, char** argv, Args* args) {
  for (int i = 1; i < argc; ++i) {
    const std::string flag = argv[i];
    if (flag == "-h" || flag == "--help") return false;
    if (i + 1 >= argc) {
      std::cerr << "bench_drift: " << flag << " needs a value\n";
      return false;
    }
    const std::string value = argv[++i];
    if (flag == "--size") {
      if (std::sscanf(value.c_str(), "%dx%d", &args->width, &args->height) != 2 || args->width < 64 ||
          args->height < 48) {
        std::cerr << "bench_drift: --size wants WxH, e.g. 1288x964\n";
        return false;
      }
    } else if (flag == "--fps") {
      args->fps = std::atof(value.c_str());
    } else if (flag == "--speed") {
      args->speed_mm_s = std::atof(value.c_str());
    } else if (flag == "--length") {
      args->length_mm = std::atof(value.c_str());
    } else if (flag == "--patterns") {
      args->patterns = Split(value);
    } else if (flag == "--textures") {
      args->textures = Split(value);
    } else if (flag == "--conditions") {
      args->conditions = Split(value);
    } else if (flag == "--estimate-tilt") {
      args->estimate_tilt = value == "on";
    } else if (flag == "--seeds") {
      args->seeds.clear();
      for (const std::string& word : Split(value)) args->seeds.push_back(std::strtoull(word.c_str(), nullptr, 10));
      if (args->seeds.empty()) {
        std::cerr << "bench_drift: --seeds wants a list of numbers\n";
        return false;
      }
    } else if (flag == "--variants") {
      args->variants = Split(value);
      FrameTrackerOptions probe;
      for (const std::string& v : args->variants) {
        if (!ApplyVariant(v, &probe)) {
          std::cerr << "bench_drift: unknown variant " << v << " (" << kVariantWords << ", joined by +)\n";
          return false;
        }
      }
    } else if (flag == "--floor-window") {
      args->floor_window_mm = std::atof(value.c_str());
      if (!(args->floor_window_mm >= 0.0)) {
        std::cerr << "bench_drift: --floor-window must be >= 0\n";
        return false;
      }
    } else if (flag == "--disturbances") {
      args->disturbances = Split(value);
      args->disturbances_subset = true;
      for (const std::string& d : args->disturbances) {
        if (!Has({"wave", "tilt", "wobble", "blur", "flicker", "hotspots", "none"}, d)) {
          std::cerr << "bench_drift: unknown disturbance " << d
                    << " (wave, tilt, wobble, blur, flicker, hotspots, none)\n";
          return false;
        }
      }
    } else if (flag == "--trace") {
      args->trace_path = value;
    } else if (flag == "--threads") {
      args->threads = std::atoi(value.c_str());
    } else {
      std::cerr << "bench_drift: unknown flag " << flag << "\n";
      return false;
    }
  }
  if (!(args->fps > 0.0) || !(args->speed_mm_s > 0.0) || !(args->length_mm >= 0.0) || args->threads < 1) {
    std::cerr << "bench_drift: --fps, --speed and --threads must be positive, --length >= 0\n";
    return false;
  }
  return true;
}


SE2 CameraPose(const SE2& T_world_base, const CameraCalibration& calib) { return T_world_base * calib.T_base_cam; }

// Default path of each pattern, after the thesis's C-arm tests (section 2.3.4, results section 3.4); see the header
// comment. For straight / in-and-out / side-to-side / oblique: the leg length; four-points: the side of the square
// the points are drawn in; random: the path length; rotation: unused (30 deg about a pivot).
double DefaultLengthMm(sim::TrajectoryKind kind) {
  switch (kind) {
    case sim::TrajectoryKind::kStraight: return 1750.0;
    case sim::TrajectoryKind::kSideToSide: return 600.0;
    case sim::TrajectoryKind::kInAndOut: return 400.0;
    case sim::TrajectoryKind::kOblique: return 600.0;
    case sim::TrajectoryKind::kFourPoints: return 400.0;
    case sim::TrajectoryKind::kRandom: return 1750.0;
    case sim::TrajectoryKind::kRotation: return 400.0;
  }
  return 400.0;
}

// "name" or "name@LENGTH_MM" -> trajectory kind and length (0: default). False on a bad spec.
bool ParsePatternSpec(const std::string& spec, sim::TrajectoryKind* kind, double* length_mm) {
  const std::size_t at = spec.find('@');
  *length_mm = 0.0;
  if (at != std::string::npos) {
    char* end = nullptr;
    *length_mm = std::strtod(spec.c_str() + at + 1, &end);
    if (end == spec.c_str() + at + 1 || *end != '\0' || !(*length_mm > 0.0)) return false;
  }
  return sim::ParseTrajectoryKind(spec.substr(0, at), kind);
}

// What the floor-height wave alone costs an ideal tracker on this path (from the simulator's truth): the keyframes
// of the optix run measure their motion exactly, at the scale of a keyframe floor distance d_est instead of the
// true d_true = d_cal - h (h: floor height under the camera at the keyframe), so the position error is
// sum over keyframes of (step to the next keyframe or the last frame) x (d_est / d_true - 1).
//   estimator: d_est from FloorScaleEstimator's formula (frame_tracker.hpp floor_mean_window_mm) fed the exact
//              height ratios d_true,k / d_true,k-1: the absolute level is unobservable from images and comes from the
//              calibration as the mean over the travelled path; the best this estimator can do.
//   fixed:     d_est = d_cal (no height estimation): the error is the path's own mean floor height.
struct WaveBound {
  double estimator_pct = 0.0, fixed_pct = 0.0;
};
// The ideal tracker's scale error at each keyframe, d_est / d_true - 1 (see above; fixed_distance: d_est = d_cal).
std::vector<double> KeyframeScaleErrors(const std::vector<Eigen::Vector2d>& cam_path_mm,
                                        const std::vector<double>& height_mm, const std::vector<int>& keyframes,
                                        double d_cal_mm, double window_mm, bool fixed_distance) {
  std::vector<double> scale_error;
  if (keyframes.empty()) return scale_error;
  double chain = 0.0, previous_chain = 0.0, sum = 0.0, weight = 0.0, offset = std::log(d_cal_mm);
  const double log_d0 = std::log(d_cal_mm - height_mm[static_cast<std::size_t>(keyframes[0])]);
  for (std::size_t i = 0; i < keyframes.size(); ++i) {
    const std::size_t k = static_cast<std::size_t>(keyframes[i]);
    const double d_true = d_cal_mm - height_mm[k];
    if (i > 0) {
      const std::size_t prev = static_cast<std::size_t>(keyframes[i - 1]);
      previous_chain = chain;
      chain = std::log(d_true) - log_d0;
      const double s_mm = (cam_path_mm[k] - cam_path_mm[prev]).norm();
      if (window_mm > 0.0 && s_mm > 0.0) {
        const double keep = std::exp(-s_mm / window_mm);
        sum = keep * sum + s_mm * 0.5 * (previous_chain + chain);
        weight = keep * weight + s_mm;
        offset = std::log(d_cal_mm) - sum / weight;
      }
    }
    const double d_est = i == 0 || fixed_distance
                             ? d_cal_mm
                             : std::clamp(std::exp(chain + offset), d_cal_mm - 10.0, d_cal_mm + 10.0);
    scale_error.push_back(d_est / d_true - 1.0);
  }
  return scale_error;
}

WaveBound FloorWaveBound(const std::vector<Eigen::Vector2d>& cam_path_mm, const std::vector<double>& height_mm,
                         const std::vector<int>& keyframes, double d_cal_mm, double window_mm, double path_mm) {
  WaveBound bound;
  if (keyframes.empty() || !(path_mm > 0.0)) return bound;
  const std::vector<double> est = KeyframeScaleErrors(cam_path_mm, height_mm, keyframes, d_cal_mm, window_mm, false);
  const std::vector<double> fix = KeyframeScaleErrors(cam_path_mm, height_mm, keyframes, d_cal_mm, window_mm, true);
  Eigen::Vector2d err_est = Eigen::Vector2d::Zero(), err_fix = Eigen::Vector2d::Zero();
  for (std::size_t i = 0; i < keyframes.size(); ++i) {
    const std::size_t k = static_cast<std::size_t>(keyframes[i]);
    const std::size_t next = i + 1 < keyframes.size() ? static_cast<std::size_t>(keyframes[i + 1]) : cam_path_mm.size() - 1;
    const Eigen::Vector2d step = cam_path_mm[next] - cam_path_mm[k];
    err_est += step * est[i];
    err_fix += step * fix[i];
  }
  bound.estimator_pct = 100.0 * err_est.norm() / path_mm;
  bound.fixed_pct = 100.0 * err_fix.norm() / path_mm;
  return bound;
}

// Trajectory events (save / target / untarget at a time) as evaluation events at the first frame at or after them.
std::vector<TrajectoryEvent> FrameEvents(const sim::Trajectory& trajectory, double fps) {
  std::vector<TrajectoryEvent> events;
  for (const sim::TrajectoryEvent& e : trajectory.events())
    events.push_back(TrajectoryEvent{static_cast<std::int64_t>(std::ceil(e.t_s * fps - 1e-9)), e.command, e.name});
  return events;
}

// The floor-height wave's share of the leg drift (same ideal tracker as FloorWaveBound; fixed_distance: d_est =
// d_cal throughout, else the estimator): the
// error it leaves at every frame, e(j) = e(keyframe i) + (p(j) - p(keyframe i)) x (d_est,i / d_true,i - 1), and the
// worst leg's |e(end) - e(begin)| / leg length. A leg's mean floor height relative to the calibration (the mean
// over the path) is a scale error no floor image can see, so this is the floor for the leg drift too.
double LegWaveBoundPct(const std::vector<Eigen::Vector2d>& cam_path_mm, const std::vector<double>& height_mm,
                       const std::vector<int>& keyframes, double d_cal_mm, double window_mm,
                       const std::vector<Leg>& legs, bool fixed_distance) {
  if (keyframes.empty() || legs.empty()) return std::numeric_limits<double>::quiet_NaN();
  const std::vector<double> scale_error =
      KeyframeScaleErrors(cam_path_mm, height_mm, keyframes, d_cal_mm, window_mm, fixed_distance);
  std::vector<Eigen::Vector2d> err(cam_path_mm.size(), Eigen::Vector2d::Zero());
  Eigen::Vector2d at_key = Eigen::Vector2d::Zero();
  for (std::size_t i = 0; i < keyframes.size(); ++i) {
    const std::size_t k = static_cast<std::size_t>(keyframes[i]);
    at_key = err[k];
    const std::size_t next = i + 1 < keyframes.size() ? static_cast<std::size_t>(keyframes[i + 1]) : cam_path_mm.size();
    for (std::size_t j = k; j < next; ++j) err[j] = at_key + (cam_path_mm[j] - cam_path_mm[k]) * scale_error[i];
    if (next < cam_path_mm.size()) err[next] = at_key + (cam_path_mm[next] - cam_path_mm[k]) * scale_error[i];
  }
  double worst = 0.0;
  for (const Leg& leg : legs)
    if (leg.length_mm >= bench::kMinLegMm)
      worst = std::max(worst, 100.0 * (err[static_cast<std::size_t>(leg.end)] - err[static_cast<std::size_t>(leg.begin)]).norm() /
                                  leg.length_mm);
  return worst;
}

struct RunResult {
  TrajectoryEvaluation eval;
  int lost = 0, degraded = 0, keyframes = 0;
  double track_s = 0.0;
  int frames = 0;
};

}  // namespace

int main(int argc, char** argv) {
  Args args;
  if (!Parse(argc, argv, &args)) {
    std::cerr << "usage: bench_drift [--size WxH] [--fps F] [--speed MM_S] [--length MM] [--patterns \"a b\"]\n"
                 "                   [--textures \"a b\"] [--conditions \"clean realistic occluded\"] [--threads N]\n"
                 "                   [--estimate-tilt on|off] [--seeds \"1 2\"] [--floor-window MM]\n"
                 "                   [--variants \"anchored tilt-on\"]\n"
                 "                   [--disturbances \"wave tilt wobble blur flicker hotspots\"] [--trace FILE]\n";
    return 2;
  }
  std::FILE* trace = nullptr;
  if (!args.trace_path.empty()) {
    trace = std::fopen(args.trace_path.c_str(), "w");
    if (trace == nullptr) {
      std::cerr << "bench_drift: cannot write " << args.trace_path << "\n";
      return 2;
    }
    std::fprintf(trace, "pattern,texture,condition,seed,mode,frame,x_mm,y_mm,yaw_deg,est_x_mm,est_y_mm,est_yaw_deg,"
                        "keyframe,status,floor_mm,true_floor_mm,normal_x_e3,normal_y_e3,true_normal_x_e3,true_normal_y_e3\n");
  }
  const CameraCalibration nominal = bench::ThesisCamera(args.width, args.height, bench::MildBarrelDistortion());
  char lengths[64] = "thesis pattern lengths";
  if (args.length_mm > 0.0) std::snprintf(lengths, sizeof(lengths), "%.0f mm paths", args.length_mm);
  std::printf("# bench_drift: %dx%d, %.1f fps, %.0f mm/s, %s, estimate_tilt %s, floor window %.0f mm\n",
              args.width, args.height, args.fps, args.speed_mm_s, lengths, args.estimate_tilt ? "on" : "off",
              args.floor_window_mm);
  std::printf("# command:");
  for (int i = 0; i < argc; ++i) {
    const std::string arg = argv[i];
    std::printf(arg.find(' ') == std::string::npos ? " %s" : " \"%s\"", arg.c_str());
  }
  std::printf("\n\n<!-- bench_drift -->\n");
  std::printf(
      "| pattern | texture | condition | seed | mode | path mm | rot deg | trans drift %% | envelope %% | leg drift %% | "
      "max mm | revisit mm | rot drift %% | leg rot %% | final mm | final deg | wave bound %% | lost | degraded | "
      "keyframes | frames/s |\n");
  std::printf("|---|---|---|---|---|---|---|---|---|---|---|---|---|---|---|---|---|---|---|---|---|\n");
  std::fflush(stdout);
  struct Worst {
    double trans = 0.0, envelope = 0.0, rot = 0.0;
    int lost = 0;
  };
  std::vector<std::pair<std::string, Worst>> worst;  // key: condition/mode
  // Summary per pattern x texture x condition (optix and thesis rows, averaged over the seeds).
  struct Summary {
    std::string pattern, texture, condition;
    int runs = 0;
    double trans[2] = {0.0, 0.0}, envelope[2] = {0.0, 0.0}, revisit[2] = {-1.0, -1.0}, wave = 0.0, leg_wave = 0.0;
    double leg[2] = {0.0, 0.0}, leg_rot[2] = {0.0, 0.0}, max_mm[2] = {0.0, 0.0};
    int leg_runs = 0, leg_rot_runs = 0;
    int lost[2] = {0, 0};
    bool has_wave = false;
  };
  std::vector<Summary> summaries;
  auto worst_of = [&](const std::string& key) -> Worst& {
    for (auto& w : worst)
      if (w.first == key) return w.second;
    worst.emplace_back(key, Worst{});
    return worst.back().second;
  };

  const auto run_start = std::chrono::steady_clock::now();
  for (const std::string& pattern : args.patterns) {
    sim::TrajectoryOptions to;
    double spec_length_mm = 0.0;
    if (!ParsePatternSpec(pattern, &to.kind, &spec_length_mm)) {
      std::cerr << "bench_drift: unknown pattern " << pattern << " (a pattern name, optionally @LENGTH_MM)\n";
      return 2;
    }
    const double length_mm =
        spec_length_mm > 0.0 ? spec_length_mm : args.length_mm > 0.0 ? args.length_mm : DefaultLengthMm(to.kind);
    to.speed_mm_s = args.speed_mm_s;
    to.yaw_rate_deg_s = 15.0;
    to.length_mm = length_mm;
    to.region_mm = length_mm;
    to.rotation_deg = 30.0;
    to.repetitions = 1;
    to.dwell_s = 0.25;
    // The thesis stopped the C-arm at small intervals along its open-loop translation runs (section 2.3.4.1).
    if (to.kind == sim::TrajectoryKind::kStraight && length_mm > 1000.0) to.stop_every_mm = 500.0;
    to.events = true;  // save / target events only mark the saved points (revisit column); the path is the same
    const sim::Trajectory trajectory = sim::MakeTrajectory(to);
    const std::vector<TrajectoryEvent> events = FrameEvents(trajectory, args.fps);
    const int num_frames = static_cast<int>(trajectory.duration_s() * args.fps) + 1;
    std::vector<Eigen::Vector2d> path;
    for (int k = 0; k < num_frames; ++k)
      path.push_back(CameraPose(trajectory.PoseAt(k / args.fps), nominal).translation_mm());

    for (const std::string& texture_name : args.textures) {
      sim::TextureOptions tex_options;
      if (!sim::ParseTextureKind(texture_name, &tex_options.kind)) {
        std::cerr << "bench_drift: unknown texture " << texture_name << "\n";
        return 2;
      }
      tex_options.seed = 11;
      const auto texture = sim::MakeFloorTexture(tex_options);
      for (const std::string& condition : args.conditions) {
        for (const std::uint64_t seed : args.seeds) {
          // Clean frames do not depend on the disturbance seed: one run.
          if (condition == "clean" && seed != args.seeds.front()) continue;
          sim::DisturbanceOptions dist_options;
          dist_options.seed = seed;
          sim::RenderOptions render;
          render.threads = args.threads;
          double exposure_s = 0.0;
          if (condition == "clean") {
            render.max_time_samples = 1;
          } else if (condition == "realistic" || condition == "occluded") {
            const std::vector<std::string>& on = args.disturbances;
            if (Has(on, "wave")) dist_options.floor.wave_amplitude_mm = 0.8;
            if (Has(on, "tilt")) dist_options.tilt.static_tilt_deg = 0.7;
            if (Has(on, "wobble")) dist_options.tilt.wobble_amplitude_deg = 0.15;
            if (Has(on, "flicker")) dist_options.lighting.flicker_amplitude = 0.05;
            if (Has(on, "hotspots")) dist_options.lighting.hot_spots = 2;
            if (condition == "occluded") dist_options.occlusion.drape_fraction = 0.3;
            if (Has(on, "blur")) {
              exposure_s = 0.003;
            } else {
              render.max_time_samples = 1;
            }
          } else {
            std::cerr << "bench_drift: unknown condition " << condition << "\n";
            return 2;
          }
          std::string condition_label = condition;
          if (args.disturbances_subset && condition != "clean") {
            condition_label += "[";
            for (std::size_t i = 0; i < args.disturbances.size(); ++i)
              condition_label += (i ? "+" : "") + args.disturbances[i];
            condition_label += "]";
          }
          const sim::Disturbances disturbances(dist_options, nominal, path, *texture);
          const CameraCalibration& calibration = disturbances.static_calibration();

          // optix, thesis, then the optix variants (the same frames, so differences are the options' alone).
          std::vector<TrackerMode> modes = {TrackerMode::kOptix, TrackerMode::kThesis};
          std::vector<std::string> labels = {"optix", "thesis"};
          std::vector<FrameTracker> trackers;
          for (std::size_t m = 0; m < 2 + args.variants.size(); ++m) {
            FrameTrackerOptions options;
            options.mode = m == 1 ? TrackerMode::kThesis : TrackerMode::kOptix;
            options.estimate_tilt = args.estimate_tilt;
            options.floor_mean_window_mm = args.floor_window_mm;
            if (m >= 2) {
              const std::string& variant = args.variants[m - 2];
              ApplyVariant(variant, &options);  // validated in Parse
              modes.push_back(TrackerMode::kOptix);
              labels.push_back("optix:" + variant);
            }
            trackers.emplace_back(calibration, options);
          }
          std::vector<RunResult> results(modes.size());
          std::vector<SE2> T_world_cam_est(modes.size(), CameraPose(SE2(), calibration));
          std::vector<std::vector<TrajectorySample>> estimates(modes.size());
          std::vector<TrajectorySample> truth;
          std::vector<int> optix_keyframes;  // frames where the (first) optix tracker switched keyframe
          std::vector<double> height_mm;     // floor height under the camera, truth
          std::vector<Eigen::Vector2d> cam_path_mm;
          for (int k = 0; k < num_frames; ++k) {
            const double t_s = k / args.fps;
            const SE2 T_world_base = trajectory.PoseAt(t_s);
            truth.push_back(TrajectorySample{k, t_s, T_world_base});
            cam_path_mm.push_back(CameraPose(T_world_base, calibration).translation_mm());
            height_mm.push_back(disturbances.FloorHeightMm(cam_path_mm.back()));
            sim::RenderOptions frame_render = render;
            disturbances.ApplyTo(k, t_s, &frame_render);
            const SE2 start = CameraPose(trajectory.PoseAt(t_s - 0.5 * exposure_s), calibration);
            const SE2 end = CameraPose(trajectory.PoseAt(t_s + 0.5 * exposure_s), calibration);
            const CameraCalibration true_calibration = disturbances.CalibrationAt(T_world_base);
            const Eigen::Vector3d true_normal_cam = true_calibration.floor_normal_cam;
            const cv::Mat frame = sim::RenderFrame(*texture, true_calibration, start, end,
                                                   frame_render, 1000 + static_cast<std::uint64_t>(k));
            for (std::size_t m = 0; m < modes.size(); ++m) {
              const auto t0 = std::chrono::steady_clock::now();
              const TrackResult r = trackers[m].Track(frame, static_cast<TimestampNs>(t_s * 1e9));
              results[m].track_s += std::chrono::duration<double>(std::chrono::steady_clock::now() - t0).count();
              ++results[m].frames;
              if (r.status == TrackStatus::kLost) ++results[m].lost;
              if (r.status == TrackStatus::kDegraded) ++results[m].degraded;
              if (r.keyframe_changed) ++results[m].keyframes;
              if (m == 0 && r.keyframe_changed) optix_keyframes.push_back(k);
              if (k > 0) T_world_cam_est[m] = T_world_cam_est[m] * r.T_prev_cur;
              estimates[m].push_back(TrajectorySample{k, t_s, T_world_cam_est[m] * calibration.T_base_cam.inverse()});
              if (trace != nullptr) {
                const SE2& est = estimates[m].back().T_world_base;
                std::fprintf(trace, "%s,%s,%s,%llu,%s,%d,%.4f,%.4f,%.5f,%.4f,%.4f,%.5f,%d,%s,%.5f,%.5f,%.5f,%.5f,%.5f,%.5f\n",
                             pattern.c_str(),
                             texture_name.c_str(), condition.c_str(), static_cast<unsigned long long>(seed),
                             labels[m].c_str(), k, T_world_base.translation_mm().x(), T_world_base.translation_mm().y(),
                             T_world_base.yaw_deg(), est.translation_mm().x(), est.translation_mm().y(), est.yaw_deg(),
                             r.keyframe_changed ? 1 : 0,
                             r.status == TrackStatus::kOk ? "ok" : r.status == TrackStatus::kLost ? "lost" : "degraded",
                             r.floor_distance_mm, calibration.floor_distance_mm - height_mm.back(),
                             1e3 * r.floor_normal_cam.x(), 1e3 * r.floor_normal_cam.y(), 1e3 * true_normal_cam.x(),
                             1e3 * true_normal_cam.y());
              }
            }
          }
          const std::vector<Leg> legs = OneWayLegs(truth);
          for (std::size_t m = 0; m < modes.size(); ++m) {
            EvaluationOptions eval_options;
            results[m].eval = EvaluateTrajectory(AssociateByFrame(truth, estimates[m]), events, eval_options);
            const TrajectoryEvaluation& e = results[m].eval;
            // Rotation drift is a ratio to the cumulative rotation: meaningless for (nearly) straight paths.
            const bool has_rotation = e.cumulative_rotation_deg >= 5.0;
            char rot[32] = "n/a", revisit[32] = "-", wave[80] = "-", leg_t[32] = "-", leg_r[32] = "n/a";
            if (has_rotation) std::snprintf(rot, sizeof(rot), "%.3f", e.rotation_drift_pct);
            const LegDrift leg = WorstLegDrift(legs, truth, estimates[m]);
            if (std::isfinite(leg.translation_pct)) std::snprintf(leg_t, sizeof(leg_t), "%.4f", leg.translation_pct);
            if (std::isfinite(leg.rotation_pct)) std::snprintf(leg_r, sizeof(leg_r), "%.3f", leg.rotation_pct);
            if (e.repositioning_error_mm.n > 0) std::snprintf(revisit, sizeof(revisit), "%.3f", e.repositioning_error_mm.max);
            if (dist_options.floor.wave_amplitude_mm > 0.0) {
              const WaveBound b = FloorWaveBound(cam_path_mm, height_mm, optix_keyframes, calibration.floor_distance_mm,
                                                 args.floor_window_mm, e.path_length_mm);
              const double leg_est = LegWaveBoundPct(cam_path_mm, height_mm, optix_keyframes,
                                                     calibration.floor_distance_mm, args.floor_window_mm, legs, false);
              const double leg_fix = LegWaveBoundPct(cam_path_mm, height_mm, optix_keyframes,
                                                     calibration.floor_distance_mm, args.floor_window_mm, legs, true);
              std::snprintf(wave, sizeof(wave), "%.4f / %.4f, leg %.4f / %.4f", b.estimator_pct, b.fixed_pct, leg_est,
                            leg_fix);
            }
            std::printf(
                "| %s | %s | %s | %llu | %s | %.0f | %.0f | %.4f | %.4f | %s | %.3f | %s | %s | %s | %.3f | %.4f | %s | %d "
                "| %d | %d | %.1f |\n",
                pattern.c_str(), texture_name.c_str(), condition_label.c_str(), static_cast<unsigned long long>(seed),
                labels[m].c_str(), e.path_length_mm, e.cumulative_rotation_deg, e.translation_drift_pct,
                e.translation_envelope_pct, leg_t, e.max_translation_error_mm, revisit, rot, leg_r,
                e.final_translation_error_mm,
                e.final_rotation_error_deg, wave, results[m].lost, results[m].degraded, results[m].keyframes,
                results[m].frames / results[m].track_s);
            Worst& w = worst_of(condition_label + " / " + labels[m]);
            w.trans = std::max(w.trans, e.translation_drift_pct);
            w.envelope = std::max(w.envelope, e.translation_envelope_pct);
            if (has_rotation) w.rot = std::max(w.rot, e.rotation_drift_pct);
            w.lost += results[m].lost;
            if (m < 2) {
              if (m == 0) {
                if (summaries.empty() || summaries.back().pattern != pattern ||
                    summaries.back().texture != texture_name || summaries.back().condition != condition_label)
                  summaries.push_back(Summary{pattern, texture_name, condition_label});
                ++summaries.back().runs;
              }
              Summary& sum = summaries.back();
              sum.trans[m] += e.translation_drift_pct;
              sum.envelope[m] += e.translation_envelope_pct;
              sum.max_mm[m] += e.max_translation_error_mm;
              if (std::isfinite(leg.translation_pct)) {
                sum.leg[m] += leg.translation_pct;
                if (m == 0) ++sum.leg_runs;
              }
              if (std::isfinite(leg.rotation_pct)) {
                sum.leg_rot[m] += leg.rotation_pct;
                if (m == 0) ++sum.leg_rot_runs;
              }
              if (e.repositioning_error_mm.n > 0) sum.revisit[m] = std::max(sum.revisit[m], e.repositioning_error_mm.max);
              sum.lost[m] += results[m].lost;
              if (m == 0 && dist_options.floor.wave_amplitude_mm > 0.0) {
                sum.has_wave = true;
                sum.wave += FloorWaveBound(cam_path_mm, height_mm, optix_keyframes, calibration.floor_distance_mm,
                                           args.floor_window_mm, e.path_length_mm)
                                .estimator_pct;
                sum.leg_wave += LegWaveBoundPct(cam_path_mm, height_mm, optix_keyframes, calibration.floor_distance_mm,
                                                args.floor_window_mm, legs, false);
              }
            }
          }
          std::fflush(stdout);
        }
      }
    }
  }
  std::printf(
      "\n| condition / mode | worst trans drift %% | worst envelope %% | worst rot drift %% | lost frames |\n"
      "|---|---|---|---|---|\n");
  for (const auto& w : worst)
    std::printf("| %s | %.4f | %.4f | %.3f | %d |\n", w.first.c_str(), w.second.trans, w.second.envelope, w.second.rot,
                w.second.lost);
  // Last table (README quotes it): optix against thesis per pattern, both drift measures, means over the seeds.
  std::printf(
      "\n| pattern | texture | condition | seeds | optix drift %% | thesis drift %% | thesis / optix | optix envelope %% | "
      "thesis envelope %% | thesis / optix (envelope) | optix leg %% | thesis leg %% | thesis / optix (leg) | "
      "max mm optix / thesis | thesis / optix (max) | leg rot %% optix / thesis | revisit mm optix / thesis | "
      "wave bound %% | thesis / wave bound (final, leg) | lost optix / thesis |\n"
      "|---|---|---|---|---|---|---|---|---|---|---|---|---|---|---|---|---|---|---|---|\n");
  for (Summary& sum : summaries) {
    const double n = std::max(1, sum.runs);
    for (int m = 0; m < 2; ++m) {
      sum.trans[m] /= n;
      sum.envelope[m] /= n;
      sum.max_mm[m] /= n;
      sum.leg[m] /= std::max(1, sum.leg_runs);
      sum.leg_rot[m] /= std::max(1, sum.leg_rot_runs);
    }
    char leg[96] = "- | - | -", leg_rot[48] = "n/a";
    if (sum.leg_runs > 0)
      std::snprintf(leg, sizeof(leg), "%.4f | %.4f | %.1fx", sum.leg[0], sum.leg[1],
                    sum.leg[1] / std::max(sum.leg[0], 1e-9));
    if (sum.leg_rot_runs > 0) std::snprintf(leg_rot, sizeof(leg_rot), "%.3f / %.3f", sum.leg_rot[0], sum.leg_rot[1]);
    char revisit[48] = "-", wave[32] = "-";
    if (sum.revisit[0] >= 0.0 && sum.revisit[1] >= 0.0)
      std::snprintf(revisit, sizeof(revisit), "%.3f / %.3f", sum.revisit[0], sum.revisit[1]);
    // thesis / wave bound: the largest thesis / optix ratio a tracker at the floor-distance estimator's physical
    // floor could show on these frames (below 10x: the 10x target is out of reach of any estimator of this kind).
    char ideal[48] = "-";
    if (sum.has_wave) {
      std::snprintf(wave, sizeof(wave), "%.4f", sum.wave / n);
      const double leg_wave = sum.leg_wave / n;
      char leg_ratio[24] = "-";
      if (sum.leg_runs > 0 && leg_wave > 0.0) std::snprintf(leg_ratio, sizeof(leg_ratio), "%.1fx", sum.leg[1] / leg_wave);
      std::snprintf(ideal, sizeof(ideal), "%.1fx, %s", sum.trans[1] / std::max(sum.wave / n, 1e-9), leg_ratio);
    }
    std::printf("| %s | %s | %s | %d | %.4f | %.4f | %.1fx | %.4f | %.4f | %.1fx | %s | %.3f / %.3f | %.1fx | %s | %s | %s "
                "| %s | %d / %d |\n",
                sum.pattern.c_str(), sum.texture.c_str(), sum.condition.c_str(), sum.runs, sum.trans[0], sum.trans[1],
                sum.trans[1] / std::max(sum.trans[0], 1e-9), sum.envelope[0], sum.envelope[1],
                sum.envelope[1] / std::max(sum.envelope[0], 1e-9), leg, sum.max_mm[0], sum.max_mm[1],
                sum.max_mm[1] / std::max(sum.max_mm[0], 1e-9), leg_rot, revisit, wave, ideal, sum.lost[0], sum.lost[1]);
  }
  if (trace != nullptr) std::fclose(trace);
  std::printf("\nRun time: %.0f s\n",
              std::chrono::duration<double>(std::chrono::steady_clock::now() - run_start).count());
  return 0;
}
