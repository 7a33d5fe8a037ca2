// Rectifier (rectifier.hpp): maps against OpenCV's projection within 0.01 px, square floor pixels with fx != fy
// and a tilted mount, a rendered image rectified, and the valid-region mask for the thesis's distortion.
#include "optix/rectifier.hpp"

#include "thesis_calibration.hpp"

#include <catch2/catch.hpp>
#include <opencv2/calib3d.hpp>
#include <opencv2/core.hpp>
#include <opencv2/imgproc.hpp>

#include <cmath>
#include <vector>

namespace {

using optix::CameraCalibration;
using optix::FloorCamera;
using optix::Rectifier;
using optix::RectifierOptions;

using optix::testing::ThesisCalibration;

// Small, anisotropic (fx != fy) and tilted: the case where a plain undistort would not give square floor pixels.
CameraCalibration TiltedAnisotropicCalibration() {
  CameraCalibration c;
  c.image_width = 320;
  c.image_height = 240;
  c.camera_matrix << 300.0, 0.0, 161.5, 0.0, 260.0, 118.25, 0.0, 0.0, 1.0;
  c.distortion_coefficients = {-0.2, 0.05, 0.001, -0.0007, -0.003};
  c.floor_distance_mm = 200.0;
  c.floor_normal_cam = Eigen::Vector3d(0.04, -0.07, 1.0).normalized();
  return c;
}

std::vector<cv::Point2d> OpenCvProject(const CameraCalibration& c, const std::vector<cv::Point3d>& points) {
  cv::Mat k(3, 3, CV_64F);
  for (int r = 0; r < 3; ++r) {
    for (int col = 0; col < 3; ++col) k.at<double>(r, col) = c.camera_matrix(r, col);
  }
  std::vector<cv::Point2d> image;
  cv::projectPoints(points, cv::Vec3d(0, 0, 0), cv::Vec3d(0, 0, 0), k, c.distortion_coefficients, image);
  return image;
}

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

// A smooth floor texture, grey levels as a function of the floor point in mm.
double Texture(const Eigen::Vector2d& p_mm) {
  return 128.0 + 90.0 * std::sin(2.0 * optix::kPi * p_mm.x() / 23.0) * std::cos(2.0 * optix::kPi * p_mm.y() / 31.0);
}

}  // namespace

TEST_CASE("Rectification maps: a floor point lands on OpenCV's distorted pixel within 0.01 px", "[rectifier]") {
  for (const CameraCalibration& calib : {ThesisCalibration(), TiltedAnisotropicCalibration()}) {
    const FloorCamera camera(calib);
    RectifierOptions options;
    options.mask_erosion_px = 0;
    const Rectifier rectifier(camera, options);
    std::vector<cv::Point3d> points;
    std::vector<cv::Point> where;
    for (int v = 0; v < rectifier.height(); v += 3) {
      for (int u = 0; u < rectifier.width(); u += 3) {
        if (rectifier.valid_mask().at<unsigned char>(v, u) == 0) continue;
        const Eigen::Vector3d p = camera.FloorToOptical(rectifier.RectifiedToFloor(Eigen::Vector2d(u, v)));
        points.emplace_back(p.x(), p.y(), p.z());
        where.emplace_back(u, v);
      }
    }
    REQUIRE(points.size() > 1000);
    const std::vector<cv::Point2d> expected = OpenCvProject(calib, points);
    double worst = 0.0;
    for (std::size_t i = 0; i < points.size(); ++i) {
      const double dx = rectifier.map_x().at<float>(where[i]) - expected[i].x;
      const double dy = rectifier.map_y().at<float>(where[i]) - expected[i].y;
      worst = std::max(worst, std::hypot(dx, dy));
    }
    CHECK(worst < 0.01);
  }
}

