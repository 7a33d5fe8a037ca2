#include "optix/loop_closer.hpp"

#include "loop_test_floor.hpp"

#include <catch2/catch.hpp>

#include <cstdio>
#include <unistd.h>

using namespace optix;

namespace {

double PositionError(const SE2& a, const SE2& b) { return (a.translation_mm() - b.translation_mm()).norm(); }
double YawErrorDeg(const SE2& a, const SE2& b) { return std::abs(RadToDeg(WrapAngleRad(a.yaw_rad() - b.yaw_rad()))); }

// Drives a LoopCloser along a true trajectory with drifting odometry, rendering synthetic views.
class Drive {
 public:
  Drive(const test::SyntheticFloor& floor, LoopCloser* closer, const CameraCalibration& calibration)
      : floor_(&floor), closer_(closer), T_base_cam_(calibration.T_base_cam) {}

  /// Drift of the relative estimate per step: a scale error on translation and a yaw bias.
  double scale_error = 0.002;
  double yaw_bias_rad = DegToRad(0.01);
  double occluded_fraction = 0.0;
  const test::SyntheticFloor* floor_override = nullptr;

  LoopCloserResult Step(const SE2& T_world_base_true, TrackStatus status = TrackStatus::kOk) {
    if (have_ && status != TrackStatus::kLost) {
      SE2 step = truth_.inverse() * T_world_base_true;
      step = SE2(step.translation_mm() * (1.0 + scale_error), step.yaw_rad() + yaw_bias_rad);
      odom_ = odom_ * step;
    }
    if (status != TrackStatus::kLost || !have_) truth_ = T_world_base_true;
    have_ = true;
    const test::SyntheticFloor& floor = floor_override != nullptr ? *floor_override : *floor_;
    FrameFeatures features;
    if (status != TrackStatus::kLost)
      features = floor.View(T_world_base_true * T_base_cam_, seed_++, 0.01, 12, occluded_fraction);
    t_ns_ += 33000000;
    last_ = closer_->Process(features, odom_, status, t_ns_);
    return last_;
  }

  /// Moves in a straight line (in the base frame) in steps of step_mm, calling check after each frame.
  template <typename Check>
  void Line(SE2* truth, const Eigen::Vector2d& delta_base_mm, double step_mm, Check check) {
    const int n = std::max(1, static_cast<int>(std::ceil(delta_base_mm.norm() / step_mm)));
    const SE2 step(delta_base_mm / n, 0.0);
    for (int i = 0; i < n; ++i) {
      *truth = *truth * step;
      check(Step(*truth), *truth);
    }
  }
  void Line(SE2* truth, const Eigen::Vector2d& delta_base_mm, double step_mm = 10.0) {
    Line(truth, delta_base_mm, step_mm, [](const LoopCloserResult&, const SE2&) {});
  }
  void Turn(SE2* truth, double angle_rad, int steps) {
    for (int i = 0; i < steps; ++i) {
      *truth = *truth * SE2(0.0, 0.0, angle_rad / steps);
      Step(*truth);
    }
  }

  /// Restarts the relative estimate at identity (a new process).
  void RestartOdometry() {
    odom_ = SE2();
    have_ = false;
  }

  const LoopCloserResult& last() const { return last_; }
  const SE2& odometry() const { return odom_; }

 private:
  const test::SyntheticFloor* floor_;
  LoopCloser* closer_;
  SE2 T_base_cam_;
  SE2 truth_, odom_;
  bool have_ = false;
  std::uint64_t seed_ = 1000;
  TimestampNs t_ns_ = 0;
  LoopCloserResult last_;
};

CameraCalibration Calibration() {
  CameraCalibration c = test::TestCalibration();
  c.T_base_cam = SE2(0.0, 150.0, 0.0);  // camera 150 mm ahead of the base reference point
  return c;
}

std::string TempPath(const std::string& name) {
  return "/tmp/optix_test_loop_" + std::to_string(::getpid()) + "_" + name;
}

// Drives a 500 mm square counter-clockwise from truth's pose (first frame included), saving "far corner" at the
// third corner; returns that corner's true pose. truth ends back at the start.
SE2 DriveSquareSavingFarCorner(Drive* drive, LoopCloser* closer, SE2* truth) {
  drive->Step(*truth);
  SE2 saved_truth;
  for (int side = 0; side < 4; ++side) {
    drive->Line(truth, Eigen::Vector2d(0.0, 500.0));
    if (side == 1) {
      saved_truth = *truth;
      closer->SavePosition("far corner");
    }
    drive->Turn(truth, kPi / 2, 9);
  }
  return saved_truth;
}

}  // namespace

