// Trajectory metrics (see trajectory_metrics.hpp).
#include "optix/trajectory_metrics.hpp"

#include <algorithm>
#include <cmath>
#include <limits>
#include <map>
#include <sstream>
#include <stdexcept>

namespace optix {
namespace {

constexpr double kNaN = std::numeric_limits<double>::quiet_NaN();

/// Copies and sorts by frame; throws on a repeated frame index.
std::vector<TrajectorySample> SortedByFrame(const std::vector<TrajectorySample>& samples, const char* what) {
  std::vector<TrajectorySample> sorted = samples;
  std::stable_sort(sorted.begin(), sorted.end(),
                   [](const TrajectorySample& a, const TrajectorySample& b) { return a.frame < b.frame; });
  for (std::size_t i = 1; i < sorted.size(); ++i) {
    if (sorted[i].frame == sorted[i - 1].frame) {
      std::ostringstream msg;
      msg << what << " has frame " << sorted[i].frame << " twice";
      throw std::invalid_argument(msg.str());
    }
  }
  return sorted;
}

/// Cumulative distance and rotation along a trajectory in its given order.
void Accumulate(const std::vector<TrajectorySample>& trajectory, std::vector<double>* distance_mm,
                std::vector<double>* rotation_rad) {
  distance_mm->assign(trajectory.size(), 0.0);
  rotation_rad->assign(trajectory.size(), 0.0);
  for (std::size_t i = 1; i < trajectory.size(); ++i) {
    const SE2& a = trajectory[i - 1].T_world_base;
    const SE2& b = trajectory[i].T_world_base;
    (*distance_mm)[i] = (*distance_mm)[i - 1] + (b.translation_mm() - a.translation_mm()).norm();
    (*rotation_rad)[i] = (*rotation_rad)[i - 1] + std::abs(WrapAngleRad(b.yaw_rad() - a.yaw_rad()));
  }
}

AssociatedPose MakePair(const TrajectorySample& truth, const TrajectorySample& estimate, double distance_mm,
                        double rotation_rad) {
  AssociatedPose pair;
  pair.frame = truth.frame;
  pair.t_s = truth.t_s;
  pair.T_world_base_truth = truth.T_world_base;
  pair.T_world_base_estimate = estimate.T_world_base;
  pair.distance_mm = distance_mm;
  pair.cumulative_rotation_rad = rotation_rad;
  return pair;
}

double Ratio(double numerator, double denominator) {
  return denominator > 0.0 ? numerator / denominator : kNaN;
}

/// Error of `estimate` against `truth` as the motion truth^-1 * estimate.
SE2 PoseError(const SE2& truth, const SE2& estimate) { return truth.inverse() * estimate; }

}  // namespace

ErrorStats ComputeErrorStats(const std::vector<double>& values) {
  ErrorStats stats;
  stats.n = values.size();
  if (values.empty()) {
    stats.mean = stats.sd = stats.rms = stats.p95 = stats.max = kNaN;
    return stats;
  }
  double sum = 0.0, sum_sq = 0.0;
  std::vector<double> magnitudes;
  magnitudes.reserve(values.size());
  for (double v : values) {
    if (!std::isfinite(v)) throw std::invalid_argument("ComputeErrorStats: non-finite value");
    sum += v;
    sum_sq += v * v;
    magnitudes.push_back(std::abs(v));
  }
  const double n = static_cast<double>(values.size());
  stats.mean = sum / n;
  stats.rms = std::sqrt(sum_sq / n);
  if (values.size() > 1) {
    double ss = 0.0;  // two-pass for accuracy
    for (double v : values) ss += (v - stats.mean) * (v - stats.mean);
    stats.sd = std::sqrt(ss / (n - 1.0));
  }
  std::sort(magnitudes.begin(), magnitudes.end());
  stats.max = magnitudes.back();
  // Linear interpolation between order statistics (numpy's default, Hyndman & Fan type 7).
  const double rank = 0.95 * (n - 1.0);
  const std::size_t lo = static_cast<std::size_t>(std::floor(rank));
  const std::size_t hi = std::min(lo + 1, magnitudes.size() - 1);
  const double frac = rank - static_cast<double>(lo);
  stats.p95 = magnitudes[lo] + frac * (magnitudes[hi] - magnitudes[lo]);
  return stats;
}

double PathLengthMm(const std::vector<TrajectorySample>& trajectory) {
  std::vector<double> distance, rotation;
  Accumulate(trajectory, &distance, &rotation);
  return distance.empty() ? 0.0 : distance.back();
}

double CumulativeRotationRad(const std::vector<TrajectorySample>& trajectory) {
  std::vector<double> distance, rotation;
  Accumulate(trajectory, &distance, &rotation);
  return rotation.empty() ? 0.0 : rotation.back();
}

Association AssociateByFrame(const std::vector<TrajectorySample>& truth,
                             const std::vector<TrajectorySample>& estimate) {
  const std::vector<TrajectorySample> truth_sorted = SortedByFrame(truth, "truth");
  const std::vector<TrajectorySample> estimate_sorted = SortedByFrame(estimate, "estimate");
  std::vector<double> distance, rotation;
  Accumulate(truth_sorted, &distance, &rotation);

  Association result;
  std::size_t j = 0;
  for (std::size_t i = 0; i < truth_sorted.size(); ++i) {
    while (j < estimate_sorted.size() && estimate_sorted[j].frame < truth_sorted[i].frame) {
      ++result.estimate_unmatched;
      ++j;
    }
    if (j < estimate_sorted.size() && estimate_sorted[j].frame == truth_sorted[i].frame) {
      result.pairs.push_back(MakePair(truth_sorted[i], estimate_sorted[j], distance[i], rotation[i]));
      ++j;
    } else {
      ++result.truth_unmatched;
    }
  }
  result.estimate_unmatched += estimate_sorted.size() - j;
  return result;
}

Association AssociateByTime(const std::vector<TrajectorySample>& truth,
                            const std::vector<TrajectorySample>& estimate, double max_dt_s) {
  if (!(max_dt_s > 0.0)) throw std::invalid_argument("AssociateByTime: max_dt_s must be > 0");
  std::vector<TrajectorySample> truth_sorted = truth;
  std::stable_sort(truth_sorted.begin(), truth_sorted.end(),
                   [](const TrajectorySample& a, const TrajectorySample& b) { return a.t_s < b.t_s; });
  std::vector<double> distance, rotation;
  Accumulate(truth_sorted, &distance, &rotation);

  // best[i]: the estimate nearest in time to truth i among those whose nearest truth is i.
  std::vector<long> best(truth_sorted.size(), -1);
  std::vector<double> best_dt(truth_sorted.size(), std::numeric_limits<double>::infinity());
  std::size_t unmatched_estimates = 0;
  for (std::size_t k = 0; k < estimate.size(); ++k) {
    const double t = estimate[k].t_s;
    auto it = std::lower_bound(truth_sorted.begin(), truth_sorted.end(), t,
                               [](const TrajectorySample& s, double value) { return s.t_s < value; });
    long nearest = -1;
    double nearest_dt = std::numeric_limits<double>::infinity();
    for (auto cand : {it, it == truth_sorted.begin() ? it : it - 1}) {
      if (cand == truth_sorted.end()) continue;
      const double dt = std::abs(cand->t_s - t);
      if (dt < nearest_dt) {
        nearest_dt = dt;
        nearest = static_cast<long>(cand - truth_sorted.begin());
      }
    }
    if (nearest < 0 || nearest_dt > max_dt_s) {
      ++unmatched_estimates;
      continue;
    }
    if (nearest_dt < best_dt[static_cast<std::size_t>(nearest)]) {
      if (best[static_cast<std::size_t>(nearest)] >= 0) ++unmatched_estimates;
      best[static_cast<std::size_t>(nearest)] = static_cast<long>(k);
      best_dt[static_cast<std::size_t>(nearest)] = nearest_dt;
    } else {
      ++unmatched_estimates;
    }
  }
  Association result;
  result.estimate_unmatched = unmatched_estimates;
  for (std::size_t i = 0; i < truth_sorted.size(); ++i) {
    if (best[i] < 0) {
      ++result.truth_unmatched;
      continue;
    }
    result.pairs.push_back(
        MakePair(truth_sorted[i], estimate[static_cast<std::size_t>(best[i])], distance[i], rotation[i]));
  }
  return result;
}

bool EvaluationOptions::IsValid(std::string* error) const {
  auto fail = [error](const std::string& why) {
    if (error) *error = why;
    return false;
  };
  for (double length : rpe_segment_lengths_mm) {
    if (!(length > 0.0) || !std::isfinite(length)) return fail("rpe_segment_lengths_mm must all be > 0");
  }
  if (rpe_start_step < 1) return fail("rpe_start_step must be >= 1");
  if (!(envelope_min_distance_mm >= 0.0)) return fail("envelope_min_distance_mm must be >= 0");
  if (!(reposition_radius_mm > 0.0)) return fail("reposition_radius_mm must be > 0");
  if (!(reposition_leave_mm > reposition_radius_mm)) {
    return fail("reposition_leave_mm must be greater than reposition_radius_mm");
  }
  return true;
}

TrajectoryEvaluation EvaluateTrajectory(const Association& association, const std::vector<TrajectoryEvent>& events,
                                        const EvaluationOptions& options) {
  std::string why;
  if (!options.IsValid(&why)) throw std::invalid_argument("EvaluationOptions: " + why);
  const std::vector<AssociatedPose>& pairs = association.pairs;
  if (pairs.empty()) throw std::invalid_argument("EvaluateTrajectory: no estimate sample matches a truth sample");

  std::vector<TrajectoryEvent> sorted_events = events;
  std::stable_sort(sorted_events.begin(), sorted_events.end(),
                   [](const TrajectoryEvent& a, const TrajectoryEvent& b) { return a.frame < b.frame; });

  // Aligned poses: truth and estimate relative to the first associated sample (thesis eq. 50), the estimate
  // re-anchored onto the truth after each reset.
  const SE2 T_truth0_world =
      options.align_start ? pairs.front().T_world_base_truth.inverse() : SE2();
  const SE2 T_est0_world = options.align_start ? pairs.front().T_world_base_estimate.inverse() : SE2();
  const std::size_t n = pairs.size();
  std::vector<SE2> truth(n), est(n);
  std::vector<double> distance(n), rotation(n);
  SE2 T_anchor;  // maps the current estimate segment onto the truth
  std::size_t next_event = 0;
  // Events are replayed in frame order alongside the samples.
  struct Saved {
    SE2 truth, est;
    int visits = 0;
    bool armed = false;     // has left the leave radius since saving / since the last visit
    bool in_visit = false;
  };
  std::map<std::string, Saved> saved;
  std::vector<std::string> saved_order;
  std::string active_target;

  TrajectoryEvaluation out;
  out.truth_samples = pairs.size() + association.truth_unmatched;
  out.estimate_samples = pairs.size() + association.estimate_unmatched;
  out.associated_samples = pairs.size();
  out.truth_unmatched = association.truth_unmatched;

  std::vector<TrajectoryEvent> pending_saves;  // save events waiting for their frame's aligned pose
  for (std::size_t i = 0; i < n; ++i) {
    truth[i] = T_truth0_world * pairs[i].T_world_base_truth;
    const SE2 est_raw = T_est0_world * pairs[i].T_world_base_estimate;
    distance[i] = pairs[i].distance_mm - pairs.front().distance_mm;
    rotation[i] = pairs[i].cumulative_rotation_rad - pairs.front().cumulative_rotation_rad;

    // Apply every event at or before this frame (events between associated frames take effect here).
    bool reset_here = false;
    while (next_event < sorted_events.size() && sorted_events[next_event].frame <= pairs[i].frame) {
      const TrajectoryEvent& event = sorted_events[next_event++];
      if (event.command == "reset") {
        reset_here = true;
        active_target.clear();
      } else if (event.command == "save") {
        pending_saves.push_back(event);
      } else if (event.command == "target") {
        active_target = event.name;
      } else if (event.command == "untarget") {
        active_target.clear();
      } else if (event.command == "delete") {
        saved.erase(event.name);
        if (active_target == event.name) active_target.clear();
      }
    }
    if (reset_here && i > 0) T_anchor = truth[i] * est_raw.inverse();
    est[i] = T_anchor * est_raw;

    for (const TrajectoryEvent& event : pending_saves) {
      if (saved.find(event.name) == saved.end()) saved_order.push_back(event.name);
      Saved entry;
      entry.truth = truth[i];
      entry.est = est[i];
      saved[event.name] = entry;
    }
    pending_saves.clear();

    // Repositioning: returns of the truth to each saved position.
    for (const std::string& name : saved_order) {
      auto it = saved.find(name);
      if (it == saved.end()) continue;
      Saved& s = it->second;
      const double offset_mm = (truth[i].translation_mm() - s.truth.translation_mm()).norm();
      if (offset_mm > options.reposition_leave_mm) {
        s.armed = true;
        s.in_visit = false;
        continue;
      }
      if (offset_mm > options.reposition_radius_mm) continue;
      if (!s.armed && !s.in_visit) continue;
      if (!s.in_visit) {
        s.in_visit = true;
        s.armed = false;
        ++s.visits;
      }
      const SE2 rel_truth = s.truth.inverse() * truth[i];
      const SE2 rel_est = s.est.inverse() * est[i];
      const SE2 error = PoseError(rel_truth, rel_est);
      RepositioningSample sample;
      sample.frame = pairs[i].frame;
      sample.name = name;
      sample.visit = s.visits;
      sample.targeted = (active_target == name);
      sample.truth_offset_mm = offset_mm;
      sample.error_mm = error.translation_mm().norm();
      sample.error_deg = error.yaw_deg();
      out.repositioning.push_back(sample);
    }
  }

  // Per-frame errors (thesis Figs. 51-52).
  std::vector<double> translation_errors, displacement_errors, rotation_errors;
  out.samples.reserve(n);
  out.translation_envelope_pct = kNaN;
  out.rotation_envelope_pct = kNaN;
  for (std::size_t i = 0; i < n; ++i) {
    SampleError e;
    e.frame = pairs[i].frame;
    e.t_s = pairs[i].t_s;
    e.distance_mm = distance[i];
    e.cumulative_rotation_deg = RadToDeg(rotation[i]);
    e.translation_error_mm = (est[i].translation_mm() - truth[i].translation_mm()).norm();
    e.displacement_error_mm = est[i].translation_mm().norm() - truth[i].translation_mm().norm();
    e.rotation_error_deg = RadToDeg(WrapAngleRad(est[i].yaw_rad() - truth[i].yaw_rad()));
    e.T_start_base_truth = truth[i];
    e.T_start_base_estimate = est[i];
    translation_errors.push_back(e.translation_error_mm);
    displacement_errors.push_back(e.displacement_error_mm);
    rotation_errors.push_back(e.rotation_error_deg);
    if (e.distance_mm >= options.envelope_min_distance_mm && e.distance_mm > 0.0) {
      const double pct = 100.0 * e.translation_error_mm / e.distance_mm;
      if (!(out.translation_envelope_pct >= pct)) out.translation_envelope_pct = pct;
    }
    if (e.cumulative_rotation_deg > 1.0) {
      const double pct = 100.0 * std::abs(e.rotation_error_deg) / e.cumulative_rotation_deg;
      if (!(out.rotation_envelope_pct >= pct)) out.rotation_envelope_pct = pct;
    }
    out.samples.push_back(e);
  }
  out.translation_error_mm = ComputeErrorStats(translation_errors);
  out.displacement_error_mm = ComputeErrorStats(displacement_errors);
  out.rotation_error_deg = ComputeErrorStats(rotation_errors);

  out.path_length_mm = distance.back();
  out.cumulative_rotation_deg = RadToDeg(rotation.back());
  out.final_translation_error_mm = out.samples.back().translation_error_mm;
  out.translation_drift_pct = Ratio(100.0 * out.final_translation_error_mm, out.path_length_mm);
  out.max_translation_error_mm = out.translation_error_mm.max;
  out.max_translation_error_pct = Ratio(100.0 * out.max_translation_error_mm, out.path_length_mm);
  out.final_rotation_error_deg = out.samples.back().rotation_error_deg;
  out.rotation_drift_pct = Ratio(100.0 * std::abs(out.final_rotation_error_deg), out.cumulative_rotation_deg);
  out.max_rotation_error_deg = out.rotation_error_deg.max;

  // KITTI-style relative pose error: from every rpe_start_step-th sample, the first later sample at least L of
  // truth path away. Divided by the segment's actual truth path length (>= L) so a pure scale error s reads
  // exactly s x 100 %.
  for (double length_mm : options.rpe_segment_lengths_mm) {
    RpeResult rpe;
    rpe.segment_length_mm = length_mm;
    std::vector<double> translation_pct, rotation_deg_per_m;
    std::size_t j = 0;
    for (std::size_t i = 0; i < n; i += static_cast<std::size_t>(options.rpe_start_step)) {
      if (j < i) j = i;
      while (j < n && distance[j] - distance[i] < length_mm) ++j;
      if (j >= n) break;
      const double segment_mm = distance[j] - distance[i];
      const SE2 error = PoseError(truth[i].inverse() * truth[j], est[i].inverse() * est[j]);
      translation_pct.push_back(100.0 * error.translation_mm().norm() / segment_mm);
      rotation_deg_per_m.push_back(std::abs(error.yaw_deg()) / (segment_mm / 1000.0));
    }
    rpe.translation_pct = ComputeErrorStats(translation_pct);
    rpe.rotation_deg_per_m = ComputeErrorStats(rotation_deg_per_m);
    out.rpe.push_back(rpe);
  }

  std::vector<double> reposition_mm, reposition_deg;
  for (const RepositioningSample& r : out.repositioning) {
    reposition_mm.push_back(r.error_mm);
    reposition_deg.push_back(r.error_deg);
  }
  out.repositioning_error_mm = ComputeErrorStats(reposition_mm);
  out.repositioning_error_deg = ComputeErrorStats(reposition_deg);
  return out;
}

std::vector<RepositioningGroup> GroupRepositioning(const std::vector<RepositioningSample>& samples) {
  std::vector<RepositioningGroup> groups;
  std::vector<std::vector<double>> mm, deg;
  for (const RepositioningSample& s : samples) {
    std::size_t g = 0;
    while (g < groups.size() && groups[g].name != s.name) ++g;
    if (g == groups.size()) {
      groups.push_back(RepositioningGroup{s.name, {}, {}});
      mm.emplace_back();
      deg.emplace_back();
    }
    mm[g].push_back(s.error_mm);
    deg[g].push_back(s.error_deg);
  }
  for (std::size_t g = 0; g < groups.size(); ++g) {
    groups[g].error_mm = ComputeErrorStats(mm[g]);
    groups[g].error_deg = ComputeErrorStats(deg[g]);
  }
  return groups;
}

}  // namespace optix
