// optix-sim: renders a simulated floor-camera sequence with exact ground truth (issue "Floor simulator").
// Thin main: flags -> optix::sim::SequenceOptions -> optix::sim::WriteSequence.
#include "optix/calibration_file.hpp"
#include "optix/sim/random.hpp"
#include "optix/sim/sequence_writer.hpp"

#include "../cli_checks.hpp"

#include <CLI/CLI.hpp>

#include <chrono>
#include <cmath>
#include <cstdio>
#include <fstream>
#include <iostream>
#include <sstream>
#include <stdexcept>
#include <string>

namespace {

constexpr int kExitOk = 0;
constexpr int kExitInternal = 1;
constexpr int kExitUsage = 2;
constexpr int kExitBadInput = 3;
constexpr int kExitWriteFailed = 4;

const char* kFooter =
    "Output directory: frame_%06d.png, groundtruth.csv (frame,t_s,x_mm,y_mm,yaw_deg: true base pose), "
    "frame_truth.csv (true floor distance/normal, faults), calib.yaml (true calibration incl. the static tilt), "
    "calib_perturbed.yaml (--perturb-calib), events.txt (optix-track --events), manifest.json (all parameters).\n"
    "The same options and seeds give byte-identical output; --threads does not change it.\n"
    "Exit codes: 0 success; 1 internal error; 2 bad command line or invalid option values; 3 an input file "
    "(--calib, --photo) is missing or unreadable; 4 the output cannot be written.";

// The thesis camera (section 2.2.3.1): Chameleon 1288x964, its K and D, thesis scale 0.137 mm/px.
optix::CameraCalibration ThesisCamera() {
  optix::CameraCalibration c;
  c.image_width = 1288;
  c.image_height = 964;
  c.camera_matrix << 722.473, 0, 666.673, 0, 724.568, 439.090, 0, 0, 1;
  c.distortion_coefficients = {-0.385, 0.227, 0.00110, -0.000491, -0.0848};
  c.floor_distance_mm = 0.137 * std::sqrt(722.473 * 724.568);
  return c;
}

// Same lens on a sensor of another resolution (pixel pitch scaled): K scaled about the pixel grid's corner.
void Resize(int width, int height, optix::CameraCalibration* c) {
  const double sx = static_cast<double>(width) / c->image_width, sy = static_cast<double>(height) / c->image_height;
  c->camera_matrix(0, 0) *= sx;
  c->camera_matrix(0, 1) *= sx;
  c->camera_matrix(0, 2) = (c->camera_matrix(0, 2) + 0.5) * sx - 0.5;
  c->camera_matrix(1, 1) *= sy;
  c->camera_matrix(1, 2) = (c->camera_matrix(1, 2) + 0.5) * sy - 0.5;
  c->image_width = width;
  c->image_height = height;
}

bool ParseSize(const std::string& text, int* w, int* h) {
  char x = 0;
  std::istringstream in(text);
  if (!(in >> *w >> x >> *h) || (x != 'x' && x != 'X') || *w < 16 || *h < 16 || *w > 20000 || *h > 20000) return false;
  std::string rest;
  return !(in >> rest);
}

}  // namespace

