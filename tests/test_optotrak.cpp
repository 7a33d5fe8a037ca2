// Optotrak import (optotrak.hpp, thesis eqs. 39-52) on synthetic markers generated from known planar poses.
#include "optix/optotrak.hpp"

#include <catch2/catch.hpp>

#include <Eigen/Geometry>

#include <cmath>
#include <filesystem>
#include <fstream>
#include <random>

#include <unistd.h>

using optix::SE2;

namespace {

/// A synthetic Optotrak session: a tilted, shifted Optotrak frame G, the floor at z = 0 of a floor frame F.
struct Session {
  Eigen::Isometry3d T_G_F = Eigen::Isometry3d::Identity();
  std::array<Eigen::Vector3d, 3> markers_base_mm = {Eigen::Vector3d(100, 50, 900), Eigen::Vector3d(-100, 60, 950),
                                                    Eigen::Vector3d(20, -150, 880)};
  Eigen::Vector3d camera_base_mm = Eigen::Vector3d(0, 0, 100);
  std::vector<SE2> T_F_base;  ///< true planar poses on the floor
  std::vector<optix::OptotrakSample> samples;
  std::vector<Eigen::Vector3d> floor_points_G;

  Eigen::Vector3d ToG(const SE2& T_F_b, const Eigen::Vector3d& p_b) const {
    const Eigen::Vector2d xy = T_F_b * Eigen::Vector2d(p_b.x(), p_b.y());
    return T_G_F * Eigen::Vector3d(xy.x(), xy.y(), p_b.z());
  }
};

Session MakeSession(double marker_noise_mm, double floor_noise_mm, unsigned seed) {
  Session s;
  s.T_G_F.linear() = (Eigen::AngleAxisd(0.4, Eigen::Vector3d::UnitX()) *
                      Eigen::AngleAxisd(-1.1, Eigen::Vector3d::UnitY()) * Eigen::AngleAxisd(2.0, Eigen::Vector3d::UnitZ()))
                         .toRotationMatrix();
  s.T_G_F.translation() = Eigen::Vector3d(-800.0, 1500.0, -2500.0);
  std::mt19937 rng(seed);
  std::normal_distribution<double> marker_noise(0.0, marker_noise_mm), floor_noise(0.0, floor_noise_mm);
  auto noisy = [&](double sd, std::normal_distribution<double>& n) {
    return sd > 0.0 ? Eigen::Vector3d(n(rng), n(rng), n(rng)) : Eigen::Vector3d::Zero();
  };
  // Drive 1 m forward while turning 40 degrees, starting from an arbitrary floor pose.
  const SE2 start(300.0, 200.0, optix::DegToRad(20.0));
  for (int i = 0; i <= 40; ++i) {
    const SE2 motion = SE2::Exp(Eigen::Vector3d(0.0, 25.0 * i, optix::DegToRad(1.0 * i)));
    s.T_F_base.push_back(start * motion);
    optix::OptotrakSample sample;
    sample.frame = i;
    sample.t_s = 0.01 * i;
    for (int m = 0; m < 3; ++m) {
      sample.markers_mm[static_cast<std::size_t>(m)] =
          s.ToG(s.T_F_base.back(), s.markers_base_mm[static_cast<std::size_t>(m)]) +
          noisy(marker_noise_mm, marker_noise);
    }
    s.samples.push_back(sample);
  }
  for (double x : {-1000.0, 0.0, 1000.0}) {
    for (double y : {-1000.0, 1000.0, 300.0}) {
      Eigen::Vector3d p = s.T_G_F * Eigen::Vector3d(x, y, 0.0);
      if (floor_noise_mm > 0.0) p += s.T_G_F.linear() * Eigen::Vector3d(0, 0, floor_noise(rng));
      s.floor_points_G.push_back(p);
    }
  }
  return s;
}

/// Heading offset that aligns the marker frame's i axis (marker 2 -> marker 1) with the base's X axis.
double HeadingOffsetDeg(const Session& s) {
  const Eigen::Vector3d i_base = s.markers_base_mm[0] - s.markers_base_mm[1];
  return -optix::RadToDeg(std::atan2(i_base.y(), i_base.x()));
}

optix::FloorPlane OrientedPlane(const Session& s) {
  optix::FloorPlane plane = optix::FitFloorPlane(s.floor_points_G, optix::FloorFitOptions());
  optix::OrientTowards(&plane, s.samples.front().markers_mm[0]);
  return plane;
}

void CheckRecovers(const Session& s, const std::vector<optix::TrajectorySample>& t, double tol_mm, double tol_deg) {
  REQUIRE(t.size() == s.T_F_base.size());
  for (std::size_t i = 0; i < t.size(); ++i) {
    const SE2 expected = s.T_F_base.front().inverse() * s.T_F_base[i];
    CHECK(t[i].frame == static_cast<std::int64_t>(i));
    CHECK(t[i].T_world_base.x_mm() == Approx(expected.x_mm()).margin(tol_mm));
    CHECK(t[i].T_world_base.y_mm() == Approx(expected.y_mm()).margin(tol_mm));
    CHECK(std::abs(optix::WrapAngleDeg(t[i].T_world_base.yaw_deg() - expected.yaw_deg())) < tol_deg);
  }
}

}  // namespace

