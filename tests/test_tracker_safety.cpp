// FrameTracker safety (issue 9): a frame reported ok never carries a wrong motion. Seeded simulator sequences with
// sudden jumps (skipped frames, kidnapping), abrupt velocity changes, large image-fixed occlusion, blur bursts,
// blank and saturated frames and low-contrast texture, at three image sizes; every ok frame's T_prev_cur is
// compared with the truth. Also counts the ok frames, so a fix cannot pass by giving up on good frames.
#include "optix/frame_tracker.hpp"
#include "optix/sim/floor_texture.hpp"
#include "optix/sim/renderer.hpp"

#include <catch2/catch.hpp>

#include <opencv2/imgproc.hpp>

#include <algorithm>
#include <cmath>
#include <cstdio>
#include <random>
#include <string>
#include <vector>

using namespace optix;

namespace {

// Camera of a size: the lens of tests/test_frame_tracker.cpp at 644x482, the C-API test scene's at 320x240 and
// the soak benchmark's at 160x120 (both 0.85 mm per px).
CameraCalibration SafetyCamera(int width) {
  CameraCalibration c;
  c.floor_distance_mm = 170.0;
  if (width == 644) {
    c.image_width = 644;
    c.image_height = 482;
    c.camera_matrix << 361.2, 0.0, 333.3, 0.0, 362.3, 219.5, 0.0, 0.0, 1.0;
    c.distortion_coefficients = {-0.30, 0.12, 0.0008, -0.0004, -0.02};
  } else {
    c.image_width = width;
    c.image_height = width * 3 / 4;
    c.camera_matrix << 200.0, 0.0, width / 2.0, 0.0, 200.0, c.image_height / 2.0, 0.0, 0.0, 1.0;
    c.distortion_coefficients = {-0.05, 0.01, 0.0, 0.0, 0.0};
  }
  return c;
}

// What happens to one frame of a sequence.
enum class Event { kNone, kSkip, kKidnap, kVelocityChange, kOcclusion, kBlur, kBlank, kSaturated, kLowContrast };
const char* EventName(Event e) {
  switch (e) {
    case Event::kNone: return "none";
    case Event::kSkip: return "skip";
    case Event::kKidnap: return "kidnap";
    case Event::kVelocityChange: return "velocity";
    case Event::kOcclusion: return "occlusion";
    case Event::kBlur: return "blur";
    case Event::kBlank: return "blank";
    case Event::kSaturated: return "saturated";
    case Event::kLowContrast: return "low-contrast";
  }
  return "?";
}

struct SafetyStats {
  int frames = 0, ok = 0, degraded = 0, lost = 0;
  int ok_clean = 0, clean = 0;  // frames without any event in the last 3 frames
  int violations = 0;
  double worst_excess_mm = 0.0, worst_excess_deg = 0.0;
  std::string first_violation;
  double tol_mm = 0.0, tol_deg = 0.0;
};

// Tolerance of an ok frame's step against the truth: translation max(0.5 mm, 1.25 px) + 1 % of the step, yaw
// max(0.1 deg, the angle that moves the view's corner by 1.25 px). Measured worst ok step (docs/reliability.md):
// 0.92 px at 160x120, 0.35 px at 320x240, 0.11 px at 644x482 (first frames of a sequence aside).
constexpr double kTolMm = 0.5, kTolPx = 1.25, kTolFraction = 0.01, kTolDeg = 0.1;
struct Tolerance {
  double mm, deg;
};
Tolerance TrackerTolerance(const FrameTracker& tracker) {
  const double half_diagonal_px = 0.5 * std::hypot(tracker.valid_mask().cols, tracker.valid_mask().rows);
  return {std::max(kTolMm, kTolPx * tracker.mm_per_px()), std::max(kTolDeg, RadToDeg(kTolPx / half_diagonal_px))};
}

// Runs one seeded sequence of `frames` frames at `width` and checks every ok frame.
SafetyStats RunSequence(int width, int frames, std::uint64_t seed) {
  const CameraCalibration calib = SafetyCamera(width);
  sim::TextureOptions texture_options;
  texture_options.kind = sim::TextureKind::kTerrazzo;
  texture_options.seed = seed;
  // Texels of a third of a pixel's footprint (the tile generation dominates the run time otherwise).
  texture_options.texel_mm = (width == 644 ? 0.45 : 0.8) / 3.0;
  const auto texture = sim::MakeFloorTexture(texture_options);
  texture_options.kind = sim::TextureKind::kEpoxyFlake;  // the occluder: a textured sheet fixed in the image
  texture_options.seed = seed + 100;
  const auto occluder_texture = sim::MakeFloorTexture(texture_options);
  sim::RenderOptions render;
  render.supersampling = 1;
  render.max_time_samples = 1;
  const cv::Mat occluder = sim::RenderFrame(*occluder_texture, calib, SE2(), SE2(), render, seed + 7);

  FrameTracker tracker(calib, FrameTrackerOptions());
  const Tolerance tol = TrackerTolerance(tracker);
  std::mt19937_64 rng(seed);
  SafetyStats stats;
  stats.tol_mm = tol.mm;
  stats.tol_deg = tol.deg;
  std::uniform_real_distribution<double> unit(0.0, 1.0);
  auto sym = [&]() { return 2.0 * unit(rng) - 1.0; };
  auto sign = [&]() { return unit(rng) < 0.5 ? -1.0 : 1.0; };
  // Per-frame velocity (mm, deg per frame nominal interval); up to ~90 mm/s and 9 deg/s at 30 fps.
  auto random_velocity = [&]() { return SE2(3.0 * sym(), 3.0 * sym(), DegToRad(0.3 * sym())); };
  SE2 velocity = random_velocity();
  SE2 T_world_cam(1000.0 * sym(), 1000.0 * sym(), kPi * sym());
  SE2 T_world_prev = T_world_cam;  // truth at the previous non-lost frame
  TimestampNs t_ns = 0;
  constexpr TimestampNs kFrameNs = 33333333;
  int burst_left = 0, since_event = 100;
  Event burst = Event::kNone;
  double occluded_fraction = 0.0, blur_sigma = 0.0;
  int occluded_side = 0;
  for (int k = 0; k < frames; ++k) {
    Event event = Event::kNone;
    if (burst_left > 0) {
      event = burst;
      --burst_left;
    } else if (k >= 8 && unit(rng) < 0.12) {
      event = static_cast<Event>(1 + static_cast<int>(unit(rng) * 8.0) % 8);
      burst = event;
      burst_left = 0;
      if (event == Event::kOcclusion || event == Event::kBlur || event == Event::kLowContrast)
        burst_left = 1 + static_cast<int>(unit(rng) * 5.0);
      if (event == Event::kBlank || event == Event::kSaturated) burst_left = static_cast<int>(unit(rng) * 3.0);
      occluded_fraction = 0.3 + 0.4 * unit(rng);
      occluded_side = static_cast<int>(unit(rng) * 4.0) % 4;
      blur_sigma = 1.0 + 2.0 * unit(rng);
    }
    // Truth motion of this frame.
    TimestampNs dt_ns = kFrameNs;
    if (event == Event::kSkip && burst_left == 0) {
      const int skipped = 2 + static_cast<int>(unit(rng) * 5.0);
      T_world_cam = T_world_cam * SE2::Exp(static_cast<double>(skipped) * velocity.Log());
      dt_ns = kFrameNs * (skipped + 1);
    } else if (event == Event::kKidnap) {
      const double d_mm = 5.0 + 45.0 * unit(rng), a = kPi * sym();
      T_world_cam = T_world_cam * SE2(d_mm * std::cos(a), d_mm * std::sin(a), sign() * DegToRad(1.0 + 9.0 * unit(rng)));
    } else if (event == Event::kVelocityChange) {
      velocity = random_velocity();
    }
    T_world_cam = T_world_cam * velocity;
    t_ns += dt_ns;

    cv::Mat frame = sim::RenderFrame(*texture, calib, T_world_cam, T_world_cam, render, seed * 1000 + k);
    switch (event) {
      case Event::kOcclusion: {
        const int w = frame.cols, h = frame.rows;
        const int ow = static_cast<int>(occluded_fraction * w), oh = static_cast<int>(occluded_fraction * h);
        const cv::Rect rect = occluded_side == 0   ? cv::Rect(0, 0, ow, h)
                              : occluded_side == 1 ? cv::Rect(w - ow, 0, ow, h)
                              : occluded_side == 2 ? cv::Rect(0, 0, w, oh)
                                                   : cv::Rect(0, h - oh, w, oh);
        occluder(rect).copyTo(frame(rect));
        break;
      }
      case Event::kBlur: cv::GaussianBlur(frame, frame, cv::Size(), blur_sigma); break;
      case Event::kBlank: frame.setTo(cv::Scalar(unit(rng) < 0.5 ? 0 : 128)); break;
      case Event::kSaturated: frame.setTo(cv::Scalar(255)); break;
      case Event::kLowContrast: {
        const double mean = cv::mean(frame)[0];
        frame.convertTo(frame, CV_8U, 0.12, 0.88 * mean);
        break;
      }
      default: break;
    }
    since_event = event == Event::kNone ? since_event + 1 : 0;

    const TrackResult r = tracker.Track(frame, t_ns);
    ++stats.frames;
    const bool clean = since_event >= 3;
    stats.clean += clean ? 1 : 0;
    if (r.status == TrackStatus::kLost) {
      ++stats.lost;
      continue;
    }
    const SE2 truth_step = T_world_prev.inverse() * T_world_cam;
    T_world_prev = T_world_cam;
    if (r.status == TrackStatus::kDegraded) {
      ++stats.degraded;
      continue;
    }
    ++stats.ok;
    stats.ok_clean += clean ? 1 : 0;
    if (r.keyframe_changed && r.T_prev_cur.translation_mm().norm() == 0.0 && k == 0) continue;  // first keyframe
    const SE2 error = truth_step.inverse() * r.T_prev_cur;
    const double tol_mm = tol.mm + kTolFraction * truth_step.translation_mm().norm();
    const double excess_mm = error.translation_mm().norm() - tol_mm;
    const double excess_deg = std::abs(error.yaw_deg()) - tol.deg;
    if (excess_mm > 0.0 || excess_deg > 0.0) {
      ++stats.violations;
      stats.worst_excess_mm = std::max(stats.worst_excess_mm, excess_mm);
      stats.worst_excess_deg = std::max(stats.worst_excess_deg, excess_deg);
      char line[400];
      std::snprintf(line, sizeof line,
                    "%dx%d seed %llu frame %d (%s): ok via %s, step (%.2f, %.2f) mm %.2f deg, truth (%.2f, %.2f) mm "
                    "%.2f deg, inliers %d, rms %.1f",
                    calib.image_width, calib.image_height, static_cast<unsigned long long>(seed), k,
                    EventName(event), TrackPathName(r.timing.path), r.T_prev_cur.x_mm(), r.T_prev_cur.y_mm(),
                    r.T_prev_cur.yaw_deg(), truth_step.x_mm(), truth_step.y_mm(), truth_step.yaw_deg(),
                    r.num_inliers, r.photometric_rms);
      if (stats.first_violation.empty()) stats.first_violation = line;
      WARN(line);
    }
  }
  return stats;
}

// known_violations: frames known to stay wrong (listed where CheckSize is called); the count may only shrink.
void CheckSize(int width, int frames, const std::vector<std::uint64_t>& seeds, int known_violations = 0) {
  SafetyStats total;
  for (std::uint64_t seed : seeds) {
    const SafetyStats s = RunSequence(width, frames, seed);
    total.frames += s.frames;
    total.ok += s.ok;
    total.degraded += s.degraded;
    total.lost += s.lost;
    total.ok_clean += s.ok_clean;
    total.clean += s.clean;
    total.violations += s.violations;
    total.worst_excess_mm = std::max(total.worst_excess_mm, s.worst_excess_mm);
    total.worst_excess_deg = std::max(total.worst_excess_deg, s.worst_excess_deg);
    if (total.first_violation.empty()) total.first_violation = s.first_violation;
    total.tol_mm = s.tol_mm;
    total.tol_deg = s.tol_deg;
  }
  WARN("width " << width << " (tolerance " << total.tol_mm << " mm + 1 %, " << total.tol_deg << " deg): " << total.frames << " frames, ok " << total.ok << ", degraded " << total.degraded
                << ", lost " << total.lost << "; ok on undisturbed frames " << total.ok_clean << " / "
                << total.clean << "; confident wrong steps " << total.violations);
  INFO("first: " << total.first_violation);
  CHECK(total.violations <= known_violations);
  // The checks must not give up on good frames: nearly all undisturbed frames stay ok.
  CHECK(total.ok_clean >= 0.8 * total.clean);
}

}  // namespace

