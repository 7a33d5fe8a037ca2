// Joint keyframe / frame tilt fit at a keyframe switch (liboptix/src/detail/keyframe_tilt.hpp).
#include "detail/keyframe_tilt.hpp"
#include "optix/frame_tracker.hpp"

#include <catch2/catch.hpp>

#include <Eigen/Core>

#include <algorithm>
#include <cmath>
#include <random>
#include <string>
#include <vector>

using optix::detail::FitPlanarMotion;
using optix::detail::FitPlanarMotionJointTilt;
using optix::detail::HomographyGrid;
using optix::detail::JointTiltFit;
using optix::detail::JointTiltPrior;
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

// Prior of the joint fit: w_key ~ N(key, sigma^2 I); the relative tilt free (change_sigma = inf), held (0) or
// under a transition prior.
JointTiltPrior Prior(const Eigen::Vector2d& key, double sigma, double change_sigma = HUGE_VAL, double decay = 1.0) {
  JointTiltPrior prior;
  prior.key_rad = key;
  prior.key_cov = sigma * sigma * Eigen::Matrix2d::Identity();
  prior.change_sigma_rad = change_sigma;
  prior.decay = decay;
  return prior;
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
        FitPlanarMotionJointTilt(H, Prior(Eigen::Vector2d::Zero(), 1.0 * kDeg), init, kHalfExtent, kFocalPx, 0.05, true);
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
      FitPlanarMotionJointTilt(H, Prior(Eigen::Vector2d::Zero(), 0.15 * kDeg), init, kHalfExtent, kFocalPx, 0.05, true);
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
      FitPlanarMotionJointTilt(H, Prior(Eigen::Vector2d::Zero(), 0.15 * kDeg, 0.0), init, kHalfExtent, kFocalPx, 0.05, true);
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
  const JointTiltFit fit = FitPlanarMotionJointTilt(ModelHomography(truth, tilt_key), Prior(prior, 0.01 * kDeg), truth,
                                                    kHalfExtent, kFocalPx, 0.05, true);
  REQUIRE(fit.success);
  CHECK((fit.tilt_key_rad - prior).norm() < 0.005 * kDeg);
  CHECK(fit.tilt_key_sigma_rad > 0.5 * 0.01 * kDeg);
}

TEST_CASE("Keyframe tilt chain: process noise grows the sigma with travel, the mean reverts to the mount",
          "[keyframe_tilt]") {
  const double wobble = 0.15 * kDeg, walk = 0.5 * kDeg / std::sqrt(1000.0);  // the FrameTrackerOptions defaults
  KeyframeTiltChain chain(wobble, walk);
  CHECK(chain.tilt_rad().norm() == 0.0);
  CHECK(chain.sigma_rad() == Approx(wobble));
  CHECK(chain.length_mm() == Approx(2.0 * wobble * wobble / (walk * walk)));
  // From the stationary spread the prediction stays there, whatever the travel.
  chain.Predict(80.0);
  CHECK(chain.sigma_rad() == Approx(wobble));
  // A precise keyframe tilt: its sigma grows like a random walk over short travel, toward the wobble beyond L.
  const Eigen::Vector2d tilt = Eigen::Vector2d(0.1, -0.05) * kDeg;
  const double s0 = 0.002 * kDeg;
  double last = s0;
  for (const double travel : {1.0, 10.0, 80.0, 300.0, 3000.0}) {
    chain.Update(tilt, s0 * s0 * Eigen::Matrix2d::Identity());
    CHECK(chain.sigma_rad() == Approx(s0));
    chain.Predict(travel);
    CHECK(chain.sigma_rad() > last);
    CHECK(chain.sigma_rad() <= wobble * (1.0 + 1e-12));
    if (travel <= 1.0) CHECK(chain.sigma_rad() == Approx(std::sqrt(s0 * s0 + walk * walk * travel)).epsilon(0.02));
    CHECK(chain.tilt_rad().x() == Approx(tilt.x() * std::exp(-travel / chain.length_mm())));
    last = chain.sigma_rad();
  }
  CHECK(last == Approx(wobble).epsilon(1e-6));
  CHECK(chain.ChangeSigma(0.0) == 0.0);
  CHECK(chain.ChangeSigma(80.0) == Approx(wobble * std::sqrt(1.0 - std::exp(-160.0 / chain.length_mm()))));
  chain.Reset();
  CHECK(chain.tilt_rad().norm() == 0.0);
  CHECK(chain.sigma_rad() == Approx(wobble));
}

