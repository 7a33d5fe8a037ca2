// optix-track end to end: rendered sequences (image pattern, directory, video) against ground truth, output
// formats, events, points persistence across a restart, live commands, Aravis's fake camera under a slow tracker
// (latest-frame policy), SIGINT, and bad inputs with their documented exit codes and messages.
#include "optix/calibration_file.hpp"
#include "optix/sim/floor_texture.hpp"
#include "optix/sim/renderer.hpp"

#include "text_test_util.hpp"

#include <catch2/catch.hpp>
#include <nlohmann/json.hpp>
#include <opencv2/imgcodecs.hpp>
#include <opencv2/videoio.hpp>

#include <sys/wait.h>
#include <unistd.h>

#include <cstdio>
#include <cstdlib>
#include <filesystem>
#include <fstream>
#include <sstream>
#include <string>
#include <vector>

using namespace optix;
namespace fs = std::filesystem;

namespace {

const std::string kExe = OPTIX_TRACK_EXE;

CameraCalibration SmallCamera(int width = 320, int height = 240) {
  CameraCalibration c;
  c.image_width = width;
  c.image_height = height;
  c.camera_matrix << 200.0, 0.0, width / 2.0, 0.0, 200.0, height / 2.0, 0.0, 0.0, 1.0;
  c.distortion_coefficients = {-0.05, 0.01, 0.0, 0.0, 0.0};
  c.floor_distance_mm = 170.0;
  return c;
}

// 24 frames out (1.5 mm, 0.6 mm, 0.2 deg per frame), 24 back: frames k and 48 - k share a pose.
constexpr int kFrames = 49;
SE2 TruePose(int k) {
  const int step = k <= 24 ? k : 48 - k;
  return SE2(1.5 * step, 0.6 * step, DegToRad(0.2 * step));
}

struct Workspace {
  Workspace() : dir(fs::temp_directory_path() / ("optix_track_e2e_" + std::to_string(::getpid()))) {
    fs::remove_all(dir);
    fs::create_directories(dir / "frames");
    SaveCalibrationFile(path("calib.yaml"), SmallCamera());
    SaveCalibrationFile(path("calib_512.yaml"), SmallCamera(512, 512));
    sim::TextureOptions texture_options;
    texture_options.kind = sim::TextureKind::kTerrazzo;
    texture_options.seed = 11;
    const auto texture = sim::MakeFloorTexture(texture_options);
    sim::RenderOptions render;
    render.max_time_samples = 1;
    render.supersampling = 2;
    cv::VideoWriter video(path("run.avi"), cv::CAP_FFMPEG, cv::VideoWriter::fourcc('F', 'F', 'V', '1'), 30.0,
                          cv::Size(320, 240), false);
    video_ok = video.isOpened();
    for (int k = 0; k < kFrames; ++k) {
      const cv::Mat frame = sim::RenderFrame(*texture, SmallCamera(), TruePose(k), TruePose(k), render, 500 + k);
      char name[64];
      std::snprintf(name, sizeof(name), "frames/frame_%06d.png", k);
      cv::imwrite(path(name), frame);
      if (video_ok) video.write(frame);
    }
  }
  ~Workspace() { fs::remove_all(dir); }
  std::string path(const std::string& name) const { return (dir / name).string(); }
  fs::path dir;
  bool video_ok = false;
};

const Workspace& Data() {
  static const Workspace workspace;
  return workspace;
}

struct Run {
  int code = -1;
  std::string out, err;
};

using optix::testing::ParseCsv;
using optix::testing::Slurp;

// Runs optix-track with args (a shell fragment), stdout and stderr captured.
Run Track(const std::string& args, const std::string& stdin_text = std::string()) {
  const std::string out = Data().path("stdout.txt"), err = Data().path("stderr.txt");
  std::string command = kExe + " " + args + " > " + out + " 2> " + err;
  if (!stdin_text.empty()) {
    std::ofstream(Data().path("stdin.txt")) << stdin_text;
    command += " < " + Data().path("stdin.txt");
  } else {
    command += " < /dev/null";
  }
  const int status = std::system(command.c_str());
  Run run;
  run.code = WIFEXITED(status) ? WEXITSTATUS(status) : -1;
  run.out = Slurp(out);
  run.err = Slurp(err);
  return run;
}

std::string Calib() { return "--calib " + Data().path("calib.yaml"); }
std::string Pattern() { return "--input " + Data().path("frames/frame_%06d.png"); }

}  // namespace

