// Guidance: what the operator needs to bring the C-arm back to a saved position (thesis section 2.2.4.4,
// Fig. 25-27): the vector and yaw from the current pose to the target, for the base and for the imaging centre
// (isocentre), and whether the base is within the repositioning tolerances (thesis: 5 mm and 3.1 degrees).
//
// Frames: all vectors are expressed in the CURRENT base frame (X right, Y forward as seen by a user standing at
// the back of the C-arm), so "x_mm > 0" means "move the base to the right". Yaw is CCW from above.
#pragma once

#include "optix/types.hpp"

#include <Eigen/Core>

#include <string>

namespace optix {

struct GuidanceOptions {
  /// on_target when the base is within this distance of the target, mm (thesis: 5 mm). > 0.
  double position_tolerance_mm = 5.0;
  /// ... and its yaw within this angle of the target's, degrees (thesis: 3.1 degrees). In (0, 180].
  double yaw_tolerance_deg = 3.1;

  /// True when every field is in range; otherwise writes a one-line reason naming the field.
  bool IsValid(std::string* error) const;
};

/// Guidance from the current pose to a target pose. Default-constructed: no target.
struct Guidance {
  bool has_target = false;
  std::string target_name;
  /// Target base position minus current base position, in the current base frame, mm.
  Eigen::Vector2d base_delta_mm = Eigen::Vector2d::Zero();
  /// |base_delta_mm|, mm.
  double base_distance_mm = 0.0;
  /// Rotation still to apply: yaw_target - yaw_current wrapped to (-pi, pi], rad (> 0: turn CCW).
  double yaw_delta_rad = 0.0;
  /// Target isocentre minus current isocentre (lever arm from CameraCalibration::isocentre_in_base_mm), in the
  /// current base frame, mm. Includes the swing caused by the remaining yaw error.
  Eigen::Vector2d isocentre_delta_mm = Eigen::Vector2d::Zero();
  double isocentre_distance_mm = 0.0;
  /// base_distance_mm <= position_tolerance_mm and |yaw_delta| <= yaw_tolerance_deg (both inclusive).
  bool on_target = false;

  double yaw_delta_deg() const { return RadToDeg(yaw_delta_rad); }
};

/// Computes the guidance from T_world_base (current) to T_world_target (the saved base pose).
/// isocentre_in_base_mm: the imaging centre on the floor in the base frame (calibration). Precondition:
/// options.IsValid() (not re-checked here; the LoopCloser validates its options once).
Guidance ComputeGuidance(const SE2& T_world_base, const SE2& T_world_target, const Eigen::Vector2d& isocentre_in_base_mm,
                         const GuidanceOptions& options, const std::string& target_name = std::string());

}  // namespace optix
