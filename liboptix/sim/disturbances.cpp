// Disturbances (disturbances.hpp): seeded floor height, tilt, lighting, occlusion and frame faults.
#include "optix/sim/disturbances.hpp"

#include "optix/sim/random.hpp"

#include <Eigen/Geometry>

#include <algorithm>
#include <cmath>
#include <stdexcept>

namespace optix::sim {

namespace {

constexpr double kTwoPi = 6.283185307179586;

bool InRange(double v, double lo, double hi) { return std::isfinite(v) && v >= lo && v <= hi; }

double SmoothStep(double edge0, double edge1, double x) {
  const double t = std::clamp((x - edge0) / (edge1 - edge0), 0.0, 1.0);
  return t * t * (3.0 - 2.0 * t);
}

// A point of the path chosen at random (with an offset), so floor objects come into view.
Eigen::Vector2d PointNearPath(const std::vector<Eigen::Vector2d>& path, double spread_mm, Rng* rng) {
  const Eigen::Vector2d base = path.empty() ? Eigen::Vector2d::Zero() : path[rng->Below(path.size())];
  return base + Eigen::Vector2d(rng->Uniform(-spread_mm, spread_mm), rng->Uniform(-spread_mm, spread_mm));
}

std::vector<Eigen::Vector2d> Blob(const Eigen::Vector2d& center, double radius_mm, int vertices, double roughness,
                                  Rng* rng) {
  // Radial profile: a few random harmonics (smooth and closed).
  double a[4], phase[4];
  for (int h = 0; h < 4; ++h) {
    a[h] = rng->Uniform(-roughness, roughness) / (h + 1);
    phase[h] = rng->Uniform(0.0, kTwoPi);
  }
  std::vector<Eigen::Vector2d> polygon;
  for (int k = 0; k < vertices; ++k) {
    const double angle = kTwoPi * k / vertices;
    double r = 1.0;
    for (int h = 0; h < 4; ++h) r += a[h] * std::sin((h + 2) * angle + phase[h]);
    polygon.push_back(center + radius_mm * std::max(0.2, r) * Eigen::Vector2d(std::cos(angle), std::sin(angle)));
  }
  return polygon;
}

std::vector<Eigen::Vector2d> Rectangle(const Eigen::Vector2d& center, double w_mm, double h_mm, double angle_rad) {
  const SE2 pose(center, angle_rad);
  return {pose * Eigen::Vector2d(-w_mm / 2, -h_mm / 2), pose * Eigen::Vector2d(w_mm / 2, -h_mm / 2),
          pose * Eigen::Vector2d(w_mm / 2, h_mm / 2), pose * Eigen::Vector2d(-w_mm / 2, h_mm / 2)};
}

}  // namespace

Eigen::Vector3d TiltedFloorNormal(double tilt_rad, double azimuth_rad) {
  return Eigen::Vector3d(std::sin(tilt_rad) * std::cos(azimuth_rad), std::sin(tilt_rad) * std::sin(azimuth_rad),
                         std::cos(tilt_rad));
}

bool DisturbanceOptions::IsValid(std::string* error) const {
  auto fail = [&](const std::string& message) {
    if (error) *error = message;
    return false;
  };
  if (!InRange(floor.wave_amplitude_mm, 0.0, 20.0)) return fail("floor wave amplitude must be in [0, 20] mm");
  if (!InRange(floor.wave_length_mm, 10.0, 1e6)) return fail("floor wave length must be in [10, 1e6] mm");
  if (!InRange(floor.bumps_per_m2, 0.0, 1000.0)) return fail("bumps per m^2 must be in [0, 1000]");
  if (!InRange(floor.bump_height_mm, 0.0, 20.0)) return fail("bump height must be in [0, 20] mm");
  if (!InRange(floor.bump_radius_mm, 1.0, 1e4)) return fail("bump radius must be in [1, 1e4] mm");
  if (!InRange(tilt.static_tilt_deg, 0.0, 10.0)) return fail("static tilt must be in [0, 10] degrees");
  if (!std::isfinite(tilt.static_azimuth_deg)) return fail("static tilt azimuth must be finite");
  if (!InRange(tilt.wobble_amplitude_deg, 0.0, 5.0)) return fail("wobble amplitude must be in [0, 5] degrees");
  if (!InRange(tilt.wobble_length_mm, 10.0, 1e6)) return fail("wobble length must be in [10, 1e6] mm");
  if (!InRange(lighting.flicker_amplitude, 0.0, 0.9)) return fail("flicker amplitude must be in [0, 0.9]");
  if (!InRange(lighting.flicker_hz, 0.0, 1000.0)) return fail("flicker frequency must be in [0, 1000] Hz");
  if (lighting.hot_spots < 0 || lighting.hot_spots > 16) return fail("hot spots must be in [0, 16]");
  if (!InRange(lighting.hot_spot_peak, 0.0, 10.0)) return fail("hot spot peak must be in [0, 10]");
  if (!InRange(lighting.hot_spot_sigma_px, 0.5, 1000.0)) return fail("hot spot sigma must be in [0.5, 1000] px");
  if (!InRange(occlusion.drape_fraction, 0.0, 0.9)) return fail("drape fraction must be in [0, 0.9]");
  if (occlusion.paper_sheets < 0 || occlusion.paper_sheets > 1000) return fail("paper sheets must be in [0, 1000]");
  if (occlusion.blood_spots < 0 || occlusion.blood_spots > 1000) return fail("blood spots must be in [0, 1000]");
  if (!InRange(occlusion.blood_appear_s, 0.0, 1e7)) return fail("blood appear time must be >= 0 s");
  if (occlusion.textureless_patches < 0 || occlusion.textureless_patches > 1000)
    return fail("textureless patches must be in [0, 1000]");
  if (!InRange(occlusion.textureless_size_mm, 1.0, 1e4)) return fail("textureless size must be in [1, 1e4] mm");
  if (!InRange(frames.drop_probability, 0.0, 0.5)) return fail("drop probability must be in [0, 0.5]");
  if (!InRange(frames.duplicate_probability, 0.0, 0.5)) return fail("duplicate probability must be in [0, 0.5]");
  return true;
}

Disturbances::Disturbances(const DisturbanceOptions& options, const CameraCalibration& nominal,
                           const std::vector<Eigen::Vector2d>& path_world_mm, const FloorTexture& texture)
    : options_(options), static_calibration_(nominal) {
  std::string error;
  if (!options.IsValid(&error)) throw std::invalid_argument("disturbance options: " + error);
  if (!nominal.IsValid(&error)) throw std::invalid_argument("disturbances: invalid calibration: " + error);
  static_calibration_.floor_normal_cam =
      TiltedFloorNormal(DegToRad(options.tilt.static_tilt_deg), DegToRad(options.tilt.static_azimuth_deg));

  Rng rng(HashCombine(options.seed, 0xD157));
  auto make_waves = [&](std::vector<Wave>* waves) {
    for (int k = 0; k < 3; ++k) {
      const double angle = rng.Uniform(0.0, kTwoPi);
      waves->push_back({Eigen::Vector2d(std::cos(angle), std::sin(angle)), rng.Uniform(0.0, kTwoPi)});
    }
  };
  make_waves(&height_waves_);
  make_waves(&wobble_waves_x_);
  make_waves(&wobble_waves_y_);

  // Bumps over the path's bounding box (plus a margin).
  if (options.floor.bumps_per_m2 > 0.0 && !path_world_mm.empty()) {
    Eigen::Vector2d lo = path_world_mm.front(), hi = lo;
    for (const auto& p : path_world_mm) {
      lo = lo.cwiseMin(p);
      hi = hi.cwiseMax(p);
    }
    lo -= Eigen::Vector2d(300, 300);
    hi += Eigen::Vector2d(300, 300);
    const double area_m2 = (hi - lo).prod() * 1e-6;
    const int count = rng.Poisson(options.floor.bumps_per_m2 * area_m2);
    for (int k = 0; k < count; ++k) {
      const Eigen::Vector2d c(rng.Uniform(lo.x(), hi.x()), rng.Uniform(lo.y(), hi.y()));
      bumps_.push_back({c, options.floor.bump_height_mm * (rng.Uniform() < 0.5 ? -1.0 : 1.0)});
    }
  }

  // Hot spots: reflections of ring-light LEDs, in the central part of the image.
  const int width = nominal.image_width, height = nominal.image_height;
  const double size_scale = width / 1288.0;
  for (int k = 0; k < options.lighting.hot_spots; ++k) {
    HotSpot h;
    h.u_px = nominal.camera_matrix(0, 2) + rng.Uniform(-0.3, 0.3) * width;
    h.v_px = nominal.camera_matrix(1, 2) + rng.Uniform(-0.3, 0.3) * height;
    h.sigma_px = options.lighting.hot_spot_sigma_px * size_scale * rng.Uniform(0.7, 1.3);
    h.peak = options.lighting.hot_spot_peak * rng.Uniform(0.7, 1.0);
    hot_spots_.push_back(h);
  }

  // Drape: enters from one side with a wavy, slightly out-of-focus edge; its depth is solved so that it covers the
  // stated fraction of the valid image (alpha >= 0.5).
  if (options.occlusion.drape_fraction > 0.0) {
    const cv::Mat valid = RenderValidMask(nominal, 1);
    const int valid_count = std::max(1, cv::countNonZero(valid));
    const int side = static_cast<int>(rng.Below(4));  // 0 left, 1 right, 2 top, 3 bottom
    const bool horizontal = side < 2;
    const double extent = horizontal ? width : height;    // across the edge
    const double along_extent = horizontal ? height : width;
    const double wave_amp = 0.04 * extent, wave_period = rng.Uniform(0.5, 1.0) * along_extent;
    const double wave_phase = rng.Uniform(0.0, kTwoPi);
    const double soft = 3.0 * size_scale + 1.0;
    const double fold_period = 60.0 * size_scale, fold_phase = rng.Uniform(0.0, kTwoPi);
    // depth(u, v): how far inside the drape a pixel is (positive = covered) for edge position e.
    auto depth = [&](int u, int v, double e) {
      const double across = horizontal ? (side == 0 ? u : width - 1 - u) : (side == 2 ? v : height - 1 - v);
      const double along = horizontal ? v : u;
      return e + wave_amp * std::sin(kTwoPi * along / wave_period + wave_phase) - across;
    };
    auto covered_fraction = [&](double e) {
      int covered = 0;
      for (int v = 0; v < height; ++v)
        for (int u = 0; u < width; ++u)
          if (valid.at<unsigned char>(v, u) && depth(u, v, e) >= 0.0) ++covered;
      return static_cast<double>(covered) / valid_count;
    };
    double lo = -wave_amp - 1.0, hi = extent + wave_amp + 1.0;
    for (int i = 0; i < 40; ++i) {
      const double mid = 0.5 * (lo + hi);
      (covered_fraction(mid) < options.occlusion.drape_fraction ? lo : hi) = mid;
    }
    const double e = 0.5 * (lo + hi);
    occluder_alpha_.create(height, width, CV_32F);
    occluder_reflectance_.create(height, width, CV_32F);
    for (int v = 0; v < height; ++v) {
      for (int u = 0; u < width; ++u) {
        const double d = depth(u, v, e);
        occluder_alpha_.at<float>(v, u) = static_cast<float>(SmoothStep(-soft, soft, d));
        const double along = horizontal ? v : u;
        // Folds: shading across the cloth, darker toward the edge (it hangs away from the light).
        const double shade = 0.24 + 0.07 * std::sin(kTwoPi * along / fold_period + fold_phase) +
                             0.05 * SmoothStep(0.0, 0.2 * extent, d);
        occluder_reflectance_.at<float>(v, u) = static_cast<float>(shade);
      }
    }
  }

  // Floor objects along the path.
  for (int k = 0; k < options.occlusion.paper_sheets; ++k) {
    FloorPatch paper;
    paper.polygon_world_mm = Rectangle(PointNearPath(path_world_mm, 60.0, &rng), 210.0, 297.0,
                                       rng.Uniform(0.0, kTwoPi));
    paper.reflectance = 0.88;
    paper.grain = 0.015;
    paper.seed = rng.NextU64();
    always_patches_.push_back(paper);
  }
  const double mean = texture.mean_reflectance();
  for (int k = 0; k < options.occlusion.textureless_patches; ++k) {
    FloorPatch patch;
    const double s = options.occlusion.textureless_size_mm;
    patch.polygon_world_mm =
        Rectangle(PointNearPath(path_world_mm, 30.0, &rng), s, s * rng.Uniform(0.6, 1.4), rng.Uniform(0.0, kTwoPi));
    patch.reflectance = mean;
    always_patches_.push_back(patch);
  }
  for (int k = 0; k < options.occlusion.blood_spots; ++k) {
    const Eigen::Vector2d c = PointNearPath(path_world_mm, 30.0, &rng);
    const double r = rng.Uniform(4.0, 18.0);
    const double reflectance = rng.Uniform(0.08, 0.16);
    FloorPatch spot;
    spot.polygon_world_mm = Blob(c, r, 32, 0.35, &rng);
    spot.reflectance = reflectance;
    blood_patches_.push_back(spot);
    const int droplets = 2 + static_cast<int>(rng.Below(4));
    for (int d = 0; d < droplets; ++d) {
      const double angle = rng.Uniform(0.0, kTwoPi), distance = r * rng.Uniform(1.2, 2.0);
      FloorPatch drop;
      drop.polygon_world_mm = Blob(c + distance * Eigen::Vector2d(std::cos(angle), std::sin(angle)),
                                   rng.Uniform(0.5, 2.0), 12, 0.2, &rng);
      drop.reflectance = reflectance;
      blood_patches_.push_back(drop);
    }
  }
}

double Disturbances::FloorHeightMm(const Eigen::Vector2d& p) const {
  double h = 0.0;
  const FloorHeightOptions& f = options_.floor;
  if (f.wave_amplitude_mm > 0.0) {
    static constexpr double kWeights[3] = {0.6, 0.3, 0.1};
    static constexpr double kLengths[3] = {1.0, 0.71, 1.37};
    for (int k = 0; k < 3; ++k) {
      const Wave& w = height_waves_[static_cast<std::size_t>(k)];
      h += f.wave_amplitude_mm * kWeights[k] *
           std::sin(kTwoPi * w.direction.dot(p) / (f.wave_length_mm * kLengths[k]) + w.phase);
    }
  }
  for (const Bump& b : bumps_) {
    const double r2 = (p - b.center).squaredNorm() / (f.bump_radius_mm * f.bump_radius_mm);
    if (r2 < 30.0) h += b.height_mm * std::exp(-0.5 * r2);
  }
  return h;
}

Eigen::Vector2d Disturbances::WobbleRad(const SE2& T_world_base) const {
  const TiltOptions& t = options_.tilt;
  if (!(t.wobble_amplitude_deg > 0.0)) return Eigen::Vector2d::Zero();
  auto field = [&](const std::vector<Wave>& waves) {
    static constexpr double kWeights[3] = {0.6, 0.3, 0.1};
    static constexpr double kLengths[3] = {1.0, 0.63, 1.51};
    double value = 0.0;
    for (int k = 0; k < 3; ++k) {
      const Wave& w = waves[static_cast<std::size_t>(k)];
      value += kWeights[k] * std::sin(kTwoPi * w.direction.dot(T_world_base.translation_mm()) /
                                          (t.wobble_length_mm * kLengths[k]) +
                                      w.phase);
    }
    return DegToRad(t.wobble_amplitude_deg) * value;
  };
  return Eigen::Vector2d(field(wobble_waves_x_), field(wobble_waves_y_));
}

CameraCalibration Disturbances::CalibrationAt(const SE2& T_world_base) const {
  CameraCalibration c = static_calibration_;
  const SE2 T_world_cam = T_world_base * c.T_base_cam;
  c.floor_distance_mm -= FloorHeightMm(T_world_cam.translation_mm());
  const Eigen::Vector2d wobble = WobbleRad(T_world_base);
  if (wobble.x() != 0.0 || wobble.y() != 0.0) {
    const Eigen::Matrix3d r = (Eigen::AngleAxisd(wobble.x(), Eigen::Vector3d::UnitX()) *
                               Eigen::AngleAxisd(wobble.y(), Eigen::Vector3d::UnitY()))
                                  .toRotationMatrix();
    c.floor_normal_cam = (r * c.floor_normal_cam).normalized();
  }
  return c;
}

double Disturbances::GainAt(std::int64_t frame, double t_s) const {
  const LightingOptions& l = options_.lighting;
  if (!(l.flicker_amplitude > 0.0)) return 1.0;
  Rng rng(HashCombine(options_.seed, frame, 0xF11C));
  const double phase = Rng(HashCombine(options_.seed, 0xF11D)).Uniform(0.0, kTwoPi);
  return 1.0 + l.flicker_amplitude * (std::sin(kTwoPi * l.flicker_hz * t_s + phase) +
                                      (rng.Uniform() * 2.0 - 1.0) / 3.0) * 0.75;
}

std::vector<FloorPatch> Disturbances::PatchesAt(double t_s) const {
  std::vector<FloorPatch> patches = always_patches_;
  if (t_s >= options_.occlusion.blood_appear_s)
    patches.insert(patches.end(), blood_patches_.begin(), blood_patches_.end());
  return patches;
}

void Disturbances::ApplyTo(std::int64_t frame, double t_s, RenderOptions* options) const {
  options->hot_spots = hot_spots_;
  options->occluder_alpha = occluder_alpha_;
  options->occluder_reflectance = occluder_reflectance_;
  options->gain = GainAt(frame, t_s);
}

FrameFault Disturbances::FaultOf(std::int64_t frame) const {
  if (frame <= 0) return FrameFault::kNone;  // the first frame always arrives
  const FrameFaultOptions& f = options_.frames;
  if (f.drop_probability <= 0.0 && f.duplicate_probability <= 0.0) return FrameFault::kNone;
  const double u = Rng(HashCombine(options_.seed, frame, 0xFA17)).Uniform();
  if (u < f.drop_probability) return FrameFault::kDropped;
  if (u < f.drop_probability + f.duplicate_probability) return FrameFault::kDuplicated;
  return FrameFault::kNone;
}

}  // namespace optix::sim