TEST_CASE("No confident wrong pose at 160x120", "[tracker_safety]") { CheckSize(160, 150, {11, 12, 13, 14}); }
TEST_CASE("No confident wrong pose at 320x240", "[tracker_safety]") { CheckSize(320, 120, {21, 22, 23}); }
// Seed 31 frames 9-10 (a textured sheet fixed in the image over ~30 % of the view, also in the keyframe made on
// frame 8) were ok via the direct path with 2.4 / 1.7 px errors until the residual-shift consistency check
// (alignment_checks.hpp): the sheet matches at no image motion, the floor at the camera's, and the alignment
// settles between them with both still correlating.
TEST_CASE("No confident wrong pose at 644x482", "[tracker_safety]") { CheckSize(644, 60, {31, 32}); }

TEST_CASE("A jump of ten steps in the C-API test scene is not a confident small step", "[tracker_safety]") {
  // tests/c_api_test_scene.cpp: 2 mm, 0.5 mm, 0.25 deg per frame; frames 0..10 tracked, then frame 20 (a jump of
  // 20.6 mm / 2.5 deg at the normal frame interval).
  const CameraCalibration calib = SafetyCamera(320);
  sim::TextureOptions texture_options;
  texture_options.kind = sim::TextureKind::kTerrazzo;
  texture_options.seed = 7;
  texture_options.texel_mm = 0.25;
  const auto texture = sim::MakeFloorTexture(texture_options);
  sim::RenderOptions render;
  render.max_time_samples = 1;
  render.supersampling = 2;
  auto pose = [](int k) { return SE2(2.0 * k, 0.5 * k, DegToRad(0.25 * k)); };
  FrameTracker tracker(calib, FrameTrackerOptions());
  const Tolerance tol = TrackerTolerance(tracker);
  std::vector<int> order;
  for (int k = 0; k <= 10; ++k) order.push_back(k);
  order.push_back(20);
  for (int k = 21; k <= 24; ++k) order.push_back(k);
  int previous = -1;
  for (std::size_t i = 0; i < order.size(); ++i) {
    const int k = order[i];
    const cv::Mat frame = sim::RenderFrame(*texture, calib, pose(k), pose(k), render, 1000 + k);
    const TrackResult r = tracker.Track(frame, static_cast<TimestampNs>(i) * 33333333);
    INFO("frame " << k << ": " << TrackStatusName(r.status) << " via " << TrackPathName(r.timing.path) << " "
                  << r.reason << ", step (" << r.T_prev_cur.x_mm() << ", " << r.T_prev_cur.y_mm() << ") mm "
                  << r.T_prev_cur.yaw_deg() << " deg");
    if (previous >= 0 && r.status == TrackStatus::kOk) {
      const SE2 truth = pose(previous).inverse() * pose(k);
      const SE2 error = truth.inverse() * r.T_prev_cur;
      CHECK(error.translation_mm().norm() < tol.mm + kTolFraction * truth.translation_mm().norm());
      CHECK(std::abs(error.yaw_deg()) < tol.deg);
    }
    if (r.status != TrackStatus::kLost) previous = k;
  }
}

