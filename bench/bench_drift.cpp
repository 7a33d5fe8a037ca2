// bench_drift: drift of the FrameTracker, optix mode against the thesis baseline, on the simulator suite.
//
// For every thesis motion pattern x floor texture x condition it renders the sequence in memory (optix_sim), feeds
// the same frames to both tracker modes, accumulates T_prev_cur into a base trajectory and evaluates it against the
// truth with optix/trajectory_metrics.hpp: translation drift (% of distance), rotation drift (% of cumulative
// rotation), final errors, lost frames and tracking frames per second. Prints a markdown table.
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
//                    [--seeds "1 2 3"] [--floor-window MM]
// --seeds: disturbance seeds (floor wave phases, wobble, hot spots, drape side); one table row per seed.
// --floor-window: FrameTrackerOptions::floor_mean_window_mm (0: the distance chain anchored at the first frame).
// --disturbances "wave tilt wobble blur flicker hotspots": the disturbances of realistic / occluded that are on
//   (default all; "none": sensor noise only), for error-budget runs; the condition is labelled e.g.
//   realistic[wobble].
// --variants "anchored tilt-on anchored+tilt-on": extra optix trackers on the same frames, rows "optix:<variant>"
//   (anchored: floor_mean_window_mm = 0; tilt-on / tilt-off: estimate_tilt).
// Defaults keep the run to a few minutes on a laptop core: 644x482, 8 fps, 60 mm/s, 400 mm paths.
// The table starts with a line <!-- bench_drift --> so a results script can splice it into docs.
#include "thesis_camera.hpp"
#include "optix/frame_tracker.hpp"
#include "optix/sim/disturbances.hpp"
#include "optix/sim/floor_texture.hpp"
#include "optix/sim/renderer.hpp"
#include "optix/sim/trajectory.hpp"
#include "optix/trajectory_metrics.hpp"

#include <chrono>
#include <cstdint>
#include <cstdio>
#include <cstdlib>
#include <iostream>
#include <sstream>
#include <string>
#include <vector>

using namespace optix;

