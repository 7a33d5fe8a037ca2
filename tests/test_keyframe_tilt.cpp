// Joint keyframe / frame tilt fit at a keyframe switch (liboptix/src/detail/keyframe_tilt.hpp).
#include "detail/keyframe_tilt.hpp"

#include <catch2/catch.hpp>

#include <Eigen/Core>

#include <algorithm>
#include <cmath>
#include <random>

using optix::detail::FitPlanarMotion;
using optix::detail::FitPlanarMotionJointTilt;
using optix::detail::HomographyGrid;
using optix::detail::JointTiltFit;
using optix::detail::KeyframeTiltChain;
using optix::detail::PlanarMotion;
using optix::detail::SampleHomographyGrid;
using optix::detail::SimilarityHomography;
using optix::detail::TiltHomography;

namespace {

constexpr double kDeg = 3.14159265358979323846 / 180.0;
const Eigen::Vector2d kHalfExtent(0.38, 0.28);  // a 644x482 view at f = 850 px
constexpr double kFocalPx = 850.0;

Eigen::Matrix3d ModelHomography(const PlanarMotion& m, const Eigen::Vector2d& tilt_key) {
  return TiltHomography(tilt_key) * SimilarityHomography(m) * TiltHomography(m.tilt_cur_rad).transpose();
}

PlanarMotion Motion(double theta_deg, double sigma, double tx, double ty, double wx_deg, double wy_deg) {
  PlanarMotion m;
  m.theta_rad = theta_deg * kDeg;
  m.sigma = sigma;
  m.t = Eigen::Vector2d(tx, ty);
  m.tilt_cur_rad = Eigen::Vector2d(wx_deg, wy_deg) * kDeg;
  return m;
}

}  // namespace

TEST_CASE("Joint tilt fit recovers the absolute keyframe and frame tilts from a keyframe step", "[keyframe_tilt]") {
  std::mt19937 rng(7);
  std::uniform_real_distribution<double> wobble(-0.2, 0.2), step(-0.35, 0.35), yaw(-10.0, 10.0);
  for (int trial = 0; trial < 20; ++trial) {
    const PlanarMotion truth = Motion(yaw(rng), 1.0 + 0.004 * wobble(rng), step(rng), step(rng), wobble(rng),
                                      wobble(rng));
    if (truth.t.norm() < 0.2) continue;  // observability needs a step (see the small-step case)
    const Eigen::Vector2d tilt_key = Eigen::Vector2d(wobble(rng), wobble(rng)) * kDeg;
    const Eigen::Matrix3d H = ModelHomography(truth, tilt_key);
    PlanarMotion init = truth;
    init.theta_rad += 0.01;
    init.sigma = 1.0;
    init.t += Eigen::Vector2d(0.01, -0.01);
    init.tilt_cur_rad.setZero();
    // Broad prior at the calibrated mount: the data decide.
    const JointTiltFit fit =
        FitPlanarMotionJointTilt(H, Eigen::Vector2d::Zero(), 1.0 * kDeg, init, kHalfExtent, kFocalPx, 0.05, true, true);
    REQUIRE(fit.success);
    CHECK((fit.tilt_key_rad - tilt_key).norm() < 0.002 * kDeg);
    CHECK((fit.motion.tilt_cur_rad - truth.tilt_cur_rad).norm() < 0.002 * kDeg);
    CHECK(std::abs(fit.motion.sigma - truth.sigma) < 1e-6);
    CHECK(std::abs(fit.motion.theta_rad - truth.theta_rad) < 1e-6);
    // The grid spans the keyframe-frame overlap only (SampleHomographyGrid): less leverage against the broad prior.
    CHECK((fit.motion.t - truth.t).norm() < 3e-6);
    CHECK(fit.motion.rms_px < 1e-4);
    CHECK(fit.tilt_key_sigma_rad < 0.05 * kDeg);
  }
}

TEST_CASE("A wrong keyframe tilt biases the fixed-tilt fit's scale, the joint fit removes it", "[keyframe_tilt]") {
  // Straight keyframe step of 0.4 view units with 0.15 deg of unknown keyframe wobble.
  const PlanarMotion truth = Motion(0.0, 1.0, 0.0, 0.4, 0.05, -0.1);
  const Eigen::Vector2d tilt_key = Eigen::Vector2d(0.15, 0.05) * kDeg;
  const Eigen::Matrix3d H = ModelHomography(truth, tilt_key);
  PlanarMotion init = truth;
  init.tilt_cur_rad.setZero();
  const PlanarMotion fixed =
      FitPlanarMotion(H, Eigen::Vector2d::Zero(), init, kHalfExtent, kFocalPx, true, true);
  CHECK(std::abs(fixed.sigma - 1.0) > 5e-4);  // the bias this fit exists to remove (|t| |e| ~ 1e-3)
  const JointTiltFit joint =
      FitPlanarMotionJointTilt(H, Eigen::Vector2d::Zero(), 0.15 * kDeg, init, kHalfExtent, kFocalPx, 0.05, true, true);
  REQUIRE(joint.success);
  // At least 90 % of the bias removed (the tilt prior, 0.15 deg, pulls against data from the overlap only).
  CHECK(std::abs(joint.motion.sigma - 1.0) < 0.1 * std::abs(fixed.sigma - 1.0));
  CHECK(std::abs(joint.motion.theta_rad) < 5e-5);
}

