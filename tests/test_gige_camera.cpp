// Live capture over real GigE Vision on the loopback interface, started and stopped by the tests:
//   - Aravis's stock simulator `arv-fake-gv-camera-0.8 -i 127.0.0.1`: optix-track runs against it by device id,
//     saves a position from stdin, stops on `quit` and on SIGINT; and the camera is killed (kill -9) mid-run and
//     started again: optix-track reports the outage, holds the pose and the saved points, reconnects, goes on.
//   - optix_test_gige_camera (gige_test_camera.cpp): the same Aravis GigE camera engine with simulator floor frames
//     written by its fill-pattern callback along a known path: the tracked motion matches the ground truth, also
//     across a kill -9 and restart of the camera; and AravisSource itself reports the lost camera.
// GigE Vision cameras answer on UDP port 3956 of their interface, so only one can run on 127.0.0.1 at a time: the
// tests take an exclusive lock file (also across test processes of other build trees) before starting one.
#include "optix/calibration_file.hpp"
#include "optix/capture.hpp"
#include "optix/sim/floor_texture.hpp"
#include "optix/sim/renderer.hpp"

#include "text_test_util.hpp"

#include <catch2/catch.hpp>
#include <nlohmann/json.hpp>
#include <opencv2/imgcodecs.hpp>

#include <fcntl.h>
#include <signal.h>
#include <sys/file.h>
#include <sys/wait.h>
#include <unistd.h>

#include <algorithm>
#include <chrono>
#include <cmath>
#include <cstdio>
#include <cstdlib>
#include <filesystem>
#include <fstream>
#include <functional>
#include <sstream>
#include <string>
#include <thread>
#include <vector>

using namespace optix;
namespace fs = std::filesystem;
using Clock = std::chrono::steady_clock;

namespace {

const std::string kTrackExe = OPTIX_TRACK_EXE;
const std::string kTestCameraExe = OPTIX_TEST_GIGE_CAMERA_EXE;
const std::string kStockCameraExe = OPTIX_ARV_FAKE_GV_CAMERA;  // empty when aravis-tools is not installed

using optix::testing::ParseCsv;
using optix::testing::Slurp;

struct Workspace {
  Workspace() : dir(fs::temp_directory_path() / ("optix_gige_" + std::to_string(::getpid()))) {
    fs::remove_all(dir);
    fs::create_directories(dir);
    CameraCalibration c;
    c.image_width = 320;
    c.image_height = 240;
    c.camera_matrix << 200.0, 0.0, 160.0, 0.0, 200.0, 120.0, 0.0, 0.0, 1.0;
    c.distortion_coefficients = {-0.05, 0.01, 0.0, 0.0, 0.0};
    c.floor_distance_mm = 170.0;
    SaveCalibrationFile(path("calib.yaml"), c);
    c.distortion_coefficients = {0.0, 0.0, 0.0, 0.0, 0.0};  // optix_test_gige_camera's camera
    SaveCalibrationFile(path("calib_pinhole.yaml"), c);
    c.image_width = 512;  // arv-fake-gv-camera's default image
    c.image_height = 512;
    c.camera_matrix << 300.0, 0.0, 256.0, 0.0, 300.0, 256.0, 0.0, 0.0, 1.0;
    SaveCalibrationFile(path("calib_512.yaml"), c);
  }
  ~Workspace() { fs::remove_all(dir); }
  std::string path(const std::string& name) const { return (dir / name).string(); }
  fs::path dir;
};

const Workspace& Data() {
  static const Workspace workspace;
  return workspace;
}

// Exclusive use of UDP port 3956 on 127.0.0.1 (flock: released when the process dies).
class LoopbackLock {
 public:
  LoopbackLock() {
    fd_ = ::open("/tmp/optix-gige-loopback.lock", O_CREAT | O_RDWR, 0666);
    const auto until = Clock::now() + std::chrono::seconds(300);
    while (fd_ >= 0 && ::flock(fd_, LOCK_EX | LOCK_NB) != 0) {
      if (Clock::now() > until) {
        ::close(fd_);
        fd_ = -1;
        break;
      }
      std::this_thread::sleep_for(std::chrono::milliseconds(100));
    }
  }
  ~LoopbackLock() {
    if (fd_ >= 0) ::close(fd_);
  }
  bool held() const { return fd_ >= 0; }