TEST_CASE("optix-track --version and --help", "[optix_track]") {
  Run run = Track("--version");
  CHECK(run.code == 0);
  CHECK(run.out.find("optix-track ") == 0);
  run = Track("--help");
  CHECK(run.code == 0);
  CHECK(run.out.find("Exit codes") != std::string::npos);
  CHECK(run.out.find("--commands") != std::string::npos);
}

TEST_CASE("optix-track on an image sequence follows the ground truth, with events and stats", "[optix_track]") {
  const std::string events = Data().path("events.txt");
  std::ofstream(events) << "# save at the start, go out, come back guided\n0 save start\n30 target start\n";
  const std::string stats = Data().path("stats.json");
  const std::string points = Data().path("points_seq.json");
  fs::remove(points);
  const Run run = Track(Calib() + " " + Pattern() + " --events " + events + " --stats " + stats + " --points " +
                        points + " --fps 30");
  INFO(run.err);
  REQUIRE(run.code == 0);
  const auto rows = ParseCsv(run.out);
  REQUIRE(rows.size() == kFrames + 1);
  const std::vector<std::string> head(rows[0].begin(), rows[0].begin() + 7);
  CHECK(head == std::vector<std::string>{"frame", "t_s", "x_mm", "y_mm", "yaw_deg", "status", "mode"});
  CHECK(rows[0][7] == "inliers");
  CHECK(rows[0][8] == "target");
  double max_error_mm = 0.0;
  for (int k = 0; k < kFrames; ++k) {
    const auto& row = rows[k + 1];
    REQUIRE(row.size() == rows[0].size());
    CHECK(std::stoi(row[0]) == k);
    CHECK(std::stod(row[1]) == Approx(k / 30.0).margin(1e-6));
    const SE2 truth = TruePose(k);
    max_error_mm = std::max(max_error_mm, std::hypot(std::stod(row[2]) - truth.x_mm(), std::stod(row[3]) - truth.y_mm()));
    // 0.05 deg: a quarter of one frame's turn (a frame late or early shows as 0.2 deg); HEAD's worst over this
    // sequence and 6 other texture seeds is 0.019 deg.
    CHECK(std::stod(row[4]) == Approx(truth.yaw_deg()).margin(0.05));
    CHECK(row[5] != "lost");
    CHECK((row[6] == "relative" || row[6] == "absolute"));
    CHECK(row[8] == (k >= 30 ? "start" : ""));
  }
  CHECK(max_error_mm < 1.0);
  // Back at the start, guided: within the 5 mm / 3.1 deg tolerances.
  CHECK(rows[kFrames][13] == "1");
  CHECK(std::stod(rows[kFrames][11]) < 1.0);
  CHECK(run.err.find("frame 0: saved 'start'") != std::string::npos);

  const nlohmann::json s = nlohmann::json::parse(Slurp(stats));
  CHECK(s["frames_processed"] == kFrames);
  CHECK(s["frames_in"] == kFrames);
  CHECK(s["frames_dropped"] == 0);
  CHECK(s["frames_lost"] == 0);
  CHECK(s["tracking_ms_median"].get<double>() > 0.0);
  CHECK(s["tracking_ms_p99"].get<double>() >= s["tracking_ms_median"].get<double>());
  CHECK(s["end_to_end_fps"].get<double>() > 0.0);
  CHECK(s["peak_memory_mb"].get<double>() > 1.0);
  CHECK(s.contains("latency_ms_median"));

  // Restart: the saved position comes back from the points file and can be targeted at once.
  std::ofstream(events) << "0 target start\n";
  const Run again = Track(Calib() + " " + Pattern() + " --events " + events + " --points " + points + " --quiet");
  INFO(again.err);
  REQUIRE(again.code == 0);
  CHECK(again.err.find("failed") == std::string::npos);
  const auto rows2 = ParseCsv(again.out);
  REQUIRE(rows2.size() == kFrames + 1);
  CHECK(rows2[1][8] == "start");
  CHECK(rows2[kFrames][13] == "1");
}

