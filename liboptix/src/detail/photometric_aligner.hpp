// Sub-pixel photometric alignment of a rectified floor frame against a keyframe: inverse-compositional
// Lucas-Kanade (Baker & Matthews 2004) on the 8-DOF homography, robust (Huber) weights, affine photometric
// compensation (gain and offset, for lighting flicker), run on a gradient-selected subset of keyframe pixels.
//
// Coordinates are normalized rectified coordinates x = (u - cx) / f, y = (v - cy) / f, where (cx, cy) is the
// rectified foot point and f = floor_distance_mm / mm_per_px the virtual focal length, so a homography here is the
// projective map between two virtual straight-down cameras (used by planar_motion.hpp).
#pragma once

#include <Eigen/Core>
#include <opencv2/core.hpp>

#include <vector>

namespace optix::detail {

struct PhotometricAlignerOptions {
  int max_iterations = 30;
  /// Convergence: the largest displacement change of the image corners, px.
  double epsilon_px = 1e-4;
  /// Gaussian pre-smoothing of template and frame, px (wider basin, less noise; the same on both, so unbiased).
  double blur_sigma_px = 1.0;
  /// Both images are divided by their local mean over a window of about this radius, px (0 = off), which removes
  /// camera-fixed illumination (vignetting) and flicker. Much larger than the texture, much smaller than the
  /// illumination falloff.
  int normalization_radius_px = 12;
  /// Selection: pixels per block of block_px x block_px with the strongest gradient.
  int block_px = 6;
  int pixels_per_block = 1;
  /// Pixels whose gradient magnitude is below this (grey levels / px, after smoothing) are never used.
  double min_gradient = 1.5;
  /// Grey levels at and above which a pixel counts as saturated (specular highlights), in either image.
  int saturation_level = 250;
  /// Huber threshold as a multiple of the robust residual scale (MAD).
  double huber_scale = 2.0;
  /// Estimate all 8 homography parameters (false: similarity, 4 parameters).
  bool full_homography = true;
};

class PhotometricAligner {
 public:
  explicit PhotometricAligner(const PhotometricAlignerOptions& options) : options_(options) {}

  /// Precomputes the template from the keyframe's rectified image and its valid mask.
  void SetTemplate(const cv::Mat& key_rectified, const cv::Mat& valid_mask, const Eigen::Vector2d& center_px,
                   double focal_px);
  bool has_template() const { return !points_.empty(); }
  int num_template_pixels() const { return static_cast<int>(points_.size()); }

  struct Result {
    bool success = false;
    /// Maps keyframe normalized coordinates to current-frame normalized coordinates (H(2,2) = 1).
    Eigen::Matrix3d H_cur_key = Eigen::Matrix3d::Identity();
    int iterations = 0;
    int num_pixels = 0;        ///< template pixels that landed in the valid current view
    double rms = 0.0;          ///< RMS photometric residual, grey levels
    double inlier_fraction = 0.0;  ///< share of used pixels below the Huber threshold
    double gain = 1.0, offset = 0.0;
  };

  /// Aligns the current rectified frame starting from H_init (keyframe -> current, normalized).
  Result Align(const cv::Mat& cur_rectified, const cv::Mat& valid_mask, const Eigen::Matrix3d& H_init) const;

 private:
  PhotometricAlignerOptions options_;
  Eigen::Vector2d center_px_ = Eigen::Vector2d::Zero();
  double focal_px_ = 1.0;
  std::vector<Eigen::Vector2d> points_;      // normalized keyframe coordinates
  std::vector<float> values_;                // smoothed template intensities
  std::vector<Eigen::Matrix<double, 8, 1>> jacobians_;  // steepest-descent rows
};

}  // namespace optix::detail