int main(int argc, char** argv) {
  using namespace optix::sim;
  CLI::App app{
      "optix-sim: renders what the floor camera of a C-arm base sees along a known trajectory (textures in world "
      "mm, exact lens and floor-plane geometry, supersampling, motion blur, optics blur, ring-light vignetting, "
      "sensor noise, and switchable seeded disturbances), with exact ground truth, calibration, events and a "
      "manifest. Example:\n  optix-sim --out seq --texture terrazzo --trajectory side-to-side --speed 40 --fps 8"};
  app.footer(kFooter);
  app.set_version_flag("--version", std::string("optix-sim ") + OPTIX_SIM_VERSION);
  optix::tools::OneLineErrors(app, "optix-sim");

  std::string out_dir, calib_path, size_text, texture_name = "terrazzo", trajectory_name = "straight", preset;
  std::uint64_t seed = 1;
  SequenceOptions o;
  bool no_noise = false, no_events = false, quiet = false, perturb = false;
  double exposure_ms = o.exposure_s * 1000.0;
  std::vector<double> pivot;

  app.add_option("--out", out_dir, "Output directory (created; files of the same names are replaced)")->required();
  app.add_option("--seed", seed, "Master seed: texture, disturbances, trajectory and noise seeds derive from it")
      ->capture_default_str();
  app.add_option("--calib", calib_path,
                 "Nominal camera calibration file (OpenCV YAML). Default: the thesis camera, 1288x964, its K and D, "
                 "0.137 mm/px (floor distance 99.1 mm)");
  app.add_option("--size", size_text, "Image size WxH: the same lens on a sensor of this resolution (e.g. 322x241 for "
                                      "quick tests)");
  app.add_option("--preset", preset,
                 "realistic: floor wave +-0.8 mm, mount tilt 0.7 deg, wobble +-0.15 deg, flicker 5 %, 2 hot spots "
                 "(explicit flags override it)")
      ->check(CLI::IsMember({"clean", "realistic"}));

  auto* tex = app.add_option_group("Texture");
  tex->add_option("--texture", texture_name, "speckle | terrazzo | epoxy | photo | uniform")->capture_default_str();
  tex->add_option("--photo", o.texture.photo_path, "Grey or colour image for --texture photo, tiled on the floor");
  tex->add_option("--photo-mm-per-px", o.texture.photo_mm_per_px, "Scale of the photo on the floor, mm per pixel")
      ->capture_default_str()
      ->check(optix::tools::FiniteIn(1e-3, 100.0));
  tex->add_option("--texel-mm", o.texture.texel_mm, "Procedural texel pitch, mm")->capture_default_str();
  tex->add_option("--contrast", o.texture.contrast, "Texture contrast factor around its mean")->capture_default_str();

  auto* traj = app.add_option_group("Trajectory (thesis 2.3.4)");
  traj->add_option("--trajectory", trajectory_name,
                   "straight | rotation | side-to-side | in-and-out | oblique | four-points | random")
      ->capture_default_str();
  traj->add_option("--speed", o.trajectory.speed_mm_s, "Cruise speed of the base, mm/s")->capture_default_str();
  traj->add_option("--yaw-rate", o.trajectory.yaw_rate_deg_s, "Cruise yaw rate, deg/s")->capture_default_str();
  traj->add_option("--accel", o.trajectory.acceleration_mm_s2, "Acceleration, mm/s^2")->capture_default_str()
      ->check(optix::tools::FiniteIn(0.0, 1e5));
  traj->add_option("--length", o.trajectory.length_mm, "Travel (straight, side-to-side, in-and-out, oblique, random), mm")
      ->capture_default_str();
  traj->add_option("--rotation", o.trajectory.rotation_deg, "Rotation amplitude / oblique yaw change, deg")
      ->capture_default_str();
  traj->add_option("--pivot", pivot, "Rotation pivot in the base frame X,Y mm (default 400,-300)")->delimiter(',')
      ->expected(2);
  traj->add_option("--repetitions", o.trajectory.repetitions, "Returns to the saved points / rotation cycles")
      ->capture_default_str();
  traj->add_option("--dwell", o.trajectory.dwell_s, "Rest at each stop, s")->capture_default_str()
      ->check(optix::tools::FiniteIn(0.0, 3600.0));
  traj->add_option("--stop-every", o.trajectory.stop_every_mm, "Straight: stop every this many mm (0: no stops)")
      ->capture_default_str()
      ->check(optix::tools::FiniteIn(0.0, 1e6));
  traj->add_option("--region", o.trajectory.region_mm, "Four points: side of their square, mm")->capture_default_str()
      ->check(optix::tools::FiniteIn(0.0, 1e5));
  traj->add_flag("--no-events", no_events, "Do not emit save/target/untarget events");
  traj->add_option("--fps", o.fps, "Frame rate (thesis ~8)")->capture_default_str();
  traj->add_option("--exposure-ms", exposure_ms, "Exposure (motion blur), ms; 0 = none")->capture_default_str();
  traj->add_option("--max-frames", o.max_frames, "Stop after this many camera frames (0: whole trajectory)")
      ->capture_default_str();

  auto* ren = app.add_option_group("Rendering");
  ren->add_option("--supersampling", o.render.supersampling, "Samples per pixel per axis")->capture_default_str();
  ren->add_option("--max-time-samples", o.render.max_time_samples, "Motion blur time samples at most (1: off)")
      ->capture_default_str();
  ren->add_option("--max-samples-per-pixel", o.render.max_samples_per_pixel,
                  "Cap on space x time samples per pixel; beyond it motion-blur samples interleave (0: no cap)")
      ->capture_default_str();
  ren->add_option("--blur-sigma", o.render.optics_blur_sigma_px, "Optics blur, Gaussian sigma px (0: off)")
      ->capture_default_str();
  ren->add_option("--vignetting", o.render.vignetting, "Ring-light illumination loss at the image corner, 0..1")
      ->capture_default_str();
  ren->add_option("--white-level", o.render.white_level_dn, "Grey value of reflectance 1 at the centre")
      ->capture_default_str();
  ren->add_option("--full-well", o.render.full_well_electrons, "Electrons at 255 DN (shot noise)")->capture_default_str()
      ->check(optix::tools::FiniteIn(0.0, 1e7));
  ren->add_option("--read-noise", o.render.read_noise_electrons, "Read noise, electrons RMS")->capture_default_str()
      ->check(optix::tools::FiniteIn(0.0, 1e4));
  ren->add_flag("--no-noise", no_noise, "Noise-free sensor");
  ren->add_option("--threads", o.render.threads, "Rendering threads (output does not depend on it)")
      ->capture_default_str();
  ren->add_option("--video", o.video_file, "Also write a lossless FFV1 video of this name in the output directory");

  auto* dis = app.add_option_group("Disturbances (all off by default)");
  auto& d = o.disturbances;
  dis->add_option("--floor-wave", d.floor.wave_amplitude_mm, "Floor height wave peak amplitude, mm");
  dis->add_option("--floor-wavelength", d.floor.wave_length_mm, "Floor wave length, mm")->capture_default_str();
  dis->add_option("--bumps", d.floor.bumps_per_m2, "Floor bumps per m^2");
  dis->add_option("--bump-height", d.floor.bump_height_mm, "Bump height, mm")->capture_default_str();
  dis->add_option("--bump-radius", d.floor.bump_radius_mm, "Bump radius (sigma), mm")->capture_default_str();
  dis->add_option("--tilt", d.tilt.static_tilt_deg, "Static mount tilt, deg (written to calib.yaml)");
  dis->add_option("--tilt-azimuth", d.tilt.static_azimuth_deg, "Direction of the tilt in the image, deg from +u")
      ->capture_default_str()
      ->check(optix::tools::FiniteIn(-360.0, 360.0));
  dis->add_option("--wobble", d.tilt.wobble_amplitude_deg, "Dynamic tilt wobble amplitude, deg (not in calib.yaml)");
  dis->add_option("--wobble-length", d.tilt.wobble_length_mm, "Wobble wavelength over the floor, mm")
      ->capture_default_str();
  dis->add_option("--flicker", d.lighting.flicker_amplitude, "Lighting/exposure flicker, relative amplitude");
  dis->add_option("--flicker-hz", d.lighting.flicker_hz, "Flicker frequency, Hz")->capture_default_str();
  dis->add_option("--hot-spots", d.lighting.hot_spots, "Specular hot spots fixed in the image");
  dis->add_option("--hot-spot-peak", d.lighting.hot_spot_peak, "Hot spot peak, fraction of white")
      ->capture_default_str();
  dis->add_option("--hot-spot-sigma", d.lighting.hot_spot_sigma_px, "Hot spot radius at 1288 px width")
      ->capture_default_str();
  dis->add_option("--drape", d.occlusion.drape_fraction, "Fraction of the valid image covered by a drape");
  dis->add_option("--paper", d.occlusion.paper_sheets, "Sheets of A4 paper on the floor along the path");
  dis->add_option("--blood", d.occlusion.blood_spots, "Blood-like spots along the path");
  dis->add_option("--blood-appear", d.occlusion.blood_appear_s, "Time the blood spots appear, s")
      ->capture_default_str();
  dis->add_option("--textureless", d.occlusion.textureless_patches, "Textureless patches along the path");
  dis->add_option("--textureless-size", d.occlusion.textureless_size_mm, "Textureless patch size, mm")
      ->capture_default_str();
  dis->add_option("--drop", d.frames.drop_probability, "Probability a frame is dropped");
  dis->add_option("--duplicate", d.frames.duplicate_probability, "Probability a frame is delivered twice");
  dis->add_flag("--perturb-calib", perturb, "Also write calib_perturbed.yaml (a calibration error)");
  dis->add_option("--perturb-distance", o.calibration_error.floor_distance_mm, "Its floor distance error, mm")
      ->capture_default_str()
      ->check(optix::tools::FiniteIn(-1000.0, 1000.0));
  dis->add_option("--perturb-focal", o.calibration_error.focal_fraction, "Its relative focal length error")
      ->capture_default_str();
  dis->add_option("--perturb-tilt", o.calibration_error.tilt_deg, "Its extra tilt, deg")->capture_default_str();
  app.add_flag("--quiet", quiet, "No progress on stderr");

  try {
    app.parse(argc, argv);
  } catch (const CLI::ParseError& e) {
    const int code = app.exit(e);
    return code == 0 ? kExitOk : kExitUsage;
  }

  auto usage = [](const std::string& message) {
    std::cerr << "optix-sim: " << message << "\n";
    return kExitUsage;
  };
  if (!ParseTextureKind(texture_name, &o.texture.kind)) return usage("unknown --texture '" + texture_name + "'");
  if (!ParseTrajectoryKind(trajectory_name, &o.trajectory.kind))
    return usage("unknown --trajectory '" + trajectory_name + "'");
  if (!pivot.empty()) o.trajectory.pivot_in_base_mm = Eigen::Vector2d(pivot[0], pivot[1]);
  o.trajectory.events = !no_events;
  o.exposure_s = exposure_ms / 1000.0;
  o.calibration_error.enabled = perturb;
  if (no_noise) o.render.full_well_electrons = 0.0;
  if (preset == "realistic") {
    auto unset = [&](const char* flag) { return app.count(flag) == 0; };
    if (unset("--floor-wave")) d.floor.wave_amplitude_mm = 0.8;
    if (unset("--tilt")) d.tilt.static_tilt_deg = 0.7;
    if (unset("--wobble")) d.tilt.wobble_amplitude_deg = 0.15;
    if (unset("--flicker")) d.lighting.flicker_amplitude = 0.05;
    if (unset("--hot-spots")) d.lighting.hot_spots = 2;
  }
  // Seeds: all from the master seed, independent streams.
  o.texture.seed = HashCombine(seed, 1);
  o.disturbances.seed = HashCombine(seed, 2);
  o.trajectory.seed = HashCombine(seed, 3);
  o.noise_seed = HashCombine(seed, 4);
  o.calibration_error_seed = HashCombine(seed, 5);

  try {
    o.calibration = ThesisCamera();
    if (!calib_path.empty()) {
      if (!std::ifstream(calib_path)) {
        std::cerr << "optix-sim: " << calib_path << ": cannot open the calibration file\n";
        return kExitBadInput;
      }
      o.calibration = optix::LoadCalibrationFile(calib_path);
      o.calibration.floor_normal_cam = Eigen::Vector3d(0, 0, 1);  // the tilt comes from --tilt
    }
  } catch (const optix::CalibrationError& e) {
    std::cerr << "optix-sim: " << e.what() << "\n";
    return kExitBadInput;
  }
  if (!size_text.empty()) {
    int w = 0, h = 0;
    if (!ParseSize(size_text, &w, &h)) return usage("--size must be WxH with 16..20000 px each, got '" + size_text + "'");
    Resize(w, h, &o.calibration);
  }
  if (o.texture.kind == TextureKind::kPhoto && !o.texture.photo_path.empty()) {
    try {
      MakeFloorTexture(o.texture);  // reads the photo: a bad file is an input error, not an output one
    } catch (const std::runtime_error& e) {
      std::cerr << "optix-sim: " << e.what() << "\n";
      return kExitBadInput;
    } catch (const std::invalid_argument&) {
      // reported by IsValid below
    }
  }
  std::string error;
  if (!o.IsValid(&error)) return usage(error);

  const auto start = std::chrono::steady_clock::now();
  auto progress = [&](std::int64_t done, std::int64_t total) {
    if (quiet) return;
    const double s = std::chrono::duration<double>(std::chrono::steady_clock::now() - start).count();
    std::fprintf(stderr, "\roptix-sim: frame %lld/%lld  %.0f ms/frame", static_cast<long long>(done),
                 static_cast<long long>(total), 1000.0 * s / static_cast<double>(done));
    if (done == total) std::fprintf(stderr, "\n");
  };
  try {
    const SequenceSummary s = WriteSequence(o, out_dir, progress);
    if (!quiet)
      std::fprintf(stderr,
                   "optix-sim: wrote %lld frames (%lld dropped, %lld duplicated), %lld events, %.1f s, path %.1f mm, "
                   "rotation %.1f deg -> %s\n",
                   static_cast<long long>(s.frames_written), static_cast<long long>(s.dropped),
                   static_cast<long long>(s.duplicated), static_cast<long long>(s.events), s.duration_s,
                   s.path_length_mm, s.cumulative_rotation_deg, out_dir.c_str());
  } catch (const std::invalid_argument& e) {
    std::cerr << "optix-sim: " << e.what() << "\n";
    return kExitUsage;
  } catch (const std::runtime_error& e) {
    std::cerr << "optix-sim: " << e.what() << "\n";
    return kExitWriteFailed;
  } catch (const std::exception& e) {
    std::cerr << "optix-sim: internal error: " << e.what() << "\n";
    return kExitInternal;
  }
  return kExitOk;
}
