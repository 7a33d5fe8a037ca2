// Trajectory and events files (trajectory_io.hpp): round trips, layout tolerance, errors naming file and line.
#include "optix/trajectory_io.hpp"

#include <catch2/catch.hpp>

#include <cstdio>
#include <filesystem>
#include <fstream>
#include <functional>
#include <string>

#include <unistd.h>

namespace fs = std::filesystem;
using optix::SE2;
using optix::TrajectoryIoError;
using optix::TrajectorySample;

namespace {

/// A fresh directory under the system temp dir, removed at scope exit.
struct TempDir {
  fs::path path;
  explicit TempDir(const std::string& tag) {
    path = fs::temp_directory_path() / ("optix_test_trajectory_io_" + tag + "_" + std::to_string(::getpid()));
    fs::remove_all(path);
    fs::create_directories(path);
  }
  ~TempDir() {
    std::error_code ec;
    fs::remove_all(path, ec);
  }
  std::string Write(const std::string& name, const std::string& text) const {
    const fs::path file = path / name;
    std::ofstream(file) << text;
    return file.string();
  }
};

std::string ErrorOf(const std::function<void()>& fn) {
  try {
    fn();
  } catch (const TrajectoryIoError& e) {
    return e.what();
  }
  return "";
}

std::vector<TrajectorySample> Spiral() {
  std::vector<TrajectorySample> t;
  for (int i = 0; i < 50; ++i) {
    TrajectorySample s;
    s.frame = i;
    s.t_s = i / 30.0;
    s.T_world_base = SE2(100.0 * std::cos(0.2 * i) + 0.12345, 37.5 * i, 0.13 * i - 3.0);
    t.push_back(s);
  }
  return t;
}

}  // namespace

TEST_CASE("CSV round trip", "[trajectory_io]") {
  TempDir dir("csv");
  const std::string file = (dir.path / "poses.csv").string();
  const auto written = Spiral();
  optix::WriteTrajectoryCsv(file, written);
  optix::TrajectoryFormat format = optix::TrajectoryFormat::kTum;
  const auto read = optix::ReadTrajectory(file, &format);
  CHECK(format == optix::TrajectoryFormat::kCsv);
  REQUIRE(read.size() == written.size());
  for (std::size_t i = 0; i < read.size(); ++i) {
    CHECK(read[i].frame == written[i].frame);
    CHECK(read[i].t_s == Approx(written[i].t_s).margin(1e-6));
    CHECK(read[i].T_world_base.x_mm() == Approx(written[i].T_world_base.x_mm()).margin(1e-4));
    CHECK(read[i].T_world_base.y_mm() == Approx(written[i].T_world_base.y_mm()).margin(1e-4));
    CHECK(read[i].T_world_base.yaw_rad() == Approx(written[i].T_world_base.yaw_rad()).margin(1e-7));
  }
}

TEST_CASE("CSV: extra columns, other orders, lost frames", "[trajectory_io]") {
  TempDir dir("csv_layout");
  const std::string tracker = dir.Write("track.csv",
                                        "frame,t_s,x_mm,y_mm,yaw_deg,status,mode,inliers\r\n"
                                        "0,0.0,0,0,0,ok,relative,120\r\n"
                                        "1,0.033,1.5,-2,90,ok,absolute,99\r\n"
                                        "2,0.066,,,,lost,relative,0\r\n"
                                        "3,0.1,nan,0,0,lost,relative,0\r\n"
                                        "\r\n"
                                        "4,0.133,3,4,-180,ok,relative,80\r\n");
  std::size_t without_pose = 0;
  const auto t = optix::ReadTrajectoryCsv(tracker, &without_pose);
  REQUIRE(t.size() == 3);
  CHECK(without_pose == 2);
  CHECK(t[1].T_world_base.yaw_deg() == Approx(90.0));
  CHECK(t[2].frame == 4);
  CHECK(t[2].T_world_base.yaw_deg() == Approx(180.0));

  const std::string reordered = dir.Write("reordered.csv", "yaw_deg,x_mm,frame,y_mm,t_s\n10,1,7,2,0.5\n");
  const auto r = optix::ReadTrajectoryCsv(reordered);
  REQUIRE(r.size() == 1);
  CHECK(r[0].frame == 7);
  CHECK(r[0].T_world_base.x_mm() == 1.0);
  CHECK(r[0].T_world_base.y_mm() == 2.0);
  CHECK(r[0].T_world_base.yaw_deg() == Approx(10.0));
}