 private:
  int fd_ = -1;
};

// A child process; killed (SIGKILL) and reaped by the destructor on every path out of a test.
class Child {
 public:
  Child() = default;
  Child(const std::vector<std::string>& argv, const std::string& out_path, const std::string& err_path,
        bool stdin_pipe) {
    int pipe_fds[2] = {-1, -1};
    if (stdin_pipe && ::pipe(pipe_fds) != 0) return;
    std::vector<char*> args;
    for (const std::string& a : argv) args.push_back(const_cast<char*>(a.c_str()));
    args.push_back(nullptr);
    pid_ = ::fork();
    if (pid_ == 0) {
      ::setpgid(0, 0);  // own process group: a terminal's SIGINT never reaches it, only ours
      if (stdin_pipe) {
        ::dup2(pipe_fds[0], 0);
        ::close(pipe_fds[1]);
      } else {
        const int null_fd = ::open("/dev/null", O_RDONLY);
        ::dup2(null_fd, 0);
      }
      const int out = ::open(out_path.c_str(), O_CREAT | O_TRUNC | O_WRONLY, 0644);
      const int err = ::open(err_path.c_str(), O_CREAT | O_TRUNC | O_WRONLY, 0644);
      ::dup2(out, 1);
      ::dup2(err, 2);
      ::execv(args[0], args.data());
      std::_Exit(127);
    }
    if (stdin_pipe) {
      ::close(pipe_fds[0]);
      stdin_fd_ = pipe_fds[1];
    }
  }
  Child(const Child&) = delete;
  Child& operator=(const Child&) = delete;
  Child(Child&& other) noexcept { *this = std::move(other); }
  Child& operator=(Child&& other) noexcept {
    Kill();
    pid_ = other.pid_;
    stdin_fd_ = other.stdin_fd_;
    other.pid_ = -1;
    other.stdin_fd_ = -1;
    return *this;
  }
  ~Child() { Kill(); }

  bool running() const { return pid_ > 0; }
  void Write(const std::string& text) {
    if (stdin_fd_ >= 0) CHECK(::write(stdin_fd_, text.data(), text.size()) == static_cast<ssize_t>(text.size()));
  }
  void Signal(int signal_number) {
    if (pid_ > 0) ::kill(pid_, signal_number);
  }
  /// Waits up to timeout for the exit; returns the exit code, -1 for a timeout (the child is then killed) or
  /// 128 + signal when a signal ended it.
  int Wait(std::chrono::milliseconds timeout) {
    const auto until = Clock::now() + timeout;
    while (pid_ > 0) {
      int status = 0;
      const pid_t done = ::waitpid(pid_, &status, WNOHANG);
      if (done == pid_) {
        pid_ = -1;
        CloseStdin();
        return WIFEXITED(status) ? WEXITSTATUS(status) : 128 + WTERMSIG(status);
      }
      if (Clock::now() > until) {
        Kill();
        return -1;
      }
      std::this_thread::sleep_for(std::chrono::milliseconds(20));
    }
    return -1;
  }
  void Kill() {
    CloseStdin();
    if (pid_ > 0) {
      ::kill(pid_, SIGKILL);
      ::waitpid(pid_, nullptr, 0);
      pid_ = -1;
    }
  }

