// Trajectory metrics on hand-computed cases (trajectory_metrics.hpp).
#include "optix/trajectory_metrics.hpp"

#include <catch2/catch.hpp>

#include <cmath>
#include <random>

using optix::Association;
using optix::EvaluationOptions;
using optix::SE2;
using optix::TrajectoryEvent;
using optix::TrajectorySample;

namespace {

TrajectorySample Sample(std::int64_t frame, double x_mm, double y_mm, double yaw_deg) {
  TrajectorySample s;
  s.frame = frame;
  s.t_s = 0.1 * static_cast<double>(frame);
  s.T_world_base = SE2::FromMmDeg(x_mm, y_mm, yaw_deg);
  return s;
}

optix::TrajectoryEvaluation Evaluate(const std::vector<TrajectorySample>& truth,
                                     const std::vector<TrajectorySample>& estimate,
                                     const std::vector<TrajectoryEvent>& events = {},
                                     const EvaluationOptions& options = {}) {
  return optix::EvaluateTrajectory(optix::AssociateByFrame(truth, estimate), events, options);
}

}  // namespace

TEST_CASE("ErrorStats on a hand-computed series", "[trajectory_metrics]") {
  const optix::ErrorStats s = optix::ComputeErrorStats({1.0, 2.0, 3.0, 4.0});
  CHECK(s.n == 4);
  CHECK(s.mean == Approx(2.5));
  CHECK(s.sd == Approx(std::sqrt(5.0 / 3.0)));
  CHECK(s.rms == Approx(std::sqrt(7.5)));
  CHECK(s.p95 == Approx(3.85));  // rank 0.95 * 3 = 2.85 between 3 and 4
  CHECK(s.max == Approx(4.0));

  const optix::ErrorStats signed_stats = optix::ComputeErrorStats({-2.0, 2.0});
  CHECK(signed_stats.mean == Approx(0.0).margin(1e-12));
  CHECK(signed_stats.sd == Approx(std::sqrt(8.0)));
  CHECK(signed_stats.max == Approx(2.0));

  const optix::ErrorStats one = optix::ComputeErrorStats({-3.0});
  CHECK(one.sd == 0.0);
  CHECK(one.max == 3.0);
  CHECK(one.p95 == 3.0);

  const optix::ErrorStats empty = optix::ComputeErrorStats({});
  CHECK(empty.n == 0);
  CHECK(std::isnan(empty.mean));
  CHECK_THROWS_AS(optix::ComputeErrorStats({1.0, std::nan("")}), std::invalid_argument);
}

TEST_CASE("Path length and cumulative rotation", "[trajectory_metrics]") {
  std::vector<TrajectorySample> t = {Sample(0, 0, 0, 0), Sample(1, 3, 4, 170), Sample(2, 3, 4, -170),
                                     Sample(3, 0, 0, -170)};
  CHECK(optix::PathLengthMm(t) == Approx(10.0));
  // 170, then 20 across the +-180 wrap, then 0.
  CHECK(optix::RadToDeg(optix::CumulativeRotationRad(t)) == Approx(190.0));
}

TEST_CASE("Straight line with a known scale error", "[trajectory_metrics]") {
  std::vector<TrajectorySample> truth, estimate;
  for (int i = 0; i <= 100; ++i) {
    truth.push_back(Sample(i, 10.0 * i, 0.0, 0.0));
    estimate.push_back(Sample(i, 1.01 * 10.0 * i, 0.0, 0.0));
  }
  const auto r = Evaluate(truth, estimate);
  CHECK(r.associated_samples == 101);
  CHECK(r.path_length_mm == Approx(1000.0));
  CHECK(r.cumulative_rotation_deg == Approx(0.0).margin(1e-12));
  CHECK(r.final_translation_error_mm == Approx(10.0));
  CHECK(r.translation_drift_pct == Approx(1.0));
  CHECK(r.max_translation_error_mm == Approx(10.0));
  CHECK(r.translation_envelope_pct == Approx(1.0));
  CHECK(r.samples.back().displacement_error_mm == Approx(10.0));  // overestimates: positive (Fig. 51)
  CHECK(r.final_rotation_error_deg == Approx(0.0).margin(1e-12));
  CHECK(std::isnan(r.rotation_drift_pct));  // no rotation to divide by
  // Mean of 0.1 * i over i = 0..100.
  CHECK(r.translation_error_mm.mean == Approx(5.0));
  REQUIRE(r.rpe.size() == 4);
  for (const optix::RpeResult& rpe : r.rpe) {
    CHECK(rpe.translation_pct.mean == Approx(1.0));
    CHECK(rpe.translation_pct.max == Approx(1.0));
    CHECK(rpe.rotation_deg_per_m.max == Approx(0.0).margin(1e-9));
  }
  // Segments of 100 mm start at samples 0..90 (91 segments), of 1000 mm only at sample 0.
  CHECK(r.rpe[0].translation_pct.n == 91);
  CHECK(r.rpe[3].translation_pct.n == 1);
}

