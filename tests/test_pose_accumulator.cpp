// PoseAccumulator (pose_accumulator.hpp): thesis eq. 22-30 against SE(2) composition, mounting, reset, set-pose,
// distance and rotation travelled.
#include "optix/pose_accumulator.hpp"

#include <catch2/catch.hpp>

#include <algorithm>
#include <cmath>
#include <limits>
#include <random>
#include <stdexcept>
#include <vector>

namespace {

using optix::kPi;
using optix::PoseAccumulator;
using optix::PoseAccumulatorOptions;
using optix::SE2;

double Uniform(std::mt19937_64* rng, double lo, double hi) {
  return std::uniform_real_distribution<double>(lo, hi)(*rng);
}

double PoseDistance(const SE2& a, const SE2& b) {
  return (a.translation_mm() - b.translation_mm()).norm() +
         1000.0 * std::abs(optix::WrapAngleRad(a.yaw_rad() - b.yaw_rad()));
}

std::vector<optix::ThesisIncrement> RandomIncrements(std::mt19937_64* rng, int count) {
  std::vector<optix::ThesisIncrement> increments;
  for (int i = 0; i < count; ++i) {
    // Frame-to-frame motions of a slowly driven base: up to 40 px and 6 degrees per frame.
    increments.push_back({Uniform(rng, -0.1, 0.1), Uniform(rng, -40.0, 40.0), Uniform(rng, -40.0, 40.0)});
  }
  return increments;
}

}  // namespace

TEST_CASE("Thesis eq. 24-30 equal SE(2) composition on random sequences", "[pose_accumulator][property]") {
  std::mt19937_64 rng(11);
  for (int trial = 0; trial < 1000; ++trial) {
    const double lambda = Uniform(&rng, 0.05, 0.5);  // mm per pixel
    const int length = 1 + static_cast<int>(rng() % 60);
    const std::vector<optix::ThesisIncrement> increments = RandomIncrements(&rng, length);

    PoseAccumulator accumulator;  // camera at the base origin, no mounting yaw: the thesis's set-up
    for (const optix::ThesisIncrement& inc : increments) {
      accumulator.AddCameraMotion(SE2(lambda * inc.tx, lambda * inc.ty, inc.dyaw_rad));
    }
    const optix::ThesisPose thesis = optix::ThesisAccumulate(increments, lambda);
    const SE2& composed = accumulator.T_world_base();
    REQUIRE(composed.x_mm() == Approx(thesis.x_mm).margin(1e-8));
    REQUIRE(composed.y_mm() == Approx(thesis.y_mm).margin(1e-8));
    REQUIRE(std::abs(optix::WrapAngleRad(composed.yaw_rad() - thesis.theta_rad)) < 1e-10);
    REQUIRE(accumulator.num_motions() == length);
  }
}

TEST_CASE("Rotating each increment by the yaw *after* it breaks the equivalence", "[pose_accumulator]") {
  // Guards the reading of eq. 25-28: theta is the yaw of the frame in which (Tx, Ty) were measured. Using the
  // updated yaw instead would misplace a forward step taken right after a turn.
  const std::vector<optix::ThesisIncrement> increments = {{kPi / 2.0, 100.0, 0.0}};
  const optix::ThesisPose thesis = optix::ThesisAccumulate(increments, 1.0);
  CHECK(thesis.x_mm == Approx(100.0));  // the step was measured before the turn
  CHECK(thesis.y_mm == Approx(0.0).margin(1e-12));
  PoseAccumulator accumulator;
  accumulator.AddCameraMotion(SE2(100.0, 0.0, kPi / 2.0));
  CHECK(accumulator.T_world_base().x_mm() == Approx(100.0));
  CHECK(accumulator.T_world_base().y_mm() == Approx(0.0).margin(1e-12));
}