 private:
  void CloseStdin() {
    if (stdin_fd_ >= 0) ::close(stdin_fd_);
    stdin_fd_ = -1;
  }
  pid_t pid_ = -1;
  int stdin_fd_ = -1;
};

// Polls until predicate() holds or timeout passes.
bool WaitFor(const std::function<bool()>& predicate, std::chrono::milliseconds timeout) {
  const auto until = Clock::now() + timeout;
  while (!predicate()) {
    if (Clock::now() > until) return false;
    std::this_thread::sleep_for(std::chrono::milliseconds(50));
  }
  return true;
}

bool Contains(const std::string& path, const std::string& text) { return Slurp(path).find(text) != std::string::npos; }

// A camera answering on 127.0.0.1: Aravis opens it (discovery + GVCP control) and can read a frame.
bool CameraAnswers(const std::string& device_id, std::chrono::milliseconds timeout) {
  return WaitFor(
      [&device_id] {
        CaptureOptions options;
        options.timeout_ms = 1000;
        std::string error;
        auto source = OpenFrameSource("aravis:" + device_id, options, &error);
        if (!source) return false;
        Frame frame;
        const bool ok = source->Next(&frame, &error) == FrameStatus::kOk;
        source->Interrupt();
        return ok;
      },
      timeout);
}

std::size_t RowCount(const std::string& csv_path) {
  const auto rows = ParseCsv(Slurp(csv_path));
  return rows.empty() ? 0 : rows.size() - 1;
}

// The stock simulator on 127.0.0.1, ready to stream.
Child StartStockCamera(const std::string& tag) {
  Child camera({kStockCameraExe, "-i", "127.0.0.1"}, Data().path(tag + ".cam.out"), Data().path(tag + ".cam.err"),
               false);
  REQUIRE(camera.running());
  INFO(Slurp(Data().path(tag + ".cam.err")));
  REQUIRE(CameraAnswers("127.0.0.1", std::chrono::seconds(20)));
  return camera;
}

// optix_test_gige_camera on 127.0.0.1 along from -> to, ready to stream.
Child StartTestCamera(const std::string& tag, const std::string& from, const std::string& to) {
  const std::string out = Data().path(tag + ".cam.out"), err = Data().path(tag + ".cam.err");
  Child camera({kTestCameraExe, "--calib", Data().path("calib_pinhole.yaml"), "--from", from, "--to", to, "--hold", "20",
                "--move", "40", "--lifetime-s", "240"},
               out, err, false);
  REQUIRE(camera.running());
  const bool ready = WaitFor([&] { return Contains(out, "ready") || Contains(err, "error"); }, std::chrono::seconds(60));
  INFO(Slurp(err));
  REQUIRE(ready);
  REQUIRE(Contains(out, "ready"));
  return camera;
}

// Writes a points file holding `name`, saved by optix-track on one rendered floor frame of calib_path's camera.
void SavePositionOnRenderedFrame(const std::string& calib_path, const std::string& points, const std::string& name) {
  const CameraCalibration calibration = LoadCalibrationFile(calib_path);
  sim::TextureOptions texture_options;
  texture_options.kind = sim::TextureKind::kTerrazzo;
  texture_options.seed = 5;
  const auto texture = sim::MakeFloorTexture(texture_options);
  sim::RenderOptions render;
  render.max_time_samples = 1;
  render.supersampling = 1;
  const cv::Mat frame = sim::RenderFrame(*texture, calibration, SE2(), SE2(), render, 1);
  fs::create_directories(Data().dir / "saved");
  REQUIRE(cv::imwrite((Data().dir / "saved" / "frame_000000.png").string(), frame));
  std::ofstream(Data().path("saved_events.txt")) << "0 save " << name << "\n";
  fs::remove(points);
  Child track({kTrackExe, "--calib", calib_path, "--input", (Data().dir / "saved" / "frame_%06d.png").string(),
               "--events", Data().path("saved_events.txt"), "--points", points, "--quiet"},
              Data().path("saved.out"), Data().path("saved.err"), false);
  INFO(Slurp(Data().path("saved.err")));
  REQUIRE(track.Wait(std::chrono::seconds(60)) == 0);
}

bool HaveStockCamera() {
  if (!kStockCameraExe.empty() && fs::exists(kStockCameraExe)) return true;
  WARN("arv-fake-gv-camera-0.8 not found (Debian package aravis-tools, scripts/setup.sh installs it): the tests "
       "against Aravis's stock GigE Vision simulator did not run");
  return false;
}

struct Row {
  long long frame = -1;
  double t_s = 0.0, x_mm = 0.0, y_mm = 0.0, yaw_deg = 0.0;
  std::string status, target, on_target, reason;
};

std::vector<Row> Rows(const std::string& csv_path) {
  std::vector<Row> rows;
  const auto cells = ParseCsv(Slurp(csv_path));
  for (std::size_t i = 1; i < cells.size(); ++i) {
    const auto& c = cells[i];
    if (c.size() != cells[0].size()) continue;  // a line still being written
    Row r;
    r.frame = std::stoll(c[0]);
    r.t_s = std::stod(c[1]);
    r.x_mm = std::stod(c[2]);
    r.y_mm = std::stod(c[3]);
    r.yaw_deg = std::stod(c[4]);
    r.status = c[5];
    r.target = c[8];
    r.on_target = c[13];
    r.reason = c.back();
    rows.push_back(r);
  }
  return rows;
}

}  // namespace

