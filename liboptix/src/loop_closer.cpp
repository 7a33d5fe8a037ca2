#include "optix/loop_closer.hpp"

#include <algorithm>
#include <chrono>
#include <cmath>
#include <future>
#include <limits>
#include <stdexcept>
#include <unordered_map>

namespace optix {
namespace {

struct Verification {
  bool ok = false;
  SE2 T_stored_cur;  // cam frames: p_stored = T_stored_cur * p_cur
  int num_matches = 0;
  int num_inliers = 0;
  double residual_mm = 0.0;
  std::string reason;
};

// A pose-graph solve running on a worker thread: input copied at launch, result applied between frames.
struct GraphSolution {
  bool usable = false;
  std::vector<std::pair<int, SE2>> poses;  // optimized node poses in the order of the input (when usable)
  double solve_ms = 0.0;               // PoseGraphSummary::solve_time_ms
};

struct GraphJob {
  std::future<GraphSolution> result;
  long started_at_frame = 0;
  long apply_at_frame = 0;  // applied by the first Process() of this frame count or later that finds it finished
  long wait_at_frame = 0;   // ... and by this frame at the latest (waiting for it)
  bool rezeroed = false;      // a Rezero() while the solve ran: T_newworld_solveworld maps its (old) world frame
  SE2 T_newworld_solveworld;  // into the current one
};

// Solves a copy of the graph (no shared state: safe on any thread).
GraphSolution SolveGraph(std::vector<std::pair<int, SE2>> nodes, int fixed_id, std::vector<PoseGraphEdge> edges,
                         PoseGraphOptions options) {
  PoseGraph graph;
  for (const auto& [id, pose] : nodes) graph.AddNode(id, pose);
  graph.SetFixed(fixed_id);
  for (const PoseGraphEdge& e : edges) graph.AddEdge(e);
  const PoseGraphSummary summary = graph.Optimize(options);
  GraphSolution solution;
  solution.usable = summary.usable;
  solution.solve_ms = summary.solve_time_ms;
  if (summary.usable) {
    solution.poses.reserve(nodes.size());
    for (const auto& node : nodes) solution.poses.emplace_back(node.first, graph.node(node.first));
  }
  return solution;
}

double TranslationDistance(const SE2& a, const SE2& b) { return (a.translation_mm() - b.translation_mm()).norm(); }
double YawDistanceRad(const SE2& a, const SE2& b) { return std::abs(WrapAngleRad(a.yaw_rad() - b.yaw_rad())); }

}  // namespace

const char* LocalizationModeName(LocalizationMode mode) {
  return mode == LocalizationMode::kAbsolute ? "absolute" : "relative";
}

bool LoopCloserOptions::IsValid(std::string* error) const {
  auto fail = [error](const std::string& message) {
    if (error != nullptr) *error = "LoopCloserOptions." + message;
    return false;
  };
  auto positive = [](double v) { return std::isfinite(v) && v > 0.0; };
  auto non_negative = [](double v) { return std::isfinite(v) && v >= 0.0; };
  std::string sub;
  if (!positive(activation_radius_mm)) return fail("activation_radius_mm must be a finite value > 0");
  if (!guidance.IsValid(&sub)) return fail("guidance: " + sub);
  if (!(match.ratio > 0.0 && match.ratio <= 1.0)) return fail("match.ratio must be in (0, 1]");
  if (match.max_hamming < 0 || match.max_hamming > 256) return fail("match.max_hamming must be in 0..256");
  if (!fit.IsValid(&sub)) return fail("fit: " + sub);
  if (min_inliers < fit.min_inliers) return fail("min_inliers must be >= fit.min_inliers");
  if (!(min_inlier_ratio >= 0.0 && min_inlier_ratio <= 1.0)) return fail("min_inlier_ratio must be in [0, 1]");
  if (!positive(max_residual_mm)) return fail("max_residual_mm must be a finite value > 0");
  if (!non_negative(gate_translation_mm) || !non_negative(gate_translation_fraction) || !non_negative(gate_yaw_deg) ||
      !non_negative(gate_yaw_deg_per_m))
    return fail("gate_* must be finite values >= 0");
  if (gate_translation_mm <= 0.0 || gate_yaw_deg <= 0.0) return fail("gate_translation_mm and gate_yaw_deg must be > 0");
  if (relocalization_min_inliers < fit.min_inliers) return fail("relocalization_min_inliers must be >= fit.min_inliers");
  if (!(relocalization_min_inlier_ratio >= 0.0 && relocalization_min_inlier_ratio <= 1.0))
    return fail("relocalization_min_inlier_ratio must be in [0, 1]");
  if (relocalization_candidates < 1) return fail("relocalization_candidates must be >= 1");
  if (relocalization_min_votes < 1) return fail("relocalization_min_votes must be >= 1");
  if (!positive(keyframe_spacing_mm)) return fail("keyframe_spacing_mm must be a finite value > 0");
  if (!positive(keyframe_spacing_deg)) return fail("keyframe_spacing_deg must be a finite value > 0");
  if (keyframe_max_features < 10) return fail("keyframe_max_features must be >= 10");
  if (!map.IsValid(&sub)) return fail("map: " + sub);
  if (loop_check_interval_frames < 1) return fail("loop_check_interval_frames must be >= 1");
  if (loop_min_keyframe_gap < 1) return fail("loop_min_keyframe_gap must be >= 1");
  if (!non_negative(loop_edge_spacing_mm)) return fail("loop_edge_spacing_mm must be a finite value >= 0");
  if (!non_negative(optimize_min_error_mm) || !non_negative(optimize_min_error_deg))
    return fail("optimize_min_error_* must be finite values >= 0");
  if (!positive(odometry_sigma_min_mm) || !non_negative(odometry_sigma_fraction) || !positive(odometry_sigma_min_deg) ||
      !non_negative(odometry_sigma_deg_per_m) || !positive(loop_sigma_mm) || !positive(loop_sigma_deg))
    return fail("sigmas must be finite (minimum and loop sigmas > 0, slopes >= 0)");
  if (!pose_graph.IsValid(&sub)) return fail("pose_graph: " + sub);
  if (graph_apply_delay_frames < 0) return fail("graph_apply_delay_frames must be >= 0");
  if (graph_apply_max_wait_frames < 0) return fail("graph_apply_max_wait_frames must be >= 0");
  if (graph_apply_keyframes_per_frame < 0) return fail("graph_apply_keyframes_per_frame must be >= 0");
  if (max_keyframes < 0) return fail("max_keyframes must be >= 0");
  if (relocalization_max_verifications < 1) return fail("relocalization_max_verifications must be >= 1");
  return true;
}

struct LoopCloser::Impl {
  Impl(const CameraCalibration& calibration_in, const LoopCloserOptions& options_in)
      : calibration(calibration_in),
        options(options_in),
        fingerprint(CalibrationFingerprint(calibration_in)),
        T_base_cam(calibration_in.T_base_cam),
        T_cam_base(calibration_in.T_base_cam.inverse()),
        map(options_in.map, calibration_in.T_base_cam) {}

