#include "optix/guidance.hpp"

#include <cmath>

namespace optix {

bool GuidanceOptions::IsValid(std::string* error) const {
  auto fail = [error](const char* message) {
    if (error != nullptr) *error = message;
    return false;
  };
  if (!(std::isfinite(position_tolerance_mm) && position_tolerance_mm > 0.0))
    return fail("GuidanceOptions.position_tolerance_mm must be a finite value > 0");
  if (!(std::isfinite(yaw_tolerance_deg) && yaw_tolerance_deg > 0.0 && yaw_tolerance_deg <= 180.0))
    return fail("GuidanceOptions.yaw_tolerance_deg must be in (0, 180]");
  return true;
}

Guidance ComputeGuidance(const SE2& T_world_base, const SE2& T_world_target, const Eigen::Vector2d& isocentre_in_base_mm,
                         const GuidanceOptions& options, const std::string& target_name) {
  Guidance guidance;
  guidance.has_target = true;
  guidance.target_name = target_name;
  // T_base_target: the target pose seen from the current base; its translation is the base vector and its yaw
  // the rotation still to apply, both in the current base frame.
  const SE2 T_base_target = T_world_base.inverse() * T_world_target;
  guidance.base_delta_mm = T_base_target.translation_mm();
  guidance.base_distance_mm = guidance.base_delta_mm.norm();
  guidance.yaw_delta_rad = T_base_target.yaw_rad();
  // Isocentre of the target pose in the current base frame, minus the current isocentre.
  guidance.isocentre_delta_mm = T_base_target * isocentre_in_base_mm - isocentre_in_base_mm;
  guidance.isocentre_distance_mm = guidance.isocentre_delta_mm.norm();
  // A tiny slack absorbs the rounding of values that sit exactly on the edge (5 mm entered as 5.0).
  const double kSlack = 1e-9;
  guidance.on_target = guidance.base_distance_mm <= options.position_tolerance_mm + kSlack &&
                       std::abs(guidance.yaw_delta_rad) <= DegToRad(options.yaw_tolerance_deg) + kSlack;
  return guidance;
}

}  // namespace optix