TEST_CASE("Floor plane fit: exact points, tolerance, outliers", "[optotrak]") {
  const Session s = MakeSession(0.0, 0.0, 1);
  optix::FloorPlane plane = OrientedPlane(s);
  const Eigen::Vector3d up_G = s.T_G_F.linear() * Eigen::Vector3d::UnitZ();
  CHECK(plane.normal.dot(up_G) == Approx(1.0));
  CHECK(plane.rms_residual_mm < 1e-9);
  CHECK(plane.inliers == 9);
  // Projection (eq. 39) drops exactly the height above the floor.
  const Eigen::Vector3d above = s.T_G_F * Eigen::Vector3d(12.0, -34.0, 900.0);
  CHECK(plane.Distance(above) == Approx(900.0));
  CHECK((plane.Project(above) - s.T_G_F * Eigen::Vector3d(12.0, -34.0, 0.0)).norm() < 1e-9);

  std::vector<Eigen::Vector3d> with_outlier = s.floor_points_G;
  with_outlier.push_back(s.T_G_F * Eigen::Vector3d(200.0, 200.0, 5.0));  // probe lifted 5 mm
  const optix::FloorPlane robust = optix::FitFloorPlane(with_outlier, optix::FloorFitOptions());
  CHECK(robust.inliers == 9);
  CHECK(robust.max_residual_mm == Approx(5.0).margin(1e-6));
  CHECK(std::abs(robust.normal.dot(up_G)) == Approx(1.0).margin(1e-12));

  CHECK_THROWS_AS(optix::FitFloorPlane({Eigen::Vector3d::Zero(), Eigen::Vector3d::UnitX()}, {}),
                  std::invalid_argument);
  CHECK_THROWS_AS(optix::FitFloorPlane({Eigen::Vector3d::Zero(), Eigen::Vector3d::UnitX(), 2 * Eigen::Vector3d::UnitX()},
                                       {}),
                  std::invalid_argument);
}

TEST_CASE("Optotrak markers of known motion give the planar poses", "[optotrak]") {
  SECTION("noise-free: exact") {
    const Session s = MakeSession(0.0, 0.0, 2);
    optix::OptotrakOptions options;
    options.reference_point_mm = s.ToG(s.T_F_base.front(), s.camera_base_mm);
    options.heading_offset_deg = HeadingOffsetDeg(s);
    CheckRecovers(s, optix::OptotrakToTrajectory(s.samples, OrientedPlane(s), options), 1e-6, 1e-7);
  }
  SECTION("Optotrak-like noise: 0.05 mm markers, 0.02 mm floor") {
    const Session s = MakeSession(0.05, 0.02, 3);
    optix::OptotrakOptions options;
    options.reference_point_mm = s.ToG(s.T_F_base.front(), s.camera_base_mm);
    options.heading_offset_deg = HeadingOffsetDeg(s);
    CheckRecovers(s, optix::OptotrakToTrajectory(s.samples, OrientedPlane(s), options), 0.3, 0.1);
  }
  SECTION("labels in the other order: yaw and displacement (eq. 52) unchanged") {
    Session s = MakeSession(0.0, 0.0, 4);
    for (optix::OptotrakSample& sample : s.samples) std::swap(sample.markers_mm[1], sample.markers_mm[2]);
    optix::OptotrakOptions options;
    options.reference_point_mm = s.ToG(s.T_F_base.front(), s.camera_base_mm);
    const auto t = optix::OptotrakToTrajectory(s.samples, OrientedPlane(s), options);
    for (std::size_t i = 0; i < t.size(); ++i) {
      const SE2 expected = s.T_F_base.front().inverse() * s.T_F_base[i];
      CHECK(t[i].T_world_base.yaw_deg() == Approx(expected.yaw_deg()).margin(1e-7));
      CHECK(t[i].T_world_base.translation_mm().norm() == Approx(expected.translation_mm().norm()).margin(1e-6));
    }
  }
}

