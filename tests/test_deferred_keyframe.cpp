// FrameTracker's deferred keyframe switch (FrameTrackerOptions::deferred_keyframe_frames, keyframe_worker; issue 8):
// the results do not depend on whether the switch work runs on the worker thread, and the switch step that the
// chain accumulates (the candidate's dense level-0 refinement against the old keyframe) is as accurate as the
// frame-pair refinement (0.02 px / 0.002 deg) from the first keyframe, and as accurate as a synchronous switch's
// after it.
#include "optix/frame_tracker.hpp"
#include "sim_test_cameras.hpp"
#include "sim_test_sequences.hpp"
#include "track_result_checks.hpp"

#include <catch2/catch.hpp>
#include <opencv2/core.hpp>

#include <algorithm>
#include <cmath>
#include <utility>
#include <vector>

using namespace optix;

namespace {

// A clean terrazzo sequence at 4 mm and 0.3 deg a frame (keyframe switches inside the run) and its true poses.
struct Sequence {
  CameraCalibration calib = sim::testing::TrackerTestCamera(0.7);
  std::vector<cv::Mat> frames;
  std::vector<SE2> T_world_cam;
};

Sequence Render(int num_frames) {
  Sequence s;
  sim::testing::SteppedSequence rendered = sim::testing::RenderSteppedTerrazzo(s.calib, num_frames);
  s.frames = std::move(rendered.frames);
  s.T_world_cam = std::move(rendered.T_world_cam);
  return s;
}

TimestampNs FrameTime(int k) { return static_cast<TimestampNs>(k * 33333333LL); }

}  // namespace

TEST_CASE("Deferred keyframe switch: the same results with the switch work on the worker thread or inline",
          "[frame_tracker][deferred_keyframe]") {
  const Sequence s = Render(48);
  FrameTrackerOptions inline_options;
  inline_options.deferred_keyframe_frames = 2;
  inline_options.keyframe_worker = false;
  FrameTrackerOptions worker_options = inline_options;
  worker_options.keyframe_worker = true;
  FrameTracker inline_tracker(s.calib, inline_options), worker_tracker(s.calib, worker_options);
  int adopted = 0;
  for (std::size_t k = 0; k < s.frames.size(); ++k) {
    const TrackResult e = inline_tracker.Track(s.frames[k], FrameTime(static_cast<int>(k)));
    const TrackResult r = worker_tracker.Track(s.frames[k], FrameTime(static_cast<int>(k)));
    INFO("frame " << k << ": " << TrackPathName(e.timing.path) << " " << TrackStatusName(e.status) << " " << e.reason);
    CHECK(e.status == TrackStatus::kOk);
    testing::CheckSameFrameMotion(r, e);
    CHECK(r.T_key_cur.x_mm() == e.T_key_cur.x_mm());
    CHECK(r.T_key_cur.y_mm() == e.T_key_cur.y_mm());
    CHECK(r.T_key_cur.yaw_rad() == e.T_key_cur.yaw_rad());
    CHECK(r.floor_distance_mm == e.floor_distance_mm);
    CHECK(r.floor_normal_cam == e.floor_normal_cam);
    CHECK(r.num_inliers == e.num_inliers);
    CHECK(r.photometric_rms == e.photometric_rms);
    CHECK(e.timing.keyframe_worker_cpu_ms == 0.0);
    // A deferred switch is adopted on a direct frame (a synchronous one switches on a feature frame).
    if (e.keyframe_changed && e.timing.path == TrackPath::kDirect) {
      ++adopted;
      CHECK(r.timing.keyframe_worker_cpu_ms > 0.0);
    }
  }
  CHECK(adopted >= 1);
}