  CameraCalibration calibration;
  LoopCloserOptions options;
  std::string fingerprint;
  SE2 T_base_cam, T_cam_base;

  KeyframeMap map;
  std::vector<PoseGraphEdge> edges;
  std::vector<SavedPosition> saved;
  std::vector<FrameFeatures> saved_features;  // parallel to saved, expanded for matching
  std::vector<int> saved_segment;             // parallel: segment it was saved in
  std::string target;

  SE2 T_world_odom;
  bool localized = true;
  int segment = 0;
  int next_segment = 1;
  // The current segment's chain of pose-graph nodes, oldest first: keyframes it inserted and old keyframes it
  // was fixed against (adopted), each with its pose in this segment's odometry frame. Odometry edges join
  // consecutive entries, so revisiting mapped floor adds no keyframes.
  struct ChainNode {
    int id = -1;
    SE2 T_odom_base;
  };
  std::vector<ChainNode> chain;
  // The keyframe the current world estimate hangs off (last fix), -1 when none: a later graph solve moves the
  // current pose with it.
  int anchor_keyframe = -1;
  std::unique_ptr<GraphJob> job;  // pose-graph solve in flight
  // A solved graph still being written into the map (graph_apply_keyframes_per_frame per frame): the target pose
  // of every map keyframe by map index; those from pending_next on are not written yet. KeyframePose() reads
  // through it, so matching never sees a half-corrected map.
  std::vector<SE2> pending_poses;
  std::size_t pending_next = 0;
  bool optimize_again = false;    // a loop edge disagreed while a solve was in flight
  // Scratch reused from frame to frame (no allocation in the steady state).
  FrameFeatures stored_scratch;
  std::vector<FeatureMatch> matches_scratch;
  std::vector<Eigen::Vector2d> fit_a_scratch, fit_b_scratch;
  bool odometry_reset_pending = false;
  bool in_absolute = false;

  // Last frame.
  bool have_frame = false;
  bool prev_lost = false;
  FrameFeatures last_features;
  SE2 last_T_odom_base, last_T_world_base;
  TimestampNs last_t_ns = 0;

  double travel_since_fix_mm = 0.0;
  double travel_since_loop_edge_mm = std::numeric_limits<double>::infinity();
  long frame_count = 0;
  int num_optimizations = 0;

  int FindSaved(const std::string& name) const {
    for (std::size_t i = 0; i < saved.size(); ++i)
      if (saved[i].name == name) return static_cast<int>(i);
    return -1;
  }

  // One of the last loop_min_keyframe_gap chain nodes: the odometry chain itself, not a loop.
  bool IsRecentChain(int keyframe_id) const {
    const std::size_t n = std::min(chain.size(), static_cast<std::size_t>(options.loop_min_keyframe_gap));
    for (std::size_t k = chain.size() - n; k < chain.size(); ++k)
      if (chain[k].id == keyframe_id) return true;
    return false;
  }

  double GateTranslationMm() const {
    return options.gate_translation_mm + options.gate_translation_fraction * travel_since_fix_mm;
  }
  double GateYawRad() const {
    return DegToRad(options.gate_yaw_deg + options.gate_yaw_deg_per_m * travel_since_fix_mm / 1000.0);
  }