TEST_CASE("The model fits sample the homography where keyframe and frame overlap", "[keyframe_tilt]") {
  // A keyframe step of 0.3 view units along +y (and a little x): the grid must lie in the current view and map
  // into the keyframe view (where the homography was measured), spanning the overlap.
  const PlanarMotion truth = Motion(2.0, 1.0, 0.05, 0.3, 0.0, 0.0);
  const Eigen::Matrix3d H = ModelHomography(truth, Eigen::Vector2d::Zero());
  HomographyGrid samples, targets;
  SampleHomographyGrid(H, kHalfExtent, &samples, &targets);
  double min_y = 1e9, max_y = -1e9;
  for (std::size_t k = 0; k < samples.size(); ++k) {
    CHECK(std::abs(samples[k].x()) <= kHalfExtent.x() + 1e-12);
    CHECK(std::abs(samples[k].y()) <= kHalfExtent.y() + 1e-12);
    // Inside the keyframe view up to the rotated box corners (2 deg: 2 * 0.38 * sin 2 deg = 0.027).
    CHECK(std::abs(targets[k].x()) <= kHalfExtent.x() + 0.03);
    CHECK(std::abs(targets[k].y()) <= kHalfExtent.y() + 0.03);
    min_y = std::min(min_y, samples[k].y());
    max_y = std::max(max_y, samples[k].y());
  }
  // The overlap's extent along the step: the view height less about the step.
  CHECK(max_y - min_y == Approx(2.0 * kHalfExtent.y() - 0.3).margin(0.03));
  // Without motion the grid spans the whole view.
  SampleHomographyGrid(Eigen::Matrix3d::Identity(), kHalfExtent, &samples, &targets);
  CHECK(samples.front().x() == Approx(-kHalfExtent.x()));
  CHECK(samples.back().y() == Approx(kHalfExtent.y()));
}

TEST_CASE("With the relative tilt held, the joint fit finds the common absolute tilt", "[keyframe_tilt]") {
  // estimate_tilt off: keyframe and frame share one tilt (the wobble is smooth over a keyframe step).
  const Eigen::Vector2d tilt = Eigen::Vector2d(-0.12, 0.08) * kDeg;
  PlanarMotion truth = Motion(5.0, 1.002, 0.3, -0.2, 0.0, 0.0);
  truth.tilt_cur_rad = tilt;
  const Eigen::Matrix3d H = ModelHomography(truth, tilt);
  PlanarMotion init = truth;
  init.tilt_cur_rad.setZero();
  init.sigma = 1.0;
  const JointTiltFit fit =
      FitPlanarMotionJointTilt(H, Eigen::Vector2d::Zero(), 0.15 * kDeg, init, kHalfExtent, kFocalPx, 0.05, true, false);
  REQUIRE(fit.success);
  CHECK((fit.tilt_key_rad - tilt).norm() < 0.004 * kDeg);
  CHECK((fit.motion.tilt_cur_rad - fit.tilt_key_rad).norm() < 1e-12);
  CHECK(std::abs(fit.motion.sigma - truth.sigma) < 3e-6);
  CHECK((fit.motion.t - truth.t).norm() < 1e-5);
}

TEST_CASE("Without a step the keyframe tilt stays at its prior", "[keyframe_tilt]") {
  // Turning on the spot: the absolute tilt is not observable, the prior holds and its sigma stays.
  const PlanarMotion truth = Motion(8.0, 1.0, 0.0, 0.0, 0.1, 0.0);
  const Eigen::Vector2d tilt_key = Eigen::Vector2d(0.1, 0.0) * kDeg;
  const Eigen::Vector2d prior = Eigen::Vector2d(0.05, 0.02) * kDeg;
  const JointTiltFit fit = FitPlanarMotionJointTilt(ModelHomography(truth, tilt_key), prior, 0.01 * kDeg, truth,
                                                    kHalfExtent, kFocalPx, 0.05, true, true);
  REQUIRE(fit.success);
  CHECK((fit.tilt_key_rad - prior).norm() < 0.005 * kDeg);
  CHECK(fit.tilt_key_sigma_rad > 0.5 * 0.01 * kDeg);
}

TEST_CASE("Keyframe tilt chain fuses each keyframe with the wobble prior", "[keyframe_tilt]") {
  KeyframeTiltChain chain(0.15 * kDeg);
  CHECK(chain.tilt_rad().norm() == 0.0);
  CHECK(chain.sigma_rad() == Approx(0.15 * kDeg));
  // A precise measurement is barely pulled; an imprecise one is pulled halfway at equal sigma.
  chain.Next(Eigen::Vector2d(0.1, -0.1) * kDeg, 0.005 * kDeg);
  CHECK(chain.tilt_rad().x() == Approx(0.1 * kDeg).epsilon(0.002));
  CHECK(chain.sigma_rad() < 0.005 * kDeg);
  chain.Next(Eigen::Vector2d(0.1, -0.1) * kDeg, 0.15 * kDeg);
  CHECK(chain.tilt_rad().x() == Approx(0.05 * kDeg));
  chain.Reset();
  CHECK(chain.tilt_rad().norm() == 0.0);
}
