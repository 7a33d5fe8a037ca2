// Sequence writer (sequence_writer.hpp): frames, ground truth, calibration, events and manifest of one sequence.
#include "optix/sim/sequence_writer.hpp"

#include "optix/calibration_file.hpp"
#include "optix/sim/random.hpp"

#include <nlohmann/json.hpp>
#include <opencv2/imgcodecs.hpp>
#include <opencv2/videoio.hpp>

#include <Eigen/Geometry>

#include <cinttypes>
#include <cmath>
#include <cstdio>
#include <filesystem>
#include <fstream>
#include <memory>
#include <sstream>
#include <stdexcept>

namespace optix::sim {

namespace fs = std::filesystem;

bool SequenceOptions::IsValid(std::string* error) const {
  auto fail = [&](const std::string& message) {
    if (error) *error = message;
    return false;
  };
  std::string inner;
  if (!calibration.IsValid(&inner)) return fail("calibration: " + inner);
  if (!texture.IsValid(&inner)) return fail("texture: " + inner);
  if (!render.IsValid(&inner)) return fail("render: " + inner);
  if (!disturbances.IsValid(&inner)) return fail("disturbances: " + inner);
  if (!trajectory.IsValid(&inner)) return fail("trajectory: " + inner);
  if (!(std::isfinite(fps) && fps > 0.0 && fps <= 10000.0)) return fail("fps must be in (0, 10000]");
  if (!(std::isfinite(exposure_s) && exposure_s >= 0.0 && exposure_s <= 1.0 / fps))
    return fail("exposure must be in [0, 1/fps] s");
  if (max_frames < 0) return fail("max_frames must be >= 0");
  if (!(std::isfinite(calibration_error.floor_distance_mm) && std::isfinite(calibration_error.focal_fraction) &&
        std::abs(calibration_error.focal_fraction) < 0.5 && std::isfinite(calibration_error.tilt_deg) &&
        std::abs(calibration_error.tilt_deg) < 10.0))
    return fail("calibration error values must be finite (|focal fraction| < 0.5, |tilt| < 10 deg)");
  return true;
}

namespace {

std::string Format(const char* format, double a) {
  char buffer[64];
  std::snprintf(buffer, sizeof(buffer), format, a);
  return buffer;
}

// Fixed-precision text so the files are byte-identical for the same options (and never "-0.000000").
std::string Fixed(double value) {
  if (std::abs(value) < 5e-7) value = 0.0;
  return Format("%.6f", value);
}

void WriteTextFile(const fs::path& path, const std::string& text) {
  std::ofstream out(path, std::ios::binary | std::ios::trunc);
  if (!out) throw std::runtime_error(path.string() + ": cannot open for writing");
  out << text;
  out.close();
  if (!out) throw std::runtime_error(path.string() + ": write failed");
}

nlohmann::ordered_json CalibrationJson(const CameraCalibration& c) {
  nlohmann::ordered_json j;
  j["image_width"] = c.image_width;
  j["image_height"] = c.image_height;
  j["camera_matrix"] = {c.camera_matrix(0, 0), c.camera_matrix(0, 1), c.camera_matrix(0, 2),
                        c.camera_matrix(1, 0), c.camera_matrix(1, 1), c.camera_matrix(1, 2),
                        c.camera_matrix(2, 0), c.camera_matrix(2, 1), c.camera_matrix(2, 2)};
  j["distortion_coefficients"] = c.distortion_coefficients;
  j["floor_distance_mm"] = c.floor_distance_mm;
  j["floor_normal_cam"] = {c.floor_normal_cam.x(), c.floor_normal_cam.y(), c.floor_normal_cam.z()};
  j["T_base_cam"] = {{"x_mm", c.T_base_cam.x_mm()}, {"y_mm", c.T_base_cam.y_mm()}, {"yaw_deg", c.T_base_cam.yaw_deg()}};
  j["isocentre_in_base_mm"] = {c.isocentre_in_base_mm.x(), c.isocentre_in_base_mm.y()};
  return j;
}

nlohmann::ordered_json ManifestJson(const SequenceOptions& o, const SequenceSummary& s) {
  nlohmann::ordered_json j;
  j["generator"] = "optix-sim";
  j["format_version"] = 1;
  j["calibration_nominal"] = CalibrationJson(o.calibration);
  j["texture"] = {{"kind", TextureKindName(o.texture.kind)},
                  {"seed", o.texture.seed},
                  {"texel_mm", o.texture.texel_mm},
                  {"tile_texels", o.texture.tile_texels},
                  {"contrast", o.texture.contrast},
                  {"uniform_reflectance", o.texture.uniform_reflectance},
                  {"photo_path", o.texture.photo_path},
                  {"photo_mm_per_px", o.texture.photo_mm_per_px}};
  const RenderOptions& r = o.render;
  j["render"] = {{"supersampling", r.supersampling},
                 {"max_time_samples", r.max_time_samples},
                 {"max_blur_step_px", r.max_blur_step_px},
                 {"max_samples_per_pixel", r.max_samples_per_pixel},
                 {"optics_blur_sigma_px", r.optics_blur_sigma_px},
                 {"vignetting", r.vignetting},
                 {"white_level_dn", r.white_level_dn},
                 {"full_well_electrons", r.full_well_electrons},
                 {"read_noise_electrons", r.read_noise_electrons}};
  const DisturbanceOptions& d = o.disturbances;
  j["disturbances"] = {
      {"seed", d.seed},
      {"floor", {{"wave_amplitude_mm", d.floor.wave_amplitude_mm}, {"wave_length_mm", d.floor.wave_length_mm},
                 {"bumps_per_m2", d.floor.bumps_per_m2}, {"bump_height_mm", d.floor.bump_height_mm},
                 {"bump_radius_mm", d.floor.bump_radius_mm}}},
      {"tilt", {{"static_tilt_deg", d.tilt.static_tilt_deg}, {"static_azimuth_deg", d.tilt.static_azimuth_deg},
                {"wobble_amplitude_deg", d.tilt.wobble_amplitude_deg}, {"wobble_length_mm", d.tilt.wobble_length_mm}}},
      {"lighting", {{"flicker_amplitude", d.lighting.flicker_amplitude}, {"flicker_hz", d.lighting.flicker_hz},
                    {"hot_spots", d.lighting.hot_spots}, {"hot_spot_peak", d.lighting.hot_spot_peak},
                    {"hot_spot_sigma_px", d.lighting.hot_spot_sigma_px}}},
      {"occlusion", {{"drape_fraction", d.occlusion.drape_fraction}, {"paper_sheets", d.occlusion.paper_sheets},
                     {"blood_spots", d.occlusion.blood_spots}, {"blood_appear_s", d.occlusion.blood_appear_s},
                     {"textureless_patches", d.occlusion.textureless_patches},
                     {"textureless_size_mm", d.occlusion.textureless_size_mm}}},
      {"frames", {{"drop_probability", d.frames.drop_probability},
                  {"duplicate_probability", d.frames.duplicate_probability}}}};
  const TrajectoryOptions& t = o.trajectory;
  j["trajectory"] = {{"kind", TrajectoryKindName(t.kind)},
                     {"speed_mm_s", t.speed_mm_s},
                     {"yaw_rate_deg_s", t.yaw_rate_deg_s},
                     {"acceleration_mm_s2", t.acceleration_mm_s2},
                     {"length_mm", t.length_mm},
                     {"rotation_deg", t.rotation_deg},
                     {"pivot_in_base_mm", {t.pivot_in_base_mm.x(), t.pivot_in_base_mm.y()}},
                     {"repetitions", t.repetitions},
                     {"dwell_s", t.dwell_s},
                     {"stop_every_mm", t.stop_every_mm},
                     {"region_mm", t.region_mm},
                     {"seed", t.seed},
                     {"events", t.events}};
  j["fps"] = o.fps;
  j["exposure_s"] = o.exposure_s;
  j["max_frames"] = o.max_frames;
  j["noise_seed"] = o.noise_seed;
  j["calibration_error"] = {{"enabled", o.calibration_error.enabled},
                            {"floor_distance_mm", o.calibration_error.floor_distance_mm},
                            {"focal_fraction", o.calibration_error.focal_fraction},
                            {"tilt_deg", o.calibration_error.tilt_deg},
                            {"seed", o.calibration_error_seed}};
  j["video_file"] = o.video_file;
  j["result"] = {{"source_frames", s.source_frames},
                 {"frames_written", s.frames_written},
                 {"dropped", s.dropped},
                 {"duplicated", s.duplicated},
                 {"events", s.events},
                 {"duration_s", s.duration_s},
                 {"path_length_mm", s.path_length_mm},
                 {"cumulative_rotation_deg", s.cumulative_rotation_deg}};
  return j;
}

CameraCalibration Perturbed(const CameraCalibration& c, const CalibrationErrorOptions& e, std::uint64_t seed) {
  CameraCalibration p = c;
  p.floor_distance_mm += e.floor_distance_mm;
  p.camera_matrix(0, 0) *= 1.0 + e.focal_fraction;
  p.camera_matrix(1, 1) *= 1.0 + e.focal_fraction;
  Rng rng(HashCombine(seed, 0xCA1E));
  const double azimuth = rng.Uniform(0.0, 6.283185307179586);
  const Eigen::Vector3d axis(std::cos(azimuth), std::sin(azimuth), 0.0);
  p.floor_normal_cam = (Eigen::AngleAxisd(DegToRad(e.tilt_deg), axis) * p.floor_normal_cam).normalized();
  return p;
}

const char* FaultName(FrameFault f) {
  switch (f) {
    case FrameFault::kNone: return "none";
    case FrameFault::kDropped: return "dropped";
    case FrameFault::kDuplicated: return "duplicated";
  }
  return "none";
}

}  // namespace

SequenceSummary WriteSequence(const SequenceOptions& options, const std::string& output_dir,
                              const SequenceProgress& progress) {
  std::string error;
  if (!options.IsValid(&error)) throw std::invalid_argument("sequence options: " + error);
  const fs::path dir(output_dir);
  std::error_code ec;
  fs::create_directories(dir, ec);
  if (ec || !fs::is_directory(dir)) throw std::runtime_error(output_dir + ": cannot create the output directory");

  const Trajectory trajectory = MakeTrajectory(options.trajectory);
  const auto texture = MakeFloorTexture(options.texture);
  std::int64_t total = static_cast<std::int64_t>(std::floor(trajectory.duration_s() * options.fps + 1e-9)) + 1;
  if (options.max_frames > 0) total = std::min(total, options.max_frames);

  std::vector<Eigen::Vector2d> path;
  for (std::int64_t k = 0; k < total; k += std::max<std::int64_t>(1, total / 400))
    path.push_back(CameraPose(trajectory.PoseAt(k / options.fps), options.calibration).translation_mm());
  const Disturbances disturbances(options.disturbances, options.calibration, path, *texture);
  const CameraCalibration& static_calib = disturbances.static_calibration();

  SaveCalibrationFile((dir / "calib.yaml").string(), static_calib);
  if (options.calibration_error.enabled)
    SaveCalibrationFile((dir / "calib_perturbed.yaml").string(),
                        Perturbed(static_calib, options.calibration_error, options.calibration_error_seed));

  std::unique_ptr<cv::VideoWriter> video;
  if (!options.video_file.empty()) {
    const std::string video_path = (dir / options.video_file).string();
    video = std::make_unique<cv::VideoWriter>(video_path, cv::CAP_FFMPEG, cv::VideoWriter::fourcc('F', 'F', 'V', '1'),
                                              options.fps, cv::Size(static_calib.image_width, static_calib.image_height),
                                              false);
    if (!video->isOpened()) throw std::runtime_error(video_path + ": cannot open an FFV1 video writer");
  }

  std::ostringstream truth, frame_truth;
  truth << "frame,t_s,x_mm,y_mm,yaw_deg\n";
  frame_truth << "frame,source_frame,fault,t_s,floor_distance_mm,normal_x,normal_y,normal_z,gain\n";
  SequenceSummary summary;
  summary.source_frames = total;
  std::vector<double> output_times;
  cv::Mat previous_image;
  SE2 previous_pose;
  std::string previous_calib_columns;
  const double half_exposure = 0.5 * options.exposure_s;
  for (std::int64_t k = 0; k < total; ++k) {
    const double t = k / options.fps;
    FrameFault fault = disturbances.FaultOf(k);
    if (fault == FrameFault::kDuplicated && previous_image.empty()) fault = FrameFault::kNone;
    if (fault == FrameFault::kDropped) {
      ++summary.dropped;
      if (progress) progress(k + 1, total);
      continue;
    }
    const std::int64_t out = summary.frames_written;
    cv::Mat image;
    SE2 shown_pose;
    std::string calib_columns;
    if (fault == FrameFault::kDuplicated) {
      image = previous_image;
      shown_pose = previous_pose;
      calib_columns = previous_calib_columns;
      ++summary.duplicated;
    } else {
      const SE2 T_world_base = trajectory.PoseAt(t);
      const CameraCalibration calib = disturbances.CalibrationAt(T_world_base);
      RenderOptions render = options.render;
      disturbances.ApplyTo(k, t, &render);
      const SE2 start = CameraPose(trajectory.PoseAt(t - half_exposure), calib);
      const SE2 end = CameraPose(trajectory.PoseAt(t + half_exposure), calib);
      const std::vector<FloorPatch> patches = disturbances.PatchesAt(t);
      const std::uint64_t seed = HashCombine(options.noise_seed, k, 0x1A6E);
      if (patches.empty()) {
        image = RenderFrame(*texture, calib, start, end, render, seed);
      } else {
        const OverlaidTexture overlaid(*texture, patches);
        image = RenderFrame(overlaid, calib, start, end, render, seed);
      }
      shown_pose = T_world_base;
      std::ostringstream columns;
      columns << Fixed(calib.floor_distance_mm) << ',' << Format("%.9f", calib.floor_normal_cam.x()) << ','
              << Format("%.9f", calib.floor_normal_cam.y()) << ',' << Format("%.9f", calib.floor_normal_cam.z())
              << ',' << Fixed(render.gain);
      calib_columns = columns.str();
    }
    char name[32];
    std::snprintf(name, sizeof(name), "frame_%06" PRId64 ".png", out);
    const fs::path frame_path = dir / name;
    if (!cv::imwrite(frame_path.string(), image)) throw std::runtime_error(frame_path.string() + ": cannot write");
    if (video) video->write(image);
    truth << out << ',' << Fixed(t) << ',' << Fixed(shown_pose.x_mm()) << ',' << Fixed(shown_pose.y_mm()) << ','
          << Fixed(shown_pose.yaw_deg()) << '\n';
    frame_truth << out << ',' << k << ',' << FaultName(fault) << ',' << Fixed(t) << ',' << calib_columns << '\n';
    output_times.push_back(t);
    previous_image = image;
    previous_pose = shown_pose;
    previous_calib_columns = calib_columns;
    ++summary.frames_written;
    if (progress) progress(k + 1, total);
  }
  if (video) video->release();

  // Events in output frame numbers: before the first delivered frame at or after the event's time.
  std::ostringstream events;
  events << "# optix-sim events: FRAME COMMAND [NAME] (frames of this directory)\n";
  for (const TrajectoryEvent& e : trajectory.events()) {
    const auto it = std::lower_bound(output_times.begin(), output_times.end(), e.t_s - 1e-9);
    if (it == output_times.end()) continue;
    events << (it - output_times.begin()) << ' ' << e.command;
    if (!e.name.empty()) events << ' ' << e.name;
    events << '\n';
    ++summary.events;
  }
  summary.duration_s = (total - 1) / options.fps;
  summary.path_length_mm = trajectory.path_length_mm();
  summary.cumulative_rotation_deg = RadToDeg(trajectory.cumulative_rotation_rad());

  WriteTextFile(dir / "groundtruth.csv", truth.str());
  WriteTextFile(dir / "frame_truth.csv", frame_truth.str());
  WriteTextFile(dir / "events.txt", events.str());
  WriteTextFile(dir / "manifest.json", ManifestJson(options, summary).dump(2) + "\n");
  return summary;
}

}  // namespace optix::sim
