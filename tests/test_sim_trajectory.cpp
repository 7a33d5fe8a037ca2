// Simulator trajectories (thesis section 2.3.4 patterns) and their events.
#include "optix/sim/trajectory.hpp"

#include <catch2/catch.hpp>

#include <cmath>
#include <map>

using optix::SE2;
using namespace optix::sim;

namespace {

double Distance(const SE2& a, const SE2& b) { return (a.translation_mm() - b.translation_mm()).norm(); }
double YawDiff(const SE2& a, const SE2& b) { return std::abs(optix::WrapAngleRad(a.yaw_rad() - b.yaw_rad())); }

// Largest speed of the base origin (mm/s) and yaw rate (rad/s), by finite differences at 1 ms.
std::pair<double, double> MaxRates(const Trajectory& t) {
  double v = 0.0, w = 0.0;
  constexpr double kDt = 0.001;
  SE2 previous = t.PoseAt(0.0);
  for (double s = kDt; s <= t.duration_s(); s += kDt) {
    const SE2 now = t.PoseAt(s);
    v = std::max(v, Distance(now, previous) / kDt);
    w = std::max(w, YawDiff(now, previous) / kDt);
    previous = now;
  }
  return {v, w};
}

// Checks every save is at rest at its saved pose, and every target is followed by arrival at that exact pose.
void CheckEvents(const Trajectory& t) {
  std::map<std::string, SE2> saved;
  std::string targeted;
  for (const TrajectoryEvent& e : t.events()) {
    INFO(e.command << " " << e.name << " at " << e.t_s);
    if (e.command == "save") {
      saved[e.name] = t.PoseAt(e.t_s);
      CHECK(Distance(t.PoseAt(e.t_s - 0.1), t.PoseAt(e.t_s)) < 1e-9);  // at rest around the save
      CHECK(Distance(t.PoseAt(e.t_s + 0.1), t.PoseAt(e.t_s)) < 1e-9);
    } else if (e.command == "target") {
      REQUIRE(saved.count(e.name) == 1);
      targeted = e.name;
    } else if (e.command == "untarget") {
      REQUIRE(!targeted.empty());
      CHECK(Distance(t.PoseAt(e.t_s), saved[targeted]) < 1e-6);
      CHECK(YawDiff(t.PoseAt(e.t_s), saved[targeted]) < 1e-9);
      targeted.clear();
    } else {
      FAIL("unexpected command " << e.command);
    }
  }
}

}  // namespace

TEST_CASE("straight line: length, stops, speed limit, rest at both ends", "[sim][trajectory]") {
  TrajectoryOptions o;
  o.kind = TrajectoryKind::kStraight;
  o.length_mm = 1000.0;
  o.speed_mm_s = 40.0;
  o.stop_every_mm = 250.0;
  o.dwell_s = 2.0;
  const Trajectory t = MakeTrajectory(o);
  CHECK(Distance(t.end_pose(), SE2(0.0, 1000.0, 0.0)) < 1e-9);
  CHECK(t.path_length_mm() == Approx(1000.0));
  CHECK(t.PoseAt(t.duration_s()).y_mm() == Approx(1000.0));
  // Four moves at 40 mm/s with 1 s... ramps: 250/40 + 0.2 s each, plus five dwells.
  CHECK(t.duration_s() == Approx(4 * (250.0 / 40.0 + 40.0 / 200.0) + 5 * 2.0));
  const auto [v, w] = MaxRates(t);
  CHECK(v <= 40.0 * (1.0 + 1e-3) * (250.0 / 40.0 + 0.2) / (250.0 / 40.0));  // trapezoid peak
  CHECK(v >= 40.0);
  CHECK(w < 1e-9);
  CHECK(Distance(t.PoseAt(0.0), t.PoseAt(1.0)) == 0.0);
  // The stop at 250 mm.
  CHECK(t.PoseAt(2.0 + 250.0 / 40.0 + 0.2 + 1.0).y_mm() == Approx(250.0));
}

TEST_CASE("speed and frame-rate independence: doubling the speed halves the move", "[sim][trajectory]") {
  TrajectoryOptions o;
  o.kind = TrajectoryKind::kStraight;
  o.dwell_s = 0.0;
  o.acceleration_mm_s2 = 1e6;
  o.length_mm = 500.0;
  o.speed_mm_s = 100.0;
  const double slow = MakeTrajectory(o).duration_s();
  o.speed_mm_s = 200.0;
  CHECK(MakeTrajectory(o).duration_s() == Approx(slow / 2.0).epsilon(1e-3));
}

TEST_CASE("rotation turns about the pivot, which stays fixed on the floor", "[sim][trajectory]") {
  TrajectoryOptions o;
  o.kind = TrajectoryKind::kRotation;
  o.rotation_deg = 35.0;
  o.pivot_in_base_mm = Eigen::Vector2d(400.0, -300.0);
  o.repetitions = 2;
  const Trajectory t = MakeTrajectory(o);
  double max_yaw = 0.0;
  for (double s = 0.0; s <= t.duration_s(); s += 0.05) {
    const SE2 pose = t.PoseAt(s);
    CHECK((pose * o.pivot_in_base_mm - o.pivot_in_base_mm).norm() < 1e-6);
    max_yaw = std::max(max_yaw, pose.yaw_deg());
  }
  CHECK(max_yaw == Approx(35.0).margin(1e-6));
  CHECK(t.cumulative_rotation_rad() == Approx(optix::DegToRad(4 * 35.0)));
  CHECK(Distance(t.end_pose(), SE2()) < 1e-9);
  // The camera (base origin) moves on the circle of radius |pivot|: 500 mm x 35 deg per swing.
  CHECK(t.path_length_mm() == Approx(4 * 500.0 * optix::DegToRad(35.0)));
}