// Two motions in one view (issue 9): a textured sheet over part of the view (its edge and texture moving together)
// slides with its own motion (a moving drape, an instrument tray) while the camera moves over the floor. No frame
// may be ok with a wrong step; once the sheet has moved against the floor since the keyframe by more than twice the
// RANSAC threshold, its matches form a second rigid motion and the frame is not ok at all. Run with the full
// tracker and with photometric refinement off (the sheet over 40 % of the view).
namespace {

struct TwoMotionStats {
  int ok = 0, wrong = 0, measurable = 0, measurable_ok = 0, second_motion = 0;
};
TwoMotionStats RunTwoMotions(const FrameTrackerOptions& options, double sheet_fraction, double sheet_speed_mm) {
  const bool photometric = options.photometric_refinement;
  const CameraCalibration calib = SafetyCamera(320);
  sim::TextureOptions texture_options;
  texture_options.kind = sim::TextureKind::kTerrazzo;
  texture_options.seed = 41;
  texture_options.texel_mm = 0.8 / 3.0;
  const auto floor = sim::MakeFloorTexture(texture_options);
  texture_options.kind = sim::TextureKind::kEpoxyFlake;
  texture_options.seed = 141;
  const auto sheet = sim::MakeFloorTexture(texture_options);
  sim::RenderOptions render;
  render.supersampling = 1;
  render.max_time_samples = 1;
  FrameTracker tracker(calib, options);
  const Tolerance tol = TrackerTolerance(tracker);
  // Camera: 1.5 mm, 0.8 mm and 0.1 deg per frame. From frame 10 on the sheet covers the image's right
  // sheet_fraction; its texture is rendered at its own pose, which follows the camera plus sheet_step per frame,
  // so in the image it slides by sheet_step per frame against the floor.
  const SE2 camera_step(1.5, 0.8, DegToRad(0.1)), sheet_step(-sheet_speed_mm, 0.5 * sheet_speed_mm, 0.0);
  SE2 T_world_cam(200.0, -100.0, 0.3), T_world_sheet(5000.0, 0.0, 0.0), T_world_prev = T_world_cam;
  const double threshold_mm = 2.0 * options.ransac_threshold_px * tracker.mm_per_px();
  double sheet_since_key_mm = 0.0;  // the sheet's motion against the floor since the keyframe
  bool sheet_in_key = false;
  double sheet_edge_px = (1.0 - sheet_fraction) * calib.image_width;
  TwoMotionStats stats;
  for (int k = 0; k < 40; ++k) {
    T_world_cam = T_world_cam * camera_step;
    cv::Mat frame = sim::RenderFrame(*floor, calib, T_world_cam, T_world_cam, render, 4100 + k);
    const bool sheet_in_view = k >= 10;
    if (sheet_in_view) {
      T_world_sheet = T_world_sheet * camera_step * sheet_step;
      const cv::Mat sheet_frame = sim::RenderFrame(*sheet, calib, T_world_sheet, T_world_sheet, render, 4200 + k);
      // Its left edge moves with it (the texture's image motion across the view, about mm / 0.85 mm per px).
      const double px_per_mm = calib.camera_matrix(0, 0) / calib.floor_distance_mm;
      if (k > 10) sheet_edge_px -= (camera_step * sheet_step).x_mm() * px_per_mm;
      const int x0 = std::clamp(static_cast<int>(std::lround(sheet_edge_px)), 0, frame.cols - 1);
      const cv::Rect rect(x0, 0, frame.cols - x0, frame.rows);
      sheet_frame(rect).copyTo(frame(rect));
      sheet_since_key_mm += sheet_step.translation_mm().norm();
    }
    const TrackResult r = tracker.Track(frame, static_cast<TimestampNs>(k + 1) * 33333333);
    const SE2 truth = T_world_prev.inverse() * T_world_cam;
    if (r.status != TrackStatus::kLost) T_world_prev = T_world_cam;
    // Two motions are measurable when the keyframe holds the sheet and it has moved since by more than twice the
    // RANSAC threshold.
    const bool measurable = sheet_in_view && sheet_in_key && sheet_since_key_mm > threshold_mm;
    INFO("sheet " << sheet_speed_mm << " mm/frame, photometric " << photometric << ", relative tilt "
                  << options.estimate_relative_tilt << ", frame " << k << ": "
                  << TrackStatusName(r.status) << " via " << TrackPathName(r.timing.path) << " (" << r.reason
                  << "), step (" << r.T_prev_cur.x_mm() << ", " << r.T_prev_cur.y_mm() << ") mm, truth ("
                  << truth.x_mm() << ", " << truth.y_mm() << ") mm, sheet moved " << sheet_since_key_mm
                  << " mm since the keyframe");
    stats.measurable += measurable ? 1 : 0;
    stats.second_motion += r.reason.find("second motion") != std::string::npos ? 1 : 0;
    if (r.keyframe_changed) {
      sheet_since_key_mm = 0.0;
      sheet_in_key = sheet_in_view;
    }
    if (r.status != TrackStatus::kOk || k == 0) continue;
    ++stats.ok;
    const SE2 error = truth.inverse() * r.T_prev_cur;
    const bool bad = error.translation_mm().norm() > tol.mm + kTolFraction * truth.translation_mm().norm() ||
                     std::abs(error.yaw_deg()) > tol.deg;
    CHECK_FALSE(bad);
    stats.wrong += bad ? 1 : 0;
    stats.measurable_ok += measurable ? 1 : 0;
    CHECK_FALSE(measurable);
  }
  WARN("two motions, photometric " << photometric << ", relative tilt " << options.estimate_relative_tilt
                                   << ", sheet over " << 100 * sheet_fraction << " % at "
                                   << sheet_speed_mm << " mm/frame: ok " << stats.ok << ", wrong ok steps "
                                   << stats.wrong << ", frames with measurable two motions " << stats.measurable
                                   << " (ok " << stats.measurable_ok << "), reason 'second motion' "
                                   << stats.second_motion);
  return stats;
}

}  // namespace

