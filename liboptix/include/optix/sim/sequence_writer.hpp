// Sequence writer: renders a whole simulated sequence along a trajectory, with disturbances, into a directory that
// optix-track and optix-eval read directly:
//   frame_%06d.png     8-bit grey frames (output numbering: dropped frames are missing, so indices stay dense)
//   groundtruth.csv    frame,t_s,x_mm,y_mm,yaw_deg: the true T_world_base of what each frame shows (camera-mount
//                      corrected; t_s = mid-exposure time of delivery; a duplicated frame repeats the pose it shows)
//   frame_truth.csv    per frame: source frame, fault, true floor_distance_mm and floor_normal_cam, gain
//   calib.yaml         the calibration the tracker needs: nominal lens, static mount tilt as floor_normal_cam
//   calib_perturbed.yaml  optional: the same with a calibration error (floor distance, focal length, tilt)
//   events.txt         FRAME COMMAND [NAME] lines (optix-track --events), frames in output numbering
//   manifest.json      every parameter and seed, the counts and the path length; no wall-clock data, so the same
//                      options give byte-identical directories
#pragma once

#include "optix/camera.hpp"
#include "optix/sim/disturbances.hpp"
#include "optix/sim/floor_texture.hpp"
#include "optix/sim/renderer.hpp"
#include "optix/sim/trajectory.hpp"

#include <cstdint>
#include <functional>
#include <string>

namespace optix::sim {

struct CalibrationErrorOptions {
  bool enabled = false;                ///< also write calib_perturbed.yaml
  double floor_distance_mm = 0.5;      ///< added to floor_distance_mm
  double focal_fraction = 0.002;       ///< fx, fy scaled by (1 + this)
  double tilt_deg = 0.1;               ///< extra tilt of floor_normal_cam, in a seeded direction
};

struct SequenceOptions {
  /// The camera: lens, image size, floor distance, T_base_cam (floor_normal_cam is replaced by the static tilt).
  CameraCalibration calibration;
  TextureOptions texture;
  RenderOptions render;  ///< hot spots, occluder and gain are filled per frame from the disturbances
  DisturbanceOptions disturbances;
  TrajectoryOptions trajectory;
  double fps = 8.0;            ///< frame rate (thesis: ~8 fps)
  double exposure_s = 0.003;   ///< exposure time (motion blur); 0 = none
  std::int64_t max_frames = 0; ///< stop after this many source frames; 0 = the whole trajectory
  std::uint64_t noise_seed = 1;
  CalibrationErrorOptions calibration_error;
  std::uint64_t calibration_error_seed = 1;
  /// Optional lossless video (FFV1) written in addition to the PNGs; empty = none. Path relative to the output dir.
  std::string video_file;

  bool IsValid(std::string* error) const;
};

struct SequenceSummary {
  std::int64_t source_frames = 0;   ///< frames the camera exposed
  std::int64_t frames_written = 0;  ///< frames in the directory
  std::int64_t dropped = 0;
  std::int64_t duplicated = 0;
  std::int64_t events = 0;
  double duration_s = 0.0;
  double path_length_mm = 0.0;
  double cumulative_rotation_deg = 0.0;
};

/// Called after each source frame: (done, total).
using SequenceProgress = std::function<void(std::int64_t, std::int64_t)>;

/// Renders and writes the sequence into output_dir (created if needed; files of the same names are replaced).
/// Throws std::invalid_argument for invalid options, std::runtime_error naming the file on I/O errors.
SequenceSummary WriteSequence(const SequenceOptions& options, const std::string& output_dir,
                              const SequenceProgress& progress = {});

/// The camera's true T_world_cam for a base pose: T_world_base * T_base_cam.
inline SE2 CameraPose(const SE2& T_world_base, const CameraCalibration& calib) { return T_world_base * calib.T_base_cam; }

}  // namespace optix::sim