TEST_CASE("Rotation with a known bias", "[trajectory_metrics]") {
  // The base pivots about a point 400 mm to its left; the estimate turns 5 % too far.
  std::vector<TrajectorySample> truth, estimate;
  const Eigen::Vector2d pivot(-400.0, 0.0);
  for (int i = 0; i <= 60; ++i) {
    for (double scale : {1.0, 1.05}) {
      const double yaw = optix::DegToRad(scale * i);
      const SE2 rotation(0.0, 0.0, yaw);
      const Eigen::Vector2d t = pivot - rotation.rotation() * pivot;
      TrajectorySample s;
      s.frame = i;
      s.T_world_base = SE2(t, yaw);
      (scale == 1.0 ? truth : estimate).push_back(s);
    }
  }
  const auto r = Evaluate(truth, estimate);
  CHECK(r.cumulative_rotation_deg == Approx(60.0));
  CHECK(r.final_rotation_error_deg == Approx(3.0));
  CHECK(r.rotation_drift_pct == Approx(5.0));
  CHECK(r.max_rotation_error_deg == Approx(3.0));
  CHECK(r.rotation_envelope_pct == Approx(5.0));
  CHECK(r.rotation_error_deg.mean == Approx(1.5));
  // Arc length 400 mm x 60 deg; the estimate's chord end is 400 x 2 sin(1.5 deg) away.
  CHECK(r.path_length_mm == Approx(400.0 * optix::DegToRad(60.0)).epsilon(1e-3));
  CHECK(r.final_translation_error_mm == Approx(400.0 * 2.0 * std::sin(optix::DegToRad(1.5))));
  // RPE over 100 mm: 100 / 400 rad = 14.3 deg of truth rotation, 5 % of it wrong per 0.1 m of path.
  REQUIRE(r.rpe[0].rotation_deg_per_m.n > 0);
  CHECK(r.rpe[0].rotation_deg_per_m.mean == Approx(0.05 * optix::RadToDeg(1.0 / 0.4)).epsilon(1e-3));
}

TEST_CASE("A return to a saved point gives the repositioning error", "[trajectory_metrics]") {
  // Dwell 5 frames at the start, 500 mm out along +x in 10 mm steps, back, dwell 5 frames. The estimate drifts
  // +0.01 mm in y per mm travelled, so back at the saved point it reads 10 mm off.
  std::vector<double> xs(5, 0.0);
  for (int k = 1; k <= 50; ++k) xs.push_back(10.0 * k);
  for (int k = 49; k >= 0; --k) xs.push_back(10.0 * k);
  for (int k = 0; k < 4; ++k) xs.push_back(0.0);
  std::vector<TrajectorySample> truth, estimate;
  double travelled = 0.0;
  for (std::size_t i = 0; i < xs.size(); ++i) {
    if (i > 0) travelled += std::abs(xs[i] - xs[i - 1]);
    truth.push_back(Sample(static_cast<std::int64_t>(i), xs[i], 0.0, 0.0));
    estimate.push_back(Sample(static_cast<std::int64_t>(i), xs[i], 0.01 * travelled, 0.02 * travelled / 100.0));
  }
  const std::vector<TrajectoryEvent> events = {{2, "save", "A"}, {60, "target", "A"}};
  const auto r = Evaluate(truth, estimate, events);
  // Returns: the last 5 frames (x = 0 again); the dwell right after saving does not count.
  REQUIRE(r.repositioning.size() == 5);
  for (const optix::RepositioningSample& s : r.repositioning) {
    CHECK(s.name == "A");
    CHECK(s.visit == 1);
    CHECK(s.targeted);
    CHECK(s.error_mm == Approx(10.0));
    CHECK(s.error_deg == Approx(0.2));
  }
  CHECK(r.repositioning.front().frame == 104);
  CHECK(r.repositioning_error_mm.mean == Approx(10.0));
  CHECK(r.repositioning_error_mm.sd == Approx(0.0).margin(1e-9));
  const auto groups = optix::GroupRepositioning(r.repositioning);
  REQUIRE(groups.size() == 1);
  CHECK(groups[0].error_mm.n == 5);

  // The error is taken relative to the saved estimate, not to the start: a rigid offset of the whole estimate
  // (no start alignment) changes nothing, and without a target the returns are not marked targeted.
  std::vector<TrajectorySample> shifted = estimate;
  for (TrajectorySample& s : shifted) s.T_world_base = SE2(50.0, -20.0, 0.3) * s.T_world_base;
  EvaluationOptions raw;
  raw.align_start = false;
  const auto untargeted = Evaluate(truth, shifted, {{2, "save", "A"}}, raw);
  REQUIRE(untargeted.repositioning.size() == 5);
  CHECK_FALSE(untargeted.repositioning.front().targeted);
  CHECK(untargeted.repositioning.front().error_mm == Approx(10.0));
  CHECK(untargeted.final_translation_error_mm > 40.0);  // the offset itself
}