  // Matches the current view against a stored view and fits T_stored_cur; prior (cam frames) guides matching.
  Verification Verify(const FrameFeatures& current, const FrameFeatures& stored, const SE2* T_stored_cur_prior,
                      double search_radius_mm, int min_inliers, double min_ratio) const {
    Verification v;
    if (static_cast<int>(current.points_cam_mm.size()) < min_inliers ||
        static_cast<int>(stored.points_cam_mm.size()) < min_inliers) {
      v.reason = "too few features";
      return v;
    }
    MatchOptions match = options.match;
    match.search_radius_mm = T_stored_cur_prior != nullptr ? search_radius_mm : 0.0;
    const std::vector<FeatureMatch> matches =
        MatchFeatures(current, stored, match, T_stored_cur_prior != nullptr ? *T_stored_cur_prior : SE2());
    v.num_matches = static_cast<int>(matches.size());
    if (v.num_matches < min_inliers) {
      v.reason = "too few matches (" + std::to_string(v.num_matches) + ")";
      return v;
    }
    std::vector<Eigen::Vector2d> a, b;
    a.reserve(matches.size());
    b.reserve(matches.size());
    for (const FeatureMatch& m : matches) {
      a.push_back(stored.points_cam_mm[m.train]);
      b.push_back(current.points_cam_mm[m.query]);
    }
    const RigidFitResult fit = FitRigid2DRobust(a, b, options.fit);
    if (!fit.success) {
      v.reason = "rigid fit failed: " + fit.reason;
      return v;
    }
    v.T_stored_cur = fit.T_a_b;
    v.num_inliers = static_cast<int>(fit.inliers.size());
    v.residual_mm = fit.rms_residual_mm;
    const double ratio = static_cast<double>(v.num_inliers) / v.num_matches;
    if (v.num_inliers < min_inliers) {
      v.reason = "too few inliers (" + std::to_string(v.num_inliers) + ")";
    } else if (ratio < min_ratio) {
      v.reason = "inlier ratio too low (" + std::to_string(ratio) + ")";
    } else if (fit.rms_residual_mm > options.max_residual_mm) {
      v.reason = "residual too high (" + std::to_string(fit.rms_residual_mm) + " mm)";
    } else {
      v.ok = true;
    }
    return v;
  }

  // The base pose implied by a stored view at T_world_stored_base and a verified match (thesis eq. 33-37).
  SE2 BasePoseFromMatch(const SE2& T_world_stored_base, const SE2& T_stored_cur_cam) const {
    return T_world_stored_base * T_base_cam * T_stored_cur_cam * T_cam_base;
  }

  // Prior of T_storedcam_curcam from the predicted base pose.
  SE2 CamPrior(const SE2& T_world_stored_base, const SE2& T_world_base_predicted) const {
    return (T_world_stored_base * T_base_cam).inverse() * (T_world_base_predicted * T_base_cam);
  }

  bool WithinGate(const SE2& fix, const SE2& predicted) const {
    return TranslationDistance(fix, predicted) <= GateTranslationMm() && YawDistanceRad(fix, predicted) <= GateYawRad();
  }

  double SearchRadiusMm() const { return std::max(3.0, GateTranslationMm() + 45.0 * GateYawRad()); }

  PoseGraphEdge OdometryEdge(int from, int to, const SE2& T_from_to) const {
    PoseGraphEdge e;
    e.from_id = from;
    e.to_id = to;
    e.T_from_to = T_from_to;
    const double length_mm = T_from_to.translation_mm().norm();
    e.sigma_translation_mm = options.odometry_sigma_min_mm + options.odometry_sigma_fraction * length_mm;
    e.sigma_yaw_rad = DegToRad(options.odometry_sigma_min_deg + options.odometry_sigma_deg_per_m * length_mm / 1000.0);
    return e;
  }

  int InsertKeyframe(const FrameFeatures& features, const SE2& T_world_base, const SE2& T_odom_base, TimestampNs t_ns) {
    Keyframe k;
    k.segment = segment;
    k.T_world_base = T_world_base;
    k.T_odom_base = T_odom_base;
    k.t_ns = t_ns;
    CompactFeatures(features, options.keyframe_max_features, &k.points_cam_mm, &k.descriptors);
    const int id = map.Add(std::move(k));
    if (!chain.empty()) AddEdge(OdometryEdge(chain.back().id, id, chain.back().T_odom_base.inverse() * T_odom_base));
    chain.push_back({id, T_odom_base});
    return id;
  }

  // Adds an edge, replacing an earlier one between the same two nodes (revisits then keep the graph bounded).
  void AddEdge(const PoseGraphEdge& edge) {
    for (PoseGraphEdge& e : edges) {
      if ((e.from_id == edge.from_id && e.to_id == edge.to_id) || (e.from_id == edge.to_id && e.to_id == edge.from_id)) {
        e = edge;
        return;
      }
    }
    edges.push_back(edge);
  }

  bool MapFull() const {
    return options.max_keyframes > 0 && map.size() >= static_cast<std::size_t>(options.max_keyframes);
  }

  bool NeedsKeyframe(const SE2& T_world_base) const {
    if (MapFull()) return false;
    const Eigen::Vector2d cam = (T_world_base * T_base_cam).translation_mm();
    for (const KeyframeCandidate& c : map.QueryNear(cam, options.keyframe_spacing_mm)) {
      if (YawDistanceRad(KeyframePose(c.id), T_world_base) < DegToRad(options.keyframe_spacing_deg))
        return false;
    }
    return true;
  }

  // The pose of keyframe id (known) as the LoopCloser uses it: the solved pose while it waits to be written.
  SE2 KeyframePose(int id) const {
    const int index = map.IndexOf(id);
    if (index >= 0 && static_cast<std::size_t>(index) >= pending_next &&
        static_cast<std::size_t>(index) < pending_poses.size())
      return pending_poses[index];
    return map.keyframe(id).T_world_base;
  }

  // Writes up to max_count pending solved poses into the map (max_count 0: all).
  void WritePending(std::size_t max_count) {
    const std::vector<Keyframe>& keyframes = map.keyframes();
    const std::size_t end =
        max_count == 0 ? pending_poses.size() : std::min(pending_poses.size(), pending_next + max_count);
    for (; pending_next < end; ++pending_next) map.SetPose(keyframes[pending_next].id, pending_poses[pending_next]);
    if (pending_next >= pending_poses.size()) {
      pending_poses.clear();
      pending_next = 0;
    }
  }
  void FlushPending() { WritePending(0); }

