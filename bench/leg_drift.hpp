// One-way legs of a truth path and the leg drift measure of bench_drift (header-only, tested by
// tests/test_leg_drift.cpp).
#pragma once

#include "optix/trajectory_metrics.hpp"
#include "optix/types.hpp"

#include <algorithm>
#include <cmath>
#include <limits>
#include <vector>

namespace optix::bench {

// One-way legs of the truth path: the motions between two rests (frames whose truth pose equals the previous
// frame's: the dwells at the saved points, the straight path's stops and the rotation's turning point). A path
// without rests is one leg. Legs shorter than kMinLegMm with less than 5 deg of rotation are left out.
// Shortest leg whose translation drift is measured: a drift measure divides by the distance, and a bounded error that
// does not grow with it (the +-0.15 deg wobble shifts the view of a camera 170 mm up by up to ~0.5 mm) would be
// over 0.25 % of a shorter leg. The same threshold for every tracker.
constexpr double kMinLegMm = 200.0;

struct Leg {
  int begin = 0, end = 0;  // frames (begin: last rest frame before the motion, end: first rest frame after)
  double length_mm = 0.0, rotation_deg = 0.0;
};
inline std::vector<Leg> OneWayLegs(const std::vector<TrajectorySample>& truth) {
  std::vector<Leg> legs;
  const int n = static_cast<int>(truth.size());
  auto rests = [&](int k) {
    if (k <= 0 || k >= n) return true;
    const SE2 d = truth[static_cast<std::size_t>(k - 1)].T_world_base.inverse() * truth[static_cast<std::size_t>(k)].T_world_base;
    return d.translation_mm().norm() < 1e-6 && std::abs(d.yaw_rad()) < 1e-9;
  };
  int begin = 0;
  for (int k = 1; k <= n; ++k) {
    if (k < n && !rests(k)) continue;
    // Frames begin..k-1 move (each from its predecessor); k rests or is past the end.
    const int end = std::min(k, n - 1);
    if (end > begin) {
      Leg leg{begin, end};
      for (int j = begin + 1; j <= end; ++j) {
        const SE2 d = truth[static_cast<std::size_t>(j - 1)].T_world_base.inverse() * truth[static_cast<std::size_t>(j)].T_world_base;
        leg.length_mm += d.translation_mm().norm();
        leg.rotation_deg += std::abs(RadToDeg(d.yaw_rad()));
      }
      if (leg.length_mm >= kMinLegMm || leg.rotation_deg >= 5.0) legs.push_back(leg);
    }
    begin = k;
  }
  return legs;
}

// Leg drift: the thesis's open-loop measure (section 3.4.2, Figs. 51-52: error of a one-way excursion against the
// distance / rotation it covered) applied to every one-way leg: the error of the estimated relative motion over the
// leg (start to end, in the leg's start frame) / the leg's truth path length, and |its yaw error| / the leg's
// rotation (legs with >= 5 deg). The worst leg of the run is reported. Unlike the final error it does not let a
// scale or yaw error cancel when the base comes back; unlike the envelope it does not divide a bounded offset at
// the start of the path by a short distance. NaN where no leg qualifies.
struct LegDrift {
  double translation_pct = std::numeric_limits<double>::quiet_NaN();
  double rotation_pct = std::numeric_limits<double>::quiet_NaN();
};
inline LegDrift WorstLegDrift(const std::vector<Leg>& legs, const std::vector<TrajectorySample>& truth,
                       const std::vector<TrajectorySample>& estimate) {
  LegDrift out;
  for (const Leg& leg : legs) {
    const auto a = static_cast<std::size_t>(leg.begin), b = static_cast<std::size_t>(leg.end);
    const SE2 rel_truth = truth[a].T_world_base.inverse() * truth[b].T_world_base;
    const SE2 rel_est = estimate[a].T_world_base.inverse() * estimate[b].T_world_base;
    if (leg.length_mm >= kMinLegMm) {
      const double pct = 100.0 * (rel_est.translation_mm() - rel_truth.translation_mm()).norm() / leg.length_mm;
      if (!(out.translation_pct >= pct)) out.translation_pct = pct;
    }
    if (leg.rotation_deg >= 5.0) {
      const double err_deg = std::abs(RadToDeg(WrapAngleRad(rel_est.yaw_rad() - rel_truth.yaw_rad())));
      const double pct = 100.0 * err_deg / leg.rotation_deg;
      if (!(out.rotation_pct >= pct)) out.rotation_pct = pct;
    }
  }
  return out;
}

}  // namespace optix::bench
