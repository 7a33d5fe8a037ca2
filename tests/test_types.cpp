// Property tests for the SE(2) value type (types.hpp): each property over 1000+ seeded random cases.
#include "optix/types.hpp"

#include <catch2/catch.hpp>

#include <cmath>
#include <random>

namespace {

using optix::kPi;
using optix::SE2;

constexpr int kTrials = 2000;

struct RandomPoses {
  std::mt19937_64 rng;
  explicit RandomPoses(unsigned seed) : rng(seed) {}
  double Uniform(double lo, double hi) { return std::uniform_real_distribution<double>(lo, hi)(rng); }
  SE2 Pose() { return SE2(Uniform(-2000.0, 2000.0), Uniform(-2000.0, 2000.0), Uniform(-kPi, kPi)); }
  Eigen::Vector2d Point() { return Eigen::Vector2d(Uniform(-1000.0, 1000.0), Uniform(-1000.0, 1000.0)); }
};

// Distance between two poses: translation (mm) plus wrapped yaw difference expressed as mm at a 1 m lever.
double PoseDistance(const SE2& a, const SE2& b) {
  return (a.translation_mm() - b.translation_mm()).norm() +
         1000.0 * std::abs(optix::WrapAngleRad(a.yaw_rad() - b.yaw_rad()));
}

}  // namespace

TEST_CASE("WrapAngleRad and WrapAngleDeg: -pi is excluded, pi is included", "[types]") {
  CHECK(optix::WrapAngleRad(optix::kPi) == Approx(optix::kPi));
  CHECK(optix::WrapAngleRad(-optix::kPi) == Approx(optix::kPi));
  CHECK(optix::WrapAngleDeg(-180.0) == Approx(180.0));
  CHECK(optix::WrapAngleDeg(540.0) == Approx(180.0));
  CHECK(optix::WrapAngleDeg(-190.0) == Approx(170.0));
  CHECK(optix::WrapAngleDeg(180.0) == Approx(180.0));
  CHECK(optix::WrapAngleDeg(0.0) == 0.0);
}

TEST_CASE("Yaw wrap: result above -pi, at most pi, and congruent to the input", "[types][property]") {
  RandomPoses random(1);
  for (int i = 0; i < kTrials; ++i) {
    const double angle = random.Uniform(-50.0, 50.0);
    const double wrapped = optix::WrapAngleRad(angle);
    REQUIRE(wrapped > -kPi);
    REQUIRE(wrapped <= kPi);
    const double turns = (angle - wrapped) / (2.0 * kPi);
    REQUIRE(std::abs(turns - std::round(turns)) < 1e-9);

    const double angle_deg = random.Uniform(-3000.0, 3000.0);
    const double wrapped_deg = optix::WrapAngleDeg(angle_deg);
    REQUIRE(wrapped_deg > -180.0);
    REQUIRE(wrapped_deg <= 180.0);
    REQUIRE(std::abs(std::sin(optix::DegToRad(angle_deg)) - std::sin(optix::DegToRad(wrapped_deg))) < 1e-9);
    REQUIRE(std::abs(std::cos(optix::DegToRad(angle_deg)) - std::cos(optix::DegToRad(wrapped_deg))) < 1e-9);
  }
  // Exactly at and around the seam.
  CHECK(optix::WrapAngleRad(3.0 * kPi) == Approx(kPi));
  CHECK(optix::WrapAngleRad(-3.0 * kPi) == Approx(kPi));
  CHECK(optix::WrapAngleRad(kPi + 1e-6) == Approx(-kPi + 1e-6));
  CHECK(optix::WrapAngleRad(-kPi + 1e-6) == Approx(-kPi + 1e-6));
}

TEST_CASE("SE2 constructor wraps the yaw, FromMmDeg converts units", "[types]") {
  const SE2 a(1.0, 2.0, 3.0 * kPi / 2.0);
  CHECK(a.yaw_rad() == Approx(-kPi / 2.0));
  const SE2 b = SE2::FromMmDeg(10.0, -5.0, 270.0);
  CHECK(b.yaw_deg() == Approx(-90.0));
  CHECK(b.x_mm() == 10.0);
  CHECK(b.y_mm() == -5.0);
  CHECK(SE2(0.0, 0.0, -kPi).yaw_rad() == Approx(kPi));
}

TEST_CASE("SE2 acts on points as R(yaw) p + t (X right, Y forward, yaw CCW)", "[types]") {
  // A quarter turn CCW maps +X onto +Y.
  const SE2 quarter(0.0, 0.0, kPi / 2.0);
  const Eigen::Vector2d p = quarter * Eigen::Vector2d(1.0, 0.0);
  CHECK(p.x() == Approx(0.0).margin(1e-12));
  CHECK(p.y() == Approx(1.0));
  const SE2 shifted(100.0, -50.0, 0.0);
  CHECK((shifted * Eigen::Vector2d(1.0, 2.0) - Eigen::Vector2d(101.0, -48.0)).norm() < 1e-12);
}

