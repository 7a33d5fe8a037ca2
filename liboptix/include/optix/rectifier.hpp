// Rectifier: maps camera frames into a virtual, square-pixel camera that looks straight down at the floor
// (thesis section 2.2.4.2: the maps are computed once and applied per frame with remap).
//
// In the rectified image a floor point (X, Y) in the cam frame (mm) sits at
//   u = cx + X / mm_per_px,   v = cy - Y / mm_per_px,
// so floor motion is an exact 2-D rigid motion of the image, scaled by mm_per_px, even with a tilted mount.
// Pixels whose ray leaves the invertible lens region or the source image are marked invalid in valid_mask().
#pragma once

#include "optix/camera.hpp"

#include <Eigen/Core>
#include <opencv2/core.hpp>

namespace optix {

struct RectifierOptions {
  /// Floor sampling of the rectified image, mm per pixel. 0: floor_distance_mm / sqrt(fx * fy), i.e. the
  /// camera's own resolution at the image centre.
  double mm_per_px = 0.0;
  /// Rectified image size in pixels; 0 means the source image size.
  int width = 0;
  int height = 0;
  /// Use OpenCV's fixed-point (CV_16SC2) maps: faster remap, 1/32 px interpolation steps.
  bool fixed_point_maps = true;
  /// Pixels of the valid mask eroded away from its border (interpolation there reads invalid pixels).
  int mask_erosion_px = 2;

  bool IsValid(std::string* error) const;
};

class Rectifier {
 public:
  Rectifier(const FloorCamera& camera, const RectifierOptions& options);

  /// Rectifies one 8-bit grey frame of the calibrated size into *rectified (allocated once, then reused).
  /// Invalid pixels are set to 0. Throws std::invalid_argument on a wrong size or type.
  void Rectify(const cv::Mat& source, cv::Mat* rectified) const;

  /// Rectifies straight into the half-resolution image, pyramid level 1 of the rectified view (the photometric
  /// aligner's convention: half pixel (i, j) sits at rectified pixel (2i, 2j); size ((width + 1) / 2,
  /// (height + 1) / 2)): the source is smoothed by the binomial [1 4 6 4 1] / 16 per axis (border replicated), as
  /// cv::pyrDown smooths before it decimates, then sampled bilinearly (fixed point) at the rectified even pixels.
  /// Close to pyrDown(Rectify(source)) (the same smoothing, applied before instead of after the resampling: at the
  /// image centre one source px is about one rectified px) at about a third of Rectify's cost: a direct frame
  /// aligned on levels 1..2 never needs the full-resolution image. Invalid pixels are 0. *half and *scratch are
  /// reallocated only when their size differs. Throws std::invalid_argument on a wrong size or type.
  void RectifyHalf(const cv::Mat& source, cv::Mat* half, cv::Mat* scratch) const;

  /// CV_8UC1, 255 where the rectified pixel sees floor through the valid lens region, 0 elsewhere.
  const cv::Mat& valid_mask() const { return valid_mask_; }
  double mm_per_px() const { return mm_per_px_; }
  int width() const { return valid_mask_.cols; }
  int height() const { return valid_mask_.rows; }
  /// Principal point of the rectified camera (the foot point), px.
  const Eigen::Vector2d& center_px() const { return center_px_; }

  /// Rectified pixel -> floor point in the cam frame (mm). Exact (linear).
  Eigen::Vector2d RectifiedToFloor(const Eigen::Vector2d& rectified_px) const;
  /// Floor point in the cam frame (mm) -> rectified pixel.
  Eigen::Vector2d FloorToRectified(const Eigen::Vector2d& p_cam_mm) const;

  /// The source-pixel maps (float, CV_32FC1 x and y), for tests and tools.
  const cv::Mat& map_x() const { return map_x_; }
  const cv::Mat& map_y() const { return map_y_; }

 private:
  FloorCamera camera_;
  double mm_per_px_ = 0.0;
  Eigen::Vector2d center_px_;
  cv::Mat map_x_, map_y_;        // float maps
  cv::Mat map_fixed_1_, map_fixed_2_;  // fixed-point maps when enabled
  cv::Mat map_half_1_, map_half_2_;    // RectifyHalf: fixed-point maps of the even rectified pixels
  cv::Mat valid_mask_;
  bool fixed_point_ = true;
};

}  // namespace optix