namespace {

struct Args {
  int width = 644, height = 482;
  double fps = 8.0;
  double speed_mm_s = 60.0;
  double length_mm = 400.0;
  std::vector<std::string> patterns = {"straight", "rotation",    "side-to-side", "in-and-out",
                                       "oblique",  "four-points", "random"};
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
      for (const std::string& v : args->variants) {
        if (v.find("tilt-on") == std::string::npos && v.find("tilt-off") == std::string::npos &&
            v.find("anchored") == std::string::npos) {
          std::cerr << "bench_drift: unknown variant " << v << " (tilt-on, tilt-off, anchored, joined by +)\n";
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
    } else if (flag == "--threads") {
      args->threads = std::atoi(value.c_str());
    } else {
      std::cerr << "bench_drift: unknown flag " << flag << "\n";
      return false;
    }
  }
  if (!(args->fps > 0.0) || !(args->speed_mm_s > 0.0) || !(args->length_mm > 0.0) || args->threads < 1) {
    std::cerr << "bench_drift: --fps, --speed, --length and --threads must be positive\n";
    return false;
  }
  return true;
}


SE2 CameraPose(const SE2& T_world_base, const CameraCalibration& calib) { return T_world_base * calib.T_base_cam; }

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
                 "                   [--disturbances \"wave tilt wobble blur flicker hotspots\"]\n";
    return 2;
  }
  const CameraCalibration nominal = bench::ThesisCamera(args.width, args.height, bench::MildBarrelDistortion());
  std::printf("# bench_drift: %dx%d, %.1f fps, %.0f mm/s, %.0f mm paths, estimate_tilt %s, floor window %.0f mm\n",
              args.width, args.height, args.fps, args.speed_mm_s, args.length_mm, args.estimate_tilt ? "on" : "off",
              args.floor_window_mm);
  std::printf("# command:");
  for (int i = 0; i < argc; ++i) {
    const std::string arg = argv[i];
    std::printf(arg.find(' ') == std::string::npos ? " %s" : " \"%s\"", arg.c_str());
  }
  std::printf("\n\n<!-- bench_drift -->\n");
  std::printf(
      "| pattern | texture | condition | seed | mode | path mm | rot deg | trans drift %% | rot drift %% | "
      "final mm | final deg | lost | degraded | keyframes | frames/s |\n");
  std::printf("|---|---|---|---|---|---|---|---|---|---|---|---|---|---|---|\n");
  std::fflush(stdout);
  struct Worst {
    double trans = 0.0, rot = 0.0;
    int lost = 0;
  };
  std::vector<std::pair<std::string, Worst>> worst;  // key: condition/mode
  auto worst_of = [&](const std::string& key) -> Worst& {
    for (auto& w : worst)
      if (w.first == key) return w.second;
    worst.emplace_back(key, Worst{});
    return worst.back().second;
  };

  for (const std::string& pattern : args.patterns) {
    sim::TrajectoryOptions to;
    if (!sim::ParseTrajectoryKind(pattern, &to.kind)) {
      std::cerr << "bench_drift: unknown pattern " << pattern << "\n";
      return 2;
    }
    to.speed_mm_s = args.speed_mm_s;
    to.yaw_rate_deg_s = 15.0;
    to.length_mm = args.length_mm;
    to.region_mm = args.length_mm;
    to.rotation_deg = 30.0;
    to.repetitions = 1;
    to.dwell_s = 0.25;
    to.events = false;
    const sim::Trajectory trajectory = sim::MakeTrajectory(to);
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
              if (variant.find("tilt-on") != std::string::npos) options.estimate_tilt = true;
              if (variant.find("tilt-off") != std::string::npos) options.estimate_tilt = false;
              if (variant.find("anchored") != std::string::npos) options.floor_mean_window_mm = 0.0;
              modes.push_back(TrackerMode::kOptix);
              labels.push_back("optix:" + variant);
            }
            trackers.emplace_back(calibration, options);
          }
          std::vector<RunResult> results(modes.size());
          std::vector<SE2> T_world_cam_est(modes.size(), CameraPose(SE2(), calibration));
          std::vector<std::vector<TrajectorySample>> estimates(modes.size());
          std::vector<TrajectorySample> truth;
          for (int k = 0; k < num_frames; ++k) {
            const double t_s = k / args.fps;
            const SE2 T_world_base = trajectory.PoseAt(t_s);
            truth.push_back(TrajectorySample{k, t_s, T_world_base});
            sim::RenderOptions frame_render = render;
            disturbances.ApplyTo(k, t_s, &frame_render);
            const SE2 start = CameraPose(trajectory.PoseAt(t_s - 0.5 * exposure_s), calibration);
            const SE2 end = CameraPose(trajectory.PoseAt(t_s + 0.5 * exposure_s), calibration);
            const cv::Mat frame = sim::RenderFrame(*texture, disturbances.CalibrationAt(T_world_base), start, end,
                                                   frame_render, 1000 + static_cast<std::uint64_t>(k));
            for (std::size_t m = 0; m < modes.size(); ++m) {
              const auto t0 = std::chrono::steady_clock::now();
              const TrackResult r = trackers[m].Track(frame, static_cast<TimestampNs>(t_s * 1e9));
              results[m].track_s += std::chrono::duration<double>(std::chrono::steady_clock::now() - t0).count();
              ++results[m].frames;
              if (r.status == TrackStatus::kLost) ++results[m].lost;
              if (r.status == TrackStatus::kDegraded) ++results[m].degraded;
              if (r.keyframe_changed) ++results[m].keyframes;
              if (k > 0) T_world_cam_est[m] = T_world_cam_est[m] * r.T_prev_cur;
              estimates[m].push_back(TrajectorySample{k, t_s, T_world_cam_est[m] * calibration.T_base_cam.inverse()});
            }
          }
          for (std::size_t m = 0; m < modes.size(); ++m) {
            EvaluationOptions eval_options;
            results[m].eval = EvaluateTrajectory(AssociateByFrame(truth, estimates[m]), {}, eval_options);
            const TrajectoryEvaluation& e = results[m].eval;
            // Rotation drift is a ratio to the cumulative rotation: meaningless for (nearly) straight paths.
            const bool has_rotation = e.cumulative_rotation_deg >= 5.0;
            char rot[32] = "n/a";
            if (has_rotation) std::snprintf(rot, sizeof(rot), "%.3f", e.rotation_drift_pct);
            std::printf("| %s | %s | %s | %llu | %s | %.0f | %.0f | %.4f | %s | %.3f | %.4f | %d | %d | %d | %.1f |\n",
                        pattern.c_str(), texture_name.c_str(), condition_label.c_str(), static_cast<unsigned long long>(seed),
                        labels[m].c_str(), e.path_length_mm, e.cumulative_rotation_deg, e.translation_drift_pct, rot,
                        e.final_translation_error_mm, e.final_rotation_error_deg, results[m].lost, results[m].degraded,
                        results[m].keyframes, results[m].frames / results[m].track_s);
            Worst& w = worst_of(condition_label + " / " + labels[m]);
            w.trans = std::max(w.trans, e.translation_drift_pct);
            if (has_rotation) w.rot = std::max(w.rot, e.rotation_drift_pct);
            w.lost += results[m].lost;
          }
          std::fflush(stdout);
        }
      }
    }
  }
  std::printf("\n| condition / mode | worst trans drift %% | worst rot drift %% | lost frames |\n|---|---|---|---|\n");
  for (const auto& w : worst)
    std::printf("| %s | %.4f | %.3f | %d |\n", w.first.c_str(), w.second.trans, w.second.rot, w.second.lost);
  return 0;
}
