// optix::Tracker facade: relative tracking against ground truth, commands applied between frames, guidance and
// absolute mode on return to a saved position, points persistence, invalid input, and the two-thread use
// (frames from a capture thread, commands and queries from a UI thread).
#include "optix/sim/floor_texture.hpp"
#include "optix/sim/renderer.hpp"
#include "optix/tracker.hpp"

#include <catch2/catch.hpp>

#include <atomic>
#include <cstdio>
#include <filesystem>
#include <fstream>
#include <set>
#include <thread>
#include <unistd.h>

using namespace optix;

namespace {

CameraCalibration SmallCamera() {
  CameraCalibration c;
  c.image_width = 320;
  c.image_height = 240;
  c.camera_matrix << 200.0, 0.0, 160.0, 0.0, 200.0, 120.0, 0.0, 0.0, 1.0;
  c.distortion_coefficients = {-0.05, 0.01, 0.0, 0.0, 0.0};
  c.floor_distance_mm = 170.0;  // 0.85 mm per pixel
  return c;
}

// Out 20 frames (2 mm and 0.25 deg per frame), then back the same way: frame k and frame 40 - k share a pose.
SE2 TruePose(int k) {
  const int step = k <= 20 ? k : 40 - k;
  return SE2(2.0 * step, 0.5 * step, DegToRad(0.25 * step));
}
constexpr int kFrames = 41;

const std::vector<Frame>& Frames() {
  static const std::vector<Frame> frames = [] {
    sim::TextureOptions texture_options;
    texture_options.kind = sim::TextureKind::kTerrazzo;
    texture_options.seed = 7;
    const auto texture = sim::MakeFloorTexture(texture_options);
    sim::RenderOptions render;
    render.max_time_samples = 1;
    render.supersampling = 2;
    std::vector<Frame> out;
    for (int k = 0; k < kFrames; ++k) {
      Frame frame;
      frame.grey = sim::RenderFrame(*texture, SmallCamera(), TruePose(k), TruePose(k), render, 1000 + k);
      frame.index = k;
      frame.t_ns = k * 33333333LL;
      out.push_back(frame);
    }
    return out;
  }();
  return frames;
}

std::string TempPath(const std::string& name) {
  // Per process: ctest -j runs this file's cases side by side, and other builds may test on the same machine.
  return (std::filesystem::temp_directory_path() / ("optix_facade_" + std::to_string(::getpid()) + "_" + name))
      .string();
}

}  // namespace

TEST_CASE("Tracker follows a rendered sequence and reports commands in the frame they were applied",
          "[tracker]") {
  Tracker tracker(SmallCamera(), TrackerOptions());
  CHECK(tracker.latest_result().frame_index == -1);

  // Before any frame there is no view to save.
  tracker.Save("too_early");
  const auto early = tracker.ApplyPendingCommands();
  REQUIRE(early.size() == 1);
  CHECK_FALSE(early[0].ok);

  TrackerResult result;
  for (int k = 0; k <= 20; ++k) {
    if (k == 1) tracker.Save("start");  // applied before frame 1: the pose of frame 0
    if (k == 1) CHECK(tracker.pending_commands() == 1);
    result = tracker.Process(Frames()[k]);
    CHECK(tracker.pending_commands() == 0);
    if (k == 1) {
      REQUIRE(result.commands.size() == 1);
      CHECK(result.commands[0].ok);
      CHECK(result.commands[0].command.type == CommandType::kSave);
      CHECK(result.commands[0].message.find("saved 'start'") == 0);
    } else {
      CHECK(result.commands.empty());
    }
    CHECK(result.frame_index == k);
    CHECK(result.status != TrackStatus::kLost);
  }
  // Relative tracking: frame 20 against the truth (world = pose of frame 0).
  const SE2 truth = TruePose(0).inverse() * TruePose(20);
  CHECK(result.T_world_base.x_mm() == Approx(truth.x_mm()).margin(0.5));
  CHECK(result.T_world_base.y_mm() == Approx(truth.y_mm()).margin(0.5));
  CHECK(result.T_world_base.yaw_deg() == Approx(truth.yaw_deg()).margin(0.1));
  CHECK(result.mode == LocalizationMode::kRelative);
  CHECK(result.distance_mm > 35.0);
  CHECK(tracker.latest_result().frame_index == 20);

  const auto saved = tracker.saved_positions();
  REQUIRE(saved.size() == 1);
  CHECK(saved[0].name == "start");
  CHECK(saved[0].T_world_base.translation_mm().norm() < 0.01);
  CHECK(saved[0].num_features > 50);

  // Target the start and drive back: guidance shrinks to on_target, absolute mode near it.
  tracker.Target("start");
  tracker.Target("nowhere");
  result = tracker.Process(Frames()[21]);
  REQUIRE(result.commands.size() == 2);
  CHECK(result.commands[0].ok);
  CHECK_FALSE(result.commands[1].ok);  // unknown name: reported, the first target stays
  CHECK(tracker.active_target() == "start");
  REQUIRE(result.guidance.has_target);
  double previous_distance = result.guidance.base_distance_mm;
  bool absolute_seen = false;
  for (int k = 22; k < kFrames; ++k) {
    result = tracker.Process(Frames()[k]);
    REQUIRE(result.guidance.has_target);
    CHECK(result.guidance.base_distance_mm < previous_distance + 0.5);
    previous_distance = result.guidance.base_distance_mm;
    absolute_seen = absolute_seen || result.mode == LocalizationMode::kAbsolute;
  }
  CHECK(result.guidance.target_name == "start");
  CHECK(result.guidance.base_distance_mm < 1.0);
  CHECK(result.guidance.on_target);
  CHECK(absolute_seen);
  CHECK(result.T_world_base.translation_mm().norm() < 1.0);

  // Untarget, delete, reset.
  tracker.Untarget();
  tracker.Delete("start");
  tracker.Delete("start");
  tracker.Reset();
  const auto outcomes = tracker.ApplyPendingCommands();
  REQUIRE(outcomes.size() == 4);
  CHECK(outcomes[0].ok);
  CHECK(outcomes[1].ok);
  CHECK_FALSE(outcomes[2].ok);
  CHECK(outcomes[3].ok);
  CHECK(tracker.saved_positions().empty());
  CHECK(tracker.active_target().empty());
  // Reset re-zeroed the pose at frame 40; the base still rests there: the origin, localized, no distance.
  result = tracker.Process(Frames()[kFrames - 1]);
  CHECK(result.localized);
  CHECK(result.T_world_base.translation_mm().norm() < 0.5);
  CHECK(std::abs(result.T_world_base.yaw_deg()) < 0.05);
  CHECK(result.distance_mm < 0.5);
  CHECK_FALSE(result.guidance.has_target);

  tracker.Submit(Command{CommandType::kQuit, ""});
  CHECK(tracker.Process(Frames()[11]).quit_requested);
}

