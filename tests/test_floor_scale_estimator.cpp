// FloorScaleEstimator: the keyframe chain's floor distance re-referenced to the calibration as the floor's mean.
#include "detail/floor_scale_estimator.hpp"

#include <catch2/catch.hpp>

#include <cmath>
#include <random>
#include <stdexcept>

using optix::detail::FloorScaleEstimator;
using optix::detail::FloorScaleEstimatorOptions;

namespace {

constexpr double kPi = 3.141592653589793;
constexpr double kCalibratedMm = 170.0;

// True floor distance along a path over a height wave of zero mean: d(s) = d_cal - h(s).
double TrueDistance(double s_mm, double amplitude_mm, double wavelength_mm, double phase_rad) {
  return kCalibratedMm - amplitude_mm * std::sin(2.0 * kPi * s_mm / wavelength_mm + phase_rad);
}

struct Drive {
  double final_error_mm = 0.0;  // keyframe distance estimate minus truth at the end
  double final_ratio = 1.0;     // estimate / truth at the end
  double mean_abs_error_mm = 0.0;
};

// Keyframes every step_mm along a straight path; each new keyframe's chained distance is the true height ratio
// (times a seeded relative noise) applied to the previous keyframe's estimate, as FrameTracker measures it.
// ratio_variance: the variance passed with each step (< 0: unknown, chained as measured).
Drive DriveOver(FloorScaleEstimator* estimator, double length_mm, double step_mm, double amplitude_mm,
                double wavelength_mm, double phase_rad, double ratio_noise, std::uint32_t seed,
                double ratio_variance = -1.0) {
  std::mt19937 rng(seed);
  std::normal_distribution<double> noise(0.0, ratio_noise);
  estimator->Start();
  double s_prev = 0.0, sum_abs = 0.0;
  int count = 0;
  Drive drive;
  for (double s = step_mm; s <= length_mm + 1e-9; s += step_mm) {
    const double sigma = TrueDistance(s, amplitude_mm, wavelength_mm, phase_rad) /
                         TrueDistance(s_prev, amplitude_mm, wavelength_mm, phase_rad) * (1.0 + noise(rng));
    const double estimate = estimator->AddKeyframe(sigma * estimator->key_distance_mm(), s - s_prev, ratio_variance);
    drive.final_error_mm = estimate - TrueDistance(s, amplitude_mm, wavelength_mm, phase_rad);
    drive.final_ratio = estimate / TrueDistance(s, amplitude_mm, wavelength_mm, phase_rad);
    sum_abs += std::abs(drive.final_error_mm);
    ++count;
    s_prev = s;
  }
  drive.mean_abs_error_mm = sum_abs / count;
  return drive;
}

FloorScaleEstimatorOptions Options(double window_mm) {
  FloorScaleEstimatorOptions o;
  o.calibrated_distance_mm = kCalibratedMm;
  o.mean_window_mm = window_mm;
  return o;
}

}  // namespace

TEST_CASE("FloorScaleEstimator starts at the calibration and anchors the chain without a window",
          "[floor_scale_estimator]") {
  FloorScaleEstimator anchored(Options(0.0));
  CHECK(anchored.key_distance_mm() == kCalibratedMm);
  CHECK(anchored.Start() == kCalibratedMm);
  // Without re-referencing the chain keeps the start point's height offset (h(0) = 0.6 mm) for ever.
  const double phase = std::asin(0.6 / 0.8);
  const Drive drive = DriveOver(&anchored, 4000.0, 80.0, 0.8, 600.0, phase, 0.0, 1);
  CHECK(drive.final_ratio == Approx(kCalibratedMm / (kCalibratedMm - 0.6)).epsilon(1e-12));
}

TEST_CASE("FloorScaleEstimator recovers the absolute distance over a zero-mean floor wave", "[floor_scale_estimator]") {
  // Several phases (start heights) and wavelengths; after a few wavelengths of travel the estimate tracks the true
  // distance to a small fraction of the wave amplitude, while the anchored chain stays off by h(0).
  for (double wavelength_mm : {300.0, 600.0, 900.0}) {
    for (double phase : {-1.2, -0.3, 0.4, 1.5}) {
      FloorScaleEstimator estimator(Options(3000.0));
      const Drive drive = DriveOver(&estimator, 6000.0, 80.0, 0.8, wavelength_mm, phase, 0.0, 2);
      FloorScaleEstimator anchored(Options(0.0));
      const Drive anchored_drive = DriveOver(&anchored, 6000.0, 80.0, 0.8, wavelength_mm, phase, 0.0, 2);
      INFO("wavelength " << wavelength_mm << " phase " << phase);
      CHECK(std::abs(drive.final_error_mm) < 0.06);
      CHECK(anchored_drive.final_ratio ==
            Approx(kCalibratedMm / TrueDistance(0.0, 0.8, wavelength_mm, phase)).epsilon(1e-12));
      CHECK(std::abs(drive.final_error_mm) < 0.2 * std::abs(anchored_drive.final_error_mm) + 0.01);
    }
  }
}