  // Starts a pose-graph solve over the whole map (on a worker thread unless graph_apply_delay_frames is 0, then
  // solved and applied at once). A solve already in flight is followed by another one when it is applied.
  void OptimizeGraph(LoopCloserResult* result) {
    if (map.size() < 2 || edges.empty()) return;
    if (job) {
      optimize_again = true;
      return;
    }
    std::vector<std::pair<int, SE2>> nodes;
    nodes.reserve(map.size());
    const std::vector<Keyframe>& keyframes = map.keyframes();
    for (std::size_t i = 0; i < keyframes.size(); ++i)
      nodes.emplace_back(keyframes[i].id,
                         i >= pending_next && i < pending_poses.size() ? pending_poses[i] : keyframes[i].T_world_base);
    const int fixed = map.keyframes().front().id;
    job = std::make_unique<GraphJob>();
    job->started_at_frame = frame_count;
    job->apply_at_frame = frame_count + options.graph_apply_delay_frames;
    job->wait_at_frame = job->apply_at_frame + options.graph_apply_max_wait_frames;
    result->graph_solve_started = true;
    if (options.graph_apply_delay_frames == 0) {
      std::promise<GraphSolution> done;
      done.set_value(SolveGraph(std::move(nodes), fixed, edges, options.pose_graph));
      job->result = done.get_future();
      ApplyGraphJob(result);
    } else {
      job->result = std::async(std::launch::async, SolveGraph, std::move(nodes), fixed, edges, options.pose_graph);
    }
  }

  // Applies a finished solve: the optimized keyframe poses; keyframes added since its launch, the current pose
  // and the saved positions move with the keyframe the current estimate hangs off (its correction D), which
  // keeps the last fix exact: T_world_base = D * (T_world_anchor * measurement) = T_world_anchor' * measurement.
  void ApplyGraphJob(LoopCloserResult* result) {
    GraphSolution solution = job->result.get();
    const long started_at_frame = job->started_at_frame;
    const SE2 T_newworld_solveworld = job->T_newworld_solveworld;
    const bool rezeroed = job->rezeroed;
    job.reset();
    const bool usable = solution.usable;
    std::vector<std::pair<int, SE2>>& poses = solution.poses;
    if (rezeroed)
      for (auto& entry : poses) entry.second = T_newworld_solveworld * entry.second;
    if (usable) {
      FlushPending();  // an earlier solve still being written (only when two come back within a few frames)
      // The solve's nodes are the map's keyframes at its launch, in map order (the map only appends), so node i is
      // keyframe i; keyframes added since then follow them.
      const std::vector<Keyframe>& keyframes = map.keyframes();
      auto solved = [&](std::size_t i) {
        return i < poses.size() && i < keyframes.size() && poses[i].first == keyframes[i].id;
      };
      SE2 D;
      for (std::size_t i = 0; i < keyframes.size() && i < poses.size(); ++i) {
        if (keyframes[i].id == anchor_keyframe && solved(i)) {
          D = poses[i].second * keyframes[i].T_world_base.inverse();
          break;
        }
      }
      pending_poses.resize(keyframes.size());
      pending_next = 0;
      for (std::size_t i = 0; i < keyframes.size(); ++i)
        pending_poses[i] = solved(i) ? poses[i].second : D * keyframes[i].T_world_base;
      for (SavedPosition& s : saved)
        if (s.keyframe_id >= 0 && map.Contains(s.keyframe_id)) s.T_world_base = KeyframePose(s.keyframe_id);
      WritePending(static_cast<std::size_t>(options.graph_apply_keyframes_per_frame));
      if (localized) {
        T_world_odom = D * T_world_odom;
        last_T_world_base = D * last_T_world_base;
        result->correction = D * result->correction;
        result->T_world_base = D * result->T_world_base;
      }
      ++num_optimizations;
      result->graph_optimized = true;
      result->graph_solve_ms = solution.solve_ms;
      result->graph_solve_frames = static_cast<int>(frame_count - started_at_frame);
    }
    if (optimize_again) {
      optimize_again = false;
      OptimizeGraph(result);
    }
  }

  // Applies a solve whose frame has come and that has finished; waits for it only at its last frame.
  void PollGraphJob(LoopCloserResult* result) {
    if (!pending_poses.empty()) WritePending(static_cast<std::size_t>(options.graph_apply_keyframes_per_frame));
    if (!job || frame_count < job->apply_at_frame) return;
    if (frame_count < job->wait_at_frame &&
        job->result.wait_for(std::chrono::seconds(0)) != std::future_status::ready)
      return;
    ApplyGraphJob(result);
  }

  // Waits for a solve in flight and drops it (the state it was computed for is being replaced).
  void DropGraphJob() {
    if (job) job->result.wait();
    job.reset();
    optimize_again = false;
    pending_poses.clear();
    pending_next = 0;
  }