TEST_CASE("LoopCloser: save, target, absolute mode inside the activation radius, leave", "[loop_closer]") {
  const CameraCalibration calibration = Calibration();
  test::SyntheticFloor floor(21, 700.0);
  for (bool build_map : {false, true}) {
    DYNAMIC_SECTION("build_map " << build_map) {
      LoopCloserOptions options;
      options.build_map = build_map;
      LoopCloser closer(calibration, options);
      Drive drive(floor, &closer, calibration);
      SE2 truth = SE2::FromMmDeg(0.0, 0.0, 0.0);
      drive.Step(truth);
      truth = truth * SE2(40.0, 25.0, DegToRad(5.0));
      drive.Step(truth);
      const SE2 saved_truth = truth;
      const SE2 saved_estimate = closer.SavePosition("A");
      CHECK(PositionError(saved_estimate, drive.last().T_world_base) == 0.0);
      REQUIRE(closer.FindPosition("A") != nullptr);
      CHECK_THROWS_AS(closer.SetTarget("nope"), std::invalid_argument);
      closer.SetTarget("A");
      CHECK(closer.target() == "A");

      // Away 400 mm and back: relative outside the radius, drift accumulates.
      drive.Line(&truth, Eigen::Vector2d(0.0, 400.0), 10.0, [&](const LoopCloserResult& r, const SE2&) {
        if (r.guidance.base_distance_mm > options.activation_radius_mm) {
          CHECK(r.mode == LocalizationMode::kRelative);
        }
        CHECK(r.guidance.has_target);
      });
      const double drift_far = PositionError(drive.last().T_world_base, truth);
      INFO("drift at the far end " << drift_far << " mm");
      CHECK(drift_far > 0.5);
      int absolute_frames = 0;
      double worst_absolute_mm = 0.0, worst_absolute_deg = 0.0;
      drive.Line(&truth, Eigen::Vector2d(0.0, -400.0), 10.0, [&](const LoopCloserResult& r, const SE2& t) {
        if (r.mode == LocalizationMode::kAbsolute) {
          ++absolute_frames;
          // Repositioning: the estimated pose relative to the saved one vs the true relative pose. (The saved
          // pose itself may move in world when the pose graph is optimized.)
          const SE2 saved_now = closer.FindPosition("A")->T_world_base;
          const SE2 estimated_offset = saved_now.inverse() * r.T_world_base;
          const SE2 true_offset = saved_truth.inverse() * t;
          worst_absolute_mm = std::max(worst_absolute_mm, PositionError(estimated_offset, true_offset));
          worst_absolute_deg = std::max(worst_absolute_deg, YawErrorDeg(estimated_offset, true_offset));
          CHECK(r.matched_position == "A");
        }
      });
      // Within 30 mm every frame is absolute (3 frames at 10 mm steps: 20, 10, 0 mm, plus the edge).
      CHECK(absolute_frames >= 3);
      // The saved pose is reproduced: the estimate at the true saved place equals the saved estimate.
      const LoopCloserResult at = drive.last();
      CHECK(at.mode == LocalizationMode::kAbsolute);
      const SE2 saved_now = closer.FindPosition("A")->T_world_base;
      if (!build_map) CHECK(PositionError(saved_now, saved_estimate) == 0.0);
      CHECK(PositionError(at.T_world_base, saved_now) < 0.02);
      CHECK(YawErrorDeg(at.T_world_base, saved_now) < 0.005);
      CHECK(worst_absolute_mm < 0.02);
      CHECK(worst_absolute_deg < 0.005);
      CHECK(at.guidance.on_target);
      CHECK(at.guidance.base_distance_mm < 0.02);

      // Leaving the radius returns to relative, with the accumulated error reset.
      drive.Line(&truth, Eigen::Vector2d(-60.0, 0.0), 10.0);
      CHECK(drive.last().mode == LocalizationMode::kRelative);
      CHECK(drive.last().guidance.base_distance_mm > options.activation_radius_mm);
      const SE2 expected = closer.FindPosition("A")->T_world_base * saved_truth.inverse() * truth;
      CHECK(PositionError(drive.last().T_world_base, expected) < 0.5);

      closer.ClearTarget();
      CHECK_FALSE(drive.Step(truth).guidance.has_target);
      CHECK(closer.DeletePosition("A"));
      CHECK_FALSE(closer.DeletePosition("A"));
    }
  }
}