TEST_CASE("side-to-side, in-and-out and oblique shuttle between two saved points", "[sim][trajectory]") {
  struct Case {
    TrajectoryKind kind;
    SE2 far;
  };
  TrajectoryOptions o;
  o.length_mm = 800.0;
  o.rotation_deg = 25.0;
  o.repetitions = 3;
  for (const Case& c : {Case{TrajectoryKind::kSideToSide, SE2(800.0, 0.0, 0.0)},
                        Case{TrajectoryKind::kInAndOut, SE2(0.0, -800.0, 0.0)},
                        Case{TrajectoryKind::kOblique, SE2(800.0, 0.0, optix::DegToRad(25.0))}}) {
    o.kind = c.kind;
    INFO(TrajectoryKindName(c.kind));
    const Trajectory t = MakeTrajectory(o);
    REQUIRE(t.saved_points().size() == 2);
    CHECK(Distance(t.saved_points()[0].second, SE2()) < 1e-9);
    CHECK(Distance(t.saved_points()[1].second, c.far) < 1e-9);
    CHECK(YawDiff(t.saved_points()[1].second, c.far) < 1e-12);
    // save A, save B, then (target, untarget) x 2 per repetition.
    REQUIRE(t.events().size() == 2 + 4 * 3);
    CHECK(t.events()[0].command == "save");
    CHECK(t.events()[1].command == "save");
    CHECK(t.events()[2].command == "target");
    CHECK(t.events()[2].name == "A");
    CheckEvents(t);
    const auto [v, w] = MaxRates(t);
    CHECK(v < o.speed_mm_s * 1.1);
    CHECK(w < optix::DegToRad(o.yaw_rate_deg_s) * 1.1);
  }
}

TEST_CASE("four saved points are visited, saved, and returned to", "[sim][trajectory]") {
  TrajectoryOptions o;
  o.kind = TrajectoryKind::kFourPoints;
  o.repetitions = 2;
  o.seed = 17;
  const Trajectory t = MakeTrajectory(o);
  REQUIRE(t.saved_points().size() == 4);
  int targets = 0;
  for (const auto& e : t.events()) targets += e.command == "target";
  CHECK(targets == 8);
  CheckEvents(t);
  for (const auto& [name, pose] : t.saved_points()) {
    CHECK(std::abs(pose.x_mm()) <= 300.0);
    CHECK(std::abs(pose.yaw_deg()) <= 20.0);
  }
  o.seed = 18;
  CHECK(Distance(MakeTrajectory(o).saved_points()[0].second, t.saved_points()[0].second) > 1.0);
}

TEST_CASE("random path is smooth, seeded and of the requested length", "[sim][trajectory]") {
  TrajectoryOptions o;
  o.kind = TrajectoryKind::kRandom;
  o.length_mm = 1500.0;
  o.speed_mm_s = 100.0;
  o.seed = 3;
  const Trajectory t = MakeTrajectory(o);
  CHECK(t.events().empty());
  const auto [v, w] = MaxRates(t);
  CHECK(v < 1.35 * 100.0);
  CHECK(w < optix::DegToRad(10.0));
  CHECK(t.path_length_mm() > 0.6 * 1500.0);
  CHECK(t.path_length_mm() < 1.4 * 1500.0);
  // Velocity changes gradually: speeds 20 ms apart differ by little.
  double worst = 0.0;
  for (double s = 1.0; s < t.duration_s() - 1.0; s += 0.01) {
    const double v1 = Distance(t.PoseAt(s + 0.01), t.PoseAt(s)) / 0.01;
    const double v2 = Distance(t.PoseAt(s + 0.03), t.PoseAt(s + 0.02)) / 0.01;
    worst = std::max(worst, std::abs(v2 - v1));
  }
  CHECK(worst < 5.0);
  const Trajectory same = MakeTrajectory(o);
  CHECK(Distance(same.end_pose(), t.end_pose()) == 0.0);
  o.seed = 4;
  CHECK(Distance(MakeTrajectory(o).end_pose(), t.end_pose()) > 1.0);
}

TEST_CASE("invalid trajectory options are rejected", "[sim][trajectory]") {
  TrajectoryOptions o;
  o.speed_mm_s = 0.0;
  std::string error;
  CHECK_FALSE(o.IsValid(&error));
  CHECK(error.find("speed") != std::string::npos);
  CHECK_THROWS_AS(MakeTrajectory(o), std::invalid_argument);
  TrajectoryKind kind;
  CHECK(ParseTrajectoryKind("side-to-side", &kind));
  CHECK(kind == TrajectoryKind::kSideToSide);
  CHECK_FALSE(ParseTrajectoryKind("zigzag", &kind));
}
