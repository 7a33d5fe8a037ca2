// FloorCamera (camera.hpp): lens model against OpenCV's own projectPoints/undistortPoints, floor round trips with
// fx != fy and a tilted mount, and the invertible region of the thesis's distortion.
#include "optix/camera.hpp"

#include "thesis_calibration.hpp"

#include <catch2/catch.hpp>
#include <opencv2/calib3d.hpp>
#include <opencv2/core.hpp>

#include <cmath>
#include <random>
#include <vector>

namespace {

using optix::CameraCalibration;
using optix::FloorCamera;

using optix::testing::ThesisCalibration;

// A mild lens with clearly different fx and fy, 8 coefficients and a skew-free K.
CameraCalibration AnisotropicCalibration() {
  CameraCalibration c;
  c.image_width = 800;
  c.image_height = 600;
  c.camera_matrix << 610.0, 0.0, 395.5, 0.0, 540.0, 305.25, 0.0, 0.0, 1.0;
  c.distortion_coefficients = {-0.12, 0.03, 0.0008, -0.0005, -0.004, 0.01, 0.002, 0.0005};
  c.floor_distance_mm = 300.0;
  return c;
}

// OpenCV's projection of one optical-frame point (independent reference implementation).
Eigen::Vector2d OpenCvProject(const CameraCalibration& c, const Eigen::Vector3d& p) {
  cv::Mat k(3, 3, CV_64F);
  for (int r = 0; r < 3; ++r) {
    for (int col = 0; col < 3; ++col) k.at<double>(r, col) = c.camera_matrix(r, col);
  }
  std::vector<cv::Point3d> object = {cv::Point3d(p.x(), p.y(), p.z())};
  std::vector<cv::Point2d> image;
  cv::projectPoints(object, cv::Vec3d(0, 0, 0), cv::Vec3d(0, 0, 0), k, c.distortion_coefficients, image);
  return Eigen::Vector2d(image[0].x, image[0].y);
}

double Uniform(std::mt19937_64* rng, double lo, double hi) {
  return std::uniform_real_distribution<double>(lo, hi)(*rng);
}

// Ideal normalized radius where the thesis's radial polynomial r (1 + k1 r^2 + k2 r^4 + k3 r^6) stops
// increasing: 1 + 3 k1 r^2 + 5 k2 r^4 + 7 k3 r^6 = 0, found by bisection (independent of camera.cpp).
double ThesisFoldRadius() {
  const double k1 = -0.385, k2 = 0.227, k3 = -0.0848;
  auto derivative = [&](double r) {
    const double r2 = r * r;
    return 1.0 + 3.0 * k1 * r2 + 5.0 * k2 * r2 * r2 + 7.0 * k3 * r2 * r2 * r2;
  };
  double lo = 0.5, hi = 2.0;
  for (int i = 0; i < 100; ++i) {
    const double mid = 0.5 * (lo + hi);
    (derivative(mid) > 0.0 ? lo : hi) = mid;
  }
  return lo;
}

}  // namespace

TEST_CASE("A known undistorted point maps to OpenCV's distorted pixel", "[camera]") {
  std::mt19937_64 rng(21);
  for (const CameraCalibration& calib : {ThesisCalibration(), AnisotropicCalibration()}) {
    const FloorCamera camera(calib);
    for (int i = 0; i < 2000; ++i) {
      // Ideal normalized points well inside the invertible region.
      const Eigen::Vector2d xy(Uniform(&rng, -0.75, 0.75), Uniform(&rng, -0.6, 0.6));
      const double depth = Uniform(&rng, 100.0, 400.0);
      const Eigen::Vector3d p(xy.x() * depth, xy.y() * depth, depth);
      Eigen::Vector2d pixel;
      REQUIRE(camera.ProjectOptical(p, &pixel));
      REQUIRE((pixel - OpenCvProject(calib, p)).norm() < 1e-6);  // far inside the 0.01 px requirement
    }
  }
}