TEST_CASE("Rectified pixels are square on the floor, also for fx != fy and a tilted mount", "[rectifier]") {
  const CameraCalibration calib = TiltedAnisotropicCalibration();
  const FloorCamera camera(calib);
  RectifierOptions options;
  options.mm_per_px = 0.5;
  options.width = 400;
  options.height = 300;
  const Rectifier rectifier(camera, options);
  CHECK(rectifier.width() == 400);
  CHECK(rectifier.height() == 300);
  CHECK(rectifier.mm_per_px() == 0.5);
  const Eigen::Vector2d a = rectifier.RectifiedToFloor(Eigen::Vector2d(100.0, 100.0));
  CHECK((rectifier.RectifiedToFloor(Eigen::Vector2d(110.0, 100.0)) - a - Eigen::Vector2d(5.0, 0.0)).norm() < 1e-12);
  CHECK((rectifier.RectifiedToFloor(Eigen::Vector2d(100.0, 110.0)) - a - Eigen::Vector2d(0.0, -5.0)).norm() < 1e-12);
  CHECK((rectifier.FloorToRectified(a) - Eigen::Vector2d(100.0, 100.0)).norm() < 1e-12);
  CHECK((rectifier.RectifiedToFloor(rectifier.center_px())).norm() < 1e-12);  // the foot point

  // Default scale: the camera's own resolution at the centre.
  const Rectifier automatic(camera, RectifierOptions());
  CHECK(automatic.mm_per_px() == Approx(200.0 / std::sqrt(300.0 * 260.0)));
  CHECK(automatic.width() == 320);
  CHECK(automatic.height() == 240);

  // A rigid floor motion is a rigid motion of the rectified image: distances between floor points scale by
  // 1 / mm_per_px whatever their direction.
  const Eigen::Vector2d p(3.0, -7.0), q(-11.0, 4.0);
  CHECK((rectifier.FloorToRectified(p) - rectifier.FloorToRectified(q)).norm() == Approx((p - q).norm() / 0.5));
}

TEST_CASE("A rendered floor image is rectified to the floor texture", "[rectifier]") {
  const CameraCalibration calib = TiltedAnisotropicCalibration();
  const FloorCamera camera(calib);
  // Render the distorted source image: each pixel shows the texture where its ray meets the floor.
  cv::Mat source(calib.image_height, calib.image_width, CV_8UC1, cv::Scalar(0));
  for (int v = 0; v < source.rows; ++v) {
    for (int u = 0; u < source.cols; ++u) {
      Eigen::Vector2d floor;
      if (camera.PixelToFloor(Eigen::Vector2d(u, v), &floor)) {
        source.at<unsigned char>(v, u) = cv::saturate_cast<unsigned char>(Texture(floor));
      }
    }
  }
  for (const bool fixed_point : {true, false}) {
    RectifierOptions options;
    options.fixed_point_maps = fixed_point;
    const Rectifier rectifier(camera, options);
    cv::Mat rectified;
    rectifier.Rectify(source, &rectified);
    REQUIRE(rectified.size() == rectifier.valid_mask().size());
    REQUIRE(rectified.type() == CV_8UC1);
    double sum_error = 0.0;
    int count = 0, invalid_nonzero = 0;
    for (int v = 0; v < rectified.rows; ++v) {
      for (int u = 0; u < rectified.cols; ++u) {
        const int value = rectified.at<unsigned char>(v, u);
        if (rectifier.valid_mask().at<unsigned char>(v, u) == 0) continue;
        sum_error += std::abs(value - Texture(rectifier.RectifiedToFloor(Eigen::Vector2d(u, v))));
        ++count;
      }
    }
    // Pixels outside the source image or the lens region read black.
    RectifierOptions raw = options;
    raw.mask_erosion_px = 0;
    const Rectifier unmasked(camera, raw);
    cv::Mat raw_rectified;
    unmasked.Rectify(source, &raw_rectified);
    for (int v = 0; v < raw_rectified.rows; ++v) {
      for (int u = 0; u < raw_rectified.cols; ++u) {
        if (unmasked.valid_mask().at<unsigned char>(v, u) == 0 && raw_rectified.at<unsigned char>(v, u) != 0) {
          ++invalid_nonzero;
        }
      }
    }
    INFO("fixed point maps: " << fixed_point);
    REQUIRE(static_cast<std::size_t>(count) > rectified.total() / 2);
    CHECK(sum_error / count < 2.0);  // grey levels; the texture spans 180
    CHECK(invalid_nonzero == 0);
  }
}