namespace {

// A chain of keyframe switches along a straight path (80 mm steps, a keyframe step of 0.35 view units), the true
// tilt at each keyframe from `truth(s)`. Each switch's homography carries noise of ~0.05 px at the grid points and
// ~1e-4 rad on the perspective row (the relative tilt's noise in the tracker). adaptive: the tracker's switch
// (data-only fit -> walk rate, fit under the transition prior, chain update); otherwise the relative tilt enters
// the chain from the data alone (the behaviour before the process noise). Returns the chain's error at each
// switch (rad, norm).
template <typename Truth>
std::vector<double> RunChain(const Truth& truth, bool adaptive, unsigned seed) {
  const double wobble = 0.15 * kDeg, walk = 0.5 * kDeg / std::sqrt(1000.0);
  const double step_mm = 80.0, step = 0.35;
  KeyframeTiltChain chain(wobble, walk);
  std::mt19937 rng(seed);
  std::normal_distribution<double> affine(0.0, 0.05 / kFocalPx), projective(0.0, 1e-4);
  std::vector<double> errors;
  for (int k = 0; k < 25; ++k) {
    const Eigen::Vector2d w_key = truth(k * step_mm), w_cur = truth((k + 1) * step_mm);
    PlanarMotion m = Motion(0.0, 1.0, 0.0, step, 0.0, 0.0);
    m.tilt_cur_rad = w_cur;
    Eigen::Matrix3d E = Eigen::Matrix3d::Zero();
    for (int r = 0; r < 2; ++r)
      for (int c = 0; c < 3; ++c) E(r, c) = affine(rng);
    E(2, 0) = projective(rng);
    E(2, 1) = projective(rng);
    const Eigen::Matrix3d H = (Eigen::Matrix3d::Identity() + E) * ModelHomography(m, w_key);
    PlanarMotion init = m;
    init.tilt_cur_rad = chain.tilt_rad();
    if (adaptive) {
      const JointTiltFit data_only =
          FitPlanarMotionJointTilt(H, chain.PriorFor(step_mm, true), init, kHalfExtent, kFocalPx, 0.05, true);
      REQUIRE(data_only.success);
      chain.AddInnovation(data_only, step_mm);
    }
    const JointTiltFit fit =
        FitPlanarMotionJointTilt(H, chain.PriorFor(step_mm, !adaptive), init, kHalfExtent, kFocalPx, 0.05, true);
    REQUIRE(fit.success);
    chain.Update(fit.motion.tilt_cur_rad, fit.tilt_cur_cov);
    errors.push_back((chain.tilt_rad() - w_cur).norm());
  }
  return errors;
}

double RmsOfLast(const std::vector<double>& v, std::size_t n) {
  double sum = 0.0;
  for (std::size_t i = v.size() - n; i < v.size(); ++i) sum += v[i] * v[i];
  return std::sqrt(sum / static_cast<double>(n));
}

}  // namespace

TEST_CASE("On a floor that does not wobble the keyframe tilt chain stays near zero", "[keyframe_tilt]") {
  // The relative tilt's noise must not accumulate: with the data alone it random-walks (bounded only by the weak
  // absolute-tilt term), with the measured walk rate (~0 here) the prior holds it.
  const auto flat = [](double) { return Eigen::Vector2d::Zero().eval(); };
  double sum_adaptive = 0.0, sum_raw = 0.0;
  for (unsigned seed = 1; seed <= 8; ++seed) {
    sum_adaptive += std::pow(RmsOfLast(RunChain(flat, true, seed), 15), 2);
    sum_raw += std::pow(RmsOfLast(RunChain(flat, false, seed), 15), 2);
  }
  const double rms_adaptive = std::sqrt(sum_adaptive / 8), rms_raw = std::sqrt(sum_raw / 8);
  CAPTURE(rms_adaptive, rms_raw);
  CHECK(rms_adaptive < 0.6 * rms_raw);  // measured 1.1e-4 against 2.3e-4
  CHECK(rms_adaptive < 1.5e-4);
}

