// Simulator disturbances: each does what it says.
#include "optix/sim/disturbances.hpp"
#include "optix/sim/floor_texture.hpp"
#include "optix/sim/renderer.hpp"
#include "sim_test_cameras.hpp"

#include <catch2/catch.hpp>
#include <opencv2/imgproc.hpp>

#include <cmath>

using optix::CameraCalibration;
using optix::FloorCamera;
using optix::SE2;
using namespace optix::sim;
using optix::sim::testing::Pinhole;
using optix::sim::testing::ThesisLens;

namespace {

std::vector<Eigen::Vector2d> LinePath() {
  std::vector<Eigen::Vector2d> path;
  for (int k = 0; k <= 100; ++k) path.emplace_back(0.0, 10.0 * k);
  return path;
}

Eigen::Vector2d Centroid(const cv::Mat& image, const cv::Rect& box) {
  const cv::Moments m = cv::moments(image(box));
  return Eigen::Vector2d(box.x + m.m10 / m.m00, box.y + m.m01 / m.m00);
}

RenderOptions Clean() {
  RenderOptions r;
  r.supersampling = 3;
  r.full_well_electrons = 0.0;
  r.optics_blur_sigma_px = 0.0;
  r.vignetting = 0.0;
  return r;
}

}  // namespace

TEST_CASE("floor height changes the floor distance and the image scale by the predicted amount",
          "[sim][disturbances]") {
  const CameraCalibration nominal = Pinhole(200, 160, 400.0, 100.0);
  DisturbanceOptions o;
  o.floor.wave_amplitude_mm = 2.0;
  o.floor.wave_length_mm = 300.0;
  const UniformTexture grey(0.5);
  const Disturbances d(o, nominal, LinePath(), grey);
  double lo = 0.0, hi = 0.0;
  SE2 highest;
  for (int k = 0; k < 2000; ++k) {
    const SE2 pose(0.37 * k, 1.3 * k, 0.0);
    const double h = d.FloorHeightMm(pose.translation_mm());
    CHECK(std::abs(h) <= 2.0 + 1e-12);
    CHECK(d.CalibrationAt(pose).floor_distance_mm == Approx(100.0 - h).margin(1e-12));
    if (h > hi) highest = pose;
    lo = std::min(lo, h);
    hi = std::max(hi, h);
  }
  CHECK(hi > 1.4);
  CHECK(lo < -1.4);
  // Two dots 20 mm apart: their image separation scales with 1 / floor distance.
  const CameraCalibration raised = d.CalibrationAt(highest);
  const SE2 T_world_cam = highest * nominal.T_base_cam;
  const DotTexture dots({{T_world_cam * Eigen::Vector2d(-10.0, 0.0), 3.0, 1.0},
                         {T_world_cam * Eigen::Vector2d(10.0, 0.0), 3.0, 1.0}},
                        0.0);
  auto separation = [&](const CameraCalibration& c) {
    const cv::Mat image = RenderReflectance(dots, c, T_world_cam, 4);
    const Eigen::Vector2d left = Centroid(image, cv::Rect(0, 40, 100, 80));
    const Eigen::Vector2d right = Centroid(image, cv::Rect(100, 40, 100, 80));
    return (right - left).norm();
  };
  const double nominal_px = separation(nominal), raised_px = separation(raised);
  CHECK(nominal_px == Approx(20.0 * 400.0 / 100.0).epsilon(1e-3));
  // The scale change is ~2 %; pixelization of the dots limits the check to a few 1e-4.
  CHECK(raised_px / nominal_px == Approx(100.0 / raised.floor_distance_mm).epsilon(4e-4));
  CHECK(raised.floor_distance_mm < 100.0 - 1.4);
}

TEST_CASE("bumps raise the floor locally", "[sim][disturbances]") {
  const CameraCalibration nominal = Pinhole(100, 80, 200.0, 100.0);
  DisturbanceOptions o;
  o.floor.bumps_per_m2 = 20.0;
  o.floor.bump_height_mm = 1.5;
  const UniformTexture grey(0.5);
  const Disturbances d(o, nominal, LinePath(), grey);
  double extreme = 0.0;
  for (int k = 0; k <= 1000; ++k) extreme = std::max(extreme, std::abs(d.FloorHeightMm({0.0, 1.0 * k})));
  CHECK(extreme > 0.3);
  CHECK(d.FloorHeightMm({1e6, 1e6}) == 0.0);  // far from every bump
}

