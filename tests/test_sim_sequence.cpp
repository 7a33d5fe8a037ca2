// Sequence writer and optix-sim: byte-identical output per seed, consistent truth with dropped and duplicated
// frames, events in optix-track's format, a loadable calibration, documented exit codes.
#include "optix/calibration_file.hpp"
#include "optix/events.hpp"
#include "optix/sim/sequence_writer.hpp"
#include "sim_test_cameras.hpp"

#include <catch2/catch.hpp>
#include <opencv2/imgcodecs.hpp>

#include <sys/wait.h>

#include <cstdlib>
#include <filesystem>
#include <fstream>
#include <map>
#include <sstream>

namespace fs = std::filesystem;
using optix::SE2;
using namespace optix::sim;

namespace {

std::string ReadFile(const fs::path& path) {
  std::ifstream in(path, std::ios::binary);
  std::ostringstream s;
  s << in.rdbuf();
  return s.str();
}

std::map<std::string, std::string> ReadDir(const fs::path& dir) {
  std::map<std::string, std::string> files;
  for (const auto& entry : fs::directory_iterator(dir)) files[entry.path().filename().string()] = ReadFile(entry.path());
  return files;
}

SequenceOptions SmallSequence() {
  SequenceOptions o;
  o.calibration = optix::sim::testing::ThesisLens(128, 96);
  o.texture.kind = TextureKind::kTerrazzo;
  o.render.supersampling = 2;
  o.trajectory.kind = TrajectoryKind::kSideToSide;
  o.trajectory.length_mm = 30.0;
  o.trajectory.speed_mm_s = 40.0;
  o.trajectory.dwell_s = 0.4;
  o.trajectory.repetitions = 1;
  o.fps = 10.0;
  o.disturbances.tilt.static_tilt_deg = 0.5;
  return o;
}

struct TruthRow {
  long frame;
  double t, x, y, yaw;
};

std::vector<TruthRow> ReadTruth(const fs::path& path) {
  std::ifstream in(path);
  std::string line;
  std::getline(in, line);
  REQUIRE(line == "frame,t_s,x_mm,y_mm,yaw_deg");
  std::vector<TruthRow> rows;
  while (std::getline(in, line)) {
    TruthRow r{};
    REQUIRE(std::sscanf(line.c_str(), "%ld,%lf,%lf,%lf,%lf", &r.frame, &r.t, &r.x, &r.y, &r.yaw) == 5);
    rows.push_back(r);
  }
  return rows;
}

}  // namespace

TEST_CASE("same options give byte-identical directories, another seed differs", "[sim][sequence]") {
  const fs::path a = "sim_sequence_a", b = "sim_sequence_b", c = "sim_sequence_c";
  for (const auto& p : {a, b, c}) fs::remove_all(p);
  SequenceOptions o = SmallSequence();
  o.disturbances.lighting.hot_spots = 1;
  o.disturbances.occlusion.paper_sheets = 1;
  o.calibration_error.enabled = true;
  const SequenceSummary s = WriteSequence(o, a.string());
  WriteSequence(o, b.string());
  CHECK(s.frames_written == s.source_frames);
  CHECK(ReadDir(a) == ReadDir(b));
  CHECK(fs::exists(a / "calib_perturbed.yaml"));
  o.noise_seed = 99;
  WriteSequence(o, c.string());
  CHECK(ReadFile(a / "frame_000003.png") != ReadFile(c / "frame_000003.png"));
  CHECK(ReadFile(a / "groundtruth.csv") == ReadFile(c / "groundtruth.csv"));
  for (const auto& p : {a, b, c}) fs::remove_all(p);
}

TEST_CASE("dropped frames are missing, duplicated frames repeat image and pose, truth rows stay consistent",
          "[sim][sequence]") {
  const fs::path dir = "sim_sequence_faults";
  fs::remove_all(dir);
  SequenceOptions o = SmallSequence();
  o.disturbances.frames.drop_probability = 0.2;
  o.disturbances.frames.duplicate_probability = 0.1;
  o.disturbances.seed = 5;
  const SequenceSummary s = WriteSequence(o, dir.string());
  REQUIRE(s.dropped > 0);
  REQUIRE(s.duplicated > 0);
  CHECK(s.frames_written == s.source_frames - s.dropped);
  const auto rows = ReadTruth(dir / "groundtruth.csv");
  REQUIRE(static_cast<std::int64_t>(rows.size()) == s.frames_written);
  int pngs = 0;
  for (const auto& e : fs::directory_iterator(dir)) pngs += e.path().extension() == ".png";
  CHECK(pngs == s.frames_written);
  // Frame numbers are dense, times strictly increase (dropped frames leave gaps of 2/fps or more).
  const Trajectory trajectory = MakeTrajectory(o.trajectory);
  std::ifstream faults(dir / "frame_truth.csv");
  std::string line;
  std::getline(faults, line);
  int gaps = 0;
  for (std::size_t i = 0; i < rows.size(); ++i) {
    CHECK(rows[i].frame == static_cast<long>(i));
    REQUIRE(std::getline(faults, line));
    const bool duplicated = line.find(",duplicated,") != std::string::npos;
    if (i > 0) {
      CHECK(rows[i].t > rows[i - 1].t);
      gaps += rows[i].t - rows[i - 1].t > 1.5 / o.fps;
    }
    char name[32];
    std::snprintf(name, sizeof(name), "frame_%06zu.png", i);
    if (duplicated) {
      REQUIRE(i > 0);
      char previous[32];
      std::snprintf(previous, sizeof(previous), "frame_%06zu.png", i - 1);
      CHECK(ReadFile(dir / name) == ReadFile(dir / previous));
      CHECK(rows[i].x == rows[i - 1].x);
      CHECK(rows[i].y == rows[i - 1].y);
    } else {
      const SE2 truth = trajectory.PoseAt(rows[i].t);
      CHECK(rows[i].x == Approx(truth.x_mm()).margin(1e-6));
      CHECK(rows[i].y == Approx(truth.y_mm()).margin(1e-6));
      CHECK(rows[i].yaw == Approx(truth.yaw_deg()).margin(1e-6));
    }
  }
  CHECK(gaps > 0);
  fs::remove_all(dir);
}