TEST_CASE("Two visits and a deleted position", "[trajectory_metrics]") {
  std::vector<TrajectorySample> truth, estimate;
  const double xs[] = {0, 0, 20, 0, 0, 20, 0, 20, 0};
  for (int i = 0; i < 9; ++i) {
    truth.push_back(Sample(i, xs[i], 0, 0));
    estimate.push_back(Sample(i, xs[i], 0, 0));
  }
  const auto r = Evaluate(truth, estimate, {{0, "save", "P"}, {7, "delete", "P"}});
  REQUIRE(r.repositioning.size() == 3);
  CHECK(r.repositioning[0].frame == 3);
  CHECK(r.repositioning[0].visit == 1);
  CHECK(r.repositioning[1].frame == 4);
  CHECK(r.repositioning[2].frame == 6);
  CHECK(r.repositioning[2].visit == 2);
  CHECK(r.repositioning_error_mm.max == Approx(0.0).margin(1e-12));
}

TEST_CASE("Start alignment removes the frames' offset", "[trajectory_metrics]") {
  std::mt19937 rng(7);
  std::normal_distribution<double> step(0.0, 5.0);
  const SE2 T_truthworld_estworld(1234.0, -567.0, optix::DegToRad(33.0));
  std::vector<TrajectorySample> truth, estimate;
  SE2 pose;
  for (int i = 0; i < 200; ++i) {
    pose = pose * SE2(step(rng), step(rng), optix::DegToRad(step(rng) * 0.2));
    truth.push_back({i, 0.0, T_truthworld_estworld * pose});
    estimate.push_back({i, 0.0, pose});
  }
  const auto r = Evaluate(truth, estimate);
  CHECK(r.max_translation_error_mm == Approx(0.0).margin(1e-6));
  CHECK(r.max_rotation_error_deg == Approx(0.0).margin(1e-9));

  EvaluationOptions raw;
  raw.align_start = false;
  CHECK(Evaluate(truth, estimate, {}, raw).max_translation_error_mm > 100.0);
}

TEST_CASE("A reset re-anchors the estimate", "[trajectory_metrics]") {
  std::vector<TrajectorySample> truth, estimate;
  for (int i = 0; i < 20; ++i) {
    truth.push_back(Sample(i, 10.0 * i, 0, 0));
    // Tracker restarted at frame 10: it reads 0 there and counts 2 % too much from then on.
    const double x = i < 10 ? 10.0 * i : 1.02 * 10.0 * (i - 10);
    estimate.push_back(Sample(i, x, 0, 0));
  }
  const auto r = Evaluate(truth, estimate, {{10, "reset", ""}});
  CHECK(r.final_translation_error_mm == Approx(0.02 * 90.0));
  const auto without = Evaluate(truth, estimate);
  CHECK(without.final_translation_error_mm > 90.0);
}

TEST_CASE("Association by frame and by time", "[trajectory_metrics]") {
  std::vector<TrajectorySample> truth, estimate;
  for (int i = 0; i < 10; ++i) truth.push_back(Sample(i, 10.0 * i, 0, 0));
  estimate = {Sample(7, 70, 0, 0), Sample(2, 20, 0, 0), Sample(42, 0, 0, 0)};
  const Association a = optix::AssociateByFrame(truth, estimate);
  REQUIRE(a.pairs.size() == 2);
  CHECK(a.pairs[0].frame == 2);
  CHECK(a.pairs[1].frame == 7);
  CHECK(a.pairs[1].distance_mm == Approx(70.0));  // along the whole truth, not just matched frames
  CHECK(a.truth_unmatched == 8);
  CHECK(a.estimate_unmatched == 1);

  std::vector<TrajectorySample> dup = {Sample(1, 0, 0, 0), Sample(1, 0, 0, 0)};
  CHECK_THROWS_AS(optix::AssociateByFrame(truth, dup), std::invalid_argument);

  std::vector<TrajectorySample> timed = {Sample(0, 0, 0, 0), Sample(0, 30, 0, 0)};
  timed[0].t_s = 0.51;  // nearest truth 5 (t = 0.5)
  timed[1].t_s = 0.29;  // nearest truth 3
  const Association b = optix::AssociateByTime(truth, timed, 0.02);
  REQUIRE(b.pairs.size() == 2);
  CHECK(b.pairs[0].frame == 3);
  CHECK(b.pairs[1].frame == 5);
  CHECK(optix::AssociateByTime(truth, timed, 0.005).pairs.empty());
  CHECK_THROWS_AS(optix::AssociateByTime(truth, timed, 0.0), std::invalid_argument);
}