TEST_CASE("On a wobbling floor the keyframe tilt chain follows the wobble", "[keyframe_tilt]") {
  // +-0.15 deg about each axis, wavelength 350 mm (out of phase): the walk rate measured from the innovations
  // keeps the relative tilt free, so the chain tracks as well as from the data alone.
  const auto wobble = [](double s) {
    const double k = 2.0 * 3.14159265358979323846 / 350.0;
    return Eigen::Vector2d(0.15 * kDeg * std::sin(k * s + 0.3), 0.15 * kDeg * std::cos(k * s - 0.7));
  };
  for (unsigned seed = 1; seed <= 4; ++seed) {
    const std::vector<double> adaptive = RunChain(wobble, true, seed), raw = RunChain(wobble, false, seed);
    CAPTURE(seed, RmsOfLast(adaptive, 20), RmsOfLast(raw, 20));
    CHECK(RmsOfLast(adaptive, 20) < 3e-4);  // 0.017 deg, against 2.6e-3 rad of wobble
    CHECK(RmsOfLast(adaptive, 20) < 1.5 * RmsOfLast(raw, 20));
  }
}

TEST_CASE("A floor that starts to wobble after a flat stretch is followed at once", "[keyframe_tilt]") {
  // 1 m flat (the measured walk rate goes to ~0), then +-0.15 deg at 350 mm: the first wobbling switch's
  // innovation frees the relative tilt again (the rate is updated before that switch's fit).
  const auto truth = [](double s) {
    const double k = 2.0 * 3.14159265358979323846 / 350.0, u = std::max(s - 1000.0, 0.0);
    return Eigen::Vector2d(0.15 * kDeg * std::sin(k * u), 0.15 * kDeg * (1.0 - std::cos(k * u)));
  };
  for (unsigned seed = 1; seed <= 4; ++seed) {
    const std::vector<double> errors = RunChain(truth, true, seed);  // switch k ends at (k + 1) * 80 mm
    CAPTURE(seed);
    // The synthetic homography noise gives ~4e-4 rad per switch here (the tracker's ~1e-4). A frozen chain would
    // be off by the wobble itself (up to 5e-3 rad) from switch 12 on (it ends at 1040 mm).
    for (std::size_t k = 0; k < errors.size(); ++k) {
      const double truth_norm = truth(80.0 * static_cast<double>(k + 1)).norm();
      CAPTURE(k, errors[k], truth_norm);
      if (k < 12) CHECK(errors[k] < 4e-4);
      if (k >= 12 && k <= 14) CHECK(errors[k] < 0.8 * truth_norm);  // the onset: partly followed at once
      if (k > 14) CHECK(errors[k] < 6e-4);
    }
  }
}

TEST_CASE("The walk rate comes from the innovations' excess over their noise", "[keyframe_tilt]") {
  const double wobble = 0.15 * kDeg, walk = 0.5 * kDeg / std::sqrt(1000.0);
  KeyframeTiltChain chain(wobble, walk);
  CHECK(chain.walk_rad_per_sqrt_mm() == Approx(walk));  // nominal until measured
  JointTiltFit fit;
  fit.tilt_relative_cov = 1e-8 * Eigen::Matrix2d::Identity();  // 1e-4 rad of measurement noise per axis
  // Innovations of the size of their noise: no walk.
  fit.tilt_relative_rad = Eigen::Vector2d(1e-4, -1e-4);
  for (int k = 0; k < 5; ++k) chain.AddInnovation(fit, 80.0);
  CHECK(chain.walk_rad_per_sqrt_mm() < 1e-3 * walk);
  CHECK(chain.ChangeSigma(80.0) < 1e-6);
  // Changes of 2e-3 rad per axis over 80 mm: q^2 = (2e-3)^2 / 80 once the quiet stretch is forgotten.
  fit.tilt_relative_rad = Eigen::Vector2d(2e-3, 2e-3);
  chain.AddInnovation(fit, 80.0);
  CHECK(chain.ChangeSigma(80.0) > 3e-4);  // one switch already frees the relative tilt (noise 1e-4)
  for (int k = 0; k < 40; ++k) chain.AddInnovation(fit, 80.0);
  CHECK(chain.walk_rad_per_sqrt_mm() == Approx(std::sqrt((4e-6 - 1e-8) / 80.0)).epsilon(0.01));
  chain.Reset();
  CHECK(chain.walk_rad_per_sqrt_mm() == Approx(walk));
}