TEST_CASE("Thesis distortion: valid mask is the monotonic lens region inside the image", "[rectifier][valid_region]") {
  const CameraCalibration calib = ThesisCalibration();
  const FloorCamera camera(calib);
  const double fold = ThesisFoldRadius();
  // Twice the default floor sampling, so the rectified view reaches past the fold of the lens model.
  for (const double scale : {1.0, 2.0}) {
    RectifierOptions options;
    options.mm_per_px = scale * 170.0 / std::sqrt(722.473 * 724.568);
    options.mask_erosion_px = 0;
    const Rectifier rectifier(camera, options);
    const cv::Mat& mask = rectifier.valid_mask();
    REQUIRE(mask.type() == CV_8UC1);
    const int w = mask.cols, h = mask.rows;
    INFO("scale " << scale);
    CHECK(mask.at<unsigned char>(h / 2, w / 2) == 255);
    if (scale > 1.5) {  // at the default scale the rectified corners still lie inside the fold
      CHECK(mask.at<unsigned char>(0, 0) == 0);
      CHECK(mask.at<unsigned char>(0, w - 1) == 0);
      CHECK(mask.at<unsigned char>(h - 1, 0) == 0);
      CHECK(mask.at<unsigned char>(h - 1, w - 1) == 0);
    }

    // Independent expectation: ideal radius below the fold and OpenCV's pixel inside the source image.
    std::vector<cv::Point3d> points;
    std::vector<double> radius;
    std::vector<cv::Point> where;
    for (int v = 0; v < h; v += 2) {
      for (int u = 0; u < w; u += 2) {
        const Eigen::Vector3d p = camera.FloorToOptical(rectifier.RectifiedToFloor(Eigen::Vector2d(u, v)));
        points.emplace_back(p.x(), p.y(), p.z());
        radius.push_back(p.head<2>().norm() / p.z());
        where.emplace_back(u, v);
      }
    }
    const std::vector<cv::Point2d> pixels = OpenCvProject(calib, points);
    int mismatches = 0, folded_back = 0;
    for (std::size_t i = 0; i < points.size(); ++i) {
      const bool in_image = pixels[i].x >= 0.0 && pixels[i].y >= 0.0 && pixels[i].x <= calib.image_width - 1.0 &&
                            pixels[i].y <= calib.image_height - 1.0;
      // Near the boundaries the two may disagree: the tangential terms move the true fold (where the Jacobian
      // of the full model turns singular) by up to a few thousandths from the radial-only fold used here.
      const bool near_edge = std::abs(radius[i] - fold) < 0.01 || std::abs(pixels[i].x) < 1e-3 ||
                             std::abs(pixels[i].y) < 1e-3 || std::abs(pixels[i].x - (calib.image_width - 1.0)) < 1e-3 ||
                             std::abs(pixels[i].y - (calib.image_height - 1.0)) < 1e-3;
      const bool expected = radius[i] < fold && in_image;
      const bool actual = mask.at<unsigned char>(where[i]) != 0;
      if (expected != actual && !near_edge) ++mismatches;
      if (radius[i] > fold && in_image) {
        ++folded_back;  // OpenCV's model folds this floor point back into the image; we must not use it
        REQUIRE_FALSE(actual);
      }
    }
    CHECK(mismatches == 0);
    if (scale > 1.5) CHECK(folded_back > 1000);  // the case the mask exists for does occur here
  }
}

TEST_CASE("Mask erosion shrinks the valid region", "[rectifier][valid_region]") {
  const FloorCamera camera(ThesisCalibration());
  RectifierOptions options;
  options.mask_erosion_px = 0;
  const Rectifier plain(camera, options);
  options.mask_erosion_px = 3;
  const Rectifier eroded(camera, options);
  cv::Mat outside;
  cv::bitwise_and(eroded.valid_mask(), ~plain.valid_mask(), outside);
  CHECK(cv::countNonZero(outside) == 0);
  CHECK(cv::countNonZero(eroded.valid_mask()) < cv::countNonZero(plain.valid_mask()));
  CHECK(cv::countNonZero(eroded.valid_mask()) > 0);
}

TEST_CASE("Rectifier rejects bad options and bad frames", "[rectifier][errors]") {
  const FloorCamera camera(TiltedAnisotropicCalibration());
  RectifierOptions options;
  std::string error;
  CHECK(options.IsValid(&error));
  options.mm_per_px = -1.0;
  CHECK_FALSE(options.IsValid(&error));
  CHECK_THAT(error, Catch::Contains("mm_per_px"));
  CHECK_THROWS_AS(Rectifier(camera, options), std::invalid_argument);
  options = RectifierOptions();
  options.width = 100;
  CHECK_FALSE(options.IsValid(&error));
  options = RectifierOptions();
  options.mask_erosion_px = -1;
  CHECK_FALSE(options.IsValid(&error));

  const Rectifier rectifier(camera, RectifierOptions());
  cv::Mat out;
  CHECK_THROWS_AS(rectifier.Rectify(cv::Mat(240, 320, CV_8UC3, cv::Scalar(0, 0, 0)), &out), std::invalid_argument);
  CHECK_THROWS_AS(rectifier.Rectify(cv::Mat(241, 320, CV_8UC1, cv::Scalar(0)), &out), std::invalid_argument);
}