TEST_CASE("Invalid options and empty associations are refused", "[trajectory_metrics]") {
  EvaluationOptions options;
  std::string why;
  CHECK(options.IsValid(&why));
  options.rpe_segment_lengths_mm = {100.0, -1.0};
  CHECK_FALSE(options.IsValid(&why));
  CHECK(why.find("rpe_segment_lengths_mm") != std::string::npos);
  options = EvaluationOptions();
  options.reposition_leave_mm = 0.5;
  CHECK_FALSE(options.IsValid(&why));
  std::vector<TrajectorySample> truth = {Sample(0, 0, 0, 0)};
  CHECK_THROWS_AS(Evaluate(truth, truth, {}, options), std::invalid_argument);
  CHECK_THROWS_AS(Evaluate(truth, {Sample(5, 0, 0, 0)}), std::invalid_argument);
}

TEST_CASE("Metrics do not depend on where each trajectory's world frame is (100 seeded cases)", "[trajectory_metrics]") {
  std::mt19937 rng(20260101);
  std::normal_distribution<double> step(0.0, 8.0), noise(0.0, 0.3);
  std::uniform_real_distribution<double> offset(-2000.0, 2000.0), angle(-optix::kPi, optix::kPi);
  for (int trial = 0; trial < 100; ++trial) {
    std::vector<TrajectorySample> truth, estimate, moved;
    SE2 pose;
    const SE2 T_other_world(offset(rng), offset(rng), angle(rng));
    for (int i = 0; i < 80; ++i) {
      pose = pose * SE2(std::abs(step(rng)), step(rng), optix::DegToRad(step(rng) * 0.3));
      truth.push_back({i, 0.0, pose});
      const SE2 noisy = pose * SE2(noise(rng), noise(rng), optix::DegToRad(noise(rng)));
      estimate.push_back({i, 0.0, noisy});
      moved.push_back({i, 0.0, T_other_world * noisy});
    }
    const std::vector<TrajectoryEvent> events = {{0, "save", "S"}};
    const auto a = Evaluate(truth, estimate, events);
    const auto b = Evaluate(truth, moved, events);
    REQUIRE(a.samples.size() == b.samples.size());
    CHECK(b.final_translation_error_mm == Approx(a.final_translation_error_mm).margin(1e-6));
    CHECK(b.max_rotation_error_deg == Approx(a.max_rotation_error_deg).margin(1e-9));
    CHECK(b.translation_error_mm.rms == Approx(a.translation_error_mm.rms).margin(1e-6));
    for (std::size_t k = 0; k < a.rpe.size(); ++k) {
      CHECK(b.rpe[k].translation_pct.n == a.rpe[k].translation_pct.n);
      if (a.rpe[k].translation_pct.n > 0) {
        CHECK(b.rpe[k].translation_pct.mean == Approx(a.rpe[k].translation_pct.mean).margin(1e-9));
      }
    }
    // Evaluating the truth against itself gives zero everywhere.
    const auto self = Evaluate(truth, truth);
    CHECK(self.max_translation_error_mm == Approx(0.0).margin(1e-9));
    CHECK(self.max_rotation_error_deg == Approx(0.0).margin(1e-9));
  }
}

TEST_CASE("Association by time gives each truth sample to the nearest estimate only", "[trajectory_metrics]") {
  std::vector<TrajectorySample> truth = {Sample(0, 0, 0, 0), Sample(1, 10, 0, 0)};  // t = 0, 0.1
  std::vector<TrajectorySample> estimate = {Sample(0, 0, 0, 0), Sample(1, 1, 0, 0)};
  estimate[0].t_s = 0.004;
  estimate[1].t_s = 0.001;  // nearer to truth 0 than estimate 0 is
  const Association a = optix::AssociateByTime(truth, estimate, 0.01);
  REQUIRE(a.pairs.size() == 1);
  CHECK(a.pairs[0].T_world_base_estimate.x_mm() == 1.0);
  CHECK(a.estimate_unmatched == 1);
  CHECK(a.truth_unmatched == 1);
}
