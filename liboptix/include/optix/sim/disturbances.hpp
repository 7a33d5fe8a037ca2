// Disturbances: the real world the simulator adds to a clean floor, each switchable and seeded.
//
//   floor height   uneven floor (a smooth wave and bumps) changes the true floor distance under the camera
//   tilt           a static mount tilt (in the calibration file, as the calibrator would measure it) plus a
//                  dynamic wobble of the base as it rolls (not in any calibration)
//   lighting       flicker / exposure changes (a gain per frame) and specular hot spots fixed in the image
//   occlusion      a drape hanging into the view (image-fixed, covering a stated fraction of the valid image),
//                  sheets of paper on the floor, blood-like spots that appear on the floor after a given time,
//                  textureless patches (all world-fixed: they move with the floor)
//   frame faults   dropped and duplicated frames
// The renderer is given a per-frame calibration (floor_distance_mm, floor_normal_cam) built here, while the tracker
// is given the static calibration only.
#pragma once

#include "optix/camera.hpp"
#include "optix/sim/floor_texture.hpp"
#include "optix/sim/renderer.hpp"
#include "optix/types.hpp"

#include <Eigen/Core>
#include <opencv2/core.hpp>

#include <cstdint>
#include <string>
#include <vector>

namespace optix::sim {

struct FloorHeightOptions {
  /// Peak amplitude of a smooth height wave over the floor (sum of three plane waves), mm; 0 off. Typical +-0.8.
  double wave_amplitude_mm = 0.0;
  /// Wavelength of the wave, mm.
  double wave_length_mm = 600.0;
  /// Bumps (Gaussian, positive = floor higher = camera closer) per square metre around the path; 0 off.
  double bumps_per_m2 = 0.0;
  /// Bump height (mm, random sign) and radius (sigma, mm).
  double bump_height_mm = 1.0;
  double bump_radius_mm = 40.0;
};

struct TiltOptions {
  /// Static mount tilt: angle between the optical axis and the floor normal, degrees (+-1 typical).
  double static_tilt_deg = 0.0;
  /// Direction of the static tilt in the image, degrees from image +u toward image +v.
  double static_azimuth_deg = 30.0;
  /// Dynamic wobble amplitude (peak, about each image axis), degrees; 0 off. Typical 0.15.
  double wobble_amplitude_deg = 0.0;
  /// Wobble is a smooth function of the base's position on the floor with this wavelength, mm.
  double wobble_length_mm = 350.0;
};

struct LightingOptions {
  /// Peak relative gain change (0.05 = +-5 %), slow sinusoid plus a third of it as per-frame jitter; 0 off.
  double flicker_amplitude = 0.0;
  /// Frequency of the slow part, Hz.
  double flicker_hz = 0.5;
  /// Number of specular hot spots of the ring light, fixed in the image; 0 off.
  int hot_spots = 0;
  double hot_spot_peak = 0.8;       ///< added signal at the centre, fraction of the white level
  double hot_spot_sigma_px = 18.0;  ///< Gaussian radius at the full image size (scaled with the image width / 1288)
};

struct OcclusionOptions {
  /// Fraction of the valid image covered by a drape hanging into the view from one side (image-fixed); 0 off.
  double drape_fraction = 0.0;
  /// Sheets of A4 paper lying on the floor along the path.
  int paper_sheets = 0;
  /// Blood-like spots along the path, appearing at blood_appear_s (between passes).
  int blood_spots = 0;
  double blood_appear_s = 0.0;
  /// Textureless patches along the path (uniform at the floor's mean reflectance), and their size, mm.
  int textureless_patches = 0;
  double textureless_size_mm = 60.0;
};

struct FrameFaultOptions {
  double drop_probability = 0.0;       ///< per frame, in [0, 0.5]
  double duplicate_probability = 0.0;  ///< per frame, in [0, 0.5]: the camera delivers the previous image again
};

struct DisturbanceOptions {
  FloorHeightOptions floor;
  TiltOptions tilt;
  LightingOptions lighting;
  OcclusionOptions occlusion;
  FrameFaultOptions frames;
  /// Seed of every random choice here.
  std::uint64_t seed = 1;

  /// True when usable; otherwise a one-line reason naming the field.
  bool IsValid(std::string* error) const;
};

enum class FrameFault { kNone, kDropped, kDuplicated };

/// The disturbances of one simulated sequence, fixed at construction (seeded), queried per frame.
class Disturbances {
 public:
  /// nominal: the camera without tilt; path_world_mm: camera positions along the trajectory (floor objects are
  /// placed along it so they come into view). Throws std::invalid_argument on invalid options or calibration.
  Disturbances(const DisturbanceOptions& options, const CameraCalibration& nominal,
               const std::vector<Eigen::Vector2d>& path_world_mm, const FloorTexture& texture);

  /// The calibration with the static mount tilt: what a calibration would measure, written for the tracker.
  const CameraCalibration& static_calibration() const { return static_calibration_; }

  /// Height of the floor above its mean at a world point, mm (positive: the camera is closer).
  double FloorHeightMm(const Eigen::Vector2d& p_world_mm) const;
  /// Dynamic wobble (rotation about the optical x and y axes, rad) with the base at T_world_base.
  Eigen::Vector2d WobbleRad(const SE2& T_world_base) const;
  /// The true calibration during an exposure with the base at T_world_base: floor distance reduced by the floor
  /// height under the camera, floor normal = static tilt turned by the wobble.
  CameraCalibration CalibrationAt(const SE2& T_world_base) const;

  /// Exposure x lighting gain of a frame.
  double GainAt(std::int64_t frame, double t_s) const;
  /// Hot spots (image-fixed) for every frame.
  const std::vector<HotSpot>& hot_spots() const { return hot_spots_; }
  /// Drape alpha and reflectance (CV_32FC1, image size), empty when off.
  const cv::Mat& occluder_alpha() const { return occluder_alpha_; }
  const cv::Mat& occluder_reflectance() const { return occluder_reflectance_; }
  /// Floor patches present at time t_s (papers and textureless patches always; blood spots once appeared).
  std::vector<FloorPatch> PatchesAt(double t_s) const;
  /// Fills the renderer's image-space fields (hot spots, occluder, gain) for a frame.
  void ApplyTo(std::int64_t frame, double t_s, RenderOptions* options) const;

  /// Whether the camera drops or repeats source frame `frame` (seeded per frame).
  FrameFault FaultOf(std::int64_t frame) const;

 private:
  DisturbanceOptions options_;
  CameraCalibration static_calibration_;
  struct Wave {
    Eigen::Vector2d direction;
    double phase;
  };
  std::vector<Wave> height_waves_, wobble_waves_x_, wobble_waves_y_;
  struct Bump {
    Eigen::Vector2d center;
    double height_mm;
  };
  std::vector<Bump> bumps_;
  std::vector<HotSpot> hot_spots_;
  cv::Mat occluder_alpha_, occluder_reflectance_;
  std::vector<FloorPatch> always_patches_;
  std::vector<FloorPatch> blood_patches_;
};

/// Floor normal in the optical frame for a tilt of tilt_rad toward image direction azimuth_rad (0 = +u).
Eigen::Vector3d TiltedFloorNormal(double tilt_rad, double azimuth_rad);

}  // namespace optix::sim