TEST_CASE("Undistortion inverts distortion and agrees with cv::undistortPoints", "[camera]") {
  std::mt19937_64 rng(22);
  const CameraCalibration calib = AnisotropicCalibration();
  const FloorCamera camera(calib);
  cv::Mat k(3, 3, CV_64F);
  for (int r = 0; r < 3; ++r) {
    for (int c = 0; c < 3; ++c) k.at<double>(r, c) = calib.camera_matrix(r, c);
  }
  for (int i = 0; i < 1000; ++i) {
    const Eigen::Vector2d xy(Uniform(&rng, -0.6, 0.6), Uniform(&rng, -0.5, 0.5));
    Eigen::Vector2d back;
    REQUIRE(camera.UndistortNormalized(camera.DistortNormalized(xy), &back));
    REQUIRE((back - xy).norm() < 1e-10);

    Eigen::Vector2d pixel;
    REQUIRE(camera.ProjectOptical(Eigen::Vector3d(xy.x(), xy.y(), 1.0), &pixel));
    std::vector<cv::Point2d> distorted = {cv::Point2d(pixel.x(), pixel.y())}, ideal;
    cv::undistortPoints(distorted, ideal, k, calib.distortion_coefficients, cv::noArray(), cv::noArray(),
                        cv::TermCriteria(cv::TermCriteria::COUNT | cv::TermCriteria::EPS, 100, 1e-14));
    REQUIRE(std::abs(ideal[0].x - xy.x()) < 1e-6);
    REQUIRE(std::abs(ideal[0].y - xy.y()) < 1e-6);
  }
}

TEST_CASE("PixelToFloor and FloorToPixel round trip: fx != fy, tilted mounts", "[camera]") {
  std::mt19937_64 rng(23);
  std::vector<Eigen::Vector3d> normals = {Eigen::Vector3d::UnitZ(), Eigen::Vector3d(0.0, 0.0122, 1.0),
                                          Eigen::Vector3d(0.05, -0.03, 1.0), Eigen::Vector3d(-0.2, 0.1, 1.0)};
  for (const CameraCalibration& base : {ThesisCalibration(), AnisotropicCalibration()}) {
    for (const Eigen::Vector3d& normal : normals) {
      CameraCalibration calib = base;
      calib.floor_normal_cam = normal.normalized();
      const FloorCamera camera(calib);
      int checked = 0;
      for (int i = 0; i < 1000; ++i) {
        const Eigen::Vector2d pixel(Uniform(&rng, 0.25 * calib.image_width, 0.75 * calib.image_width),
                                    Uniform(&rng, 0.25 * calib.image_height, 0.75 * calib.image_height));
        Eigen::Vector2d floor, back;
        REQUIRE(camera.PixelToFloor(pixel, &floor));
        REQUIRE(camera.FloorToPixel(floor, &back));
        REQUIRE((back - pixel).norm() < 1e-6);
        // The floor point is where the pixel's ray meets the plane n . p = d.
        const Eigen::Vector3d p = camera.FloorToOptical(floor);
        REQUIRE(calib.floor_normal_cam.dot(p) == Approx(calib.floor_distance_mm).epsilon(1e-12));
        REQUIRE((OpenCvProject(calib, p) - pixel).norm() < 1e-6);
        ++checked;
      }
      CHECK(checked == 1000);
    }
  }
}

TEST_CASE("Cam floor frame: origin at the foot point, X along image u, Y along image up", "[camera]") {
  CameraCalibration calib = AnisotropicCalibration();
  calib.distortion_coefficients.clear();
  calib.floor_normal_cam = Eigen::Vector3d(0.03, -0.08, 1.0).normalized();
  const FloorCamera camera(calib);
  const Eigen::Matrix3d& r = camera.R_optical_floor();
  CHECK((r.transpose() * r - Eigen::Matrix3d::Identity()).norm() < 1e-12);
  CHECK(r.determinant() == Approx(1.0));
  CHECK((r.col(2) + calib.floor_normal_cam).norm() < 1e-12);  // floor Z points up, toward the camera
  // X is the image x-axis projected on the floor: in the plane of x and n, perpendicular to n.
  Eigen::Matrix3d span;
  span << r.col(0), Eigen::Vector3d::UnitX(), calib.floor_normal_cam;
  CHECK(std::abs(span.determinant()) < 1e-12);
  CHECK(std::abs(r.col(0).dot(calib.floor_normal_cam)) < 1e-12);
  CHECK(r.col(0).x() > 0.0);
  CHECK(r.col(1).y() < 0.0);                                   // Y is image up
  // The origin is the perpendicular foot point of the optical centre.
  CHECK((camera.FloorToOptical(Eigen::Vector2d::Zero()) - calib.floor_distance_mm * calib.floor_normal_cam).norm() <
        1e-12);

  // Straight down, no distortion: floor mm = (pixel - c) * d / f per axis, with Y flipped.
  CameraCalibration straight = AnisotropicCalibration();
  straight.distortion_coefficients.clear();
  const FloorCamera down(straight);
  Eigen::Vector2d floor;
  REQUIRE(down.PixelToFloor(Eigen::Vector2d(395.5 + 61.0, 305.25 - 54.0), &floor));
  CHECK(floor.x() == Approx(61.0 * 300.0 / 610.0));
  CHECK(floor.y() == Approx(54.0 * 300.0 / 540.0));
}