TEST_CASE("Camera mounting: T_world_cam is the chain of camera motions", "[pose_accumulator][property]") {
  std::mt19937_64 rng(12);
  for (int trial = 0; trial < 1000; ++trial) {
    PoseAccumulatorOptions options;
    options.T_base_cam = SE2(Uniform(&rng, -600.0, 600.0), Uniform(&rng, -600.0, 600.0), Uniform(&rng, -kPi, kPi));
    PoseAccumulator accumulator(options);
    SE2 T_world_cam = options.T_base_cam;  // the base starts at the world origin
    const int length = 1 + static_cast<int>(rng() % 30);
    for (int i = 0; i < length; ++i) {
      const SE2 motion(Uniform(&rng, -20.0, 20.0), Uniform(&rng, -20.0, 20.0), Uniform(&rng, -0.1, 0.1));
      accumulator.AddCameraMotion(motion);
      T_world_cam = T_world_cam * motion;
    }
    REQUIRE(PoseDistance(accumulator.T_world_cam(), T_world_cam) < 1e-8);
    REQUIRE(PoseDistance(accumulator.T_world_base(), T_world_cam * options.T_base_cam.inverse()) < 1e-8);
  }
}

TEST_CASE("A camera ahead of the base turning in place swings the base around it", "[pose_accumulator]") {
  PoseAccumulatorOptions options;
  options.T_base_cam = SE2(0.0, 500.0, 0.0);  // camera 500 mm ahead of the base origin
  PoseAccumulator accumulator(options);
  accumulator.AddCameraMotion(SE2(0.0, 0.0, kPi / 2.0));  // the floor under the camera turns, camera stays
  // The camera stays at (0, 500); the base origin, 500 mm behind it, swings CCW to (500, 500).
  CHECK(accumulator.T_world_cam().x_mm() == Approx(0.0).margin(1e-9));
  CHECK(accumulator.T_world_cam().y_mm() == Approx(500.0));
  CHECK(accumulator.T_world_base().x_mm() == Approx(500.0));
  CHECK(accumulator.T_world_base().y_mm() == Approx(500.0));
  CHECK(accumulator.T_world_base().yaw_rad() == Approx(kPi / 2.0));
  CHECK(accumulator.distance_mm() == Approx(500.0 * std::sqrt(2.0)));  // chord of the base's increment
  CHECK(accumulator.rotation_rad() == Approx(kPi / 2.0));
}

TEST_CASE("Mounting yaw: image +u along base +Y maps a camera step to a base step", "[pose_accumulator]") {
  PoseAccumulatorOptions options;
  options.T_base_cam = SE2::FromMmDeg(0.0, 0.0, 90.0);
  PoseAccumulator accumulator(options);
  accumulator.AddCameraMotion(SE2(10.0, 0.0, 0.0));  // moved 10 mm along image +u
  CHECK(accumulator.T_world_base().x_mm() == Approx(0.0).margin(1e-12));
  CHECK(accumulator.T_world_base().y_mm() == Approx(10.0));
}

TEST_CASE("Distance and rotation travelled around a square", "[pose_accumulator]") {
  PoseAccumulator accumulator;
  for (int side = 0; side < 4; ++side) {
    for (int step = 0; step < 10; ++step) accumulator.AddBaseMotion(SE2(0.0, 25.0, 0.0));
    accumulator.AddBaseMotion(SE2(0.0, 0.0, -kPi / 2.0));  // clockwise turns count as |rotation|
  }
  CHECK(PoseDistance(accumulator.T_world_base(), SE2()) < 1e-9);
  CHECK(accumulator.distance_mm() == Approx(1000.0));
  CHECK(accumulator.rotation_rad() == Approx(2.0 * kPi));
  CHECK(accumulator.num_motions() == 44);
}

TEST_CASE("Turning back and forth adds rotation, yaw wraps past 180 degrees", "[pose_accumulator]") {
  PoseAccumulator accumulator;
  for (int i = 0; i < 190; ++i) accumulator.AddBaseMotion(SE2::FromMmDeg(0.0, 0.0, 1.0));
  CHECK(accumulator.T_world_base().yaw_deg() == Approx(-170.0));
  for (int i = 0; i < 190; ++i) accumulator.AddBaseMotion(SE2::FromMmDeg(0.0, 0.0, -1.0));
  CHECK(accumulator.T_world_base().yaw_deg() == Approx(0.0).margin(1e-9));
  CHECK(optix::RadToDeg(accumulator.rotation_rad()) == Approx(380.0));
  CHECK(accumulator.distance_mm() == 0.0);
}