TEST_CASE("LoopCloser: a 30 % occluded view still closes, a different floor never does", "[loop_closer]") {
  const CameraCalibration calibration = Calibration();
  test::SyntheticFloor floor(22, 400.0);
  test::SyntheticFloor other_floor(23, 400.0);
  for (int variant = 0; variant < 2; ++variant) {
    DYNAMIC_SECTION((variant == 0 ? "occluded" : "other floor")) {
      LoopCloser closer(calibration, LoopCloserOptions());
      Drive drive(floor, &closer, calibration);
      SE2 truth;
      drive.Step(truth);
      closer.SavePosition("A");
      closer.SetTarget("A");
      drive.Line(&truth, Eigen::Vector2d(200.0, 0.0));
      if (variant == 0) drive.occluded_fraction = 0.3;
      else drive.floor_override = &other_floor;
      int absolute = 0;
      drive.Line(&truth, Eigen::Vector2d(-200.0, 0.0), 10.0, [&](const LoopCloserResult& r, const SE2&) {
        if (r.mode == LocalizationMode::kAbsolute) ++absolute;
        CHECK_FALSE(r.relocalized);
      });
      if (variant == 0) {
        CHECK(absolute >= 3);
        CHECK(drive.last().mode == LocalizationMode::kAbsolute);
        CHECK(drive.last().guidance.base_distance_mm < 0.05);
      } else {
        CHECK(absolute == 0);
        CHECK(drive.last().message.find("refused") != std::string::npos);
      }
    }
  }
}

TEST_CASE("LoopCloser: relocalization after a loss with a jump, and no false relocalization", "[loop_closer]") {
  const CameraCalibration calibration = Calibration();
  test::SyntheticFloor floor(24, 800.0);
  test::SyntheticFloor other_floor(25, 800.0);
  LoopCloser closer(calibration, LoopCloserOptions());
  Drive drive(floor, &closer, calibration);
  drive.scale_error = 0.0;
  drive.yaw_bias_rad = 0.0;  // exact odometry: the map is exact, so errors measure the relocalization
  SE2 truth;
  drive.Step(truth);
  drive.Line(&truth, Eigen::Vector2d(0.0, 500.0));
  drive.Line(&truth, Eigen::Vector2d(300.0, 0.0));
  REQUIRE(closer.map().size() > 20);
  CHECK(drive.last().localized);

  // Lost for 5 frames while the base is pushed 250 mm back along the mapped path and turned.
  for (int i = 0; i < 5; ++i) {
    const LoopCloserResult r = drive.Step(truth, TrackStatus::kLost);
    CHECK_FALSE(r.localized);
  }
  // First over a floor that is not mapped (another texture): must not relocalize.
  drive.floor_override = &other_floor;
  SE2 jumped = SE2(75.0, 250.0, DegToRad(30.0));  // camera over the mapped path at (0, 380)
  for (int i = 0; i < 5; ++i) {
    jumped = jumped * SE2(2.0, 0.0, 0.0);
    const LoopCloserResult r = drive.Step(jumped);
    CHECK_FALSE(r.relocalized);
    CHECK_FALSE(r.localized);
  }
  // Back on mapped floor: relocalized on the first frame.
  drive.floor_override = nullptr;
  const LoopCloserResult r = drive.Step(jumped * SE2(2.0, 0.0, 0.0));
  CHECK(r.relocalized);
  CHECK(r.localized);
  CHECK(r.num_inliers >= closer.options().relocalization_min_inliers);
  const SE2 truth_now = jumped * SE2(2.0, 0.0, 0.0);
  CHECK(PositionError(r.T_world_base, truth_now) < 0.05);
  CHECK(YawErrorDeg(r.T_world_base, truth_now) < 0.01);
  // And it keeps tracking in world.
  SE2 t = truth_now;
  drive.Line(&t, Eigen::Vector2d(0.0, 50.0));
  CHECK(drive.last().localized);
  CHECK(PositionError(drive.last().T_world_base, t) < 0.1);
}

