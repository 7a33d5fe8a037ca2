// bench/leg_drift.hpp: one-way legs of a truth path and the leg drift measure that bench_drift prints beside the
// final drift (issue 4: a final-error ratio lets back-and-forth errors cancel).
#include "leg_drift.hpp"

#include <catch2/catch.hpp>

#include <cmath>
#include <vector>

using namespace optix;
using namespace optix::bench;

namespace {

// Truth: rest, straight out to +x by `leg_mm` in 10 mm steps, rest (2 frames), back to the start, rest.
std::vector<TrajectorySample> BackAndForth(double leg_mm) {
  std::vector<TrajectorySample> truth;
  auto add = [&](double x_mm, double yaw_rad) {
    const auto k = static_cast<std::int64_t>(truth.size());
    truth.push_back(TrajectorySample{k, 0.125 * static_cast<double>(k), SE2(x_mm, 0.0, yaw_rad)});
  };
  add(0.0, 0.0);
  add(0.0, 0.0);
  const int steps = static_cast<int>(leg_mm / 10.0);
  for (int i = 1; i <= steps; ++i) add(10.0 * i, 0.0);
  add(leg_mm, 0.0);
  add(leg_mm, 0.0);
  for (int i = steps - 1; i >= 0; --i) add(10.0 * i, 0.0);
  add(0.0, 0.0);
  return truth;
}

std::vector<TrajectorySample> Mapped(const std::vector<TrajectorySample>& truth, double scale, double offset_mm) {
  std::vector<TrajectorySample> estimate = truth;
  for (std::size_t k = 0; k < estimate.size(); ++k) {
    const SE2& T = truth[k].T_world_base;
    const double offset = k >= 2 ? offset_mm : 0.0;  // a bounded offset from the first motion on
    estimate[k].T_world_base = SE2(scale * T.translation_mm().x() + offset, T.translation_mm().y(), T.yaw_rad());
  }
  return estimate;
}

}  // namespace

TEST_CASE("Legs are the motions between rests of the truth path", "[leg_drift]") {
  const std::vector<TrajectorySample> truth = BackAndForth(500.0);
  const std::vector<Leg> legs = OneWayLegs(truth);
  REQUIRE(legs.size() == 2);
  for (const Leg& leg : legs) {
    CHECK(leg.length_mm == Approx(500.0).margin(1e-9));
    CHECK(leg.rotation_deg == Approx(0.0).margin(1e-12));
    CHECK(leg.end > leg.begin);
  }
  CHECK(truth[static_cast<std::size_t>(legs[0].end)].T_world_base.translation_mm().x() == Approx(500.0));
  CHECK(truth[static_cast<std::size_t>(legs[1].end)].T_world_base.translation_mm().x() == Approx(0.0).margin(1e-12));
}

TEST_CASE("A scale error that cancels on the way back is a 1 % leg drift", "[leg_drift]") {
  const std::vector<TrajectorySample> truth = BackAndForth(500.0);
  const std::vector<TrajectorySample> estimate = Mapped(truth, 1.01, 0.0);
  // The final error is zero: the path came back.
  CHECK(estimate.back().T_world_base.translation_mm().norm() == Approx(0.0).margin(1e-9));
  const LegDrift drift = WorstLegDrift(OneWayLegs(truth), truth, estimate);
  CHECK(drift.translation_pct == Approx(1.0).epsilon(1e-9));
  CHECK(std::isnan(drift.rotation_pct));  // no leg turns >= 5 deg
}

TEST_CASE("A bounded offset counts once per leg, not over a short distance", "[leg_drift]") {
  const std::vector<TrajectorySample> truth = BackAndForth(500.0);
  // 0.5 mm from the first moving frame on (the wobble's view shift): 0.5 mm / 500 mm on the first leg, none on the
  // second (both its ends carry it).
  const LegDrift drift = WorstLegDrift(OneWayLegs(truth), truth, Mapped(truth, 1.0, 0.5));
  CHECK(drift.translation_pct == Approx(0.1).epsilon(1e-9));
}

TEST_CASE("Leg rotation drift is the yaw error over the leg's rotation", "[leg_drift]") {
  std::vector<TrajectorySample> truth, estimate;
  auto add = [&](double yaw_deg, double est_yaw_deg) {
    const auto k = static_cast<std::int64_t>(truth.size());
    // Rotation about a pivot 500 mm away: the base moves along the arc too.
    const double a = DegToRad(yaw_deg), b = DegToRad(est_yaw_deg);
    truth.push_back(TrajectorySample{k, 0.0, SE2(500.0 * std::sin(a), 500.0 * (1.0 - std::cos(a)), a)});
    estimate.push_back(TrajectorySample{k, 0.0, SE2(500.0 * std::sin(a), 500.0 * (1.0 - std::cos(a)), b)});
  };
  add(0.0, 0.0);
  for (int i = 1; i <= 30; ++i) add(i, 1.02 * i);  // 2 % too much yaw on the way out
  add(30.0, 30.6);
  for (int i = 29; i >= 0; --i) add(i, 30.6 - (30 - i));  // exact on the way back: the final yaw error stays 0.6 deg
  add(0.0, 0.6);
  const std::vector<Leg> legs = OneWayLegs(truth);
  REQUIRE(legs.size() == 2);
  CHECK(legs[0].rotation_deg == Approx(30.0));
  const LegDrift drift = WorstLegDrift(legs, truth, estimate);
  CHECK(drift.rotation_pct == Approx(2.0).epsilon(1e-6));
}

TEST_CASE("Legs under kMinLegMm do not enter the translation drift", "[leg_drift]") {
  const std::vector<TrajectorySample> truth = BackAndForth(100.0);
  CHECK(OneWayLegs(truth).empty());  // 100 mm legs without rotation
  const std::vector<TrajectorySample> longer = BackAndForth(kMinLegMm);
  CHECK(OneWayLegs(longer).size() == 2);
}

TEST_CASE("A path at rest has no leg", "[leg_drift]") {
  std::vector<TrajectorySample> truth;
  for (std::int64_t k = 0; k < 5; ++k) truth.push_back(TrajectorySample{k, 0.0, SE2(1.0, 2.0, 0.1)});
  CHECK(OneWayLegs(truth).empty());
  const LegDrift drift = WorstLegDrift({}, truth, truth);
  CHECK(std::isnan(drift.translation_pct));
  CHECK(std::isnan(drift.rotation_pct));
}