TEST_CASE("Tracker reset re-zeroes the pose where the base stands and keeps the saved positions",
          "[tracker][reset]") {
  Tracker tracker(SmallCamera(), TrackerOptions());
  TrackerResult result;
  for (int k = 0; k <= 20; ++k) {
    if (k == 1) tracker.Save("start");  // the pose of frame 0
    result = tracker.Process(Frames()[k]);
  }
  const SE2 before = result.T_world_base;
  CHECK(before.translation_mm().norm() > 35.0);
  tracker.Reset();
  tracker.Target("start");
  result = tracker.Process(Frames()[21]);
  REQUIRE(result.commands.size() == 2);
  CHECK(result.commands[0].ok);
  CHECK(result.commands[0].message.find("re-zeroed") != std::string::npos);
  // The origin is now frame 20's pose: frame 21 is one step (2.06 mm) from it, and nothing was lost.
  const SE2 step = TruePose(20).inverse() * TruePose(21);
  CHECK(result.localized);
  CHECK((result.T_world_base.translation_mm() - step.translation_mm()).norm() < 0.3);
  CHECK(result.distance_mm == Approx(step.translation_mm().norm()).margin(0.3));
  // "start" is the same place on the floor, seen from the new origin.
  const auto saved = tracker.saved_positions();
  REQUIRE(saved.size() == 1);
  const SE2 start_expected = TruePose(20).inverse() * TruePose(0);
  CHECK((saved[0].T_world_base.translation_mm() - start_expected.translation_mm()).norm() < 1.0);
  CHECK(std::abs(RadToDeg(WrapAngleRad(saved[0].T_world_base.yaw_rad() - start_expected.yaw_rad()))) < 0.1);
  // Guidance back to it works in the new frame: on target at frame 40 (the true pose of frame 0).
  for (int k = 22; k < kFrames; ++k) result = tracker.Process(Frames()[k]);
  CHECK(result.guidance.on_target);
  CHECK(result.guidance.base_distance_mm < 1.0);
  CHECK((result.T_world_base.translation_mm() - start_expected.translation_mm()).norm() < 1.0);
}

