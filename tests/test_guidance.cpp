#include "optix/guidance.hpp"

#include <catch2/catch.hpp>

#include <random>

using namespace optix;

TEST_CASE("Guidance vectors are in the current base frame", "[guidance]") {
  GuidanceOptions options;
  const Eigen::Vector2d iso(0.0, 800.0);
  // Base at (100, 0) facing +90 deg (its +Y is world -X); target at the origin, same yaw.
  const SE2 current(100.0, 0.0, kPi / 2);
  const SE2 target(0.0, 0.0, kPi / 2);
  const Guidance g = ComputeGuidance(current, target, iso, options, "A");
  REQUIRE(g.has_target);
  CHECK(g.target_name == "A");
  // World -X is the base's +Y: move 100 mm forward.
  CHECK(g.base_delta_mm.x() == Approx(0.0).margin(1e-9));
  CHECK(g.base_delta_mm.y() == Approx(100.0));
  CHECK(g.base_distance_mm == Approx(100.0));
  CHECK(g.yaw_delta_rad == Approx(0.0).margin(1e-12));
  // Pure translation: the isocentre moves like the base.
  CHECK((g.isocentre_delta_mm - g.base_delta_mm).norm() == Approx(0.0).margin(1e-9));
  CHECK_FALSE(g.on_target);
}

TEST_CASE("Guidance isocentre lever arm swings with the yaw error", "[guidance]") {
  GuidanceOptions options;
  const Eigen::Vector2d iso(0.0, 800.0);
  const SE2 current(0.0, 0.0, 0.0);
  const SE2 target(0.0, 0.0, DegToRad(1.0));
  const Guidance g = ComputeGuidance(current, target, iso, options);
  CHECK(g.base_distance_mm == Approx(0.0).margin(1e-12));
  CHECK(g.yaw_delta_deg() == Approx(1.0));
  // 1 degree at 800 mm is 13.96 mm of isocentre motion (chord 2 r sin(a/2)).
  CHECK(g.isocentre_distance_mm == Approx(2.0 * 800.0 * std::sin(DegToRad(0.5))).epsilon(1e-9));
  CHECK(g.isocentre_delta_mm.x() < 0.0);  // CCW rotation swings a forward point to the left
  CHECK(g.on_target);                     // the thesis tolerance is on the base
}

TEST_CASE("Guidance on_target at the tolerance edges", "[guidance]") {
  GuidanceOptions options;  // 5 mm, 3.1 deg
  const Eigen::Vector2d iso(0.0, 800.0);
  const SE2 target = SE2::FromMmDeg(250.0, -40.0, 30.0);
  auto at = [&](double dx_mm, double dy_mm, double dyaw_deg) {
    const SE2 current = target * SE2::FromMmDeg(dx_mm, dy_mm, dyaw_deg);
    return ComputeGuidance(current, target, iso, options).on_target;
  };
  CHECK(at(0.0, 0.0, 0.0));
  CHECK(at(4.999, 0.0, 0.0));
  CHECK(at(5.0, 0.0, 0.0));
  CHECK_FALSE(at(5.001, 0.0, 0.0));
  CHECK(at(3.0, 4.0, 0.0));          // |(3, 4)| = 5
  CHECK_FALSE(at(3.0, 4.01, 0.0));
  CHECK(at(0.0, 0.0, 3.099));
  CHECK(at(0.0, 0.0, -3.099));
  CHECK_FALSE(at(0.0, 0.0, 3.101));
  CHECK_FALSE(at(0.0, 0.0, -3.101));
  CHECK_FALSE(at(4.9, 0.0, 3.2));    // both conditions needed

  GuidanceOptions tight;
  tight.position_tolerance_mm = 0.5;
  tight.yaw_tolerance_deg = 0.1;
  const SE2 current = target * SE2::FromMmDeg(0.4, 0.0, 0.05);
  CHECK(ComputeGuidance(current, target, iso, tight).on_target);
  CHECK_FALSE(ComputeGuidance(target * SE2::FromMmDeg(0.6, 0.0, 0.0), target, iso, tight).on_target);
}

TEST_CASE("Guidance yaw delta wraps at +-180 degrees", "[guidance]") {
  GuidanceOptions options;
  const Eigen::Vector2d iso(0.0, 800.0);
  const Guidance g = ComputeGuidance(SE2::FromMmDeg(0, 0, 179.0), SE2::FromMmDeg(0, 0, -179.0), iso, options);
  CHECK(g.yaw_delta_deg() == Approx(2.0));
  CHECK(g.on_target);
}

TEST_CASE("Guidance: applying the delta reaches the target (random property)", "[guidance]") {
  std::mt19937_64 rng(42);
  std::uniform_real_distribution<double> pos(-2000.0, 2000.0), yaw(-kPi, kPi);
  GuidanceOptions options;
  const Eigen::Vector2d iso(30.0, 800.0);
  for (int trial = 0; trial < 1000; ++trial) {
    const SE2 current(pos(rng), pos(rng), yaw(rng));
    const SE2 target(pos(rng), pos(rng), yaw(rng));
    const Guidance g = ComputeGuidance(current, target, iso, options);
    const SE2 moved = current * SE2(g.base_delta_mm, g.yaw_delta_rad);
    REQUIRE((moved.translation_mm() - target.translation_mm()).norm() < 1e-8);
    REQUIRE(std::abs(WrapAngleRad(moved.yaw_rad() - target.yaw_rad())) < 1e-12);
    const Eigen::Vector2d iso_world_target = target * iso;
    const Eigen::Vector2d iso_world_current = current * iso;
    REQUIRE((current.rotation() * g.isocentre_delta_mm - (iso_world_target - iso_world_current)).norm() < 1e-8);
  }
}

TEST_CASE("GuidanceOptions validation", "[guidance]") {
  std::string error;
  GuidanceOptions options;
  CHECK(options.IsValid(&error));
  options.position_tolerance_mm = 0.0;
  CHECK_FALSE(options.IsValid(&error));
  CHECK(error.find("position_tolerance_mm") != std::string::npos);
  options = GuidanceOptions();
  options.yaw_tolerance_deg = std::nan("");
  CHECK_FALSE(options.IsValid(&error));
  CHECK(error.find("yaw_tolerance_deg") != std::string::npos);
}