TEST_CASE("A textured object moving across the view with its own motion is not a confident pose",
          "[tracker_safety]") {
  int second_motion = 0;
  FrameTrackerOptions full_options;
  for (const double speed_mm : {0.4, 1.2}) {
    const TwoMotionStats full = RunTwoMotions(full_options, 0.5, speed_mm);
    CHECK(full.measurable > 5);
    second_motion += full.second_motion;
  }
  // With the per-frame relative tilt on too: the sheet pulls the homography's perspective row, and before the
  // relative tilt's wobble prior was bounded by the nominal walk (KeyframeTiltChain::BoundedChangeSigma) the rate
  // measured at the switches grew to 4x nominal and the gate passed the pull (a direct frame ok 1.6 mm off).
  full_options.estimate_relative_tilt = !full_options.estimate_relative_tilt;
  for (const double speed_mm : {0.4, 1.2}) CHECK(RunTwoMotions(full_options, 0.5, speed_mm).measurable > 5);
  FrameTrackerOptions feature_options;
  feature_options.photometric_refinement = false;
  const TwoMotionStats features = RunTwoMotions(feature_options, 0.4, 1.2);
  CHECK(features.measurable > 5);
  second_motion += features.second_motion;
  // The feature path names the second motion (other checks, inlier coverage and warp agreement, usually see the
  // sheet too).
  CHECK(second_motion >= 5);
}