TEST_CASE("Tracker writes the points file after every change and reloads it", "[tracker][points]") {
  const std::string path = TempPath("points.json");
  std::filesystem::remove(path);
  TrackerOptions options;
  options.points_path = path;
  {
    Tracker tracker(SmallCamera(), options);
    for (int k = 0; k <= 5; ++k) tracker.Process(Frames()[k]);
    tracker.Save("A");
    tracker.Process(Frames()[6]);
    REQUIRE(std::filesystem::exists(path));  // written by the save, no explicit SavePoints
    tracker.Target("A");
    tracker.Process(Frames()[7]);
  }
  Tracker restarted(SmallCamera(), TrackerOptions());
  std::string error;
  REQUIRE(restarted.LoadPoints(path, &error));
  const auto saved = restarted.saved_positions();
  REQUIRE(saved.size() == 1);
  CHECK(saved[0].name == "A");
  const SE2 truth = TruePose(5);
  CHECK(saved[0].T_world_base.x_mm() == Approx(truth.x_mm()).margin(0.5));
  CHECK(restarted.active_target() == "A");

  // Explicit save to another file round-trips too.
  const std::string copy = TempPath("points_copy.json");
  REQUIRE(restarted.SavePoints(copy, &error));
  Tracker third(SmallCamera(), TrackerOptions());
  REQUIRE(third.LoadPoints(copy, &error));
  CHECK(third.saved_positions().size() == 1);

  // A corrupt file is refused with its name and changes nothing.
  {
    std::ofstream(path) << "{ not json";
  }
  CHECK_FALSE(third.LoadPoints(path, &error));
  CHECK(error.find(path) != std::string::npos);
  CHECK(third.saved_positions().size() == 1);
  CHECK_FALSE(third.LoadPoints(TempPath("missing.json"), &error));
  CHECK_FALSE(third.SavePoints("/nonexistent_dir/points.json", &error));
  CHECK(error.find("/nonexistent_dir/points.json") != std::string::npos);
  std::filesystem::remove(path);
  std::filesystem::remove(copy);
}

TEST_CASE("Tracker rejects invalid calibration, options and frames", "[tracker][errors]") {
  CameraCalibration bad = SmallCamera();
  bad.floor_distance_mm = -1.0;
  CHECK_THROWS_AS(Tracker(bad, TrackerOptions()), std::invalid_argument);
  TrackerOptions options;
  options.loop_closer.activation_radius_mm = -5.0;
  CHECK_THROWS_AS(Tracker(SmallCamera(), options), std::invalid_argument);
  Tracker tracker(SmallCamera(), TrackerOptions());
  Frame wrong;
  wrong.grey = cv::Mat(100, 100, CV_8UC1, cv::Scalar(0));
  CHECK_THROWS_AS(tracker.Process(wrong), std::invalid_argument);
  tracker.Save("bad name");
  tracker.Process(Frames()[0]);
  tracker.Save("bad name");
  const auto outcomes = tracker.ApplyPendingCommands();
  REQUIRE(outcomes.size() == 1);
  CHECK_FALSE(outcomes[0].ok);
  CHECK(outcomes[0].message.find("invalid name") != std::string::npos);
}

TEST_CASE("Tracker: frames from a capture thread, commands and queries from a UI thread", "[tracker][threads]") {
  Tracker tracker(SmallCamera(), TrackerOptions());
  tracker.Process(Frames()[0]);
  std::atomic<bool> done{false};
  std::atomic<int> outcomes_seen{0};
  std::atomic<int> frames_processed{0};
  std::atomic<bool> order_ok{true};

  std::thread capture([&] {
    std::int64_t index = 1;
    for (int lap = 0; lap < 2; ++lap) {
      for (int k = 1; k < kFrames; ++k) {
        Frame frame = Frames()[k];
        frame.index = index;
        frame.t_ns = index * 33333333LL;
        ++index;
        const TrackerResult result = tracker.Process(frame);
        if (result.frame_index != frame.index) order_ok = false;
        outcomes_seen += static_cast<int>(result.commands.size());
        ++frames_processed;
      }
    }
    done = true;
  });

  int submitted = 0;
  int queries = 0;
  std::set<std::string> names;
  while (!done.load()) {
    const std::string name = "P" + std::to_string(submitted % 5);
    names.insert(name);
    switch (submitted % 4) {
      case 0: tracker.Save(name); break;
      case 1: tracker.Target(name); break;
      case 2: tracker.Untarget(); break;
      case 3: tracker.Delete("P" + std::to_string((submitted + 2) % 5)); break;
    }
    ++submitted;
    for (const SavedPositionInfo& s : tracker.saved_positions()) CHECK(names.count(s.name) == 1);
    const TrackerResult latest = tracker.latest_result();
    CHECK(latest.T_world_base.IsFinite());
    ++queries;
    std::this_thread::sleep_for(std::chrono::milliseconds(2));
  }
  capture.join();
  // Commands submitted after the last frame are applied on request; every command gets exactly one outcome.
  outcomes_seen += static_cast<int>(tracker.ApplyPendingCommands().size());
  CHECK(order_ok.load());
  CHECK(frames_processed.load() == 2 * (kFrames - 1));
  CHECK(submitted > 10);
  CHECK(queries == submitted);
  CHECK(outcomes_seen.load() == submitted);
  CHECK(tracker.pending_commands() == 0);
}
