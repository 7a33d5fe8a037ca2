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
//
// Residual shift: a warp off by a pixel or two still correlates (the smoothed texture's correlation length), but
// then the floor under every agreeing block is displaced the same way. Per agreeing block, one Lucas-Kanade step
// (with the block's own gain and offset) measures the shift d of the keyframe texture that best explains the
// frame's samples, cur(w(x)) = a key(x + d) + b, with its information matrix (the block's gradient structure
// tensor, times a^2). Those shifts are fitted by weighted least squares with one image-plane rigid correction
// (translation t, rotation omega about the view's centre): a right warp leaves only noise (t, omega ~ 0); a warp
// biased by something that is not the floor (an image-fixed textured sheet pulling the optimizer, a second
// motion) leaves the floor's blocks consistently shifted. The residual is |t| + |omega| r_max, the largest
// displacement of the correction over the blocks seen, in px. One linearized step underestimates shifts beyond
// ~1.5 px (the smoothed texture's correlation length) but keeps their direction and grows with them, so a
// threshold of about 1 px catches warps off by 1.5 px or more.
#pragma once

#include <Eigen/Core>
#include <opencv2/core.hpp>

#include <vector>

namespace optix::detail {

struct WarpAgreementOptions {
  /// Block edge, rectified px.
  int block_px = 16;
  /// Sample spacing inside a block, px (block_px / sample_step_px samples per row).
  int sample_step_px = 2;
  /// Cost (issue 8: the check's cost is per sample, not per decision): with subsample_min_blocks > 0 and more
  /// textured keyframe blocks than that, one block in s of the block grid is used, s = 4 or 2 (the largest that
  /// keeps at least subsample_min_blocks of them): block (i, j) (column, row of the grid) when
  /// (i + (s / 2) j) % s == 0, a lattice spread evenly over the view. Each block's own statistics are unchanged;
  /// the means and shares below estimate the same quantities from fewer blocks (standard error of a share at most
  /// 0.5 / sqrt(subsample_min_blocks)). Decided once per keyframe. 0: every block.
  int subsample_min_blocks = 0;
  /// A keyframe block whose sample standard deviation is below this (grey levels) carries no texture: skipped.
  double min_block_std = 3.0;
  /// A block agrees when its ZNCC is at least this.
  double agree_zncc = 0.5;
  /// Residual shift: a block enters the fit when its gradient tensor's smaller eigenvalue per sample is at least
  /// min_shift_gradient^2 (grey levels per px, squared) and its own shift is at most max_block_shift_px.
  double min_shift_gradient = 1.0;
  double max_block_shift_px = 3.0;
  /// A block is inconsistent with the fitted correction when its shift leaves it by a chi-square (2 degrees of
  /// freedom, in units of the block's own fit noise) above outlier_chi2 (9.21: 1 % of pure noise) and by more
  /// than outlier_shift_px.
  double outlier_chi2 = 9.21;
  double outlier_shift_px = 0.25;
};

struct WarpAgreement {
  int blocks = 0;                  ///< textured blocks seen in both images
  double mean_zncc = 0.0;          ///< mean ZNCC over those blocks (0 when none)
  double agreeing_fraction = 0.0;  ///< share of those blocks with ZNCC >= agree_zncc (0 when none)
  /// Mean over those blocks of the frame's sample standard deviation over the keyframe's: the frame's texture
  /// contrast relative to the keyframe's (low contrast, blur, defocus: < 1; the alignment's noise grows as 1/it).
  double contrast_ratio = 0.0;
  /// Residual shift (see above): blocks that entered the fit (agreeing, textured in two directions), the
  /// fitted correction's translation (px, rectified u right / v down) and rotation (rad, about center_px), and its
  /// largest displacement over those blocks, px (0 when fewer than 3 blocks).
  int shift_blocks = 0;
  Eigen::Vector2d shift_px = Eigen::Vector2d::Zero();
  double shift_rotation_rad = 0.0;
  double residual_shift_px = 0.0;
  /// Share of those blocks whose own shift is inconsistent with the fitted correction (WarpAgreementOptions::
  /// outlier_chi2): the floor seen through a right warp leaves noise and resampling errors only (measured: at most
  /// 0.26-0.37 of the blocks on the undisturbed frames of tests/test_tracker_safety); a second motion in view (an
  /// image-fixed textured sheet in the keyframe, a moving object) or a warp off by a pixel or more leaves a
  /// larger share.
  double inconsistent_fraction = 0.0;
};

/// Per-block values of the residual shift fit, and the keyframe side of the check, kept between calls so that
/// MeasureWarpAgreement does not allocate once its capacity fits the image (the first call reserves it).
///
/// Keyframe side (issue 8): everything that depends on the keyframe, the valid mask and the block geometry only
/// (which blocks are complete and textured in the keyframe, their keyframe sums, the normalized coordinates of the
/// sample grid, the mask eroded to bilinear support) is computed once and reused while those inputs stay the same
/// (compared by content: a keyframe rebuilt into the same buffer is seen). Two such caches (the tracker checks
/// direct frames on pyramid level 1 and feature frames at full resolution). Results are bit-identical to computing
/// everything per call: the same sums in the same order.
struct WarpAgreementWorkspace {
  struct Block {
    double du, dv;         ///< the block's shift, px
    double ru, rv;         ///< block centre relative to center_px, px
    double h00, h01, h11;  ///< information matrix of the shift
  };
  std::vector<Block> blocks;
  /// A keyframe block that is complete in the valid view and textured (its share of the sums).
  struct KeyBlock {
    int bx, by, n;  ///< top-left corner, px; samples
    double sk, skk, sku, skv, su, sv, suu, suv, svv;
    double var_k;
  };
  struct KeyCache {
    cv::Mat key, mask;  ///< copies of the inputs the cache was built from
    cv::Mat support;    ///< mask and its right, lower and diagonal neighbours all valid (bilinear support)
    std::vector<int> support_lo, support_hi;  ///< support rows as [lo, hi] where one interval (else lo = -1)
    double cx = 0.0, cy = 0.0, focal = 0.0, min_var = 0.0;
    int block = 0, step = 0, subsample_min = 0;
    int stride = 1;  ///< one block in stride of the grid kept (WarpAgreementOptions::subsample_min_blocks)
    std::vector<double> xn, yn;  ///< (u - cx) / f per column, (v - cy) / f per row
    std::vector<KeyBlock> key_blocks;
    bool valid = false;
    unsigned long long last_use = 0;
  };
  KeyCache caches[2];
  unsigned long long uses = 0;
  /// Per-call scratch: the homography's terms of each keyframe column (sized to the image width on first use).
  std::vector<double> column_terms;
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
                                   double focal_px, const WarpAgreementOptions& options,
                                   WarpAgreementWorkspace* workspace = nullptr);

/// The acceptance rule: enough textured blocks (min_blocks), mean ZNCC at least min_zncc and at least
/// min_zncc_ratio times reference_zncc (the value on the last frame verified by features and photometry; <= 0:
/// no reference yet), at least min_agreeing_fraction of the blocks agreeing, and a contrast ratio of at least
/// min_contrast_ratio, a residual shift of at most max_residual_shift_px and at most max_inconsistent_fraction of
/// the blocks inconsistent with it.
struct WarpAgreementRule {
  int min_blocks = 8;
  double min_zncc = 0.5;
  double min_zncc_ratio = 0.75;
  double min_agreeing_fraction = 0.6;
  double min_contrast_ratio = 0.5;
  double max_residual_shift_px = 1.0;
  double max_inconsistent_fraction = 0.45;
};
bool WarpAgrees(const WarpAgreement& agreement, double reference_zncc, const WarpAgreementRule& rule);

}  // namespace optix::detail