TEST_CASE("CSV errors name the file and line", "[trajectory_io]") {
  TempDir dir("csv_errors");
  const std::string no_header = dir.Write("no_header.csv", "0,0,0,0,0\n");
  std::string e = ErrorOf([&] { optix::ReadTrajectory(no_header); });
  CHECK(e.find("no_header.csv:1:") != std::string::npos);

  const std::string missing = dir.Write("missing.csv", "frame,t_s,x_mm,y_mm\n0,0,0,0\n");
  e = ErrorOf([&] { optix::ReadTrajectoryCsv(missing); });
  CHECK(e.find("missing.csv:1:") != std::string::npos);
  CHECK(e.find("yaw_deg") != std::string::npos);

  const std::string bad = dir.Write("bad.csv", "frame,t_s,x_mm,y_mm,yaw_deg\n0,0,0,0,0\n1,0.1,abc,0,0\n");
  e = ErrorOf([&] { optix::ReadTrajectoryCsv(bad); });
  CHECK(e.find("bad.csv:3:") != std::string::npos);
  CHECK(e.find("x_mm 'abc'") != std::string::npos);

  const std::string short_row = dir.Write("short.csv", "frame,t_s,x_mm,y_mm,yaw_deg\n0,0,0\n");
  CHECK(ErrorOf([&] { optix::ReadTrajectoryCsv(short_row); }).find("short.csv:2:") != std::string::npos);

  const std::string frame = dir.Write("frame.csv", "frame,t_s,x_mm,y_mm,yaw_deg\n1.5,0,0,0,0\n");
  CHECK(ErrorOf([&] { optix::ReadTrajectoryCsv(frame); }).find("frame '1.5'") != std::string::npos);

  const std::string empty = dir.Write("empty.csv", "");
  CHECK(ErrorOf([&] { optix::ReadTrajectory(empty); }).find("empty.csv: empty file") != std::string::npos);

  const std::string absent = (dir.path / "absent.csv").string();
  CHECK(ErrorOf([&] { optix::ReadTrajectory(absent); }).find("absent.csv: cannot open") != std::string::npos);
  CHECK(ErrorOf([&] { optix::WriteTrajectoryCsv((dir.path / "no" / "dir.csv").string(), {}); })
            .find("cannot open for writing") != std::string::npos);
}

TEST_CASE("TUM round trip and yaw from quaternions", "[trajectory_io]") {
  TempDir dir("tum");
  const std::string file = (dir.path / "poses.tum").string();
  const auto written = Spiral();
  optix::WriteTrajectoryTum(file, written);
  optix::TrajectoryFormat format = optix::TrajectoryFormat::kCsv;
  const auto read = optix::ReadTrajectory(file, &format);
  CHECK(format == optix::TrajectoryFormat::kTum);
  REQUIRE(read.size() == written.size());
  for (std::size_t i = 0; i < read.size(); ++i) {
    CHECK(read[i].frame == static_cast<std::int64_t>(i));
    CHECK(read[i].T_world_base.x_mm() == Approx(written[i].T_world_base.x_mm()).margin(1e-3));
    CHECK(read[i].T_world_base.y_mm() == Approx(written[i].T_world_base.y_mm()).margin(1e-3));
    CHECK(std::abs(optix::WrapAngleRad(read[i].T_world_base.yaw_rad() - written[i].T_world_base.yaw_rad())) < 1e-8);
  }
  // evo-style file: comment, 90 degrees about z (qz = qw = sqrt(1/2)).
  const std::string evo = dir.Write("evo.txt", "# timestamp tx ty tz qx qy qz qw\n"
                                               "1.0 0.5 -0.25 0.0 0 0 0.7071067811865476 0.7071067811865476\n");
  const auto e = optix::ReadTrajectory(evo);
  REQUIRE(e.size() == 1);
  CHECK(e[0].T_world_base.x_mm() == Approx(500.0));
  CHECK(e[0].T_world_base.y_mm() == Approx(-250.0));
  CHECK(e[0].T_world_base.yaw_deg() == Approx(90.0));

  const std::string seven = dir.Write("seven.tum", "1 2 3 4 5 6 7\n");
  CHECK(ErrorOf([&] { optix::ReadTrajectoryTum(seven); }).find("seven.tum:1: expected 8 values") !=
        std::string::npos);
  const std::string unnormalised = dir.Write("q.tum", "1 0 0 0 0 0 0 2\n");
  CHECK(ErrorOf([&] { optix::ReadTrajectoryTum(unnormalised); }).find("unit length") != std::string::npos);
  const std::string neither = dir.Write("neither.txt", "hello world\n");
  CHECK(ErrorOf([&] { optix::ReadTrajectory(neither); }).find("neither.txt:1:") != std::string::npos);
}

TEST_CASE("Events files", "[trajectory_io]") {
  TempDir dir("events");
  const std::string good = dir.Write("events.txt",
                                     "# frame command name\n"
                                     "0 save start\n"
                                     "\n"
                                     "120 TARGET start   # returning\n"
                                     "200 untarget\n"
                                     "250 delete start\n"
                                     "300 reset\n"
                                     "400 quit\n");
  const auto events = optix::ReadTrajectoryEvents(good);
  REQUIRE(events.size() == 6);
  CHECK(events[0].frame == 0);
  CHECK(events[0].command == "save");
  CHECK(events[0].name == "start");
  CHECK(events[1].command == "target");
  CHECK(events[2].name.empty());
  CHECK(events[5].command == "quit");

  CHECK(ErrorOf([&] { optix::ReadTrajectoryEvents(dir.Write("a.txt", "10 jump\n")); }).find("a.txt:1: unknown") !=
        std::string::npos);
  CHECK(ErrorOf([&] { optix::ReadTrajectoryEvents(dir.Write("b.txt", "\n10 save\n")); })
            .find("b.txt:2: 'save' takes exactly one NAME") != std::string::npos);
  CHECK(ErrorOf([&] { optix::ReadTrajectoryEvents(dir.Write("c.txt", "x save A\n")); }).find("c.txt:1: expected a frame number (0-based integer) first, got 'x'") !=
        std::string::npos);
  CHECK(ErrorOf([&] { optix::ReadTrajectoryEvents(dir.Write("d.txt", "5 reset now\n")); }).find("d.txt:1: 'reset' takes no argument") !=
        std::string::npos);
  CHECK(ErrorOf([&] { optix::ReadTrajectoryEvents(dir.Write("e.txt", "5\n")); }).find("missing command") !=
        std::string::npos);
}