TEST_CASE("Thesis distortion: the model is invertible only inside the fold", "[camera][valid_region]") {
  const CameraCalibration calib = ThesisCalibration();
  const FloorCamera camera(calib);
  const double fold = ThesisFoldRadius();
  CHECK(fold == Approx(1.177).margin(0.002));
  CHECK(camera.max_valid_radius() == Approx(fold).margin(1e-4));
  // The largest distorted radius the lens produces, about 0.8 (the figure quoted in the issue).
  const double max_distorted = fold * (1.0 - 0.385 * fold * fold + 0.227 * std::pow(fold, 4) -
                                       0.0848 * std::pow(fold, 6));
  CHECK(max_distorted == Approx(0.797).margin(0.002));

  // Image corners (distorted radius about 1.1) have no preimage on the monotonic branch: masked, never folded.
  const double w = calib.image_width - 1.0, h = calib.image_height - 1.0;
  for (const Eigen::Vector2d& corner :
       {Eigen::Vector2d(0.0, 0.0), Eigen::Vector2d(w, 0.0), Eigen::Vector2d(0.0, h), Eigen::Vector2d(w, h)}) {
    Eigen::Vector2d floor;
    Eigen::Vector3d ray;
    INFO("corner " << corner.transpose());
    CHECK_FALSE(camera.PixelToRay(corner, &ray));
    CHECK_FALSE(camera.PixelToFloor(corner, &floor));
  }
  Eigen::Vector2d floor;
  CHECK(camera.PixelToFloor(Eigen::Vector2d(w / 2.0, h / 2.0), &floor));
  CHECK(camera.PixelToFloor(Eigen::Vector2d(666.673, 5.0), &floor));  // top centre: distorted radius 0.6

  // Along a ray from the principal point, PixelToRay succeeds exactly up to the distorted radius g(fold).
  const double fx = 722.473, fy = 724.568, cx = 666.673, cy = 439.090;
  for (double angle = 0.0; angle < 2.0 * optix::kPi; angle += 0.4) {
    const Eigen::Vector2d dir(std::cos(angle), std::sin(angle));
    auto pixel_at = [&](double rd) { return Eigen::Vector2d(cx + fx * rd * dir.x(), cy + fy * rd * dir.y()); };
    Eigen::Vector3d ray;
    CHECK(camera.PixelToRay(pixel_at(max_distorted - 0.01), &ray));
    CHECK_FALSE(camera.PixelToRay(pixel_at(max_distorted + 0.01), &ray));
  }

  // Ideal points beyond the fold are refused in the forward direction too (their pixel would duplicate a valid
  // one: the fold-back the mask exists to prevent).
  Eigen::Vector2d pixel;
  CHECK(camera.IsNormalizedValid(Eigen::Vector2d(fold - 0.01, 0.0)));
  CHECK_FALSE(camera.IsNormalizedValid(Eigen::Vector2d(fold + 0.01, 0.0)));
  CHECK_FALSE(camera.ProjectOptical(Eigen::Vector3d(1.3, 0.0, 1.0), &pixel));
  CHECK(camera.ProjectOptical(Eigen::Vector3d(0.0, 0.5, 1.0), &pixel));
  CHECK_FALSE(camera.ProjectOptical(Eigen::Vector3d(0.0, 0.5, -1.0), &pixel));  // behind the camera
}