TEST_CASE("LoopCloser: persistence and a restart that relocalizes over a saved position", "[loop_closer]") {
  const CameraCalibration calibration = Calibration();
  test::SyntheticFloor floor(26, 800.0);
  const std::string path = TempPath("restart.json");
  SE2 saved_estimate, saved_truth;
  {
    LoopCloser closer(calibration, LoopCloserOptions());
    Drive drive(floor, &closer, calibration);
    SE2 truth;
    drive.Step(truth);
    drive.Line(&truth, Eigen::Vector2d(120.0, 300.0));
    saved_truth = truth;
    saved_estimate = closer.SavePosition("lateral");
    drive.Line(&truth, Eigen::Vector2d(0.0, 200.0));
    closer.SavePosition("AP");
    closer.SetTarget("lateral");
    closer.SaveToFile(path);
  }
  LoopCloser restarted(calibration, LoopCloserOptions());
  restarted.LoadFromFile(path);
  REQUIRE(restarted.saved_positions().size() == 2);
  CHECK(restarted.target() == "lateral");
  CHECK(restarted.map().size() > 10);
  // The C-arm was left 4 mm and 1 degree off the saved place; the new process starts at identity.
  Drive drive(floor, &restarted, calibration);
  const SE2 start = saved_truth * SE2::FromMmDeg(3.0, -2.6, 1.0);
  LoopCloserResult r = drive.Step(start);
  CHECK(r.relocalized);
  CHECK(r.localized);
  const SE2 expected = saved_estimate * saved_truth.inverse() * start;  // truth in the saved session's world
  CHECK(PositionError(r.T_world_base, expected) < 0.02);
  CHECK(YawErrorDeg(r.T_world_base, expected) < 0.005);
  CHECK(r.guidance.has_target);
  CHECK(r.guidance.base_distance_mm == Approx(std::hypot(3.0, 2.6)).margin(0.05));
  // Moving onto it: absolute mode, on target.
  SE2 t = start;
  t = saved_truth;
  r = drive.Step(t);
  CHECK(r.mode == LocalizationMode::kAbsolute);
  CHECK(r.guidance.on_target);
  CHECK(r.guidance.base_distance_mm < 0.02);

  // A file of another calibration is refused with a clear error.
  CameraCalibration other = calibration;
  other.camera_matrix(0, 0) += 5.0;
  LoopCloser foreign(other, LoopCloserOptions());
  CHECK_THROWS_WITH(foreign.LoadFromFile(path), Catch::Contains("another calibration"));
  std::remove(path.c_str());
}

