// Renderer geometry and determinism (issue "Floor simulator": dot test within 0.05 px incl. distorted corners).
#include "optix/sim/floor_texture.hpp"
#include "optix/sim/renderer.hpp"

#include <catch2/catch.hpp>
#include <opencv2/imgproc.hpp>

#include <cmath>
#include <vector>

using optix::CameraCalibration;
using optix::FloorCamera;
using optix::SE2;
using namespace optix::sim;

namespace {

// The thesis lens (K, D of thesis section 2.2.3.1) scaled to a quarter of the image size: the same normalized
// distortion, 16x fewer pixels.
CameraCalibration ThesisLensQuarter() {
  CameraCalibration c;
  c.image_width = 322;
  c.image_height = 241;
  c.camera_matrix << 722.473 / 4, 0, (666.673 + 0.5) / 4 - 0.5, 0, 724.568 / 4, (439.090 + 0.5) / 4 - 0.5, 0, 0, 1;
  c.distortion_coefficients = {-0.385, 0.227, 0.00110, -0.000491, -0.0848};
  c.floor_distance_mm = 100.0;
  return c;
}

CameraCalibration MildLens() {
  CameraCalibration c;
  c.image_width = 240;
  c.image_height = 180;
  c.camera_matrix << 170.0, 0, 121.3, 0, 171.0, 88.6, 0, 0, 1;
  c.distortion_coefficients = {-0.12, 0.015, 0.0004, -0.0003, 0.0};
  c.floor_distance_mm = 90.0;
  return c;
}

// Intensity centroid the image of a uniform disc on the floor must have: integral of the pixel position over the
// disc, weighted by the image area element |det d(pixel)/d(floor)|. Uses only FloorCamera's forward model.
bool PredictedCentroid(const FloorCamera& camera, const Eigen::Vector2d& center_cam_mm, double radius_mm,
                       Eigen::Vector2d* centroid) {
  constexpr int kSteps = 80;
  constexpr double kH = 1e-4;
  Eigen::Vector2d sum = Eigen::Vector2d::Zero();
  double weight = 0.0;
  for (int j = 0; j < kSteps; ++j) {
    for (int i = 0; i < kSteps; ++i) {
      const Eigen::Vector2d offset((-1.0 + (2.0 * i + 1.0) / kSteps) * radius_mm,
                                   (-1.0 + (2.0 * j + 1.0) / kSteps) * radius_mm);
      if (offset.squaredNorm() > radius_mm * radius_mm) continue;
      const Eigen::Vector2d p = center_cam_mm + offset;
      Eigen::Vector2d q, qx0, qx1, qy0, qy1;
      if (!camera.FloorToPixel(p, &q) || !camera.FloorToPixel(p + Eigen::Vector2d(kH, 0), &qx1) ||
          !camera.FloorToPixel(p - Eigen::Vector2d(kH, 0), &qx0) ||
          !camera.FloorToPixel(p + Eigen::Vector2d(0, kH), &qy1) ||
          !camera.FloorToPixel(p - Eigen::Vector2d(0, kH), &qy0))
        return false;
      Eigen::Matrix2d j_matrix;
      j_matrix.col(0) = (qx1 - qx0) / (2 * kH);
      j_matrix.col(1) = (qy1 - qy0) / (2 * kH);
      const double w = std::abs(j_matrix.determinant());
      sum += w * q;
      weight += w;
    }
  }
  *centroid = sum / weight;
  return true;
}

struct DotCase {
  Eigen::Vector2d pixel;       // where the dot is placed
  Eigen::Vector2d predicted;   // predicted centroid
  Eigen::Vector2d measured;    // rendered centroid
  double normalized_radius;    // distorted normalized radius of the pixel (how far into the distortion)
};

// Dots of a few pixels radius: the centroid of a pixelized hard-edged disc has a phase-dependent bias of a few
// hundredths of a pixel at 1.5 px radius, which would hide the geometry.
// Places a dot at each pixel of a grid (if its whole footprint is valid), renders them all at once and measures
// each centroid.
std::vector<DotCase> RunDotTest(const CameraCalibration& calib, const SE2& T_world_cam, double radius_mm, int grid) {
  const FloorCamera camera(calib);
  const int ss = 8;
  const cv::Mat valid = RenderValidMask(calib, ss);
  std::vector<DotCase> cases;
  std::vector<DotTexture::Dot> dots;
  const double mm_per_px = calib.floor_distance_mm / calib.camera_matrix(0, 0);
  const int window = static_cast<int>(std::ceil(radius_mm / mm_per_px * 2.0)) + 3;
  for (int gy = 0; gy < grid; ++gy) {
    for (int gx = 0; gx < grid; ++gx) {
      const Eigen::Vector2d pixel(window + (calib.image_width - 1 - 2.0 * window) * gx / (grid - 1.0),
                                  window + (calib.image_height - 1 - 2.0 * window) * gy / (grid - 1.0));
      Eigen::Vector2d p_cam;
      if (!camera.PixelToFloor(pixel, &p_cam)) continue;
      const int u0 = static_cast<int>(std::lround(pixel.x())), v0 = static_cast<int>(std::lround(pixel.y()));
      const cv::Rect box(u0 - window, v0 - window, 2 * window + 1, 2 * window + 1);
      if ((box & cv::Rect(0, 0, calib.image_width, calib.image_height)) != box) continue;
      if (cv::countNonZero(valid(box)) != box.area()) continue;
      DotCase c;
      c.pixel = pixel;
      if (!PredictedCentroid(camera, p_cam, radius_mm, &c.predicted)) continue;
      const Eigen::Vector3d n = calib.camera_matrix.inverse() * Eigen::Vector3d(pixel.x(), pixel.y(), 1.0);
      c.normalized_radius = n.head<2>().norm();
      cases.push_back(c);
      dots.push_back({T_world_cam * p_cam, radius_mm, 1.0});
    }
  }
  const DotTexture texture(dots, 0.0);
  const cv::Mat image = RenderReflectance(texture, calib, T_world_cam, ss);
  for (DotCase& c : cases) {
    const int u0 = static_cast<int>(std::lround(c.pixel.x())), v0 = static_cast<int>(std::lround(c.pixel.y()));
    double sum = 0.0, su = 0.0, sv = 0.0;
    for (int v = v0 - window; v <= v0 + window; ++v)
      for (int u = u0 - window; u <= u0 + window; ++u) {
        const double w = image.at<float>(v, u);
        sum += w;
        su += w * u;
        sv += w * v;
      }
    c.measured = Eigen::Vector2d(su / sum, sv / sum);
  }
  return cases;
}

}  // namespace

