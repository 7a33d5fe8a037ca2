// Rectifier: precomputed floor-rectification maps (rectifier.hpp).
#include "optix/rectifier.hpp"

#include "detail/binomial5.hpp"
#include "detail/remap_linear.hpp"

#include <opencv2/imgproc.hpp>

#include <algorithm>
#include <cmath>
#include <cstdint>
#include <stdexcept>

namespace optix {

bool RectifierOptions::IsValid(std::string* error) const {
  auto fail = [&](const char* message) {
    if (error) *error = message;
    return false;
  };
  if (!std::isfinite(mm_per_px) || mm_per_px < 0.0) return fail("mm_per_px must be >= 0 (0 = automatic)");
  if (width < 0 || height < 0) return fail("width and height must be >= 0 (0 = source size)");
  if ((width == 0) != (height == 0)) return fail("give both width and height, or neither");
  if (mask_erosion_px < 0) return fail("mask_erosion_px must be >= 0");
  return true;
}

Rectifier::Rectifier(const FloorCamera& camera, const RectifierOptions& options)
    : camera_(camera), fixed_point_(options.fixed_point_maps) {
  std::string error;
  if (!options.IsValid(&error)) throw std::invalid_argument("invalid rectifier options: " + error);
  const CameraCalibration& calib = camera_.calibration();
  const double fx = calib.camera_matrix(0, 0), fy = calib.camera_matrix(1, 1);
  mm_per_px_ = options.mm_per_px > 0.0 ? options.mm_per_px : calib.floor_distance_mm / std::sqrt(fx * fy);
  const int width = options.width > 0 ? options.width : calib.image_width;
  const int height = options.height > 0 ? options.height : calib.image_height;

  // Centre the rectified view on the floor point seen by the source image centre, so the valid overlap is
  // as large as possible; center_px_ is then where the optical centre's foot point lands.
  Eigen::Vector2d floor_at_centre(0.0, 0.0);
  const Eigen::Vector2d source_centre(0.5 * (calib.image_width - 1), 0.5 * (calib.image_height - 1));
  if (!camera_.PixelToFloor(source_centre, &floor_at_centre)) floor_at_centre.setZero();
  center_px_ = Eigen::Vector2d(0.5 * (width - 1) - floor_at_centre.x() / mm_per_px_,
                               0.5 * (height - 1) + floor_at_centre.y() / mm_per_px_);

  map_x_.create(height, width, CV_32FC1);
  map_y_.create(height, width, CV_32FC1);
  valid_mask_.create(height, width, CV_8UC1);
  const double max_u = calib.image_width - 1.0, max_v = calib.image_height - 1.0;
  cv::parallel_for_(cv::Range(0, height), [&](const cv::Range& rows) {
    for (int v = rows.start; v < rows.end; ++v) {
      float* mx = map_x_.ptr<float>(v);
      float* my = map_y_.ptr<float>(v);
      unsigned char* valid = valid_mask_.ptr<unsigned char>(v);
      for (int u = 0; u < width; ++u) {
        Eigen::Vector2d pixel;
        const bool ok = camera_.FloorToPixel(RectifiedToFloor(Eigen::Vector2d(u, v)), &pixel) &&
                        pixel.x() >= 0.0 && pixel.y() >= 0.0 && pixel.x() <= max_u && pixel.y() <= max_v;
        // Invalid pixels read from outside the source image, which remap fills with 0.
        mx[u] = ok ? static_cast<float>(pixel.x()) : -10.0f;
        my[u] = ok ? static_cast<float>(pixel.y()) : -10.0f;
        valid[u] = ok ? 255 : 0;
      }
    }
  });
  if (options.mask_erosion_px > 0) {
    const int size = 2 * options.mask_erosion_px + 1;
    cv::erode(valid_mask_, valid_mask_, cv::getStructuringElement(cv::MORPH_RECT, cv::Size(size, size)),
              cv::Point(-1, -1), 1, cv::BORDER_CONSTANT, cv::Scalar(0));
  }
  if (fixed_point_) cv::convertMaps(map_x_, map_y_, map_fixed_1_, map_fixed_2_, CV_16SC2);
  // Half resolution: the maps at the even rectified pixels (the same source positions, so the same valid region).
  const cv::Size half((width + 1) / 2, (height + 1) / 2);
  cv::Mat half_x(half, CV_32FC1), half_y(half, CV_32FC1);
  for (int i = 0; i < half.height; ++i) {
    for (int j = 0; j < half.width; ++j) {
      half_x.at<float>(i, j) = map_x_.at<float>(2 * i, 2 * j);
      half_y.at<float>(i, j) = map_y_.at<float>(2 * i, 2 * j);
    }
  }
  cv::convertMaps(half_x, half_y, map_half_1_, map_half_2_, CV_16SC2);
}

void Rectifier::RectifyHalf(const cv::Mat& source, cv::Mat* half, cv::Mat* scratch) const {
  const CameraCalibration& calib = camera_.calibration();
  if (half == nullptr || scratch == nullptr) throw std::invalid_argument("Rectifier::RectifyHalf: output is null");
  if (source.type() != CV_8UC1) throw std::invalid_argument("Rectifier::RectifyHalf: frame must be 8-bit grey");
  if (source.cols != calib.image_width || source.rows != calib.image_height)
    throw std::invalid_argument("Rectifier::RectifyHalf: frame is " + std::to_string(source.cols) + "x" +
                                std::to_string(source.rows) + ", calibration is " +
                                std::to_string(calib.image_width) + "x" + std::to_string(calib.image_height));
  // scratch: the smoothed source (8-bit) on top, the 16-bit row sums below, one allocation.
  scratch->create(3 * source.rows, source.cols, CV_8UC1);
  cv::Mat smoothed = scratch->rowRange(0, source.rows);
  cv::Mat sums(source.rows, source.cols, CV_16UC1, scratch->ptr(source.rows));
  detail::Binomial5(source, &smoothed, &sums);
  detail::RemapLinear8U(smoothed, map_half_1_, map_half_2_, half);  // cv::remap's result, bit for bit
}

void Rectifier::Rectify(const cv::Mat& source, cv::Mat* rectified) const {
  const CameraCalibration& calib = camera_.calibration();
  if (source.type() != CV_8UC1) throw std::invalid_argument("Rectifier::Rectify: frame must be 8-bit grey");
  if (source.cols != calib.image_width || source.rows != calib.image_height)
    throw std::invalid_argument("Rectifier::Rectify: frame is " + std::to_string(source.cols) + "x" +
                                std::to_string(source.rows) + ", calibration is " +
                                std::to_string(calib.image_width) + "x" + std::to_string(calib.image_height));
  if (fixed_point_) {
    detail::RemapLinear8U(source, map_fixed_1_, map_fixed_2_, rectified);  // cv::remap's result, bit for bit
  } else {
    cv::remap(source, *rectified, map_x_, map_y_, cv::INTER_LINEAR, cv::BORDER_CONSTANT, 0);
  }
}

Eigen::Vector2d Rectifier::RectifiedToFloor(const Eigen::Vector2d& rectified_px) const {
  return Eigen::Vector2d((rectified_px.x() - center_px_.x()) * mm_per_px_,
                         -(rectified_px.y() - center_px_.y()) * mm_per_px_);
}

Eigen::Vector2d Rectifier::FloorToRectified(const Eigen::Vector2d& p_cam_mm) const {
  return Eigen::Vector2d(center_px_.x() + p_cam_mm.x() / mm_per_px_, center_px_.y() - p_cam_mm.y() / mm_per_px_);
}

}  // namespace optix