TEST_CASE("LoopCloser: loop closure corrects the trajectory and later saved positions", "[loop_closer]") {
  const CameraCalibration calibration = Calibration();
  test::SyntheticFloor floor(27, 800.0);
  // The solve on the calling thread (delay 0); on the worker thread, applied exactly 15 frames later (max wait 0:
  // that frame waits for it, no timing dependence); and applied by the first frame from the 15th that finds it
  // finished (the default policy, here with a maximum wait of 1 frame so the test knows where it ends).
  LoopCloserOptions options;
  // The last variant writes the solved map 7 keyframes per frame (a map of 10,000 would be written in 10 frames).
  const auto [delay, max_wait, per_frame] =
      GENERATE(std::make_tuple(0, 0, 1000), std::make_tuple(15, 0, 1000), std::make_tuple(15, 1, 1000),
               std::make_tuple(15, 0, 7));
  options.graph_apply_delay_frames = delay;
  options.graph_apply_max_wait_frames = max_wait;
  options.graph_apply_keyframes_per_frame = per_frame;
  INFO("graph_apply_delay_frames " << delay << ", graph_apply_max_wait_frames " << max_wait
                                   << ", graph_apply_keyframes_per_frame " << per_frame);
  LoopCloser closer(calibration, options);
  Drive drive(floor, &closer, calibration);
  drive.scale_error = 0.003;
  drive.yaw_bias_rad = DegToRad(0.01);
  SE2 truth;
  const SE2 saved_truth = DriveSquareSavingFarCorner(&drive, &closer, &truth);
  const SE2 saved_before = closer.FindPosition("far corner")->T_world_base;
  const double saved_error_before = PositionError(saved_before, saved_truth);
  // Drive on along the first side: the loop closes on the old keyframes.
  bool closed = false, optimized = false, started = false;
  auto watch = [&](const LoopCloserResult& r, const SE2&) {
    closed |= r.loop_closed;
    if (r.graph_solve_started && !started) {
      started = true;
      CHECK(r.loop_closed);
      CHECK(r.graph_optimized == (delay == 0));  // delay 0: solved and applied in the closing frame
    }
    if (r.graph_optimized && !optimized) {
      CHECK(started);
      CHECK(r.graph_solve_frames >= delay);
      CHECK(r.graph_solve_frames <= delay + max_wait);
      CHECK(r.graph_solve_ms >= 0.0);
    }
    optimized |= r.graph_optimized;
  };
  drive.Line(&truth, Eigen::Vector2d(0.0, 200.0), 10.0, watch);
  drive.Line(&truth, Eigen::Vector2d(0.0, 160.0), 10.0, watch);  // 16 more frames: the delayed solve applies
  CHECK(closed);
  CHECK(optimized);
  CHECK(closer.num_optimizations() >= 1);
  const double saved_error_after = PositionError(closer.FindPosition("far corner")->T_world_base, saved_truth);
  INFO("saved position error before " << saved_error_before << " mm, after " << saved_error_after << " mm");
  CHECK(saved_error_before > 3.0);
  CHECK(saved_error_after < 0.5 * saved_error_before);
  // The current pose agrees with the truth again, far better than the relative estimate alone.
  INFO("pose error " << PositionError(drive.last().T_world_base, truth) << " mm, relative alone "
                     << PositionError(drive.odometry(), truth) << " mm");
  CHECK(PositionError(drive.last().T_world_base, truth) < 0.15 * PositionError(drive.odometry(), truth));
}