TEST_CASE("dot centroids land on the predicted pixel across the thesis lens", "[sim][renderer][geometry]") {
  const CameraCalibration calib = ThesisLensQuarter();
  const FloorCamera camera(calib);
  const auto cases = RunDotTest(calib, SE2::FromMmDeg(1234.5, -678.25, 37.0), 2.0, 9);
  REQUIRE(cases.size() >= 30);
  double worst = 0.0, farthest = 0.0;
  for (const DotCase& c : cases) {
    const double error = (c.measured - c.predicted).norm();
    worst = std::max(worst, error);
    farthest = std::max(farthest, c.normalized_radius);
    INFO("pixel " << c.pixel.transpose() << " predicted " << c.predicted.transpose() << " measured "
                  << c.measured.transpose());
    CHECK(error < 0.05);
  }
  // The grid reaches well into the strongly distorted rim of the valid region.
  Eigen::Vector2d rim_distorted = camera.DistortNormalized(Eigen::Vector2d(camera.max_valid_radius(), 0.0));
  CHECK(farthest > 0.75 * rim_distorted.norm());
  WARN("thesis lens: " << cases.size() << " dots, worst centroid error " << worst << " px");
}

TEST_CASE("dot centroids are exact in the image corners of a mild lens with a tilted mount",
          "[sim][renderer][geometry]") {
  CameraCalibration calib = MildLens();
  calib.floor_normal_cam = Eigen::Vector3d(std::sin(optix::DegToRad(1.0)), -std::sin(optix::DegToRad(0.6)), 1.0)
                               .normalized();
  const auto cases = RunDotTest(calib, SE2::FromMmDeg(-50.0, 3000.0, -121.0), 0.8, 7);
  REQUIRE(cases.size() == 49);  // all of the grid, corners included
  double worst = 0.0;
  for (const DotCase& c : cases) {
    const double error = (c.measured - c.predicted).norm();
    worst = std::max(worst, error);
    INFO("pixel " << c.pixel.transpose() << " predicted " << c.predicted.transpose() << " measured "
                  << c.measured.transpose());
    CHECK(error < 0.05);
  }
  WARN("mild lens, tilted: worst centroid error " << worst << " px");
}