  // Applies a verified fix (base pose in world). keyframe_id: the matched map keyframe (-1: none).
  void ApplyFix(const SE2& fix, const SE2& predicted, const SE2& T_odom_base, int keyframe_id, const SE2& T_stored_cur,
                const FrameFeatures& features, TimestampNs t_ns, bool force_edge, LoopCloserResult* result) {
    (void)features;
    (void)t_ns;
    result->correction = fix * predicted.inverse();
    T_world_odom = fix * T_odom_base.inverse();
    travel_since_fix_mm = 0.0;
    result->T_world_base = fix;
    anchor_keyframe = keyframe_id >= 0 && map.Contains(keyframe_id) ? keyframe_id : -1;
    if (!options.build_map || keyframe_id < 0 || !map.Contains(keyframe_id) || IsRecentChain(keyframe_id)) return;
    if (!force_edge && travel_since_loop_edge_mm < options.loop_edge_spacing_mm) return;
    // Loop edge: the matched keyframe joins the chain. Its pose in this segment's odometry frame follows from the
    // measurement; the edge from the chain's last node carries the odometry since that node and the measurement
    // (no new keyframe: revisiting mapped floor does not grow the map).
    const SE2 T_stored_cur_base = T_base_cam * T_stored_cur * T_cam_base;
    const SE2 T_odom_stored = T_odom_base * T_stored_cur_base.inverse();
    // Disagreement of the new edge with the graph as it stands: the odometry chain's prediction vs the fix.
    const double error_mm = TranslationDistance(fix, predicted);
    const double error_rad = YawDistanceRad(fix, predicted);
    const bool chain_before = !chain.empty();
    if (chain_before && chain.back().id != keyframe_id) {
      const ChainNode& last = chain.back();
      PoseGraphEdge loop = OdometryEdge(last.id, keyframe_id, last.T_odom_base.inverse() * T_odom_stored);
      // Odometry from the last node to here, then the measured view-to-view motion (independent errors).
      loop.sigma_translation_mm = std::hypot(loop.sigma_translation_mm, options.loop_sigma_mm);
      loop.sigma_yaw_rad = std::hypot(loop.sigma_yaw_rad, DegToRad(options.loop_sigma_deg));
      loop.is_loop = true;
      AddEdge(loop);
    }
    chain.push_back({keyframe_id, T_odom_stored});
    travel_since_loop_edge_mm = 0.0;
    result->loop_closed = true;
    if (chain_before &&
        (error_mm > options.optimize_min_error_mm || error_rad > DegToRad(options.optimize_min_error_deg))) {
      // The pose stays the direct measurement against the matched view (thesis eq. 33-37), not the compromise of
      // the graph; the solve moves it with that view (ApplyGraphJob).
      OptimizeGraph(result);
    }
  }

  // Moves provisional (unlocalized) saved positions of this segment by a correction.
  void MoveProvisional(const SE2& correction) {
    for (std::size_t i = 0; i < saved.size(); ++i)
      if (saved_segment[i] == segment && saved[i].keyframe_id < 0) saved[i].T_world_base = correction * saved[i].T_world_base;
  }

  bool TryRelocalize(const FrameFeatures& features, const SE2& predicted, const SE2& T_odom_base, TimestampNs t_ns,
                     LoopCloserResult* result) {
    const int min_inliers = options.relocalization_min_inliers;
    const double min_ratio = options.relocalization_min_inlier_ratio;
    if (static_cast<int>(features.size()) < min_inliers) return false;
    Verification best;
    int best_keyframe = -1, best_saved = -1;
    // Candidates in order of promise; the first that passes the strict verification is taken (a view of another
    // place or another floor does not pass it, and each further verification costs a full match).
    int verifications = 0;
    auto consider_saved = [&](int index) {
      if (best.ok || verifications >= options.relocalization_max_verifications) return;
      if (saved_segment[index] == segment && saved[index].keyframe_id < 0) return;  // provisional: same frame as us
      ++verifications;
      const Verification v = Verify(features, saved_features[index], nullptr, 0.0, min_inliers, min_ratio);
      if (v.ok && v.num_inliers > best.num_inliers) {
        best = v;
        best_saved = index;
        best_keyframe = -1;
      }
    };
    std::vector<int> tried_keyframes;
    auto consider_keyframe = [&](int id) {
      if (best.ok || verifications >= options.relocalization_max_verifications) return;
      if (std::find(tried_keyframes.begin(), tried_keyframes.end(), id) != tried_keyframes.end()) return;
      tried_keyframes.push_back(id);
      const Keyframe& k = map.keyframe(id);
      if (k.segment == segment) return;  // provisional frame
      ++verifications;
      const Verification v = Verify(features, StoredView(k), nullptr, 0.0, min_inliers, min_ratio);
      if (v.ok && v.num_inliers > best.num_inliers) {
        best = v;
        best_keyframe = id;
        best_saved = -1;
      }
    };
    // The target first: through its map keyframe when it has one (thinned features: a quarter of the matching
    // cost of the full saved view; absolute mode then refines against the full view, guided, next frame).
    const int target_index = FindSaved(target);
    if (target_index >= 0) {
      const int kf = saved[target_index].keyframe_id;
      if (options.build_map && kf >= 0 && map.Contains(kf)) consider_keyframe(kf);
      else consider_saved(target_index);
    }
    if (!options.build_map) {
      for (int i = 0; i < static_cast<int>(saved.size()) && i < 8; ++i)
        if (i != target_index) consider_saved(i);
    }
    for (const KeyframeCandidate& c : map.QueryAppearance(features.descriptors, options.relocalization_candidates,
                                                           options.relocalization_min_votes))
      consider_keyframe(c.id);
    const std::vector<KeyframeCandidate> near =
        map.QueryNear((predicted * T_base_cam).translation_mm(), 2.0 * options.activation_radius_mm);
    for (std::size_t i = 0; i < near.size() && i < 2; ++i) consider_keyframe(near[i].id);
    if (best_keyframe < 0 && best_saved < 0) return false;

    SE2 fix;
    if (best_saved >= 0) {
      fix = BasePoseFromMatch(saved[best_saved].T_world_base, best.T_stored_cur);
      result->matched_position = saved[best_saved].name;
      best_keyframe = saved[best_saved].keyframe_id;  // for the loop edge when it is in the map
      result->message = "relocalized on saved position '" + saved[best_saved].name + "'";
    } else {
      fix = BasePoseFromMatch(KeyframePose(best_keyframe), best.T_stored_cur);
      result->message = "relocalized on keyframe " + std::to_string(best_keyframe);
    }
    result->matched_keyframe_id = best_keyframe;
    result->num_inliers = best.num_inliers;
    result->residual_mm = best.residual_mm;
    localized = true;
    result->localized = true;
    result->relocalized = true;
    MoveProvisional(fix * predicted.inverse());
    ApplyFix(fix, predicted, T_odom_base, best_keyframe, best.T_stored_cur, features, t_ns, true, result);
    return true;
  }

