// Trajectories of the C-arm base for the simulator (thesis section 2.3.4): straight line, rotation about a pivot
// off the camera, the four repositioning patterns (side-to-side, in-and-out, oblique, four saved points) and a
// random smooth path, with the events a user would make (save a point on arrival, target it before returning).
//
// A trajectory is T_world_base(t): segments of constant twist (SE2::Interpolate, i.e. a straight line or a circular
// arc about a fixed point, as a base rolling on locked wheels does) with a trapezoidal speed profile (accelerate,
// cruise, decelerate), and dwells at rest. World frame: X right along the table, Y forward toward the table; the
// base starts at the origin with yaw 0.
#pragma once

#include "optix/types.hpp"

#include <Eigen/Core>

#include <cstdint>
#include <string>
#include <vector>

namespace optix::sim {

/// A command the user issues at a time (optix-track's event file holds it with a frame number).
struct TrajectoryEvent {
  double t_s = 0.0;
  std::string command;  ///< "save", "target" or "untarget"
  std::string name;     ///< saved-position name (empty for untarget)
};

class Trajectory {
 public:
  /// One piece: from T_start, for duration_s, along a constant twist (body frame: vx_mm, vy_mm, w_rad for the
  /// whole piece), progress following a trapezoid with ramp_s of acceleration at each end (0: constant speed).
  struct Segment {
    double t_begin_s = 0.0;
    double duration_s = 0.0;
    SE2 T_world_base_start;
    Eigen::Vector3d twist = Eigen::Vector3d::Zero();
    double ramp_s = 0.0;
  };

  Trajectory() = default;
  explicit Trajectory(SE2 T_world_base_start) : end_(T_world_base_start) {}

  /// Appends a move to T_world_base_target at the given limits (speed of the base origin mm/s, yaw rate deg/s,
  /// acceleration mm/s^2 and deg/s^2 alike via the ramp time speed/acceleration). Nothing for a null move.
  void MoveTo(const SE2& T_world_base_target, double speed_mm_s, double yaw_rate_deg_s, double acceleration_mm_s2);
  /// Appends a move along a constant twist at constant speed (no ramps), for smooth paths made of many pieces.
  void MoveConstant(const Eigen::Vector3d& twist, double duration_s);
  /// Stays at rest for duration_s.
  void Dwell(double duration_s);
  /// Adds an event at the current end time plus offset_s.
  void AddEvent(const std::string& command, const std::string& name, double offset_s = 0.0);

  /// Base pose at t_s (clamped to [0, duration]).
  SE2 PoseAt(double t_s) const;
  double duration_s() const { return segments_.empty() ? 0.0 : segments_.back().t_begin_s + segments_.back().duration_s; }
  const SE2& end_pose() const { return end_; }
  const std::vector<Segment>& segments() const { return segments_; }
  const std::vector<TrajectoryEvent>& events() const { return events_; }
  /// Saved positions by name, in the order saved (name, T_world_base).
  const std::vector<std::pair<std::string, SE2>>& saved_points() const { return saved_; }
  /// Path length of the base origin (mm) and cumulative |yaw| (rad) over the whole trajectory.
  double path_length_mm() const;
  double cumulative_rotation_rad() const;

 private:
  void Append(const Segment& segment);
  std::vector<Segment> segments_;
  std::vector<TrajectoryEvent> events_;
  std::vector<std::pair<std::string, SE2>> saved_;
  SE2 end_;
};

enum class TrajectoryKind {
  kStraight,    ///< straight along base +Y for length_mm, stopping every stop_every_mm (thesis Fig. 33)
  kRotation,    ///< back and forth by rotation_deg about pivot_in_base_mm (thesis Fig. 34)
  kSideToSide,  ///< between two saved points along the table (world X), repeated (thesis Fig. 35)
  kInAndOut,    ///< away from the table (world -Y) and back, repeated (thesis Fig. 36)
  kOblique,     ///< between two points along the table at different yaws (thesis Fig. 37)
  kFourPoints,  ///< four saved points visited repeatedly in random order (thesis Fig. 38)
  kRandom,      ///< a random smooth path (varying speed and curvature), no events
};

/// "straight", "rotation", "side-to-side", "in-and-out", "oblique", "four-points", "random".
const char* TrajectoryKindName(TrajectoryKind kind);
bool ParseTrajectoryKind(const std::string& name, TrajectoryKind* kind);

struct TrajectoryOptions {
  TrajectoryKind kind = TrajectoryKind::kStraight;
  double speed_mm_s = 40.0;          ///< cruise speed of the base origin (thesis ~40 mm/s)
  double yaw_rate_deg_s = 10.0;      ///< cruise yaw rate
  double acceleration_mm_s2 = 200.0; ///< ramp: speed / acceleration seconds at each end of a move
  double length_mm = 1000.0;         ///< straight length; side-to-side, in-and-out, oblique travel; random length
  double rotation_deg = 30.0;        ///< rotation pattern amplitude; oblique yaw change
  /// Pivot of the rotation pattern in the base frame, mm (the base turns about its wheels, not the camera).
  Eigen::Vector2d pivot_in_base_mm = Eigen::Vector2d(400.0, -300.0);
  int repetitions = 2;          ///< returns to the saved points (rotation: back-and-forth cycles)
  double dwell_s = 1.0;         ///< rest at each stop (events fall inside it)
  double stop_every_mm = 0.0;   ///< straight: intermediate stops (thesis: 10 s pauses); 0 none
  double region_mm = 600.0;     ///< four points: side of the square they are drawn in
  std::uint64_t seed = 1;       ///< four points and random path
  bool events = true;           ///< emit save/target/untarget events

  bool IsValid(std::string* error) const;
};

/// Builds the trajectory. Throws std::invalid_argument on invalid options.
Trajectory MakeTrajectory(const TrajectoryOptions& options);

}  // namespace optix::sim