TEST_CASE("a floor displacement moves the image by the camera model's prediction", "[sim][renderer][geometry]") {
  // Moving the camera by +1 mm along its X axis moves a floor point by -1 mm in the cam frame.
  const CameraCalibration calib = MildLens();
  const FloorCamera camera(calib);
  const SE2 start = SE2::FromMmDeg(10.0, 20.0, 30.0);
  const SE2 moved = start * SE2(1.0, 0.0, 0.0);
  Eigen::Vector2d p_cam;
  REQUIRE(camera.PixelToFloor(Eigen::Vector2d(120.0, 90.0), &p_cam));
  const DotTexture texture({{start * p_cam, 1.0, 1.0}}, 0.0);
  auto centroid = [&](const SE2& pose) {
    const cv::Mat image = RenderReflectance(texture, calib, pose, 6);
    const cv::Moments m = cv::moments(image(cv::Rect(100, 70, 40, 40)));
    return Eigen::Vector2d(100.0 + m.m10 / m.m00, 70.0 + m.m01 / m.m00);
  };
  const Eigen::Vector2d shift = centroid(moved) - centroid(start);
  Eigen::Vector2d q0, q1;
  REQUIRE(camera.FloorToPixel(p_cam, &q0));
  REQUIRE(camera.FloorToPixel(p_cam - Eigen::Vector2d(1.0, 0.0), &q1));
  CHECK((shift - (q1 - q0)).norm() < 0.03);
}

TEST_CASE("same seed gives the same bytes, another seed differs, threads do not matter", "[sim][renderer]") {
  const CameraCalibration calib = ThesisLensQuarter();
  TextureOptions texture_options;
  texture_options.kind = TextureKind::kTerrazzo;
  texture_options.seed = 5;
  const auto texture = MakeFloorTexture(texture_options);
  RenderOptions options;
  options.supersampling = 2;
  options.hot_spots.push_back({100.0, 80.0, 15.0, 0.5});
  const SE2 a = SE2::FromMmDeg(3.0, 4.0, 5.0), b = SE2::FromMmDeg(4.5, 4.2, 5.3);
  const cv::Mat first = RenderFrame(*texture, calib, a, b, options, 42);
  const cv::Mat second = RenderFrame(*texture, calib, a, b, options, 42);
  REQUIRE(first.type() == CV_8UC1);
  REQUIRE(first.size() == cv::Size(calib.image_width, calib.image_height));
  CHECK(cv::norm(first, second, cv::NORM_INF) == 0.0);
  const cv::Mat other_noise = RenderFrame(*texture, calib, a, b, options, 43);
  CHECK(cv::norm(first, other_noise, cv::NORM_L1) > 0.0);
  options.threads = 2;
  const cv::Mat threaded = RenderFrame(*texture, calib, a, b, options, 42);
  CHECK(cv::norm(first, threaded, cv::NORM_INF) == 0.0);
  // A fresh texture object with the same seed renders the same floor.
  const auto again = MakeFloorTexture(texture_options);
  options.threads = 1;
  CHECK(cv::norm(first, RenderFrame(*again, calib, a, b, options, 42), cv::NORM_INF) == 0.0);
  texture_options.seed = 6;
  const auto other_floor = MakeFloorTexture(texture_options);
  CHECK(cv::norm(first, RenderFrame(*other_floor, calib, a, b, options, 42), cv::NORM_L1) > 0.0);
}