  bool TryAbsolute(const FrameFeatures& features, const SE2& predicted, const SE2& T_odom_base, TimestampNs t_ns,
                   LoopCloserResult* result) {
    const int index = FindSaved(target);
    if (index < 0) return false;
    const SavedPosition& s = saved[index];
    if (TranslationDistance(predicted, s.T_world_base) > options.activation_radius_mm) return false;
    const SE2 prior = CamPrior(s.T_world_base, predicted);
    const Verification v = Verify(features, saved_features[index], &prior, SearchRadiusMm(), options.min_inliers,
                                  options.min_inlier_ratio);
    if (!v.ok) {
      result->message = "absolute fix on '" + s.name + "' refused: " + v.reason;
      return false;
    }
    const SE2 fix = BasePoseFromMatch(s.T_world_base, v.T_stored_cur);
    if (!WithinGate(fix, predicted)) {
      result->message = "absolute fix on '" + s.name + "' refused: inconsistent with the relative estimate";
      return false;
    }
    const bool entering = !in_absolute;
    result->mode = LocalizationMode::kAbsolute;
    result->matched_position = s.name;
    result->matched_keyframe_id = s.keyframe_id;
    result->num_inliers = v.num_inliers;
    result->residual_mm = v.residual_mm;
    result->message = "absolute fix on '" + s.name + "'";
    ApplyFix(fix, predicted, T_odom_base, s.keyframe_id, v.T_stored_cur, features, t_ns, entering, result);
    return true;
  }

  bool TryLoop(const FrameFeatures& features, const SE2& predicted, const SE2& T_odom_base, TimestampNs t_ns,
               LoopCloserResult* result) {
    const Eigen::Vector2d cam = (predicted * T_base_cam).translation_mm();
    int tried = 0;
    for (const KeyframeCandidate& c : map.QueryNear(cam, std::min(GateTranslationMm(), options.activation_radius_mm) +
                                                             options.keyframe_spacing_mm)) {
      if (IsRecentChain(c.id)) continue;
      if (tried++ >= 2) break;
      const Keyframe& k = map.keyframe(c.id);
      const SE2 T_world_k = KeyframePose(k.id);
      const SE2 prior = CamPrior(T_world_k, predicted);
      const Verification v =
          Verify(features, StoredView(k), &prior, SearchRadiusMm(), options.min_inliers, options.min_inlier_ratio);
      if (!v.ok) continue;
      const SE2 fix = BasePoseFromMatch(T_world_k, v.T_stored_cur);
      if (!WithinGate(fix, predicted)) continue;
      result->matched_keyframe_id = k.id;
      result->num_inliers = v.num_inliers;
      result->residual_mm = v.residual_mm;
      result->message = "loop fix on keyframe " + std::to_string(k.id);
      ApplyFix(fix, predicted, T_odom_base, k.id, v.T_stored_cur, features, t_ns, false, result);
      return true;
    }
    return false;
  }

  // A keyframe's compact features as FrameFeatures for matching, in reused scratch storage.
  const FrameFeatures& StoredView(const Keyframe& k) {
    FrameFeatures& f = stored_scratch;
    f.points_cam_mm.resize(k.size());
    f.keypoints_px.resize(k.size());
    for (std::size_t i = 0; i < k.size(); ++i) {
      f.points_cam_mm[i] = k.points_cam_mm[i].cast<double>();
      f.keypoints_px[i] = cv::KeyPoint(cv::Point2f(k.points_cam_mm[i].x(), k.points_cam_mm[i].y()), 31.0f);
    }
    f.descriptors = k.descriptors;
    return f;
  }

  void StartSegment() {
    segment = next_segment++;
    chain.clear();
    anchor_keyframe = -1;
    travel_since_loop_edge_mm = std::numeric_limits<double>::infinity();
  }