TEST_CASE("optix-track reads a directory and a video, writes TUM and JSON lines", "[optix_track]") {
  Run run = Track(Calib() + " --input " + Data().path("frames") + " --format jsonl --quiet --max-frames 10");
  INFO(run.err);
  REQUIRE(run.code == 0);
  std::istringstream lines(run.out);
  std::string line;
  int count = 0;
  while (std::getline(lines, line)) {
    const nlohmann::json j = nlohmann::json::parse(line);
    CHECK(j["frame"] == count);
    CHECK(j["x_mm"].get<double>() == Approx(TruePose(count).x_mm()).margin(0.5));
    CHECK(j["status"] != "lost");
    CHECK(j["target"].is_null());
    ++count;
  }
  CHECK(count == 10);

  if (!Data().video_ok) {
    WARN("no FFV1 encoder: video input not tested");
    return;
  }
  const std::string tum = Data().path("out.tum");
  run = Track(Calib() + " --input " + Data().path("run.avi") + " --format tum --output " + tum + " --quiet");
  INFO(run.err);
  REQUIRE(run.code == 0);
  CHECK(run.out.empty());
  std::istringstream tum_lines(Slurp(tum));
  std::getline(tum_lines, line);
  CHECK(line == "# timestamp tx ty tz qx qy qz qw");
  count = 0;
  while (std::getline(tum_lines, line)) {
    std::istringstream fields(line);
    std::vector<double> v;
    double x;
    while (fields >> x) v.push_back(x);
    REQUIRE(v.size() == 8);
    CHECK(v[0] == Approx(count / 30.0).margin(1e-6));
    CHECK(v[1] * 1000.0 == Approx(TruePose(count).x_mm()).margin(1.0));
    CHECK(v[6] == Approx(std::sin(TruePose(count).yaw_rad() / 2)).margin(0.002));
    CHECK(v[4] * v[4] + v[5] * v[5] + v[6] * v[6] + v[7] * v[7] == Approx(1.0));
    ++count;
  }
  CHECK(count == kFrames);
}

TEST_CASE("optix-track applies live commands from stdin", "[optix_track]") {
  const std::string points = Data().path("points_live.json");
  fs::remove(points);
  // The commands arrive while the sequence is being tracked (49 frames at >= 100 ms each).
  const std::string err = Data().path("live.err");
  const std::string command = "(sleep 2; printf 'save here\\nfly away\\n') | " + kExe + " " + Calib() + " " +
                              Pattern() + " --commands - --points " + points + " --slow-ms 100 > /dev/null 2> " + err;
  const int status = std::system(command.c_str());
  const std::string messages = Slurp(err);
  INFO(messages);
  REQUIRE(WIFEXITED(status));
  REQUIRE(WEXITSTATUS(status) == 0);
  CHECK(messages.find("saved 'here'") != std::string::npos);
  CHECK(messages.find("commands:2: unknown command 'fly'") != std::string::npos);
  CHECK(Slurp(points).find("\"here\"") != std::string::npos);
}

TEST_CASE("optix-track on Aravis's fake camera keeps only the newest frame under a slow tracker",
          "[optix_track][aravis]") {
  const std::string stats = Data().path("stats_live.json");
  const Run run = Track("--calib " + Data().path("calib_512.yaml") +
                        " --input aravis:Fake_1 --fps 50 --duration 1.5 --slow-ms 100 --quiet --stats " + stats);
  INFO(run.err);
  if (run.err.find("no Aravis support") != std::string::npos) return;
  REQUIRE(run.code == 0);
  const nlohmann::json s = nlohmann::json::parse(Slurp(stats));
  CHECK(s["live"] == true);
  const int processed = s["frames_processed"];
  CHECK(processed >= 3);
  CHECK(processed <= 16);  // ~1.5 s at >= 100 ms per frame
  CHECK(s["frames_dropped"].get<int>() > 0);
  CHECK(s["frames_in"].get<int>() > processed);
  const auto rows = ParseCsv(run.out);
  REQUIRE(rows.size() == static_cast<std::size_t>(processed) + 1);
  // Frame indices count the camera's frames: the dropped ones show as gaps.
  CHECK(std::stoi(rows.back()[0]) > processed);
}