TEST_CASE("optix-track reads arv-fake-gv-camera over GigE Vision on loopback: quit, latest frame, SIGINT",
          "[gige][optix_track]") {
  if (!HaveStockCamera()) return;
  LoopbackLock lock;
  REQUIRE(lock.held());
  Child camera = StartStockCamera("stock");

  // By the camera's address as its device id (an id found by discovery may come back through another interface's
  // broadcast when the camera listens on 127.0.0.1, and Aravis then talks to it from that interface), commands
  // from stdin, quit.
  const std::string out = Data().path("stock.csv"), err = Data().path("stock.err"), stats = Data().path("stock.json");
  Child track({kTrackExe, "--calib", Data().path("calib_512.yaml"), "--input", "aravis:127.0.0.1",
               "--commands", "-", "--stats", stats, "--output", out},
              out + ".stdout", err, true);
  REQUIRE(WaitFor([&] { return RowCount(out) >= 10; }, std::chrono::seconds(30)));
  track.Write("quit\n");
  const int code = track.Wait(std::chrono::seconds(20));
  INFO(Slurp(err));
  CHECK(code == 0);
  CHECK(Contains(err, "tracking aravis camera 127.0.0.1"));
  CHECK(Contains(err, ": quit"));
  const nlohmann::json s = nlohmann::json::parse(Slurp(stats));
  CHECK(s["live"] == true);
  CHECK(s["frames_processed"].get<int>() >= 10);
  CHECK(s["camera_outages"] == 0);
  const auto rows = ParseCsv(Slurp(out));
  REQUIRE(rows.size() >= 11);
  CHECK(rows[0][0] == "frame");

  // A slow tracker (150 ms a frame at 25 fps) takes the newest frame; stopped by SIGINT: exit 0, rows flushed.
  const std::string out2 = Data().path("stock_sigint.csv"), err2 = Data().path("stock_sigint.err");
  const std::string stats2 = Data().path("stock_sigint.json");
  Child again({kTrackExe, "--calib", Data().path("calib_512.yaml"), "--input", "aravis:127.0.0.1", "--quiet",
               "--output", out2, "--slow-ms", "150", "--stats", stats2},
              out2 + ".stdout", err2, false);
  REQUIRE(WaitFor([&] { return RowCount(out2) >= 5; }, std::chrono::seconds(30)));
  again.Signal(SIGINT);
  const int code2 = again.Wait(std::chrono::seconds(20));
  INFO(Slurp(err2));
  CHECK(code2 == 0);
  const auto rows2 = ParseCsv(Slurp(out2));
  REQUIRE(rows2.size() >= 6);
  CHECK(rows2.back().size() == rows2[0].size());  // the last row is complete
  const nlohmann::json s2 = nlohmann::json::parse(Slurp(stats2));
  CHECK(s2["frames_dropped"].get<int>() > 0);
  CHECK(s2["frames_in"].get<int>() > s2["frames_processed"].get<int>());
  CHECK(std::stoll(rows2.back()[0]) > static_cast<long long>(rows2.size()) - 1);  // gaps: the dropped frames
}