TEST_CASE("No distortion: the whole plane is valid", "[camera][valid_region]") {
  CameraCalibration calib = AnisotropicCalibration();
  calib.distortion_coefficients.clear();
  const FloorCamera camera(calib);
  CHECK(std::isinf(camera.max_valid_radius()));
  Eigen::Vector2d floor;
  CHECK(camera.PixelToFloor(Eigen::Vector2d(0.0, 0.0), &floor));
}

TEST_CASE("Invalid calibrations are rejected with the field named", "[camera][errors]") {
  std::string error;
  CameraCalibration calib = ThesisCalibration();
  CHECK(calib.IsValid(&error));
  calib.floor_distance_mm = -1.0;
  CHECK_FALSE(calib.IsValid(&error));
  CHECK_THAT(error, Catch::Contains("floor_distance_mm"));
  CHECK_THROWS_AS(FloorCamera(calib), std::invalid_argument);
  calib = ThesisCalibration();
  calib.distortion_coefficients = {0.1, 0.2, 0.3};
  CHECK_FALSE(calib.IsValid(&error));
  CHECK_THAT(error, Catch::Contains("distortion_coefficients"));
  calib = ThesisCalibration();
  calib.floor_normal_cam = Eigen::Vector3d(0.0, 0.0, 2.0);
  CHECK_FALSE(calib.IsValid(&error));
  CHECK_THAT(error, Catch::Contains("floor_normal_cam"));
  calib.floor_normal_cam = Eigen::Vector3d(0.0, 1.0, 1.0).normalized();  // 45 degrees: a mounting error
  CHECK_FALSE(calib.IsValid(&error));
  calib = ThesisCalibration();
  calib.camera_matrix(1, 1) = 0.0;
  CHECK_FALSE(calib.IsValid(&error));
  CHECK_THAT(error, Catch::Contains("camera_matrix"));
  calib = ThesisCalibration();
  calib.image_width = 0;
  CHECK_FALSE(calib.IsValid(&error));
  CHECK_THAT(error, Catch::Contains("image_width"));
}

TEST_CASE("Thesis distortion: source-image valid region is the disc inside the fold", "[camera][valid_region]") {
  const CameraCalibration calib = ThesisCalibration();
  const FloorCamera camera(calib);
  const double fold = ThesisFoldRadius();
  const double max_distorted = fold * (1.0 - 0.385 * fold * fold + 0.227 * std::pow(fold, 4) -
                                       0.0848 * std::pow(fold, 6));
  const double fx = 722.473, fy = 724.568, cx = 666.673, cy = 439.090;
  cv::Mat valid(calib.image_height, calib.image_width, CV_8UC1, cv::Scalar(0));
  int wrong = 0;
  for (int v = 0; v < valid.rows; v += 2) {
    for (int u = 0; u < valid.cols; u += 2) {
      Eigen::Vector2d floor;
      const bool ok = camera.PixelToFloor(Eigen::Vector2d(u, v), &floor);
      valid.at<unsigned char>(v, u) = ok ? 255 : 0;
      // Tangential terms shift the boundary by a little; away from it the radius decides.
      const double rd = std::hypot((u - cx) / fx, (v - cy) / fy);
      if (rd < max_distorted - 0.01 && !ok) ++wrong;
      if (rd > max_distorted + 0.01 && ok) ++wrong;
    }
  }
  CHECK(wrong == 0);
  const int last_u = (calib.image_width - 1) / 2 * 2, last_v = (calib.image_height - 1) / 2 * 2;
  CHECK(valid.at<unsigned char>(0, 0) == 0);
  CHECK(valid.at<unsigned char>(0, last_u) == 0);
  CHECK(valid.at<unsigned char>(last_v, 0) == 0);
  CHECK(valid.at<unsigned char>(last_v, last_u) == 0);
  CHECK(valid.at<unsigned char>(440, 666) == 255);
  // About three quarters of the frame is usable with this lens model.
  const double fraction = cv::countNonZero(valid) / (valid.total() / 4.0);
  CHECK(fraction > 0.6);
  CHECK(fraction < 0.95);
}