TEST_CASE("SE2 composition matches homogeneous matrices and is associative", "[types][property]") {
  RandomPoses random(2);
  for (int i = 0; i < kTrials; ++i) {
    const SE2 a = random.Pose(), b = random.Pose(), c = random.Pose();
    const SE2 ab = a * b;
    REQUIRE((ab.matrix() - a.matrix() * b.matrix()).norm() < 1e-9);
    REQUIRE(PoseDistance((a * b) * c, a * (b * c)) < 1e-8);
    REQUIRE(ab.yaw_rad() > -kPi);
    REQUIRE(ab.yaw_rad() <= kPi);
    const Eigen::Vector2d p = random.Point();
    REQUIRE(((a * b) * p - a * (b * p)).norm() < 1e-8);
    const Eigen::Vector3d ph = a.matrix() * Eigen::Vector3d(p.x(), p.y(), 1.0);
    REQUIRE((a * p - ph.head<2>()).norm() < 1e-9);
  }
}

TEST_CASE("SE2 inverse: T * T^-1 = identity, (ab)^-1 = b^-1 a^-1, distances preserved", "[types][property]") {
  RandomPoses random(3);
  const SE2 identity;
  for (int i = 0; i < kTrials; ++i) {
    const SE2 a = random.Pose(), b = random.Pose();
    REQUIRE(PoseDistance(a * a.inverse(), identity) < 1e-9);
    REQUIRE(PoseDistance(a.inverse() * a, identity) < 1e-9);
    REQUIRE(PoseDistance((a * b).inverse(), b.inverse() * a.inverse()) < 1e-8);
    REQUIRE(PoseDistance(a.inverse().inverse(), a) < 1e-9);
    const Eigen::Vector2d p = random.Point(), q = random.Point();
    REQUIRE((a.inverse() * (a * p) - p).norm() < 1e-9);
    REQUIRE(std::abs((a * p - a * q).norm() - (p - q).norm()) < 1e-9);  // rigid
  }
}

TEST_CASE("SE2 Exp and Log are inverse to each other", "[types][property]") {
  RandomPoses random(4);
  for (int i = 0; i < kTrials; ++i) {
    const SE2 a = random.Pose();
    REQUIRE(PoseDistance(SE2::Exp(a.Log()), a) < 1e-8);
    const Eigen::Vector3d tangent(random.Uniform(-500.0, 500.0), random.Uniform(-500.0, 500.0),
                                  random.Uniform(-kPi + 1e-6, kPi));
    REQUIRE((SE2::Exp(tangent).Log() - tangent).norm() < 1e-8);
    // Tiny rotations go through the series branch and must agree with the closed form nearby.
    const Eigen::Vector3d small(tangent.x(), tangent.y(), random.Uniform(-1e-9, 1e-9));
    REQUIRE((SE2::Exp(small).Log() - small).norm() < 1e-9);
  }
  // Pure rotation about the origin and pure translation.
  CHECK(PoseDistance(SE2::Exp(Eigen::Vector3d(0.0, 0.0, 0.5)), SE2(0.0, 0.0, 0.5)) < 1e-12);
  CHECK(PoseDistance(SE2::Exp(Eigen::Vector3d(3.0, 4.0, 0.0)), SE2(3.0, 4.0, 0.0)) < 1e-12);
  // A half turn of a unit-speed forward twist ends 2/pi * pi = 2 units to the side: a semicircle of radius 1.
  const SE2 half = SE2::Exp(Eigen::Vector3d(kPi, 0.0, kPi));
  CHECK(half.x_mm() == Approx(0.0).margin(1e-12));
  CHECK(half.y_mm() == Approx(2.0));
}

TEST_CASE("SE2 interpolation: end points, constant twist, yaw across the seam", "[types][property]") {
  RandomPoses random(5);
  for (int i = 0; i < kTrials; ++i) {
    const SE2 a = random.Pose(), b = random.Pose();
    REQUIRE(PoseDistance(SE2::Interpolate(a, b, 0.0), a) < 1e-8);
    REQUIRE(PoseDistance(SE2::Interpolate(a, b, 1.0), b) < 1e-7);
    // Constant body velocity: going from a to the midpoint equals going from the midpoint to b.
    const SE2 mid = SE2::Interpolate(a, b, 0.5);
    REQUIRE(PoseDistance(a.inverse() * mid, mid.inverse() * b) < 1e-7);
    // Interpolation commutes with a common left transform (it is geometric, not coordinate dependent).
    const SE2 g = random.Pose();
    const double t = random.Uniform(0.0, 1.0);
    REQUIRE(PoseDistance(g * SE2::Interpolate(a, b, t), SE2::Interpolate(g * a, g * b, t)) < 1e-7);
  }
  // The shorter way round: from +170 deg to -170 deg passes through 180, not through 0.
  const SE2 from = SE2::FromMmDeg(0.0, 0.0, 170.0), to = SE2::FromMmDeg(0.0, 0.0, -170.0);
  CHECK(std::abs(SE2::Interpolate(from, to, 0.5).yaw_deg()) == Approx(180.0));
  CHECK(SE2::Interpolate(from, to, 0.25).yaw_deg() == Approx(175.0));
  CHECK(SE2::Interpolate(from, to, 0.75).yaw_deg() == Approx(-175.0));
}

TEST_CASE("SE2 IsFinite rejects NaN and infinity", "[types]") {
  CHECK(SE2(1.0, 2.0, 0.3).IsFinite());
  CHECK_FALSE(SE2(std::nan(""), 0.0, 0.0).IsFinite());
  CHECK_FALSE(SE2(0.0, HUGE_VAL, 0.0).IsFinite());
  CHECK_FALSE(SE2(0.0, 0.0, std::nan("")).IsFinite());
}