TEST_CASE("optix-track survives kill -9 of arv-fake-gv-camera: outage rows, held pose and points, reconnect",
          "[gige][optix_track][reliability]") {
  if (!HaveStockCamera()) return;
  LoopbackLock lock;
  REQUIRE(lock.held());
  // A saved position from an earlier run (arv-fake-gv-camera's ramp image has no features to save on).
  const std::string points = Data().path("outage_points.json");
  SavePositionOnRenderedFrame(Data().path("calib_512.yaml"), points, "before");
  REQUIRE(Contains(points, "\"before\""));
  Child camera = StartStockCamera("outage");
  const std::string out = Data().path("outage.csv"), err = Data().path("outage.err");
  const std::string stats = Data().path("outage.json");
  Child track({kTrackExe, "--calib", Data().path("calib_512.yaml"), "--input", "aravis:127.0.0.1", "--commands",
               "-", "--points", points, "--stats", stats, "--output", out, "--timeout-ms", "500",
               "--reconnect-attempts", "40", "--reconnect-delay-ms", "200", "--reconnect-max-delay-ms", "1000"},
              out + ".stdout", err, true);
  track.Write("target before\n");
  REQUIRE(WaitFor([&] { return RowCount(out) >= 10; }, std::chrono::seconds(30)));

  camera.Signal(SIGKILL);
  camera.Wait(std::chrono::seconds(5));
  INFO(Slurp(err));
  REQUIRE(WaitFor([&] { return Contains(err, "camera disconnected") || Contains(err, "times in a row"); },
                  std::chrono::seconds(20)));
  // Started again once an attempt has failed while it was away.
  REQUIRE(WaitFor([&] { return Contains(err, "reconnect attempt 1/40 failed"); }, std::chrono::seconds(40)));
  camera = Child({kStockCameraExe, "-i", "127.0.0.1"}, Data().path("outage2.cam.out"),
                 Data().path("outage2.cam.err"), false);
  REQUIRE(WaitFor([&] { return Contains(err, "reconnected after"); }, std::chrono::seconds(40)));
  const std::size_t rows_at_reconnect = RowCount(out);
  REQUIRE(WaitFor([&] { return RowCount(out) >= rows_at_reconnect + 10; }, std::chrono::seconds(30)));
  track.Write("quit\n");
  const int code = track.Wait(std::chrono::seconds(20));
  CHECK(code == 0);

  const std::vector<Row> rows = Rows(out);
  REQUIRE(rows.size() > 20);
  std::size_t first_outage = rows.size(), last_outage = 0, outage_rows = 0;
  for (std::size_t i = 0; i < rows.size(); ++i) {
    if (i > 0) {
      CHECK(rows[i].frame > rows[i - 1].frame);  // frame numbers go on across the reconnect
      CHECK(rows[i].t_s >= rows[i - 1].t_s);
    }
    if (rows[i].reason.find("camera disconnected") == std::string::npos) continue;
    ++outage_rows;
    first_outage = std::min(first_outage, i);
    last_outage = i;
    CHECK(rows[i].status == "lost");
  }
  REQUIRE(outage_rows >= 2);  // the loss and at least one failed attempt
  REQUIRE(first_outage > 0);
  REQUIRE(last_outage + 1 < rows.size());
  CHECK(last_outage - first_outage + 1 == outage_rows);  // one contiguous gap
  const Row& held = rows[first_outage - 1];
  CHECK(held.target == "before");
  for (std::size_t i = first_outage; i <= last_outage; ++i) {  // the pose is held exactly during the outage
    CHECK(rows[i].target == "before");
    CHECK(rows[i].on_target == "0");
    CHECK(rows[i].x_mm == held.x_mm);
    CHECK(rows[i].y_mm == held.y_mm);
    CHECK(rows[i].yaw_deg == held.yaw_deg);
  }
  CHECK(rows[last_outage].t_s - rows[first_outage].t_s > 0.5);  // host time runs on through the gap
  CHECK(rows.size() - last_outage - 1 >= 10);                    // tracking went on after the reconnect
  CHECK(Contains(err, "loaded 1 saved positions"));
  CHECK(Contains(points, "\"before\""));  // saved positions kept on disk
  const nlohmann::json s = nlohmann::json::parse(Slurp(stats));
  CHECK(s["camera_outages"] == 1);
  CHECK(s["camera_reconnects"] == 1);
  CHECK(s["camera_outage_s"].get<double>() > 0.5);
  // One warning line for the loss and one for the reconnect.
  const std::string messages = Slurp(err);
  CHECK(messages.find("; holding the last pose, reconnecting (up to 40 attempts)\n") != std::string::npos);
  CHECK(messages.find("aravis camera 127.0.0.1: reconnected after ") != std::string::npos);
}

TEST_CASE("AravisSource reports a GigE camera that disappears as 'camera disconnected'", "[gige][aravis]") {
  LoopbackLock lock;
  REQUIRE(lock.held());
  Child camera = StartTestCamera("source", "0,0,0", "0,0,0");
  CaptureOptions options;
  options.timeout_ms = 500;
  std::string error;
  auto source = OpenFrameSource("aravis:127.0.0.1", options, &error);
  INFO(error);
  REQUIRE(source);
  Frame frame;
  REQUIRE(source->Next(&frame, &error) == FrameStatus::kOk);
  CHECK(frame.grey.cols == 320);
  CHECK(frame.grey.rows == 240);
  camera.Kill();
  // Timeouts first, then the GigE Vision heartbeat gives up on the camera (a few seconds).
  FrameStatus status = FrameStatus::kOk;
  const auto until = Clock::now() + std::chrono::seconds(30);
  while (Clock::now() < until) {
    status = source->Next(&frame, &error);
    if (status != FrameStatus::kOk && status != FrameStatus::kTimeout) break;
  }
  CHECK(status == FrameStatus::kError);
  CHECK(error == "aravis camera 127.0.0.1: camera disconnected (control lost)");
}

