#include "optix/points_file.hpp"

#include "loop_test_floor.hpp"

#include <catch2/catch.hpp>

#include <cstdio>
#include <fstream>
#include <sstream>
#include <unistd.h>

using namespace optix;

namespace {

std::string TempPath(const std::string& name) {
  return "/tmp/optix_test_points_" + std::to_string(::getpid()) + "_" + name;
}

PointsFileContents SampleContents(const CameraCalibration& calibration) {
  test::SyntheticFloor floor(11, 200.0);
  PointsFileContents c;
  c.calibration_fingerprint = CalibrationFingerprint(calibration);
  for (int i = 0; i < 3; ++i) {
    Keyframe k;
    k.id = 10 + i;
    k.segment = i == 2 ? 1 : 0;
    k.T_world_base = SE2::FromMmDeg(20.0 * i, -3.5 * i, 7.25 * i);
    k.T_odom_base = SE2::FromMmDeg(20.0 * i + 0.5, -3.5 * i, 7.0 * i);
    k.t_ns = 1000000000LL * i + 17;
    CompactFeatures(floor.View(k.T_world_base, 100 + i), 120, &k.points_cam_mm, &k.descriptors);
    c.keyframes.push_back(k);
  }
  PoseGraphEdge e;
  e.from_id = 10;
  e.to_id = 11;
  e.T_from_to = SE2::FromMmDeg(20.0, -3.5, 7.25);
  e.sigma_translation_mm = 0.07;
  e.sigma_yaw_rad = DegToRad(0.02);
  c.edges.push_back(e);
  e.from_id = 12;
  e.to_id = 10;
  e.is_loop = true;
  c.edges.push_back(e);
  SavedPosition s;
  s.name = "AP view";
  s.T_world_base = c.keyframes[1].T_world_base;
  s.keyframe_id = 11;
  s.t_ns = 123456789;
  const FrameFeatures view = floor.View(s.T_world_base, 7);
  for (const auto& p : view.points_cam_mm) s.points_cam_mm.push_back(p.cast<float>());
  s.descriptors = view.descriptors.clone();
  c.saved_positions.push_back(s);
  c.active_target = "AP view";
  c.next_segment = 2;
  return c;
}

std::string ReadAll(const std::string& path) {
  std::ifstream in(path, std::ios::binary);
  std::stringstream ss;
  ss << in.rdbuf();
  return ss.str();
}

void WriteAll(const std::string& path, const std::string& text) {
  std::ofstream out(path, std::ios::binary | std::ios::trunc);
  out << text;
}

std::string ErrorOf(const std::string& path, const std::string& fingerprint) {
  try {
    ReadPointsFile(path, fingerprint);
  } catch (const PointsFileError& e) {
    return e.what();
  }
  return "";
}

}  // namespace

TEST_CASE("Points file round trip keeps every field", "[points_file]") {
  const CameraCalibration calibration = test::TestCalibration();
  const PointsFileContents c = SampleContents(calibration);
  const std::string path = TempPath("roundtrip.json");
  WritePointsFile(path, c);
  const PointsFileContents r = ReadPointsFile(path, CalibrationFingerprint(calibration));
  std::remove(path.c_str());
  REQUIRE(r.keyframes.size() == 3);
  REQUIRE(r.edges.size() == 2);
  REQUIRE(r.saved_positions.size() == 1);
  CHECK(r.active_target == "AP view");
  CHECK(r.next_segment == 2);
  for (std::size_t i = 0; i < 3; ++i) {
    const Keyframe &a = c.keyframes[i], &b = r.keyframes[i];
    CHECK(a.id == b.id);
    CHECK(a.segment == b.segment);
    CHECK(a.t_ns == b.t_ns);
    CHECK((a.T_world_base.translation_mm() - b.T_world_base.translation_mm()).norm() < 1e-9);
    CHECK(std::abs(a.T_odom_base.yaw_rad() - b.T_odom_base.yaw_rad()) < 1e-12);
    REQUIRE(a.size() == b.size());
    for (std::size_t k = 0; k < a.size(); ++k) REQUIRE(a.points_cam_mm[k] == b.points_cam_mm[k]);
    CHECK(cv::norm(a.descriptors, b.descriptors, cv::NORM_HAMMING) == 0.0);
  }
  CHECK(r.edges[1].is_loop);
  CHECK(r.edges[0].sigma_translation_mm == Approx(0.07));
  CHECK(r.edges[0].sigma_yaw_rad == Approx(DegToRad(0.02)));
  CHECK(r.saved_positions[0].name == "AP view");
  CHECK(r.saved_positions[0].keyframe_id == 11);
  CHECK(r.saved_positions[0].points_cam_mm.size() == c.saved_positions[0].points_cam_mm.size());
  CHECK(cv::norm(r.saved_positions[0].descriptors, c.saved_positions[0].descriptors, cv::NORM_HAMMING) == 0.0);
}