TEST_CASE("optix-track stops cleanly on SIGINT", "[optix_track][aravis]") {
  const std::string out = Data().path("sigint.csv");
  const std::string command = kExe + " --calib " + Data().path("calib_512.yaml") +
                              " --input aravis:Fake_1 --quiet --output " + out + " < /dev/null 2> " +
                              Data().path("sigint.err") + " & pid=$!; sleep 4; kill -INT $pid; wait $pid";
  const int status = std::system(command.c_str());
  if (Slurp(Data().path("sigint.err")).find("no Aravis support") != std::string::npos) return;
  INFO(Slurp(Data().path("sigint.err")));
  REQUIRE(WIFEXITED(status));
  CHECK(WEXITSTATUS(status) == 0);
  const auto rows = ParseCsv(Slurp(out));
  REQUIRE(rows.size() >= 2);  // header + at least one pose, flushed
  CHECK(rows[0][0] == "frame");
}

TEST_CASE("optix-track bad inputs: exit codes and one-line messages", "[optix_track][errors]") {
  Run run = Track(Pattern());
  CHECK(run.code == 2);
  CHECK(run.err.find("--calib") != std::string::npos);
  run = Track(Calib() + " " + Pattern() + " --format xml");
  CHECK(run.code == 2);

  run = Track("--calib " + Data().path("missing.yaml") + " " + Pattern());
  CHECK(run.code == 4);
  CHECK(run.err.find(Data().path("missing.yaml")) != std::string::npos);
  run = Track("--calib " + Data().path("calib_512.yaml") + " " + Pattern());
  CHECK(run.code == 4);
  CHECK(run.err.find("calibration is for 512x512 images") != std::string::npos);

  run = Track(Calib() + " --input " + Data().path("missing.mp4"));
  CHECK(run.code == 3);
  CHECK(run.err == "optix-track: error: " + Data().path("missing.mp4") + ": no such file or directory\n");
  const std::string bad_events = Data().path("bad_events.txt");
  std::ofstream(bad_events) << "0 save A\n5 jump\n";
  run = Track(Calib() + " " + Pattern() + " --events " + bad_events);
  CHECK(run.code == 3);
  CHECK(run.err.find(bad_events + ":2: unknown command 'jump'") != std::string::npos);
  const std::string bad_points = Data().path("bad_points.json");
  std::ofstream(bad_points) << "not json";
  run = Track(Calib() + " " + Pattern() + " --points " + bad_points);
  CHECK(run.code == 3);
  CHECK(run.err.find(bad_points) != std::string::npos);

  run = Track(Calib() + " " + Pattern() + " --output /nonexistent_dir/out.csv");
  CHECK(run.code == 6);
  CHECK(run.err.find("/nonexistent_dir/out.csv") != std::string::npos);

  run = Track("--calib " + Data().path("calib_512.yaml") + " --input aravis:NoSuchCamera_42");
  if (run.err.find("no Aravis support") == std::string::npos) {
    CHECK(run.code == 5);
    CHECK(run.err.find("NoSuchCamera_42") != std::string::npos);
  }
  run = Track(Calib() + " --input v4l2:99");
  CHECK(run.code == 5);
  CHECK(run.err.find("/dev/video99") != std::string::npos);
}

TEST_CASE("optix-track events: applied before their frame is tracked, a save and what follows it after", "[optix_track]") {
  // 3 target A fails (A is saved only at frame 5); 5 save A + 5 target A: A holds frame 5's pose and row 5 already
  // shows the target; 8 untarget: row 8 has none; 9 quit: row 9 is the last one.
  const std::string events = Data().path("order_events.txt");
  std::ofstream(events) << "3 target A\n5 save A\n5 target A\n8 untarget\n9 quit\n";
  const Run run = Track(Calib() + " " + Pattern() + " --events " + events);
  INFO(run.err);
  REQUIRE(run.code == 0);
  const auto rows = ParseCsv(run.out);
  REQUIRE(rows.size() == 11);  // header + frames 0..9
  CHECK(rows.back()[0] == "9");
  CHECK(rows[4][8].empty());
  CHECK(rows[6][8] == "A");
  CHECK(rows[6][11] == "0.000");  // row 5: at the position just saved
  CHECK(rows[8][8] == "A");
  CHECK(rows[9][8].empty());
  CHECK(run.err.find("frame 3: target failed") != std::string::npos);
  CHECK(run.err.find("frame 5: saved 'A'") != std::string::npos);
  CHECK(rows[0].back() == "reason");
}