TEST_CASE("optix-track follows rendered floor frames sent over GigE Vision, across a camera kill and restart",
          "[gige][optix_track][reliability]") {
  LoopbackLock lock;
  REQUIRE(lock.held());
  // First camera: 20 frames at the origin, 40 frames to (12 mm, 6 mm, 3 deg), then still.
  Child camera = StartTestCamera("floor1", "0,0,0", "12,6,3");
  const std::string out = Data().path("floor.csv"), err = Data().path("floor.err");
  const std::string points = Data().path("floor_points.json");
  Child track({kTrackExe, "--calib", Data().path("calib_pinhole.yaml"), "--input", "aravis:127.0.0.1", "--commands",
               "-", "--points", points, "--output", out, "--timeout-ms", "500", "--reconnect-attempts", "40",
               "--reconnect-delay-ms", "200", "--reconnect-max-delay-ms", "1000"},
              out + ".stdout", err, true);
  INFO(Slurp(err));
  REQUIRE(WaitFor([&] { return Contains(Data().path("floor1.cam.out"), "done"); }, std::chrono::seconds(60)));
  std::this_thread::sleep_for(std::chrono::milliseconds(500));  // a few frames at the end of the path
  track.Write("save middle\n");
  REQUIRE(WaitFor([&] { return Contains(points, "\"middle\""); }, std::chrono::seconds(10)));
  const std::vector<Row> segment1 = Rows(out);
  REQUIRE(segment1.size() >= 10);

  // Ground truth of the first segment: the first row is at the origin (hold), the last at the end of the path,
  // and every row lies on the straight path with the yaw that belongs to its position on it.
  CHECK(segment1.front().x_mm == Approx(0.0).margin(0.5));
  const Row& end1 = segment1.back();
  CHECK(end1.x_mm == Approx(12.0).margin(1.5));
  CHECK(end1.y_mm == Approx(6.0).margin(1.5));
  CHECK(end1.yaw_deg == Approx(3.0).margin(0.3));
  for (const Row& r : segment1) {
    const double f = std::clamp((r.x_mm * 12.0 + r.y_mm * 6.0) / (12.0 * 12.0 + 6.0 * 6.0), 0.0, 1.0);
    CHECK(std::hypot(r.x_mm - 12.0 * f, r.y_mm - 6.0 * f) < 1.5);
    CHECK(r.yaw_deg == Approx(3.0 * f).margin(0.4));
    CHECK(r.status != "lost");
  }

  // The camera dies; a new one starts where the first stopped and moves on to (20 mm, -4 mm, -2 deg).
  camera.Kill();
  REQUIRE(WaitFor([&] { return Contains(err, "holding the last pose"); }, std::chrono::seconds(20)));
  camera = StartTestCamera("floor2", "12,6,3", "20,-4,-2");
  REQUIRE(WaitFor([&] { return Contains(err, "reconnected after"); }, std::chrono::seconds(40)));
  REQUIRE(WaitFor([&] { return Contains(Data().path("floor2.cam.out"), "done"); }, std::chrono::seconds(60)));
  std::this_thread::sleep_for(std::chrono::milliseconds(500));
  track.Write("quit\n");
  CHECK(track.Wait(std::chrono::seconds(20)) == 0);

  const std::vector<Row> rows = Rows(out);
  REQUIRE(rows.size() > segment1.size() + 10);
  bool seen_outage = false;
  for (std::size_t i = segment1.size(); i < rows.size(); ++i) {
    const Row& r = rows[i];
    if (r.reason.find("camera disconnected") != std::string::npos) {
      seen_outage = true;
      CHECK(r.x_mm == end1.x_mm);  // held exactly
      CHECK(r.y_mm == end1.y_mm);
      CHECK(r.yaw_deg == end1.yaw_deg);
      continue;
    }
    if (!seen_outage) continue;
    CHECK(r.status != "lost");
  }
  CHECK(seen_outage);
  const Row& end2 = rows.back();
  CHECK(end2.x_mm == Approx(20.0).margin(2.0));
  CHECK(end2.y_mm == Approx(-4.0).margin(2.0));
  CHECK(end2.yaw_deg == Approx(-2.0).margin(0.4));
  CHECK(Contains(points, "\"middle\""));
}