TEST_CASE("Deferred keyframe switch: adopted switch steps as accurate as a frame pair / a synchronous switch",
          "[frame_tracker][deferred_keyframe][accuracy]") {
  const Sequence s = Render(48);
  FrameTrackerOptions deferred_options;
  deferred_options.deferred_keyframe_frames = 2;
  FrameTrackerOptions sync_options;
  sync_options.deferred_keyframe_frames = 0;
  const int L = deferred_options.deferred_keyframe_frames;
  FrameTracker tracker(s.calib, deferred_options), sync_tracker(s.calib, sync_options);
  const double mm_per_px = tracker.mm_per_px();
  SE2 T_world_est = s.T_world_cam[0], T_world_sync = s.T_world_cam[0];
  int keyframe = 0;  // frame index of the current keyframe
  SE2 T_key_prev;    // the previous frame in the current keyframe
  int adopted = 0, sync_switches = 0, sync_keyframe = 0;
  double worst_px = 0.0, worst_deg = 0.0, sync_worst_px = 0.0, sync_worst_deg = 0.0;
  for (int k = 0; k < static_cast<int>(s.frames.size()); ++k) {
    const TrackResult r = tracker.Track(s.frames[static_cast<std::size_t>(k)], FrameTime(k));
    const TrackResult q = sync_tracker.Track(s.frames[static_cast<std::size_t>(k)], FrameTime(k));
    INFO("frame " << k << ": " << TrackPathName(r.timing.path) << " " << TrackStatusName(r.status) << " " << r.reason);
    REQUIRE(r.status == TrackStatus::kOk);
    REQUIRE(q.status != TrackStatus::kLost);
    if (k > 0) {
      T_world_est = T_world_est * r.T_prev_cur;
      T_world_sync = T_world_sync * q.T_prev_cur;
    }
    if (q.keyframe_changed && k > 0) {
      const SE2 truth = s.T_world_cam[static_cast<std::size_t>(sync_keyframe)].inverse() *
                        s.T_world_cam[static_cast<std::size_t>(k)];
      const SE2 error = truth.inverse() * q.T_key_cur;
      WARN("synchronous switch " << sync_keyframe << " -> " << k << ": " << error.translation_mm().norm() / mm_per_px
                                  << " px, " << error.yaw_deg() << " deg");
      sync_worst_px = std::max(sync_worst_px, error.translation_mm().norm() / mm_per_px);
      sync_worst_deg = std::max(sync_worst_deg, std::abs(error.yaw_deg()));
      sync_keyframe = k;
      ++sync_switches;
    }
    if (r.keyframe_changed && r.timing.path == TrackPath::kDirect) {
      // Adopted here: the candidate (L frames back) became the keyframe. The step between the keyframes, as the
      // tracker measured it: this frame in the old keyframe (direct) composed with its re-expression in the new one.
      const SE2 T_old_cur = T_key_prev * r.T_prev_cur;
      const SE2 T_old_new = T_old_cur * r.T_key_cur.inverse();
      const int candidate = k - L;
      const SE2 truth = s.T_world_cam[static_cast<std::size_t>(keyframe)].inverse() *
                        s.T_world_cam[static_cast<std::size_t>(candidate)];
      const SE2 error = truth.inverse() * T_old_new;
      WARN("deferred switch " << keyframe << " -> " << candidate << ": " << error.translation_mm().norm() / mm_per_px
                               << " px, " << error.yaw_deg() << " deg");
      if (keyframe == 0) {
        // From the first keyframe: a frame pair measured by the dense refinement, as in the pair test.
        CHECK(error.translation_mm().norm() / mm_per_px < 0.02);
        CHECK(std::abs(error.yaw_deg()) < 0.002);
      }
      worst_px = std::max(worst_px, error.translation_mm().norm() / mm_per_px);
      worst_deg = std::max(worst_deg, std::abs(error.yaw_deg()));
      keyframe = candidate;
      ++adopted;
    } else if (r.keyframe_changed) {
      keyframe = k;  // the first keyframe or a synchronous switch
    }
    T_key_prev = r.T_key_cur;
  }
  CHECK(adopted >= 1);
  CHECK(sync_switches >= 1);
  // End to end: the deferred run's pose error stays at the synchronous run's level.
  const SE2 T_world_last = s.T_world_cam.back();
  const double error_px = (T_world_last.inverse() * T_world_est).translation_mm().norm() / mm_per_px;
  const double sync_error_px = (T_world_last.inverse() * T_world_sync).translation_mm().norm() / mm_per_px;
  WARN("final error deferred " << error_px << " px, synchronous " << sync_error_px << " px; " << adopted
                               << " adopted switches, " << sync_switches << " synchronous");
  // Later switches carry the keyframe tilt chain's error (after the first switch, ~0.01 deg of yaw at this
  // field of view), as the synchronous switches do on the same frames: the same order of magnitude.
  CHECK(worst_px < 2.0 * sync_worst_px + 0.01);
  CHECK(worst_deg < 2.0 * sync_worst_deg + 0.001);
  CHECK(error_px < 2.0 * sync_error_px + 0.02);
}