TEST_CASE("RectifyHalf gives pyramid level 1 of the rectified view", "[rectifier][half]") {
  // A finer texture than Texture() (period ~6 mm, about 8 rectified px): the smoothing before the resampling
  // matters. The half image must agree with pyrDown of the full-resolution rectification (the aligner's level 1),
  // pixel (i, j) at rectified (2i, 2j), to a small fraction of the texture's contrast.
  const CameraCalibration calib = TiltedAnisotropicCalibration();
  const FloorCamera camera(calib);
  auto fine = [](const Eigen::Vector2d& p) {
    return 128.0 + 60.0 * std::sin(0.9 * p.x()) * std::cos(0.7 * p.y()) + 30.0 * std::sin(0.35 * (p.x() + p.y()));
  };
  cv::Mat source(calib.image_height, calib.image_width, CV_8UC1, cv::Scalar(0));
  for (int v = 0; v < source.rows; ++v) {
    for (int u = 0; u < source.cols; ++u) {
      Eigen::Vector2d floor;
      if (camera.PixelToFloor(Eigen::Vector2d(u, v), &floor))
        source.at<unsigned char>(v, u) = cv::saturate_cast<unsigned char>(fine(floor));
    }
  }
  const Rectifier rectifier(camera, RectifierOptions{});
  cv::Mat full, half, scratch, expected;
  rectifier.Rectify(source, &full);
  rectifier.RectifyHalf(source, &half, &scratch);
  REQUIRE(half.type() == CV_8UC1);
  REQUIRE(half.cols == (full.cols + 1) / 2);
  REQUIRE(half.rows == (full.rows + 1) / 2);
  cv::pyrDown(full, expected);
  const cv::Mat& mask = rectifier.valid_mask();
  double sum = 0.0, sum_expected = 0.0, mean_expected = 0.0;
  int count = 0, invalid_nonzero = 0;
  std::vector<double> e;
  for (int i = 0; i < half.rows; ++i) {
    for (int j = 0; j < half.cols; ++j) {
      const int value = half.at<unsigned char>(i, j);
      // Full support of both filters inside the valid view (5 x 5 around the pixel).
      bool inside = true;
      for (int dv = -3; dv <= 3 && inside; ++dv)
        for (int du = -3; du <= 3 && inside; ++du) {
          const int v = 2 * i + dv, u = 2 * j + du;
          inside = v >= 0 && u >= 0 && v < mask.rows && u < mask.cols && mask.at<unsigned char>(v, u) != 0;
        }
      if (!inside) {
        // Pixels whose source position is outside the image read black, as in Rectify.
        if (2 * i < full.rows && 2 * j < full.cols && rectifier.map_x().at<float>(2 * i, 2 * j) < -1.0f)
          invalid_nonzero += value != 0;
        continue;
      }
      const double x = expected.at<unsigned char>(i, j);
      sum += std::abs(value - x);
      sum_expected += x;
      e.push_back(x);
      ++count;
    }
  }
  REQUIRE(count > static_cast<int>(half.total() / 2));
  mean_expected = sum_expected / count;
  double var = 0.0;
  for (double x : e) var += (x - mean_expected) * (x - mean_expected);
  const double stddev = std::sqrt(var / count);
  INFO("mean |half - pyrDown(full)| " << sum / count << " grey levels, texture std " << stddev);
  CHECK(stddev > 20.0);
  CHECK(sum / count < 0.1 * stddev);
  CHECK(invalid_nonzero == 0);
  cv::Mat reused = half;
  rectifier.RectifyHalf(source, &half, &scratch);
  CHECK(half.data == reused.data);  // a reused buffer stays put
  CHECK_THROWS_AS(rectifier.RectifyHalf(cv::Mat(241, 320, CV_8UC1, cv::Scalar(0)), &half, &scratch),
                  std::invalid_argument);
  CHECK_THROWS_AS(rectifier.RectifyHalf(source, nullptr, &scratch), std::invalid_argument);
}