TEST_CASE("Order independence where it holds: pure translations and pure rotations", "[pose_accumulator]") {
  std::mt19937_64 rng(13);
  for (int trial = 0; trial < 1000; ++trial) {
    std::vector<SE2> translations, rotations;
    for (int i = 0; i < 8; ++i) {
      translations.emplace_back(Uniform(&rng, -50.0, 50.0), Uniform(&rng, -50.0, 50.0), 0.0);
      rotations.emplace_back(0.0, 0.0, Uniform(&rng, -1.0, 1.0));
    }
    PoseAccumulator a, b, c, d;
    for (const SE2& m : translations) a.AddBaseMotion(m);
    for (const SE2& m : rotations) c.AddBaseMotion(m);
    std::shuffle(translations.begin(), translations.end(), rng);
    std::shuffle(rotations.begin(), rotations.end(), rng);
    for (const SE2& m : translations) b.AddBaseMotion(m);
    for (const SE2& m : rotations) d.AddBaseMotion(m);
    REQUIRE(PoseDistance(a.T_world_base(), b.T_world_base()) < 1e-9);
    REQUIRE(PoseDistance(c.T_world_base(), d.T_world_base()) < 1e-9);
    REQUIRE(a.distance_mm() == Approx(b.distance_mm()));
    REQUIRE(c.rotation_rad() == Approx(d.rotation_rad()));
  }
}

TEST_CASE("Reset returns to the origin, SetPose moves without adding travel", "[pose_accumulator]") {
  PoseAccumulator accumulator;
  accumulator.AddBaseMotion(SE2(30.0, 40.0, 0.2));
  REQUIRE(accumulator.distance_mm() == Approx(50.0));

  accumulator.SetPose(SE2(1000.0, -200.0, 1.0));
  CHECK(PoseDistance(accumulator.T_world_base(), SE2(1000.0, -200.0, 1.0)) < 1e-12);
  CHECK(accumulator.distance_mm() == Approx(50.0));
  CHECK(accumulator.rotation_rad() == Approx(0.2));
  // Motions continue from the new pose, in its own frame.
  accumulator.AddBaseMotion(SE2(0.0, 10.0, 0.0));
  CHECK(PoseDistance(accumulator.T_world_base(), SE2(1000.0, -200.0, 1.0) * SE2(0.0, 10.0, 0.0)) < 1e-9);

  accumulator.Reset();
  CHECK(PoseDistance(accumulator.T_world_base(), SE2()) == 0.0);
  CHECK(accumulator.distance_mm() == 0.0);
  CHECK(accumulator.rotation_rad() == 0.0);
  CHECK(accumulator.num_motions() == 0);
}

TEST_CASE("Invalid input is rejected", "[pose_accumulator]") {
  const double nan = std::numeric_limits<double>::quiet_NaN();
  PoseAccumulatorOptions bad;
  bad.T_base_cam = SE2(nan, 0.0, 0.0);
  std::string error;
  CHECK_FALSE(bad.IsValid(&error));
  CHECK(error.find("T_base_cam") != std::string::npos);
  CHECK_THROWS_AS(PoseAccumulator(bad), std::invalid_argument);
  CHECK(PoseAccumulatorOptions().IsValid(nullptr));

  PoseAccumulator accumulator;
  CHECK_THROWS_AS(accumulator.AddCameraMotion(SE2(0.0, nan, 0.0)), std::invalid_argument);
  CHECK_THROWS_AS(accumulator.AddBaseMotion(SE2(0.0, 0.0, nan)), std::invalid_argument);
  CHECK_THROWS_AS(accumulator.SetPose(SE2(nan, 0.0, 0.0)), std::invalid_argument);
  CHECK(accumulator.num_motions() == 0);  // rejected motions leave no trace
  CHECK(accumulator.T_world_base().IsFinite());
}
