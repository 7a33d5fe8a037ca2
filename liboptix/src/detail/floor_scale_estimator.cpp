// Online floor distance of the keyframe chain (floor_scale_estimator.hpp).
#include "detail/floor_scale_estimator.hpp"

#include <algorithm>
#include <cmath>
#include <stdexcept>
#include <string>

namespace optix::detail {

bool FloorScaleEstimatorOptions::IsValid(const char** error) const {
  auto fail = [&](const char* message) {
    if (error) *error = message;
    return false;
  };
  if (!(std::isfinite(calibrated_distance_mm) && calibrated_distance_mm > 0.0))
    return fail("calibrated_distance_mm must be > 0");
  if (!(std::isfinite(mean_window_mm) && mean_window_mm >= 0.0)) return fail("mean_window_mm must be >= 0");
  if (!(std::isfinite(max_change_mm) && max_change_mm > 0.0)) return fail("max_change_mm must be > 0");
  if (!(std::isfinite(nominal_walk_mm_per_sqrt_m) && nominal_walk_mm_per_sqrt_m > 0.0))
    return fail("nominal_walk_mm_per_sqrt_m must be > 0");
  if (!(std::isfinite(rate_forget_mm) && rate_forget_mm > 0.0)) return fail("rate_forget_mm must be > 0");
  return true;
}

FloorScaleEstimator::FloorScaleEstimator(const FloorScaleEstimatorOptions& options) : options_(options) {
  const char* error = nullptr;
  if (!options.IsValid(&error)) throw std::invalid_argument(std::string("FloorScaleEstimator: ") + error);
  Reset();
}

void FloorScaleEstimator::Reset() {
  started_ = false;
  chain_log_ = 0.0;
  offset_log_ = std::log(options_.calibrated_distance_mm);
  weighted_sum_ = 0.0;
  weight_mm_ = 0.0;
  key_distance_mm_ = options_.calibrated_distance_mm;
  // mm / sqrt(m) -> log distance per sqrt(mm), squared.
  const double walk_log = options_.nominal_walk_mm_per_sqrt_m / options_.calibrated_distance_mm / std::sqrt(1000.0);
  nominal_walk_var_per_mm_ = walk_log * walk_log;
  walk_var_per_mm_ = nominal_walk_var_per_mm_;
  excess_sum_ = 0.0;
  rate_travel_mm_ = 0.0;
  last_gain_ = 1.0;
}

double FloorScaleEstimator::Start() {
  Reset();
  started_ = true;
  return key_distance_mm_;
}

double FloorScaleEstimator::AddKeyframe(double chained_distance_mm, double travelled_mm, double log_ratio_variance) {
  if (!started_) return Start();
  if (!(std::isfinite(chained_distance_mm) && chained_distance_mm > 0.0)) return key_distance_mm_;
  const double s_mm = std::isfinite(travelled_mm) ? std::max(0.0, travelled_mm) : 0.0;
  // The chain: the measured ratio to the previous keyframe (independent of that keyframe's reference level),
  // weighed by its variance against the walk expected over the step (header).
  const double previous_log = chain_log_;
  const double z = std::log(chained_distance_mm / key_distance_mm_);
  last_gain_ = 1.0;
  if (options_.filter_chain && std::isfinite(log_ratio_variance) && log_ratio_variance >= 0.0) {
    const double keep = std::exp(-s_mm / options_.rate_forget_mm);
    excess_sum_ = keep * excess_sum_ + (z * z - log_ratio_variance);
    rate_travel_mm_ = keep * rate_travel_mm_ + s_mm;
    if (rate_travel_mm_ > 0.0) walk_var_per_mm_ = std::max(excess_sum_, 0.0) / rate_travel_mm_;
    const double walk = walk_var_per_mm_ * s_mm;
    last_gain_ = walk + log_ratio_variance > 0.0 ? walk / (walk + log_ratio_variance) : 1.0;
  }
  chain_log_ += last_gain_ * z;
  if (options_.mean_window_mm > 0.0 && s_mm > 0.0) {
    const double keep = std::exp(-s_mm / options_.mean_window_mm);
    weighted_sum_ = keep * weighted_sum_ + s_mm * 0.5 * (previous_log + chain_log_);
    weight_mm_ = keep * weight_mm_ + s_mm;
    offset_log_ = std::log(options_.calibrated_distance_mm) - weighted_sum_ / weight_mm_;
  }
  const double d_cal = options_.calibrated_distance_mm;
  key_distance_mm_ =
      std::clamp(std::exp(chain_log_ + offset_log_), d_cal - options_.max_change_mm, d_cal + options_.max_change_mm);
  return key_distance_mm_;
}

}  // namespace optix::detail