TEST_CASE("FrameTrackerOptions validates the tilt walk", "[keyframe_tilt]") {
  optix::FrameTrackerOptions options;
  std::string error;
  CHECK(options.IsValid(&error));
  options.tilt_walk_deg_per_sqrt_m = 0.0;
  CHECK_FALSE(options.IsValid(&error));
  CHECK(error.find("tilt_walk_deg_per_sqrt_m") != std::string::npos);
}

TEST_CASE("The per-frame relative tilt is used only where the data make it significant and plausible",
          "[keyframe_tilt]") {
  using optix::detail::FitRelativeTilt;
  using optix::detail::GatedRelativeTilt;
  using optix::detail::RelativeTiltEstimate;
  const Eigen::Vector2d tilt_key = Eigen::Vector2d(0.05, -0.03) * kDeg;
  const Eigen::Vector2d none = Eigen::Vector2d::Zero();
  // A wobble of 0.1 deg between keyframe and frame: recovered, beyond its noise (~0.015 deg per axis here).
  PlanarMotion truth = Motion(3.0, 1.0, 0.15, -0.1, 0.0, 0.0);
  truth.tilt_cur_rad = tilt_key + Eigen::Vector2d(0.1, -0.06) * kDeg;
  PlanarMotion init = truth;
  init.tilt_cur_rad = tilt_key;
  const RelativeTiltEstimate wobble =
      FitRelativeTilt(ModelHomography(truth, tilt_key), tilt_key, init, kHalfExtent, kFocalPx, 0.05, true);
  CHECK((wobble.relative_rad - (truth.tilt_cur_rad - tilt_key)).norm() < 1e-4 * kDeg);
  CHECK(wobble.chi2 > 40.0);
  const double sigma_rad = 1.0 / std::sqrt(0.5 * wobble.information.trace());
  CHECK(sigma_rad > 0.001 * kDeg);
  CHECK(sigma_rad < 0.03 * kDeg);
  // Data alone (infinite prior): used as fitted; under a broad prior nearly so; under a tight one implausible.
  CHECK((GatedRelativeTilt(wobble, HUGE_VAL, 13.8, 13.8, none, HUGE_VAL) - wobble.relative_rad).norm() == 0.0);
  const Eigen::Vector2d broad = GatedRelativeTilt(wobble, 0.15 * kDeg, 13.8, 13.8, none, 0.15 * kDeg);
  CHECK((broad - wobble.relative_rad).norm() < 0.01 * wobble.relative_rad.norm());
  CHECK(GatedRelativeTilt(wobble, 0.01 * kDeg, 13.8, 13.8, none, 0.15 * kDeg).isZero(0.0));
  // A jump from the previous frame's relative tilt beyond the wobble change over the frame step: not a wobble.
  CHECK(GatedRelativeTilt(wobble, 0.15 * kDeg, 13.8, 13.8, -wobble.relative_rad, 0.005 * kDeg).isZero(0.0));
  CHECK_FALSE(GatedRelativeTilt(wobble, 0.15 * kDeg, 13.8, 13.8, wobble.relative_rad, 0.005 * kDeg).isZero(0.0));
  // No relative tilt and homography noise at its nominal level (0.05 px at the grid points): below the gate.
  std::mt19937 rng(11);
  std::normal_distribution<double> noise(0.0, 0.05 / kFocalPx);
  PlanarMotion flat = truth;
  flat.tilt_cur_rad = tilt_key;
  int passed = 0;
  for (int trial = 0; trial < 50; ++trial) {
    Eigen::Matrix3d H = ModelHomography(flat, tilt_key);
    Eigen::Matrix3d E = Eigen::Matrix3d::Zero();
    for (int r = 0; r < 2; ++r)
      for (int c = 0; c < 3; ++c) E(r, c) = noise(rng) * (c == 2 ? 1.0 : 2.0);
    H += E;
    const RelativeTiltEstimate flat_fit = FitRelativeTilt(H, tilt_key, init, kHalfExtent, kFocalPx, 0.05, true);
    passed += GatedRelativeTilt(flat_fit, 0.15 * kDeg, 13.8, 13.8, none, 0.15 * kDeg).isZero(0.0) ? 0 : 1;
  }
  CHECK(passed <= 2);
  optix::FrameTrackerOptions options;
  std::string error;
  options.relative_tilt_min_chi2 = -1.0;
  CHECK_FALSE(options.IsValid(&error));
  CHECK(error.find("relative_tilt_min_chi2") != std::string::npos);
}