TEST_CASE("static tilt goes into the calibration, wobble only into the true per-frame one", "[sim][disturbances]") {
  const CameraCalibration nominal = ThesisLens(160, 120);
  DisturbanceOptions o;
  o.tilt.static_tilt_deg = 0.7;
  o.tilt.static_azimuth_deg = 40.0;
  o.tilt.wobble_amplitude_deg = 0.15;
  const UniformTexture grey(0.5);
  const Disturbances d(o, nominal, LinePath(), grey);
  const Eigen::Vector3d n = d.static_calibration().floor_normal_cam;
  CHECK(optix::RadToDeg(std::acos(n.z())) == Approx(0.7).epsilon(1e-9));
  CHECK(optix::RadToDeg(std::atan2(n.y(), n.x())) == Approx(40.0).epsilon(1e-9));
  double largest = 0.0, smallest = 1.0;
  for (int k = 0; k < 500; ++k) {
    const CameraCalibration c = d.CalibrationAt(SE2(3.0 * k, 7.0 * k, 0.1 * k));
    const double wobble_deg = optix::RadToDeg(std::acos(std::min(1.0, c.floor_normal_cam.dot(n))));
    CHECK(wobble_deg <= 0.15 * std::sqrt(2.0) + 1e-9);
    largest = std::max(largest, wobble_deg);
    smallest = std::min(smallest, wobble_deg);
    CHECK(c.floor_distance_mm == nominal.floor_distance_mm);  // no floor wave configured
  }
  CHECK(largest > 0.08);
  CHECK(smallest < 0.05);
}

TEST_CASE("hot spots stay fixed in the image while the floor moves", "[sim][disturbances]") {
  const CameraCalibration nominal = ThesisLens(160, 120);
  DisturbanceOptions o;
  o.lighting.hot_spots = 2;
  TextureOptions t;
  t.kind = TextureKind::kSpeckle;
  const auto texture = MakeFloorTexture(t);
  const Disturbances d(o, nominal, LinePath(), *texture);
  REQUIRE(d.hot_spots().size() == 2);
  auto hot_minus_plain = [&](const SE2& pose) {
    RenderOptions r = Clean();
    r.white_level_dn = 100.0;
    const cv::Mat plain = RenderFrame(*texture, nominal, pose, pose, r, 1);
    d.ApplyTo(0, 0.0, &r);
    const cv::Mat hot = RenderFrame(*texture, nominal, pose, pose, r, 1);
    cv::Mat diff;
    cv::subtract(hot, plain, diff, cv::noArray(), CV_32F);
    return diff;
  };
  const cv::Mat a = hot_minus_plain(SE2(0.0, 0.0, 0.0)), b = hot_minus_plain(SE2(37.0, -12.0, 0.8));
  CHECK(cv::norm(a, cv::NORM_INF) > 20.0);  // the spots are bright
  double max_value = 0.0;
  cv::Point at_a, at_b;
  cv::minMaxLoc(a, nullptr, &max_value, nullptr, &at_a);
  cv::minMaxLoc(b, nullptr, nullptr, nullptr, &at_b);
  CHECK(std::hypot(at_a.x - at_b.x, at_a.y - at_b.y) <= 1.5);
  const HotSpot& h = d.hot_spots()[0].peak >= d.hot_spots()[1].peak ? d.hot_spots()[0] : d.hot_spots()[1];
  CHECK(std::hypot(at_a.x - h.u_px, at_a.y - h.v_px) < 3.0);
}

TEST_CASE("drape covers the stated fraction of the valid image, whatever the pose", "[sim][disturbances]") {
  const CameraCalibration nominal = ThesisLens(160, 120);
  const cv::Mat valid = RenderValidMask(nominal, 1);
  const UniformTexture grey(0.5);
  for (double fraction : {0.1, 0.3, 0.5}) {
    for (std::uint64_t seed : {1u, 2u, 3u, 4u}) {
      DisturbanceOptions o;
      o.seed = seed;
      o.occlusion.drape_fraction = fraction;
      const Disturbances d(o, nominal, LinePath(), grey);
      cv::Mat covered = (d.occluder_alpha() >= 0.5) & (valid > 0);
      const double measured = static_cast<double>(cv::countNonZero(covered)) / cv::countNonZero(valid);
      INFO("fraction " << fraction << " seed " << seed);
      CHECK(measured == Approx(fraction).margin(0.01));
    }
  }
  // Fully covered pixels show the drape, not the floor, at any pose.
  DisturbanceOptions o;
  o.occlusion.drape_fraction = 0.3;
  TextureOptions t;
  const auto texture = MakeFloorTexture(t);
  const Disturbances d(o, nominal, LinePath(), *texture);
  RenderOptions r = Clean();
  d.ApplyTo(0, 0.0, &r);
  const cv::Mat a = RenderFrame(*texture, nominal, SE2(), SE2(), r, 1);
  const cv::Mat b = RenderFrame(*texture, nominal, SE2(50.0, 20.0, 1.0), SE2(50.0, 20.0, 1.0), r, 1);
  const cv::Mat solid = (d.occluder_alpha() > 0.999f) & (valid > 0);
  REQUIRE(cv::countNonZero(solid) > 500);
  cv::Mat diff;
  cv::absdiff(a, b, diff);
  double worst = 0.0;
  cv::minMaxLoc(diff, nullptr, &worst, nullptr, nullptr, solid);
  CHECK(worst <= 1.0);
}

