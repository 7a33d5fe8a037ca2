// PoseAccumulator: integrates the camera's frame-to-frame motions into the pose of the C-arm base in the world
// frame (thesis section 2.2.4.2, eq. 22-30), and keeps the distance and rotation travelled.
//
// The thesis sums yaw increments (eq. 24), rotates each scaled image-space translation by the running yaw
// (eq. 25-28) and sums the results (eq. 29-30). That is exactly the SE(2) composition
//   T_world_base <- T_world_base * T_base_cam * T_camprev_camcur * T_base_cam^-1
// for a camera mounted at the base origin with no rotation (T_base_cam = identity); the composition also handles
// any mounting offset and yaw. ThesisAccumulate() keeps the literal equations so tests can show the equivalence.
#pragma once

#include "optix/types.hpp"

#include <string>
#include <vector>

namespace optix {

struct PoseAccumulatorOptions {
  /// Camera floor frame in the base frame (mounting), mm and rad. Identity: the camera sits at the base origin
  /// with image +u along base +X and image up along base +Y.
  SE2 T_base_cam;

  /// Returns true when the options are usable; otherwise writes a one-line reason into *error (may be null).
  bool IsValid(std::string* error) const;
};

class PoseAccumulator {
 public:
  /// Starts at the world origin (T_world_base = identity) with zero distance and rotation travelled.
  /// Throws std::invalid_argument when !options.IsValid().
  explicit PoseAccumulator(const PoseAccumulatorOptions& options = {});

  /// Back to the world origin; clears distance, rotation and the motion count.
  void Reset();

  /// Replaces the current pose (e.g. after an absolute fix). The distance and rotation travelled are kept: a
  /// correction is not travel. Precondition: T_world_base.IsFinite() (throws std::invalid_argument otherwise).
  void SetPose(const SE2& T_world_base);

  /// Adds one camera motion: the current camera floor frame expressed in the previous one (mm, rad), as a
  /// frame-to-frame tracker measures it. Precondition: finite (throws std::invalid_argument otherwise).
  void AddCameraMotion(const SE2& T_camprev_camcur);

  /// Adds one base motion (the current base frame in the previous one), for sources that already work in the
  /// base frame (wheel odometry, simulators).
  void AddBaseMotion(const SE2& T_baseprev_basecur);

  /// Pose of the base in the world frame: p_world = T_world_base * p_base.
  const SE2& T_world_base() const { return T_world_base_; }
  /// Pose of the camera floor frame in the world frame.
  SE2 T_world_cam() const { return T_world_base_ * options_.T_base_cam; }

  /// Cumulative path length of the base origin, mm (sum of |translation| of each base motion).
  double distance_mm() const { return distance_mm_; }
  /// Cumulative |yaw change|, rad (sum of |dyaw| of each motion; turning back and forth adds up).
  double rotation_rad() const { return rotation_rad_; }
  /// Number of motions added since construction or Reset().
  long long num_motions() const { return num_motions_; }

  const PoseAccumulatorOptions& options() const { return options_; }

 private:
  PoseAccumulatorOptions options_;
  SE2 T_base_cam_inv_;
  SE2 T_world_base_;
  double distance_mm_ = 0.0;
  double rotation_rad_ = 0.0;
  long long num_motions_ = 0;
};

/// One frame-to-frame rigid transform as the thesis writes it (eq. 22): rotation dyaw and translation (Tx, Ty)
/// in the image-space units of the tracker (pixels of a square-pixel image with +y along the world +Y
/// direction, i.e. image up).
struct ThesisIncrement {
  double dyaw_rad = 0.0;
  double tx = 0.0;
  double ty = 0.0;
};

/// The thesis's pose, eq. 24, 29, 30: (X, Y) in mm and theta in rad (theta is the plain sum, not wrapped).
struct ThesisPose {
  double x_mm = 0.0;
  double y_mm = 0.0;
  double theta_rad = 0.0;
};

/// The thesis's literal accumulation (eq. 24-30) over a sequence of increments with scale lambda (mm per
/// image unit). Each increment's translation is rotated by the yaw accumulated *before* it (the yaw of the
/// frame in which Tx, Ty were measured), then theta is advanced by dyaw. Kept for tests and documentation; the
/// library uses PoseAccumulator.
ThesisPose ThesisAccumulate(const std::vector<ThesisIncrement>& increments, double lambda_mm_per_unit);

}  // namespace optix
