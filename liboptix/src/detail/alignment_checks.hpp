// Absolute consistency checks of a keyframe -> frame alignment (issue 9: a frame reported ok never carries a wrong
// pose). The tracker's other checks are relative (robust inlier share against the current residual scale, closeness
// to the motion prior the alignment started from), so an alignment caught in a wrong local optimum near the prior
// passes them. These checks compare the two images themselves through the estimated warp.
//
// Warp agreement: the keyframe is cut into blocks of block_px x block_px rectified pixels; in each block a grid of
// keyframe pixels (every sample_step_px) is mapped into the current frame through the homography and sampled there
// (bilinear). A block counts when all its samples land in the valid view of both images and the keyframe varies
// inside it (standard deviation >= min_block_std grey levels: texture, not a blank or saturated patch). Per block
// the zero-mean normalized cross-correlation (ZNCC) of keyframe and frame samples is computed; zero mean and unit
// variance per block remove gain, offset and the slowly varying camera-fixed illumination (vignetting, hot-spot
// flanks). At the right warp the ZNCC is near 1 (texture matches, noise aside); a warp off by more than the
// texture's correlation length (about a pixel or two) drops it toward 0, whatever the optimizer's residual says.
#pragma once

#include <Eigen/Core>
#include <opencv2/core.hpp>

namespace optix::detail {

struct WarpAgreementOptions {
  /// Block edge, rectified px.
  int block_px = 16;
  /// Sample spacing inside a block, px (block_px / sample_step_px samples per row).
  int sample_step_px = 4;
  /// A keyframe block whose sample standard deviation is below this (grey levels) carries no texture: skipped.
  double min_block_std = 3.0;
  /// A block agrees when its ZNCC is at least this.
  double agree_zncc = 0.5;
};

struct WarpAgreement {
  int blocks = 0;                  ///< textured blocks seen in both images
  double mean_zncc = 0.0;          ///< mean ZNCC over those blocks (0 when none)
  double agreeing_fraction = 0.0;  ///< share of those blocks with ZNCC >= agree_zncc (0 when none)
  /// Mean over those blocks of the frame's sample standard deviation over the keyframe's: the frame's texture
  /// contrast relative to the keyframe's (low contrast, blur, defocus: < 1; the alignment's noise grows as 1/it).
  double contrast_ratio = 0.0;
};

/// Binomial 5-tap smoothing ([1 4 6 4 1] / 16 per axis, about a Gaussian of sigma 1 px) of a CV_8UC1 image into
/// *dst (border replicated). dst and tmp are reallocated only when their size differs (allocation-free when reused).
void SmoothForCheck(const cv::Mat& src, cv::Mat* dst, cv::Mat* tmp);

/// Warp agreement of keyframe and current frame (both CV_8UC1 rectified images of the same size, valid_mask CV_8UC1
/// of that size, 255 = valid) under H_cur_key, which maps keyframe normalized coordinates x = (u - cx) / f,
/// y = (v - cy) / f to the current frame's (photometric_aligner.hpp). center_px = (cx, cy), focal_px = f.
/// Allocation-free. Cost: one homography map and bilinear sample per (block_px / sample_step_px)^2 samples per
/// block.
WarpAgreement MeasureWarpAgreement(const cv::Mat& key, const cv::Mat& cur, const cv::Mat& valid_mask,
                                   const Eigen::Matrix3d& H_cur_key, const Eigen::Vector2d& center_px,
                                   double focal_px, const WarpAgreementOptions& options);

/// The acceptance rule: enough textured blocks (min_blocks), mean ZNCC at least min_zncc and at least
/// min_zncc_ratio times reference_zncc (the value on the last frame verified by features and photometry; <= 0:
/// no reference yet), at least min_agreeing_fraction of the blocks agreeing, and a contrast ratio of at least
/// min_contrast_ratio.
struct WarpAgreementRule {
  int min_blocks = 8;
  double min_zncc = 0.5;
  double min_zncc_ratio = 0.75;
  double min_agreeing_fraction = 0.6;
  double min_contrast_ratio = 0.5;
};
bool WarpAgrees(const WarpAgreement& agreement, double reference_zncc, const WarpAgreementRule& rule);

}  // namespace optix::detail