TEST_CASE("LoopCloser: misuse and options", "[loop_closer]") {
  const CameraCalibration calibration = Calibration();
  LoopCloserOptions options;
  std::string error;
  REQUIRE(options.IsValid(&error));
  options.activation_radius_mm = -1.0;
  CHECK_FALSE(options.IsValid(&error));
  CHECK(error.find("activation_radius_mm") != std::string::npos);
  CHECK_THROWS_AS(LoopCloser(calibration, options), std::invalid_argument);
  options = LoopCloserOptions();
  options.guidance.yaw_tolerance_deg = 0.0;
  CHECK_FALSE(options.IsValid(&error));
  CHECK(error.find("guidance") != std::string::npos);
  options = LoopCloserOptions();
  options.min_inliers = 2;
  CHECK_FALSE(options.IsValid(&error));
  options = LoopCloserOptions();
  options.graph_apply_max_wait_frames = -1;
  CHECK_FALSE(options.IsValid(&error));
  CHECK(error.find("graph_apply_max_wait_frames") != std::string::npos);
  options = LoopCloserOptions();
  options.graph_apply_keyframes_per_frame = -1;
  CHECK_FALSE(options.IsValid(&error));
  CHECK(error.find("graph_apply_keyframes_per_frame") != std::string::npos);

  LoopCloser closer(calibration, LoopCloserOptions());
  CHECK_THROWS_AS(closer.SavePosition("x"), std::logic_error);  // no frame yet
  closer.Process(FrameFeatures(), SE2(), TrackStatus::kOk, 0);
  CHECK_THROWS_AS(closer.SavePosition("x"), std::logic_error);  // no features
  CHECK_THROWS_AS(closer.SavePosition(""), std::invalid_argument);
  CHECK_THROWS_AS(closer.Process(FrameFeatures(), SE2(std::nan(""), 0, 0), TrackStatus::kOk, 1), std::invalid_argument);
  CHECK(std::string(LocalizationModeName(LocalizationMode::kAbsolute)) == "absolute");
}

TEST_CASE("LoopCloser: revisiting mapped floor adds no keyframes and keeps the graph bounded", "[loop_closer]") {
  const CameraCalibration calibration = Calibration();
  test::SyntheticFloor floor(31, 800.0);
  LoopCloser closer(calibration, LoopCloserOptions());
  Drive drive(floor, &closer, calibration);
  SE2 truth;
  drive.Step(truth);
  std::vector<std::size_t> keyframes, edges;
  int closures = 0;
  double worst_mm = 0.0;
  auto watch = [&](const LoopCloserResult& r, const SE2& t) {
    closures += r.loop_closed ? 1 : 0;
    worst_mm = std::max(worst_mm, PositionError(r.T_world_base, t));
  };
  for (int pass = 0; pass < 6; ++pass) {  // out 400 mm and back, six times
    drive.Line(&truth, Eigen::Vector2d(0.0, 400.0), 8.0, watch);
    drive.Line(&truth, Eigen::Vector2d(0.0, -400.0), 8.0, watch);
    keyframes.push_back(closer.map().size());
    edges.push_back(closer.Snapshot().edges.size());
  }
  INFO("keyframes after each pass " << keyframes[0] << " .. " << keyframes.back() << ", edges " << edges[0] << " "
                                    << edges[1] << " .. " << edges.back() << ", loop closures " << closures);
  CHECK(closures >= 10);
  CHECK(keyframes.back() == keyframes[0]);  // the first pass mapped the floor; later passes only close loops
  CHECK(edges.back() <= edges[1] + 4);      // an edge between two nodes replaces the earlier one
  CHECK(worst_mm < 2.0);
}

TEST_CASE("LoopCloser: max_keyframes bounds the map", "[loop_closer]") {
  const CameraCalibration calibration = Calibration();
  test::SyntheticFloor floor(33, 800.0);
  LoopCloserOptions options;
  options.max_keyframes = 10;
  LoopCloser closer(calibration, options);
  Drive drive(floor, &closer, calibration);
  SE2 truth;
  drive.Step(truth);
  drive.Line(&truth, Eigen::Vector2d(0.0, 600.0), 10.0);
  CHECK(closer.map().size() == 10);
  CHECK(drive.last().localized);
  options.max_keyframes = -1;
  CHECK_FALSE(options.IsValid(nullptr));
}