TEST_CASE("pixels outside the valid lens region are dark", "[sim][renderer]") {
  const CameraCalibration calib = ThesisLensQuarter();
  const cv::Mat valid = RenderValidMask(calib, 2);
  REQUIRE(valid.at<unsigned char>(120, 161) == 255);
  REQUIRE(valid.at<unsigned char>(0, 0) == 0);  // the thesis D folds back before the image corners
  const UniformTexture white(1.0);
  RenderOptions options;
  options.supersampling = 2;
  options.full_well_electrons = 0.0;
  options.optics_blur_sigma_px = 0.0;
  const cv::Mat image = RenderFrame(white, calib, SE2(), SE2(), options, 1);
  CHECK(image.at<unsigned char>(0, 0) == 0);
  CHECK(image.at<unsigned char>(120, 161) > 150);
}

TEST_CASE("invalid render options are rejected with the field name", "[sim][renderer]") {
  RenderOptions options;
  std::string error;
  options.supersampling = 0;
  CHECK_FALSE(options.IsValid(&error));
  CHECK(error.find("supersampling") != std::string::npos);
  options = RenderOptions();
  options.vignetting = 1.5;
  CHECK_FALSE(options.IsValid(&error));
  CHECK(error.find("vignetting") != std::string::npos);
  const UniformTexture grey(0.5);
  CameraCalibration bad = MildLens();
  bad.floor_distance_mm = -1.0;
  CHECK_THROWS_AS(RenderFrame(grey, bad, SE2(), SE2(), RenderOptions(), 1), std::invalid_argument);
}

TEST_CASE("motion blur smears along the motion, interleaved sampling matches the full product", "[sim][renderer]") {
  const CameraCalibration calib = MildLens();
  const FloorCamera camera(calib);
  Eigen::Vector2d p_cam;
  REQUIRE(camera.PixelToFloor(Eigen::Vector2d(120.0, 90.0), &p_cam));
  const SE2 start = SE2::FromMmDeg(0.0, 0.0, 0.0), end = SE2::FromMmDeg(4.0, 0.0, 0.0);  // ~7.5 px along +u
  const DotTexture dot({{SE2::Interpolate(start, end, 0.5) * p_cam, 0.8, 1.0}}, 0.0);
  RenderOptions options;
  options.full_well_electrons = 0.0;
  options.optics_blur_sigma_px = 0.0;
  options.vignetting = 0.0;
  options.max_time_samples = 16;
  options.max_samples_per_pixel = 0;
  const cv::Mat full = RenderFrame(dot, calib, start, end, options, 1);
  options.max_samples_per_pixel = 27;
  const cv::Mat interleaved = RenderFrame(dot, calib, start, end, options, 1);
  cv::Mat full_f, inter_f;
  full.convertTo(full_f, CV_32F);
  interleaved.convertTo(inter_f, CV_32F);
  const cv::Rect box(95, 75, 50, 30);
  const cv::Moments a = cv::moments(full_f(box)), b = cv::moments(inter_f(box));
  // Elongated along u: second moment along u much larger than along v.
  CHECK(a.mu20 > 3.0 * a.mu02);
  // The blurred dot's centroid is the mid-exposure position (the camera moves +u, the floor point moves -u).
  Eigen::Vector2d mid;
  REQUIRE(camera.FloorToPixel(p_cam, &mid));
  CHECK(std::abs(box.x + a.m10 / a.m00 - mid.x()) < 0.1);
  CHECK(std::abs(box.x + b.m10 / b.m00 - mid.x()) < 0.15);
  CHECK(std::abs(a.m00 - b.m00) / a.m00 < 0.05);
}