TEST_CASE("Deferred keyframe switch: a candidate failing a switch frame's checks is dropped, the switch made "
          "synchronously",
          "[frame_tracker][deferred_keyframe]") {
  // max_ok_residual_px below any feature fit's residual (~0.1-0.3 px): every feature frame is degraded ("high
  // residual"), so every deferred candidate's job fails JobAcceptable's residual check, while the direct frames
  // (no features) are measured as without it. The documented fallback: the frame that would adopt the candidate
  // runs the feature path and switches there; no candidate is adopted. The synchronous run (deferred 0, same
  // options) switches on the candidate frame itself; both runs are the same frame for frame until then.
  const Sequence s = Render(48);
  FrameTrackerOptions failing_options;
  failing_options.max_ok_residual_px = 1e-3;
  failing_options.deferred_keyframe_frames = 2;
  FrameTrackerOptions sync_options = failing_options;
  sync_options.deferred_keyframe_frames = 0;
  const int L = failing_options.deferred_keyframe_frames;
  FrameTracker tracker(s.calib, failing_options), sync_tracker(s.calib, sync_options);
  const double mm_per_px = tracker.mm_per_px();
  std::vector<TrackResult> deferred, sync;
  SE2 T_world_est = s.T_world_cam[0], T_world_sync = s.T_world_cam[0];
  for (int k = 0; k < static_cast<int>(s.frames.size()); ++k) {
    deferred.push_back(tracker.Track(s.frames[static_cast<std::size_t>(k)], FrameTime(k)));
    sync.push_back(sync_tracker.Track(s.frames[static_cast<std::size_t>(k)], FrameTime(k)));
    const TrackResult& r = deferred.back();
    INFO("frame " << k << ": " << TrackPathName(r.timing.path) << " " << TrackStatusName(r.status) << " " << r.reason);
    REQUIRE(r.status != TrackStatus::kLost);
    // No candidate is adopted: every switch after the first keyframe is made on the feature path.
    if (k > 0 && r.keyframe_changed) CHECK(r.timing.path == TrackPath::kFeatures);
    if (k > 0) {
      T_world_est = T_world_est * r.T_prev_cur;
      T_world_sync = T_world_sync * sync.back().T_prev_cur;
    }
  }
  // The first synchronous switch on a frame the direct path would have measured (its predecessors direct): there
  // the deferred run made that frame its candidate.
  int candidate = -1;
  for (int k = 2; k < static_cast<int>(sync.size()) - L && candidate < 0; ++k) {
    const std::size_t i = static_cast<std::size_t>(k);
    if (sync[i].keyframe_changed && sync[i - 1].timing.path == TrackPath::kDirect) candidate = k;
  }
  REQUIRE(candidate > 0);
  INFO("candidate frame " << candidate);
  for (int k = 0; k < candidate; ++k) {
    INFO("frame " << k);
    testing::CheckSameFrameMotion(deferred[static_cast<std::size_t>(k)], sync[static_cast<std::size_t>(k)]);
  }
  // The candidate and the frames after it, up to the adoption, are direct frames on the old keyframe.
  for (int k = candidate; k < candidate + L; ++k) {
    INFO("frame " << k);
    CHECK(deferred[static_cast<std::size_t>(k)].timing.path == TrackPath::kDirect);
    CHECK(deferred[static_cast<std::size_t>(k)].status == TrackStatus::kOk);
    CHECK_FALSE(deferred[static_cast<std::size_t>(k)].keyframe_changed);
  }
  // The frame that would adopt it switches synchronously on the feature path instead.
  const TrackResult& fallback = deferred[static_cast<std::size_t>(candidate + L)];
  CHECK(fallback.timing.path == TrackPath::kFeatures);
  CHECK(fallback.keyframe_changed);
  CHECK(fallback.num_features > 0);
  // And the poses stay as right as the synchronous run's (the fallback's switch step measured as a synchronous
  // switch's, two frames later).
  const double error_px = (s.T_world_cam.back().inverse() * T_world_est).translation_mm().norm() / mm_per_px;
  const double sync_error_px = (s.T_world_cam.back().inverse() * T_world_sync).translation_mm().norm() / mm_per_px;
  WARN("candidate " << candidate << ", final error with every candidate dropped " << error_px << " px, synchronous "
                    << sync_error_px << " px");
  CHECK(error_px < 2.0 * sync_error_px + 0.02);
}