TEST_CASE("Points file rejects corrupt, newer and foreign files with a clear error", "[points_file]") {
  const CameraCalibration calibration = test::TestCalibration();
  const std::string fingerprint = CalibrationFingerprint(calibration);
  const std::string path = TempPath("bad.json");
  WritePointsFile(path, SampleContents(calibration));
  const std::string good = ReadAll(path);

  SECTION("missing file") { CHECK(ErrorOf(path + ".none", fingerprint).find("cannot read") != std::string::npos); }
  SECTION("empty file") {
    WriteAll(path, "");
    CHECK(ErrorOf(path, fingerprint).find("empty") != std::string::npos);
  }
  SECTION("a number that overflows a double (fuzz finding)") {
    WriteAll(path, "[-4E1111]");
    const std::string e = ErrorOf(path, fingerprint);
    CHECK(e.find("not valid JSON") != std::string::npos);
    CHECK(e.find(path) != std::string::npos);
  }
  SECTION("truncated") {
    WriteAll(path, good.substr(0, good.size() / 2));
    const std::string e = ErrorOf(path, fingerprint);
    CHECK(e.find("not valid JSON") != std::string::npos);
    CHECK(e.find(path) != std::string::npos);
  }
  SECTION("a flipped byte inside a blob") {
    std::string bad = good;
    const std::size_t at = bad.find("\"descriptors\": \"") + 30;
    bad[at] = bad[at] == 'A' ? 'B' : 'A';
    WriteAll(path, bad);
    CHECK(ErrorOf(path, fingerprint).find("checksum mismatch") != std::string::npos);
  }
  SECTION("an edited number") {
    std::string bad = good;
    const std::size_t at = bad.find("\"next_segment\": 2");
    REQUIRE(at != std::string::npos);
    bad.replace(at, 17, "\"next_segment\": 3");
    WriteAll(path, bad);
    CHECK(ErrorOf(path, fingerprint).find("checksum mismatch") != std::string::npos);
  }
  SECTION("newer version") {
    std::string bad = good;
    const std::size_t at = bad.find("\"version\": 1");
    REQUIRE(at != std::string::npos);
    bad.replace(at, 12, "\"version\": 2");
    WriteAll(path, bad);
    CHECK(ErrorOf(path, fingerprint).find("newer OPTIX (version 2 > supported 1)") != std::string::npos);
  }
  SECTION("other calibration") {
    CameraCalibration other = calibration;
    other.floor_distance_mm += 0.5;
    CHECK(CalibrationFingerprint(other) != fingerprint);
    CHECK(ErrorOf(path, CalibrationFingerprint(other)).find("another calibration") != std::string::npos);
    // The isocentre only changes guidance: same fingerprint.
    other = calibration;
    other.isocentre_in_base_mm.y() += 10.0;
    CHECK(CalibrationFingerprint(other) == fingerprint);
  }
  SECTION("not a points file") {
    WriteAll(path, "{\"format\": \"something-else\", \"version\": 1}");
    CHECK(ErrorOf(path, fingerprint).find("not an OPTIX points file") != std::string::npos);
  }
  std::remove(path.c_str());
}

TEST_CASE("Points file parser rejects inconsistent content", "[points_file]") {
  const CameraCalibration calibration = test::TestCalibration();
  PointsFileContents c = SampleContents(calibration);
  c.edges[0].to_id = 99;  // not a keyframe
  const std::string text = SerializePointsFile(c);
  CHECK_THROWS_AS(ParsePointsFile(text, "mem", ""), PointsFileError);
  c = SampleContents(calibration);
  c.saved_positions.push_back(c.saved_positions[0]);  // repeated name
  CHECK_THROWS_WITH(ParsePointsFile(SerializePointsFile(c), "mem", ""), Catch::Contains("repeated"));
  c = SampleContents(calibration);
  c.active_target = "nowhere";
  CHECK_THROWS_WITH(ParsePointsFile(SerializePointsFile(c), "mem", ""), Catch::Contains("active_target"));
}

TEST_CASE("Points file write to an unwritable place fails cleanly", "[points_file]") {
  const CameraCalibration calibration = test::TestCalibration();
  CHECK_THROWS_AS(WritePointsFile("/nonexistent_dir_optix/points.json", SampleContents(calibration)), PointsFileError);
}