TEST_CASE("events parse as optix-track events and saves happen at the saved poses", "[sim][sequence]") {
  const fs::path dir = "sim_sequence_events";
  fs::remove_all(dir);
  const SequenceOptions o = SmallSequence();
  const SequenceSummary s = WriteSequence(o, dir.string());
  std::vector<optix::ScheduledCommand> events;
  std::string error;
  REQUIRE(optix::LoadEventsFile((dir / "events.txt").string(), &events, &error));
  CHECK(static_cast<std::int64_t>(events.size()) == s.events);
  REQUIRE(events.size() == 6);  // save A, save B, target A, untarget, target B, untarget
  const auto rows = ReadTruth(dir / "groundtruth.csv");
  CHECK(events[0].command.type == optix::CommandType::kSave);
  CHECK(events[0].command.name == "A");
  CHECK(events[1].command.name == "B");
  // The frame before a save is at rest at the saved pose (the tracker saves its current pose).
  const auto& before_b = rows[static_cast<std::size_t>(events[1].frame - 1)];
  CHECK(before_b.x == Approx(30.0).margin(1e-6));
  CHECK(rows[static_cast<std::size_t>(events[1].frame)].x == Approx(30.0).margin(1e-6));
  // After "target A" the truth returns exactly to A before "untarget".
  CHECK(events[2].command.type == optix::CommandType::kTarget);
  CHECK(events[3].command.type == optix::CommandType::kUntarget);
  CHECK(rows[static_cast<std::size_t>(events[3].frame - 1)].x == Approx(0.0).margin(1e-6));
  for (const auto& e : events) CHECK(e.frame < static_cast<std::int64_t>(rows.size()));
  // The calibration file holds the static tilt and loads.
  const optix::CameraCalibration calib = optix::LoadCalibrationFile((dir / "calib.yaml").string());
  CHECK(optix::RadToDeg(std::acos(calib.floor_normal_cam.z())) == Approx(0.5).epsilon(1e-6));
  CHECK(calib.image_width == 128);
  const cv::Mat frame = cv::imread((dir / "frame_000000.png").string(), cv::IMREAD_UNCHANGED);
  CHECK(frame.type() == CV_8UC1);
  CHECK(frame.cols == 128);
  CHECK(fs::exists(dir / "manifest.json"));
  fs::remove_all(dir);
}

#ifdef OPTIX_SIM_EXE
namespace {
int Run(const std::string& args) {
  const std::string command = std::string(OPTIX_SIM_EXE) + " " + args + " > sim_tool_out.txt 2>&1";
  const int status = std::system(command.c_str());
  return WEXITSTATUS(status);
}
}  // namespace

TEST_CASE("optix-sim: help, version, exit codes, and a quick run", "[sim][tool]") {
  CHECK(Run("--help") == 0);
  CHECK(ReadFile("sim_tool_out.txt").find("Exit codes") != std::string::npos);
  CHECK(Run("--version") == 0);
  CHECK(Run("") == 2);                                         // --out missing
  CHECK(Run("--out x --texture marble") == 2);                 // unknown texture
  CHECK(Run("--out x --fps -3") == 2);                         // invalid value
  CHECK(Run("--out x --calib does_not_exist.yaml") == 3);      // missing input
  CHECK(Run("--out x --texture photo --photo nothing.png") == 3);
  const fs::path dir = "sim_tool_run";
  fs::remove_all(dir);
  REQUIRE(Run("--out " + dir.string() +
              " --size 96x72 --texture speckle --trajectory straight --length 10 --dwell 0.2 --fps 10 "
              "--supersampling 2 --quiet") == 0);
  const auto rows = ReadTruth(dir / "groundtruth.csv");
  CHECK(rows.size() > 5);
  CHECK(rows.back().y == Approx(10.0).margin(1e-6));
  CHECK(fs::exists(dir / "frame_000000.png"));
  CHECK(ReadFile(dir / "manifest.json").find("\"speckle\"") != std::string::npos);
  fs::remove_all(dir);
  std::remove("sim_tool_out.txt");
}
#endif