TEST_CASE("The per-frame relative tilt is not pulled by the keyframe tilt's error on a long step",
          "[keyframe_tilt]") {
  using optix::detail::FitRelativeTilt;
  using optix::detail::FitRelativeTiltWithKeyPrior;
  using optix::detail::RelativeTiltEstimate;
  // The first keyframe's tilt is known only to the wobble's spread (the chain starts at the calibrated mount,
  // sigma 0.15 deg): here it is off by e = (0.12, -0.09) deg. The frame is half a view on, with a wobble change of
  // (0.08, 0.06) deg since the keyframe. Held at the wrong keyframe tilt the fit pulls the relative tilt by a share
  // of e (the homography's affine part measures the frame's absolute tilt, its perspective row the relative one);
  // with the keyframe's tilt marginalised under its prior the relative tilt is the true one.
  const Eigen::Vector2d tilt_key_true = Eigen::Vector2d(0.12, -0.09) * kDeg;
  const Eigen::Vector2d tilt_key_estimate = Eigen::Vector2d::Zero();
  const Eigen::Vector2d relative_true = Eigen::Vector2d(0.08, 0.06) * kDeg;
  const Eigen::Matrix<double, 8, 8> no_alignment_noise = Eigen::Matrix<double, 8, 8>::Zero();
  const Eigen::Matrix2d key_cov = std::pow(0.15 * kDeg, 2) * Eigen::Matrix2d::Identity();
  for (const Eigen::Vector2d& t : {Eigen::Vector2d(0.3, -0.2), Eigen::Vector2d(-0.1, 0.35), Eigen::Vector2d(0.05, 0.02)}) {
    PlanarMotion truth = Motion(4.0, 1.002, t.x(), t.y(), 0.0, 0.0);
    truth.tilt_cur_rad = tilt_key_true + relative_true;
    const Eigen::Matrix3d H = ModelHomography(truth, tilt_key_true);
    PlanarMotion init = truth;
    init.tilt_cur_rad = tilt_key_estimate;
    const RelativeTiltEstimate held =
        FitRelativeTilt(H, tilt_key_estimate, init, kHalfExtent, kFocalPx, 0.05, no_alignment_noise, 2.0, true);
    const RelativeTiltEstimate marginal = FitRelativeTiltWithKeyPrior(
        H, tilt_key_estimate, key_cov, init, kHalfExtent, kFocalPx, 0.05, no_alignment_noise, 2.0, true);
    const double held_error_deg = (held.relative_rad - relative_true).norm() / kDeg;
    const double marginal_error_deg = (marginal.relative_rad - relative_true).norm() / kDeg;
    INFO("step (" << t.x() << ", " << t.y() << "): relative tilt error held " << held_error_deg << " deg, marginalised "
                  << marginal_error_deg << " deg");
    if (t.norm() > 0.3) CHECK(held_error_deg > 0.03);  // the pull that biased long keyframe steps
    CHECK(marginal_error_deg < 0.003);
    CHECK((marginal.motion.tilt_cur_rad - tilt_key_estimate - marginal.relative_rad).norm() < 1e-12);
    // Significant (a wobble change of 0.1 deg) with the keyframe's tilt uncertain too, not beyond what is measured.
    CHECK(marginal.chi2 > 13.8);
    CHECK(marginal.chi2 <= held.chi2 * 1.0001);
    // Held (zero covariance): the fit without the prior, the same relative tilt and information.
    const RelativeTiltEstimate zero_cov = FitRelativeTiltWithKeyPrior(
        H, tilt_key_estimate, Eigen::Matrix2d::Zero(), init, kHalfExtent, kFocalPx, 0.05, no_alignment_noise, 2.0, true);
    CHECK((zero_cov.relative_rad - held.relative_rad).norm() < 1e-6 * kDeg);
    CHECK((zero_cov.information - held.information).norm() < 1e-6 * held.information.norm());
  }
}