TEST_CASE("FloorScaleEstimator bounds the chain's random walk", "[floor_scale_estimator]") {
  // A flat floor and 2e-4 relative noise per keyframe ratio: the anchored chain random-walks (sqrt(n) growth), the
  // re-referenced estimate stays near the calibration. Seeded, several seeds.
  double anchored_sum = 0.0, referenced_sum = 0.0;
  for (std::uint32_t seed = 1; seed <= 8; ++seed) {
    FloorScaleEstimator anchored(Options(0.0)), referenced(Options(3000.0));
    anchored_sum += DriveOver(&anchored, 20000.0, 80.0, 0.0, 600.0, 0.0, 2e-4, seed).mean_abs_error_mm;
    referenced_sum += DriveOver(&referenced, 20000.0, 80.0, 0.0, 600.0, 0.0, 2e-4, seed).mean_abs_error_mm;
  }
  CHECK(referenced_sum < 0.5 * anchored_sum);
  CHECK(referenced_sum / 8 < 0.15);
}

TEST_CASE("FloorScaleEstimator: the filtered chain holds a flat floor's distance", "[floor_scale_estimator]") {
  // Flat floor, 3e-5 relative noise per keyframe ratio with its variance known: the raw chain random-walks by the
  // ratios' noise (re-referencing bounds it only over floor_mean_window), the filtered chain measures the floor's
  // rate of change as ~0 and holds the distance near the calibration. Seeded, several seeds.
  constexpr double kNoise = 3e-5;
  double raw_sum = 0.0, filtered_sum = 0.0;
  for (std::uint32_t seed = 1; seed <= 8; ++seed) {
    FloorScaleEstimator raw(Options(3000.0)), filtered(Options(3000.0));
    raw_sum += DriveOver(&raw, 1750.0, 80.0, 0.0, 600.0, 0.0, kNoise, seed, -1.0).mean_abs_error_mm;
    filtered_sum += DriveOver(&filtered, 1750.0, 80.0, 0.0, 600.0, 0.0, kNoise, seed, kNoise * kNoise).mean_abs_error_mm;
    CHECK(filtered.walk_rate_per_mm() * 80.0 < kNoise * kNoise);
  }
  INFO("raw " << raw_sum / 8 << " mm, filtered " << filtered_sum / 8 << " mm");
  CHECK(filtered_sum < 0.3 * raw_sum);
  CHECK(filtered_sum / 8 < 0.004);  // 170 mm x 3e-5 x a few switches' worth at most
  // The filter off (option): the steps are chained as measured even with their variance given.
  FloorScaleEstimatorOptions off = Options(3000.0);
  off.filter_chain = false;
  FloorScaleEstimator unfiltered(off), raw(Options(3000.0));
  CHECK(DriveOver(&unfiltered, 1750.0, 80.0, 0.0, 600.0, 0.0, kNoise, 3, kNoise * kNoise).final_error_mm ==
        DriveOver(&raw, 1750.0, 80.0, 0.0, 600.0, 0.0, kNoise, 3, -1.0).final_error_mm);
}

TEST_CASE("FloorScaleEstimator: the filtered chain follows a floor wave as the raw chain does",
          "[floor_scale_estimator]") {
  // A +-0.8 mm wave (and a weaker +-0.1 mm one) with the same ratio noise: the steps are far beyond their noise,
  // the gain stays ~1 and the estimate tracks the wave like the raw chain.
  constexpr double kNoise = 3e-5;
  for (double amplitude_mm : {0.8, 0.1}) {
    for (double phase : {-1.2, 0.4}) {
      FloorScaleEstimator raw(Options(3000.0)), filtered(Options(3000.0));
      const Drive r = DriveOver(&raw, 3000.0, 80.0, amplitude_mm, 600.0, phase, kNoise, 5, -1.0);
      const Drive f = DriveOver(&filtered, 3000.0, 80.0, amplitude_mm, 600.0, phase, kNoise, 5, kNoise * kNoise);
      INFO("amplitude " << amplitude_mm << " phase " << phase << ": raw " << r.mean_abs_error_mm << " filtered "
                        << f.mean_abs_error_mm << " mm, gain " << filtered.last_gain());
      CHECK(filtered.last_gain() > 0.8);
      CHECK(f.mean_abs_error_mm < 1.2 * r.mean_abs_error_mm + 0.005);
    }
  }
}