TEST_CASE("paper, textureless patches and blood spots lie on the floor, blood appears later", "[sim][disturbances]") {
  const CameraCalibration nominal = ThesisLens(160, 120);
  TextureOptions t;
  t.kind = TextureKind::kTerrazzo;
  const auto texture = MakeFloorTexture(t);
  DisturbanceOptions o;
  o.occlusion.paper_sheets = 1;
  o.occlusion.textureless_patches = 2;
  o.occlusion.blood_spots = 3;
  o.occlusion.blood_appear_s = 5.0;
  const Disturbances d(o, nominal, LinePath(), *texture);
  const auto before = d.PatchesAt(4.9), after = d.PatchesAt(5.0);
  REQUIRE(before.size() == 3);
  CHECK(after.size() > before.size() + 3);  // spots and their droplets
  // The paper sheet is A4.
  const auto& paper = before[0].polygon_world_mm;
  CHECK((paper[1] - paper[0]).norm() == Approx(210.0));
  CHECK((paper[2] - paper[1]).norm() == Approx(297.0));
  CHECK(before[1].reflectance == Approx(texture->mean_reflectance()));
  // Overlaid: the paper's centre reads as paper, and is textureless (variance tiny) compared to terrazzo.
  const Eigen::Vector2d centre = 0.5 * (paper[0] + paper[2]);
  const OverlaidTexture overlaid(*texture, before);
  CHECK(overlaid.SampleAt(centre.x(), centre.y()) == Approx(0.88).margin(0.02));
  double spread = 0.0;
  for (int k = 0; k < 50; ++k) spread = std::max(spread, std::abs(overlaid.SampleAt(centre.x() + k, centre.y()) - 0.88));
  CHECK(spread < 0.03);
  // Blood spots are dark.
  const OverlaidTexture with_blood(*texture, after);
  const FloorPatch& spot = after[3];
  Eigen::Vector2d spot_centre = Eigen::Vector2d::Zero();
  for (const auto& p : spot.polygon_world_mm) spot_centre += p;
  spot_centre /= static_cast<double>(spot.polygon_world_mm.size());
  CHECK(with_blood.SampleAt(spot_centre.x(), spot_centre.y()) < 0.2);
}

TEST_CASE("frame faults: dropped and duplicated at the stated rates, seeded", "[sim][disturbances]") {
  const CameraCalibration nominal = Pinhole(64, 48, 100.0, 100.0);
  DisturbanceOptions o;
  o.frames.drop_probability = 0.2;
  o.frames.duplicate_probability = 0.1;
  const UniformTexture grey(0.5);
  const Disturbances d(o, nominal, LinePath(), grey);
  int dropped = 0, duplicated = 0;
  constexpr int kFrames = 5000;
  for (int k = 0; k < kFrames; ++k) {
    dropped += d.FaultOf(k) == FrameFault::kDropped;
    duplicated += d.FaultOf(k) == FrameFault::kDuplicated;
  }
  CHECK(d.FaultOf(0) == FrameFault::kNone);
  CHECK(dropped / double(kFrames) == Approx(0.2).margin(0.02));
  CHECK(duplicated / double(kFrames) == Approx(0.1).margin(0.015));
}

TEST_CASE("flicker changes the gain within its amplitude", "[sim][disturbances]") {
  const CameraCalibration nominal = Pinhole(64, 48, 100.0, 100.0);
  DisturbanceOptions o;
  o.lighting.flicker_amplitude = 0.1;
  const UniformTexture grey(0.5);
  const Disturbances d(o, nominal, LinePath(), grey);
  double lo = 2.0, hi = 0.0;
  for (int k = 0; k < 400; ++k) {
    const double g = d.GainAt(k, k / 8.0);
    lo = std::min(lo, g);
    hi = std::max(hi, g);
  }
  CHECK(lo >= 0.9 - 1e-12);
  CHECK(hi <= 1.1 + 1e-12);
  CHECK(hi - lo > 0.1);
  DisturbanceOptions off;
  CHECK(Disturbances(off, nominal, LinePath(), grey).GainAt(3, 1.0) == 1.0);
}

TEST_CASE("invalid disturbance options are rejected", "[sim][disturbances]") {
  DisturbanceOptions o;
  o.occlusion.drape_fraction = 1.5;
  std::string error;
  CHECK_FALSE(o.IsValid(&error));
  CHECK(error.find("drape") != std::string::npos);
  const UniformTexture grey(0.5);
  CHECK_THROWS_AS(Disturbances(o, Pinhole(64, 48, 100.0, 100.0), LinePath(), grey), std::invalid_argument);
}