  bool HasReference() const { return !map.empty() || !saved.empty(); }
};

LoopCloser::LoopCloser(const CameraCalibration& calibration, const LoopCloserOptions& options) {
  std::string error;
  if (!calibration.IsValid(&error)) throw std::invalid_argument("LoopCloser: calibration: " + error);
  if (!options.IsValid(&error)) throw std::invalid_argument(error);
  impl_ = std::make_unique<Impl>(calibration, options);
}

LoopCloser::~LoopCloser() = default;
LoopCloser::LoopCloser(LoopCloser&&) noexcept = default;
LoopCloser& LoopCloser::operator=(LoopCloser&&) noexcept = default;

LoopCloserResult LoopCloser::Process(const FrameFeatures& features, const SE2& T_odom_base, TrackStatus status,
                                     TimestampNs t_ns) {
  Impl& s = *impl_;
  const auto start = std::chrono::steady_clock::now();
  if (!T_odom_base.IsFinite()) throw std::invalid_argument("LoopCloser::Process: T_odom_base is not finite");
  LoopCloserResult result;
  ++s.frame_count;
  s.PollGraphJob(&result);

  if (s.odometry_reset_pending) {
    s.odometry_reset_pending = false;
    if (s.have_frame) s.T_world_odom = s.last_T_world_base * T_odom_base.inverse();  // assume no motion meanwhile
    s.StartSegment();
    s.localized = !s.HasReference();
    s.in_absolute = false;
  } else if (s.have_frame && !s.prev_lost && status != TrackStatus::kLost) {
    const double step = TranslationDistance(T_odom_base, s.last_T_odom_base);
    s.travel_since_fix_mm += step;
    s.travel_since_loop_edge_mm += step;
  }
  const bool lost = status == TrackStatus::kLost;
  if (lost && !s.prev_lost && s.have_frame) {
    // The motion during the loss is unknown: a new segment, not localized until a verified match.
    s.StartSegment();
    s.localized = false;
    s.in_absolute = false;
  }

  const SE2 predicted = s.T_world_odom * T_odom_base;
  const SE2 graph_correction = result.correction;  // a solve applied above moved the world estimate by this
  result.T_world_base = predicted;
  result.correction = graph_correction;
  result.localized = s.localized;
  bool absolute = false;
  if (!s.localized) {
    if (s.HasReference()) s.TryRelocalize(features, predicted, T_odom_base, t_ns, &result);
  } else if (!lost) {
    absolute = !s.target.empty() && s.TryAbsolute(features, predicted, T_odom_base, t_ns, &result);
    if (!absolute && s.options.build_map && s.frame_count % s.options.loop_check_interval_frames == 0)
      s.TryLoop(features, predicted, T_odom_base, t_ns, &result);
    if (s.options.build_map && static_cast<int>(features.size()) >= s.options.min_inliers &&
        s.NeedsKeyframe(result.T_world_base))
      s.InsertKeyframe(features, result.T_world_base, T_odom_base, t_ns);
  }
  s.in_absolute = absolute;
  result.mode = absolute ? LocalizationMode::kAbsolute : LocalizationMode::kRelative;

  s.have_frame = true;
  s.prev_lost = lost;
  // Copy into reused storage (the caller may reuse its buffers for the next frame).
  s.last_features.points_cam_mm.assign(features.points_cam_mm.begin(), features.points_cam_mm.end());
  s.last_features.keypoints_px.assign(features.keypoints_px.begin(), features.keypoints_px.end());
  features.descriptors.copyTo(s.last_features.descriptors);
  s.last_T_odom_base = T_odom_base;
  s.last_T_world_base = result.T_world_base;
  s.last_t_ns = t_ns;
  result.guidance = CurrentGuidance();
  result.process_ms = std::chrono::duration<double, std::milli>(std::chrono::steady_clock::now() - start).count();
  return result;
}

SE2 LoopCloser::SavePosition(const std::string& name) {
  Impl& s = *impl_;
  if (name.empty()) throw std::invalid_argument("LoopCloser::SavePosition: empty name");
  if (!s.have_frame || static_cast<int>(s.last_features.size()) < s.options.min_inliers)
    throw std::logic_error("LoopCloser::SavePosition: no frame with enough features to save '" + name + "'");
  SavedPosition position;
  position.name = name;
  position.T_world_base = s.last_T_world_base;
  position.t_ns = s.last_t_ns;
  position.points_cam_mm.reserve(s.last_features.size());
  for (const Eigen::Vector2d& p : s.last_features.points_cam_mm) position.points_cam_mm.push_back(p.cast<float>());
  position.descriptors = s.last_features.descriptors.clone();
  if (s.options.build_map && s.localized)
    position.keyframe_id = s.InsertKeyframe(s.last_features, s.last_T_world_base, s.last_T_odom_base, s.last_t_ns);
  FrameFeatures expanded = s.last_features;
  const int existing = s.FindSaved(name);
  if (existing >= 0) {
    s.saved[existing] = std::move(position);
    s.saved_features[existing] = std::move(expanded);
    s.saved_segment[existing] = s.segment;
  } else {
    s.saved.push_back(std::move(position));
    s.saved_features.push_back(std::move(expanded));
    s.saved_segment.push_back(s.segment);
  }
  return s.last_T_world_base;
}

void LoopCloser::SetTarget(const std::string& name) {
  if (impl_->FindSaved(name) < 0) throw std::invalid_argument("LoopCloser::SetTarget: no saved position '" + name + "'");
  impl_->target = name;
  impl_->in_absolute = false;
}

void LoopCloser::ClearTarget() {
  impl_->target.clear();
  impl_->in_absolute = false;
}

bool LoopCloser::DeletePosition(const std::string& name) {
  Impl& s = *impl_;
  const int index = s.FindSaved(name);
  if (index < 0) return false;
  s.saved.erase(s.saved.begin() + index);
  s.saved_features.erase(s.saved_features.begin() + index);
  s.saved_segment.erase(s.saved_segment.begin() + index);
  if (s.target == name) ClearTarget();
  return true;
}

void LoopCloser::ResetOdometry() { impl_->odometry_reset_pending = true; }

void LoopCloser::Rezero() {
  Impl& s = *impl_;
  // New world and new odometry frame: both have the last processed base pose at their origin.
  const SE2 T_newworld_oldworld = s.have_frame ? s.last_T_world_base.inverse() : SE2();
  // A solve in flight was set up in the old world frame: its result is moved into the new one when applied.
  if (s.job) {
    s.job->T_newworld_solveworld = T_newworld_oldworld * s.job->T_newworld_solveworld;
    s.job->rezeroed = true;
  }
  const SE2 T_newodom_oldodom = s.have_frame ? s.last_T_odom_base.inverse() : SE2();
  s.FlushPending();
  for (const Keyframe& k : s.map.keyframes()) s.map.SetPose(k.id, T_newworld_oldworld * k.T_world_base);
  for (SavedPosition& p : s.saved) p.T_world_base = T_newworld_oldworld * p.T_world_base;
  for (Impl::ChainNode& node : s.chain) node.T_odom_base = T_newodom_oldodom * node.T_odom_base;
  s.T_world_odom = T_newworld_oldworld * s.T_world_odom * T_newodom_oldodom.inverse();
  s.last_T_world_base = SE2();
  s.last_T_odom_base = SE2();
}

void LoopCloser::Clear() {
  Impl& s = *impl_;
  s.DropGraphJob();
  s.map = KeyframeMap(s.options.map, s.T_base_cam);
  s.edges.clear();
  s.saved.clear();
  s.saved_features.clear();
  s.saved_segment.clear();
  s.target.clear();
  s.T_world_odom = SE2();
  s.localized = true;
  s.in_absolute = false;
  s.StartSegment();
  s.travel_since_fix_mm = 0.0;
}

const std::vector<SavedPosition>& LoopCloser::saved_positions() const { return impl_->saved; }

const SavedPosition* LoopCloser::FindPosition(const std::string& name) const {
  const int index = impl_->FindSaved(name);
  return index < 0 ? nullptr : &impl_->saved[index];
}

const std::string& LoopCloser::target() const { return impl_->target; }
const KeyframeMap& LoopCloser::map() const { return impl_->map; }
const LoopCloserOptions& LoopCloser::options() const { return impl_->options; }
int LoopCloser::num_optimizations() const { return impl_->num_optimizations; }
const std::string& LoopCloser::calibration_fingerprint() const { return impl_->fingerprint; }

Guidance LoopCloser::CurrentGuidance() const {
  const Impl& s = *impl_;
  const int index = s.FindSaved(s.target);
  if (index < 0 || !s.have_frame) return Guidance();
  return ComputeGuidance(s.last_T_world_base, s.saved[index].T_world_base, s.calibration.isocentre_in_base_mm,
                         s.options.guidance, s.target);
}

PointsFileContents LoopCloser::Snapshot() const {
  const Impl& s = *impl_;
  PointsFileContents contents;
  contents.calibration_fingerprint = s.fingerprint;
  contents.saved_positions = s.saved;
  contents.keyframes = s.map.keyframes();
  for (std::size_t i = s.pending_next; i < s.pending_poses.size() && i < contents.keyframes.size(); ++i)
    contents.keyframes[i].T_world_base = s.pending_poses[i];  // solved poses not yet written into the map
  contents.edges = s.edges;
  contents.active_target = s.target;
  contents.next_segment = s.next_segment;
  return contents;
}

void LoopCloser::Restore(const PointsFileContents& contents) {
  Impl& s = *impl_;
  KeyframeMap map(s.options.map, s.T_base_cam);
  for (const Keyframe& k : contents.keyframes) map.Add(k);
  for (const PoseGraphEdge& e : contents.edges)
    if (!map.Contains(e.from_id) || !map.Contains(e.to_id))
      throw std::invalid_argument("LoopCloser::Restore: edge joins unknown keyframes");
  for (const SavedPosition& p : contents.saved_positions) {
    if (p.keyframe_id >= 0 && !map.Contains(p.keyframe_id))
      throw std::invalid_argument("LoopCloser::Restore: saved position '" + p.name + "' names an unknown keyframe");
    if (p.descriptors.rows != static_cast<int>(p.points_cam_mm.size()))
      throw std::invalid_argument("LoopCloser::Restore: saved position '" + p.name + "' has inconsistent features");
  }
  bool target_found = contents.active_target.empty();
  for (const SavedPosition& p : contents.saved_positions) target_found |= p.name == contents.active_target;
  if (!target_found) throw std::invalid_argument("LoopCloser::Restore: unknown active target");
  s.DropGraphJob();
  s.map = std::move(map);
  s.edges = contents.edges;
  s.saved = contents.saved_positions;
  s.saved_features.clear();
  s.saved_segment.assign(s.saved.size(), -1);
  for (const SavedPosition& p : s.saved) s.saved_features.push_back(ToFrameFeatures(p.points_cam_mm, p.descriptors));
  s.target = contents.active_target;
  s.next_segment = std::max(contents.next_segment, 0);
  for (const Keyframe& k : s.map.keyframes()) s.next_segment = std::max(s.next_segment, k.segment + 1);
  s.StartSegment();
  s.T_world_odom = SE2();
  s.localized = !s.HasReference();
  s.in_absolute = false;
  s.travel_since_fix_mm = 0.0;
}

void LoopCloser::SaveToFile(const std::string& path) const { WritePointsFile(path, Snapshot()); }

void LoopCloser::LoadFromFile(const std::string& path) { Restore(ReadPointsFile(path, impl_->fingerprint)); }

}  // namespace optix