TEST_CASE("LoopCloser: Rezero moves the world to the current pose and keeps saved positions on the floor",
          "[loop_closer][reset]") {
  const CameraCalibration calibration = Calibration();
  test::SyntheticFloor floor(35, 800.0);
  LoopCloser closer(calibration, LoopCloserOptions());
  Drive drive(floor, &closer, calibration);
  SE2 truth;
  drive.Step(truth);
  drive.Line(&truth, Eigen::Vector2d(0.0, 100.0));
  const SE2 saved_truth = truth;
  closer.SavePosition("A");
  const SE2 saved_before = closer.FindPosition("A")->T_world_base;
  drive.Line(&truth, Eigen::Vector2d(60.0, 150.0));
  drive.Turn(&truth, DegToRad(30.0), 5);
  const SE2 at_reset = drive.last().T_world_base;
  const SE2 keyframe0_before = closer.map().keyframes().front().T_world_base;
  const SE2 truth_at_reset = truth;
  closer.Rezero();
  drive.RestartOdometry();  // the caller restarts its relative estimate with the reset
  LoopCloserResult r = drive.Step(truth);
  CHECK(r.localized);
  CHECK(r.T_world_base.translation_mm().norm() < 1e-9);
  CHECK(std::abs(r.T_world_base.yaw_rad()) < 1e-12);
  // Saved positions and keyframes are the same places, now seen from the new origin.
  const SE2 expected = at_reset.inverse() * saved_before;
  CHECK(PositionError(closer.FindPosition("A")->T_world_base, expected) < 1e-9);
  CHECK(PositionError(closer.map().keyframes().front().T_world_base, at_reset.inverse() * keyframe0_before) < 1e-9);
  // Guidance to A and absolute mode on return work in the new frame.
  closer.SetTarget("A");
  r = drive.Step(truth);
  const SE2 true_offset = truth_at_reset.inverse() * saved_truth;
  CHECK(r.guidance.base_distance_mm == Approx(true_offset.translation_mm().norm()).margin(1.0));
  truth = saved_truth;
  r = drive.Step(truth);
  r = drive.Step(truth);
  CHECK(r.mode == LocalizationMode::kAbsolute);
  CHECK(r.guidance.on_target);
  CHECK(PositionError(r.T_world_base, expected) < 0.05);
}

TEST_CASE("LoopCloser: a Rezero while the pose-graph solve runs moves its result into the new frame",
          "[loop_closer][reset]") {
  const CameraCalibration calibration = Calibration();
  test::SyntheticFloor floor(27, 800.0);
  LoopCloserOptions options;
  options.graph_apply_delay_frames = 15;
  options.graph_apply_max_wait_frames = 0;  // applied exactly 15 frames after the closure
  LoopCloser closer(calibration, options);
  Drive drive(floor, &closer, calibration);
  drive.scale_error = 0.003;
  drive.yaw_bias_rad = DegToRad(0.01);
  SE2 truth;
  const SE2 saved_truth = DriveSquareSavingFarCorner(&drive, &closer, &truth);
  const double saved_error_before = PositionError(closer.FindPosition("far corner")->T_world_base, saved_truth);
  // Drive on along the first side until the closing frame starts the solve, then reset at once.
  bool started = false;
  for (int i = 0; i < 20 && !started; ++i) {
    drive.Line(&truth, Eigen::Vector2d(0.0, 10.0), 10.0, [&](const LoopCloserResult& r, const SE2&) {
      started |= r.graph_solve_started;
      CHECK_FALSE(r.graph_optimized);
    });
  }
  REQUIRE(started);
  const SE2 truth_at_reset = truth;
  closer.Rezero();
  drive.RestartOdometry();
  drive.Step(truth);
  bool optimized = false;
  for (int i = 0; i < 20; ++i) {
    drive.Line(&truth, Eigen::Vector2d(0.0, 10.0), 10.0,
               [&](const LoopCloserResult& r, const SE2&) { optimized |= r.graph_optimized; });
  }
  CHECK(optimized);
  // In the new frame the saved position is where the truth has it as seen from the reset pose, corrected.
  const double saved_error_after =
      PositionError(closer.FindPosition("far corner")->T_world_base, truth_at_reset.inverse() * saved_truth);
  INFO("saved position error before " << saved_error_before << " mm, after " << saved_error_after << " mm");
  CHECK(saved_error_before > 3.0);
  CHECK(saved_error_after < 0.5 * saved_error_before);
  CHECK(PositionError(drive.last().T_world_base, truth_at_reset.inverse() * truth) < 1.0);
}
