// Trajectories (trajectory.hpp): constant-twist segments with trapezoidal speed profiles, and the thesis patterns.
#include "optix/sim/trajectory.hpp"

#include "optix/sim/random.hpp"

#include <algorithm>
#include <cmath>
#include <numeric>
#include <stdexcept>

namespace optix::sim {

namespace {

// Progress in [0, 1] at time tau of a move lasting total_s with ramp_s of constant acceleration at each end.
double Progress(double tau, double total_s, double ramp_s) {
  if (total_s <= 0.0) return 1.0;
  tau = std::clamp(tau, 0.0, total_s);
  if (ramp_s <= 0.0) return tau / total_s;
  const double peak = 1.0 / (total_s - ramp_s);
  if (tau < ramp_s) return peak * tau * tau / (2.0 * ramp_s);
  if (tau > total_s - ramp_s) {
    const double rest = total_s - tau;
    return 1.0 - peak * rest * rest / (2.0 * ramp_s);
  }
  return peak * (tau - 0.5 * ramp_s);
}

}  // namespace

void Trajectory::Append(const Segment& segment) {
  Segment s = segment;
  s.t_begin_s = duration_s();
  s.T_world_base_start = end_;
  segments_.push_back(s);
  end_ = end_ * SE2::Exp(s.twist);
}

void Trajectory::MoveTo(const SE2& target, double speed_mm_s, double yaw_rate_deg_s, double acceleration_mm_s2) {
  if (!(speed_mm_s > 0.0 && yaw_rate_deg_s > 0.0 && acceleration_mm_s2 > 0.0))
    throw std::invalid_argument("Trajectory::MoveTo: speed, yaw rate and acceleration must be positive");
  const Eigen::Vector3d twist = (end_.inverse() * target).Log();
  const double length = twist.head<2>().norm(), angle = std::abs(twist.z());
  if (length < 1e-9 && angle < 1e-12) return;
  const double cruise_s = std::max(length / speed_mm_s, angle / DegToRad(yaw_rate_deg_s));
  const double ramp_s = speed_mm_s / acceleration_mm_s2;
  Segment s;
  s.duration_s = cruise_s + ramp_s;
  s.ramp_s = std::min(ramp_s, 0.5 * s.duration_s);
  s.twist = twist;
  Append(s);
  end_ = target;  // exact, not the re-exponentiated twist
}

void Trajectory::MoveConstant(const Eigen::Vector3d& twist, double duration_s) {
  if (!(duration_s > 0.0)) throw std::invalid_argument("Trajectory::MoveConstant: duration must be positive");
  Segment s;
  s.duration_s = duration_s;
  s.twist = twist;
  Append(s);
}

void Trajectory::Dwell(double duration_s) {
  if (!(duration_s > 0.0)) return;
  Segment s;
  s.duration_s = duration_s;
  Append(s);
}

void Trajectory::AddEvent(const std::string& command, const std::string& name, double offset_s) {
  events_.push_back({duration_s() + offset_s, command, name});
  if (command == "save") saved_.emplace_back(name, end_);
}

SE2 Trajectory::PoseAt(double t_s) const {
  if (segments_.empty()) return end_;
  auto it = std::upper_bound(segments_.begin(), segments_.end(), t_s,
                             [](double t, const Segment& s) { return t < s.t_begin_s; });
  if (it == segments_.begin()) return segments_.front().T_world_base_start;
  const Segment& s = *(it - 1);
  const double tau = t_s - s.t_begin_s;
  if (tau >= s.duration_s) {
    // Past the end of this segment (only possible for the last one): the exact end pose.
    if (it == segments_.end()) return end_;
    return it->T_world_base_start;
  }
  return s.T_world_base_start * SE2::Exp(Progress(tau, s.duration_s, s.ramp_s) * s.twist);
}

double Trajectory::path_length_mm() const {
  return std::accumulate(segments_.begin(), segments_.end(), 0.0,
                         [](double sum, const Segment& s) { return sum + s.twist.head<2>().norm(); });
}

double Trajectory::cumulative_rotation_rad() const {
  return std::accumulate(segments_.begin(), segments_.end(), 0.0,
                         [](double sum, const Segment& s) { return sum + std::abs(s.twist.z()); });
}

const char* TrajectoryKindName(TrajectoryKind kind) {
  switch (kind) {
    case TrajectoryKind::kStraight: return "straight";
    case TrajectoryKind::kRotation: return "rotation";
    case TrajectoryKind::kSideToSide: return "side-to-side";
    case TrajectoryKind::kInAndOut: return "in-and-out";
    case TrajectoryKind::kOblique: return "oblique";
    case TrajectoryKind::kFourPoints: return "four-points";
    case TrajectoryKind::kRandom: return "random";
  }
  return "unknown";
}

bool ParseTrajectoryKind(const std::string& name, TrajectoryKind* kind) {
  for (TrajectoryKind k : {TrajectoryKind::kStraight, TrajectoryKind::kRotation, TrajectoryKind::kSideToSide,
                           TrajectoryKind::kInAndOut, TrajectoryKind::kOblique, TrajectoryKind::kFourPoints,
                           TrajectoryKind::kRandom}) {
    if (name == TrajectoryKindName(k)) {
      *kind = k;
      return true;
    }
  }
  return false;
}

bool TrajectoryOptions::IsValid(std::string* error) const {
  auto fail = [&](const std::string& message) {
    if (error) *error = message;
    return false;
  };
  auto positive = [](double v) { return std::isfinite(v) && v > 0.0; };
  if (!positive(speed_mm_s) || speed_mm_s > 1e4) return fail("speed must be in (0, 10000] mm/s");
  if (!positive(yaw_rate_deg_s) || yaw_rate_deg_s > 3600) return fail("yaw rate must be in (0, 3600] deg/s");
  if (!positive(acceleration_mm_s2)) return fail("acceleration must be positive");
  if (!positive(length_mm) || length_mm > 1e6) return fail("length must be in (0, 1e6] mm");
  if (!std::isfinite(rotation_deg) || std::abs(rotation_deg) > 179.0) return fail("rotation must be in [-179, 179] deg");
  if (!pivot_in_base_mm.allFinite()) return fail("pivot must be finite");
  if (repetitions < 0 || repetitions > 1000) return fail("repetitions must be in [0, 1000]");
  if (!(std::isfinite(dwell_s) && dwell_s >= 0.0)) return fail("dwell must be >= 0 s");
  if (!(std::isfinite(stop_every_mm) && stop_every_mm >= 0.0)) return fail("stop interval must be >= 0 mm");
  if (!positive(region_mm)) return fail("four-points region must be positive");
  return true;
}

Trajectory MakeTrajectory(const TrajectoryOptions& o) {
  std::string error;
  if (!o.IsValid(&error)) throw std::invalid_argument("trajectory options: " + error);
  Trajectory t{SE2()};
  const double dwell = std::max(o.dwell_s, 0.0);
  auto move = [&](const SE2& target) { t.MoveTo(target, o.speed_mm_s, o.yaw_rate_deg_s, o.acceleration_mm_s2); };
  // Save on arrival (in the middle of the rest, so the tracker's pose is already the resting one).
  auto arrive_and_save = [&](const std::string& name) {
    if (o.events) t.AddEvent("save", name, 0.5 * dwell);
    t.Dwell(dwell);
  };
  // Target before leaving toward a saved point; untarget once there and rested.
  auto return_to = [&](const std::string& name, const SE2& pose) {
    if (o.events) t.AddEvent("target", name);
    move(pose);
    t.Dwell(dwell);
    if (o.events) t.AddEvent("untarget", "");
  };
  auto shuttle = [&](const SE2& far_pose) {
    arrive_and_save("A");
    move(far_pose);
    arrive_and_save("B");
    for (int r = 0; r < o.repetitions; ++r) {
      return_to("A", SE2());
      return_to("B", far_pose);
    }
  };

  switch (o.kind) {
    case TrajectoryKind::kStraight: {
      t.Dwell(dwell);
      const double step = o.stop_every_mm > 0.0 ? o.stop_every_mm : o.length_mm;
      double done = 0.0;
      while (done < o.length_mm - 1e-9) {
        const double next = std::min(o.length_mm, done + step);
        move(SE2(0.0, next, 0.0));
        t.Dwell(dwell);
        done = next;
      }
      break;
    }
    case TrajectoryKind::kRotation: {
      t.Dwell(dwell);
      const Eigen::Vector2d pivot_world = o.pivot_in_base_mm;  // base starts at the world origin
      auto rotated = [&](double angle_rad) {
        const SE2 about(pivot_world - SE2(0.0, 0.0, angle_rad).rotation() * pivot_world, angle_rad);
        return about;  // about * T_world_base_start, with T_world_base_start = identity
      };
      for (int r = 0; r < std::max(1, o.repetitions); ++r) {
        move(rotated(DegToRad(o.rotation_deg)));
        t.Dwell(dwell);
        move(rotated(0.0));
        t.Dwell(dwell);
      }
      break;
    }
    case TrajectoryKind::kSideToSide:
      t.Dwell(0.5 * dwell);
      shuttle(SE2(o.length_mm, 0.0, 0.0));
      break;
    case TrajectoryKind::kInAndOut:
      t.Dwell(0.5 * dwell);
      shuttle(SE2(0.0, -o.length_mm, 0.0));
      break;
    case TrajectoryKind::kOblique:
      t.Dwell(0.5 * dwell);
      shuttle(SE2(o.length_mm, 0.0, DegToRad(o.rotation_deg)));
      break;
    case TrajectoryKind::kFourPoints: {
      Rng rng(HashCombine(o.seed, 0x4F4));
      std::vector<SE2> points;
      for (int k = 0; k < 4; ++k)
        points.push_back(SE2(rng.Uniform(-0.5, 0.5) * o.region_mm, rng.Uniform(-0.5, 0.5) * o.region_mm,
                             DegToRad(rng.Uniform(-20.0, 20.0))));
      t.Dwell(0.5 * dwell);
      for (int k = 0; k < 4; ++k) {
        move(points[static_cast<std::size_t>(k)]);
        arrive_and_save("P" + std::to_string(k + 1));
      }
      int last = 3;
      for (int r = 0; r < o.repetitions; ++r) {
        std::vector<int> order = {0, 1, 2, 3};
        for (int k = 3; k > 0; --k) std::swap(order[static_cast<std::size_t>(k)], order[rng.Below(k + 1)]);
        if (order[0] == last) std::swap(order[0], order[3]);  // never "return" to where the base already is
        for (int k : order) {
          return_to("P" + std::to_string(k + 1), points[static_cast<std::size_t>(k)]);
          last = k;
        }
      }
      break;
    }
    case TrajectoryKind::kRandom: {
      Rng rng(HashCombine(o.seed, 0x7A4D));
      t.Dwell(dwell);
      const double total_s = o.length_mm / o.speed_mm_s;
      const double ramp_s = std::min(o.speed_mm_s / o.acceleration_mm_s2, 0.25 * total_s);
      double w[3], phase[3];
      for (int k = 0; k < 3; ++k) {
        w[k] = 6.283185307179586 * rng.Uniform(0.05, 0.25);  // rad/s: changes over seconds
        phase[k] = rng.Uniform(0.0, 6.283185307179586);
      }
      constexpr double kPiece = 0.02;
      const int pieces = std::max(1, static_cast<int>(std::ceil(total_s / kPiece)));
      const double dt = total_s / pieces;
      for (int k = 0; k < pieces; ++k) {
        const double tm = (k + 0.5) * dt;
        const double envelope = std::min({1.0, tm / ramp_s, (total_s - tm) / ramp_s});
        const double forward = o.speed_mm_s * (0.75 + 0.25 * std::sin(w[0] * tm + phase[0]));
        const double sideways = 0.3 * o.speed_mm_s * std::sin(w[1] * tm + phase[1]);
        const double yaw_rate = 0.8 * DegToRad(o.yaw_rate_deg_s) * std::sin(w[2] * tm + phase[2]);
        t.MoveConstant(Eigen::Vector3d(sideways, forward, yaw_rate) * (envelope * dt), dt);
      }
      t.Dwell(dwell);
      break;
    }
  }
  // A last rest so that the final untarget falls on a frame (events after the last frame are not written).
  if (o.events && !t.events().empty() && t.events().back().t_s >= t.duration_s() - 1e-9) t.Dwell(std::max(dwell, 0.5));
  return t;
}

}  // namespace optix::sim