TEST_CASE("FloorScaleEstimator: a floor that starts to undulate is followed from its first switches",
          "[floor_scale_estimator]") {
  // 1 m flat (the rate measured ~0), then a 0.5 mm step in height over one keyframe step: the innovation is far
  // beyond its noise, so the rate and the gain jump at that switch.
  constexpr double kNoise = 3e-5;
  FloorScaleEstimator estimator(Options(3000.0));
  DriveOver(&estimator, 1000.0, 80.0, 0.0, 600.0, 0.0, kNoise, 7, kNoise * kNoise);
  const double before = estimator.key_distance_mm();
  const double stepped = estimator.AddKeyframe(before * (kCalibratedMm - 0.5) / kCalibratedMm, 80.0, kNoise * kNoise);
  CHECK(estimator.last_gain() > 0.8);
  CHECK(before - stepped > 0.4);
  CHECK(before - stepped < 0.5 + 1e-9);
}

TEST_CASE("FloorScaleEstimator: turning on the spot, unknown motion and clamping", "[floor_scale_estimator]") {
  FloorScaleEstimator estimator(Options(3000.0));
  estimator.Start();
  estimator.AddKeyframe(170.4, 100.0);
  const double reference = estimator.key_distance_mm();
  // No travel: the chain moves with the measured ratio, the reference level does not.
  const double on_the_spot = estimator.AddKeyframe(estimator.key_distance_mm() * 1.001, 0.0);
  CHECK(on_the_spot == Approx(reference * 1.001).epsilon(1e-12));
  CHECK(estimator.averaged_path_mm() == Approx(100.0));
  // Non-finite or non-positive measurements are ignored.
  CHECK(estimator.AddKeyframe(std::nan(""), 50.0) == on_the_spot);
  CHECK(estimator.AddKeyframe(-1.0, 50.0) == on_the_spot);
  // Filtered: a step measured on the spot (variance known, no travel) changes no height.
  CHECK(estimator.AddKeyframe(on_the_spot * 1.001, 0.0, 1e-9) == Approx(on_the_spot).epsilon(1e-12));
  CHECK(estimator.last_gain() == 0.0);
  // A wild chain is clamped to the calibration +- max_change_mm.
  FloorScaleEstimatorOptions tight = Options(0.0);
  tight.max_change_mm = 2.0;
  FloorScaleEstimator clamped(tight);
  clamped.Start();
  CHECK(clamped.AddKeyframe(200.0, 10.0) == Approx(172.0));
  // Before Start(), AddKeyframe starts the chain at the calibration.
  FloorScaleEstimator fresh(Options(3000.0));
  CHECK(fresh.AddKeyframe(180.0, 10.0) == kCalibratedMm);
}

TEST_CASE("FloorScaleEstimator rejects invalid options", "[floor_scale_estimator]") {
  FloorScaleEstimatorOptions o = Options(3000.0);
  o.calibrated_distance_mm = 0.0;
  CHECK_THROWS_AS(FloorScaleEstimator(o), std::invalid_argument);
  o = Options(-1.0);
  CHECK_THROWS_AS(FloorScaleEstimator(o), std::invalid_argument);
  o = Options(3000.0);
  o.max_change_mm = std::nan("");
  const char* error = nullptr;
  CHECK_FALSE(o.IsValid(&error));
  CHECK(std::string(error).find("max_change_mm") != std::string::npos);
  o = Options(3000.0);
  o.nominal_walk_mm_per_sqrt_m = 0.0;
  CHECK_THROWS_AS(FloorScaleEstimator(o), std::invalid_argument);
  o = Options(3000.0);
  o.rate_forget_mm = -5.0;
  CHECK_FALSE(o.IsValid(&error));
  CHECK(std::string(error).find("rate_forget_mm") != std::string::npos);
}