TEST_CASE("Optotrak import refuses degenerate input", "[optotrak]") {
  Session s = MakeSession(0.0, 0.0, 5);
  const optix::FloorPlane plane = OrientedPlane(s);
  CHECK_THROWS_AS(optix::OptotrakToTrajectory({}, plane, {}), std::invalid_argument);
  s.samples[3].markers_mm[2] = 0.5 * (s.samples[3].markers_mm[0] + s.samples[3].markers_mm[1]);  // collinear
  try {
    optix::OptotrakToTrajectory(s.samples, plane, {});
    FAIL("expected an exception");
  } catch (const std::invalid_argument& e) {
    CHECK(std::string(e.what()).find("frame 3") != std::string::npos);
  }
  optix::OptotrakOptions bad;
  bad.min_marker_separation_mm = 0.0;
  CHECK_THROWS_AS(optix::OptotrakToTrajectory(s.samples, plane, bad), std::invalid_argument);
}

TEST_CASE("Optotrak CSV readers", "[optotrak]") {
  namespace fs = std::filesystem;
  const fs::path dir = fs::temp_directory_path() / ("optix_test_optotrak_" + std::to_string(::getpid()));
  fs::create_directories(dir);
  const std::string markers = (dir / "markers.csv").string();
  std::ofstream(markers) << "frame,t_s,m1_x_mm,m1_y_mm,m1_z_mm,m2_x_mm,m2_y_mm,m2_z_mm,m3_x_mm,m3_y_mm,m3_z_mm\n"
                            "0,0.00,1,2,3,4,5,6,7,8,9\n"
                            "1,0.01,1,2,3,,5,6,7,8,9\n"
                            "2,0.02,1,2,3,4,5,6,7,8,nan\n"
                            "3,0.03,1,2,3,4,5,6,7,8,9.5\n";
  std::size_t skipped = 0;
  const auto samples = optix::ReadOptotrakMarkersCsv(markers, &skipped);
  REQUIRE(samples.size() == 2);
  CHECK(skipped == 2);
  CHECK(samples[1].frame == 3);
  CHECK(samples[1].markers_mm[2].z() == 9.5);
  CHECK(samples[0].markers_mm[1].x() == 4.0);

  const std::string floor = (dir / "floor.csv").string();
  std::ofstream(floor) << "x_mm,y_mm,z_mm\n0,0,0\n1,0,0\n0,1,0.001\n";
  CHECK(optix::ReadFloorPointsCsv(floor).size() == 3);

  const std::string bad = (dir / "bad.csv").string();
  std::ofstream(bad) << "x_mm,y_mm\n0,0\n";
  try {
    optix::ReadFloorPointsCsv(bad);
    FAIL("expected an exception");
  } catch (const optix::TrajectoryIoError& e) {
    CHECK(std::string(e.what()).find("bad.csv:1: header lacks column 'z_mm'") != std::string::npos);
  }
  std::ofstream(bad) << "x_mm,y_mm,z_mm\n0,zero,0\n";
  CHECK_THROWS_WITH(optix::ReadFloorPointsCsv(bad), Catch::Contains("bad.csv:2:"));
  fs::remove_all(dir);
}
