// Sub-pixel photometric alignment of a rectified floor frame against a keyframe: inverse-compositional
// Lucas-Kanade (Baker & Matthews 2004) on the 8-DOF homography, robust (Huber) weights, affine photometric
// compensation (gain and offset, for lighting flicker), run on a gradient-selected subset of keyframe pixels.
//
// Coordinates are normalized rectified coordinates x = (u - cx) / f, y = (v - cy) / f, where (cx, cy) is the
// rectified foot point and f = floor_distance_mm / mm_per_px the virtual focal length, so a homography here is the
// projective map between two virtual straight-down cameras (used by planar_motion.hpp).
//
// Pyramid. Level 0 is the rectified image, Gaussian-smoothed and divided by its full-resolution local mean
// (float); level l >= 1 is cv::pyrDown applied l times (8-bit), so a level-l pixel (i, j) sits at level-0 pixel
// (2^l i, 2^l j). The template keeps a dense pixel set on level 0 (block_px / pixels_per_block: the accurate
// refinement, run where an estimate accumulates; the session-1 computation, unchanged) and a sparse set on each
// level 1..coarsest_level (pyramid_pixels: the cheap per-frame direct alignment), whose intensities are divided by
// a local mean computed once per image on level 2 (bilinearly interpolated). Each level applies the same operator
// to template and frame, so the alignment stays unbiased under camera-fixed illumination. Levels >= 2 sample the
// frame bilinearly; level 1, where the direct path ends, with the cubic B-spline (bspline_level1: no sub-pixel
// phase bias).
//
// Cost model. SetTemplate (a keyframe) processes the whole image; PrepareFrame builds the two pyrDown levels and
// the local mean (about two quarter-image passes); Align touches only the template pixels. After the first call
// with a given image size nothing allocates (all buffers are members and reused).
#pragma once

#include <Eigen/Core>
#include <opencv2/core.hpp>

#include <array>
#include <cstdint>
#include <vector>

namespace optix::detail {

/// Buffers of the level-0 normalization (photometric_aligner.cpp Normalize), reused call to call: no fresh
/// full-resolution buffers (no page faults, no allocation once sized). The denominator depends on the valid mask
/// only and is computed once per mask.
struct NormalizeWorkspace {
  cv::Mat as_float, mask_f, num, den, local;
  std::vector<float> levels;
  const unsigned char* den_source = nullptr;
  cv::Size den_size;
  int den_radius = -1;
};

struct PhotometricAlignerOptions {
  int max_iterations = 30;
  /// Convergence: the largest displacement change of the image corners, px.
  double epsilon_px = 1e-4;
  /// Gaussian pre-smoothing of template and frame on level 0, px (wider basin, less noise; the same on both).
  double blur_sigma_px = 1.0;
  /// Both images are divided by their local mean over a window of about this radius, px (0 = off), which removes
  /// camera-fixed illumination (vignetting) and flicker. Much larger than the texture, much smaller than the
  /// illumination falloff.
  int normalization_radius_px = 12;
  /// Level-0 selection: pixels per block of block_px x block_px with the strongest gradient.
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
  /// Coarsest pyramid level of the direct alignment (1..3).
  int coarsest_level = 2;
  /// Template pixels kept on pyramid level 1 (level l >= 2 keeps a quarter of level l-1's count).
  int pyramid_pixels = 8000;
  /// Iterations and convergence threshold (that level's px) on each pyramid level.
  int pyramid_max_iterations = 12;
  double pyramid_epsilon_px = 2e-3;
  /// Level 1 (where the direct path ends) is sampled with the cubic B-spline (4 x 4 taps of the 8-bit level; the
  /// template's values and gradients from the same spline at its pixels, i.e. its [1 4 1] / 6 smoothing) instead of
  /// bilinearly. Bilinear interpolation (and Keys bicubic, whose phase response is the same) shifts fine texture
  /// by up to ~0.07 px at a quarter-pixel phase, which biases the estimated shift periodically in its sub-pixel
  /// phase (pixel locking: ~0.045 level-1 px on a fine floor texture); the B-spline's phase error is ~10x smaller.
  bool bspline_level1 = true;
  /// Build the dense level-0 set at each level-0 Align from the blocks that can land in that frame's view (the
  /// same results as the whole set: less work where part of the keyframe has left the view, as at a keyframe
  /// switch); false: every block, at SetTemplate*.
  bool compact_dense_set = true;
};

class PhotometricAligner {
 public:
  explicit PhotometricAligner(const PhotometricAlignerOptions& options) : options_(options) {}

  /// Computes now what the first SetTemplate / PrepareFrame / level-0 Align with this valid mask would compute
  /// first (the per-level masks, the normalization's denominator). Optional; the mask must stay alive and unchanged
  /// (as for those calls).
  void PrepareMask(const cv::Mat& valid_mask);
  /// Precomputes the template (all levels) from the keyframe's rectified image and its valid mask.
  void SetTemplate(const cv::Mat& key_rectified, const cv::Mat& valid_mask, const Eigen::Vector2d& center_px,
                   double focal_px);
  /// The same template from the frame given to the last PrepareFrame (its pyramid and, when built, its normalized
  /// level 0 are taken over instead of recomputed). Precondition: that image is the keyframe and still unchanged.
  void SetTemplateFromFrame(const Eigen::Vector2d& center_px, double focal_px);
  bool has_template() const { return has_template_; }
  /// Exchanges the templates (keyframe pyramid, template pixels with their workspace, centre and focal length)
  /// of two aligners built with the same options and valid mask; the prepared frames stay. No copy, no allocation.
  void SwapTemplate(PhotometricAligner* other);
  /// Copies other's template into this aligner (buffers reused: no allocation once sized). Reads only other's
  /// template, which Align does not write: another thread may align frames against other meanwhile (not set a
  /// template on it). Aligning this aligner then gives the same results as aligning other.
  void CopyTemplateFrom(const PhotometricAligner& other);
  /// Template pixels on a level (0 = dense level-0 set: the blocks built for the last level-0 Align, those that
  /// can land in its frame's view; 0 before the first).
  int num_template_pixels(int level = 0) const { return static_cast<int>(levels_[level].x.size()); }

  struct Result {
    bool success = false;
    /// Maps keyframe normalized coordinates to current-frame normalized coordinates (H(2,2) = 1).
    Eigen::Matrix3d H_cur_key = Eigen::Matrix3d::Identity();
    int iterations = 0;        ///< on the finest level aligned
    int num_pixels = 0;        ///< template pixels that landed in the valid current view (finest level)
    int num_template_pixels = 0;  ///< template pixels of the finest level (level 0: those built for this view)
    double rms = 0.0;          ///< RMS photometric residual, grey levels (finest level)
    double inlier_fraction = 0.0;  ///< share of used pixels below the Huber threshold (finest level)
    int num_inliers = 0;       ///< used pixels below the Huber threshold (finest level)
    double gain = 1.0, offset = 0.0;
    /// Gauss-Newton covariance of the finest level's homography (read-only; the noise model of the tracker's
    /// per-frame relative tilt, detail::FitRelativeTilt): of the 8 parameters p of an increment on the keyframe
    /// side, H_cur_key_true = H_cur_key * (I + D(p))^-1 with D(p) = [p0 p1 p2; p3 p4 p5; p6 p7 0] (normalized
    /// keyframe coordinates). residual variance (sum of (w e)^2 over the pixels below the Huber threshold less
    /// the parameters) times the inverse normal matrix sum w j j^T of the last iteration. Zero when not aligned.
    Eigen::Matrix<double, 8, 8> covariance = Eigen::Matrix<double, 8, 8>::Zero();
  };

  /// Builds the current frame's pyramid and local mean. Must precede Align for that frame; the image must stay
  /// alive and unchanged until the last Align on it. valid_mask: the same mask as the template's.
  void PrepareFrame(const cv::Mat& cur_rectified, const cv::Mat& valid_mask);

  /// PrepareFrame from the frame's pyramid level 1 alone (Rectifier::RectifyHalf: rectified straight into half
  /// resolution; copied): levels 2.. and the local mean as in PrepareFrame, level 0 unset until SetFrameLevel0.
  /// Align on levels >= 1 needs nothing more; Align on level 0 and SetTemplateFromFrame need SetFrameLevel0.
  /// A tracker that uses it must prepare every frame so (keyframes included): template and frame levels then come
  /// from the same operator.
  void PrepareFrameLevel1(const cv::Mat& level1, const cv::Mat& valid_mask);
  /// PrepareFrameLevel1 in two stages for a pipeline on two threads (issue 8): the frame-only work (level 1
  /// copied, levels 2.., the local mean) into *frame, const and with frame's own scratch, so it may run on another
  /// thread while this aligner aligns an earlier frame (the geometry of valid_mask must be prepared already:
  /// PrepareMask, and valid_mask the same buffer); then AdoptFrame makes it the current frame (buffers swapped,
  /// no copy: *frame holds the previous frame's buffers for reuse). Bit-identical to PrepareFrameLevel1.
  struct PreparedFrame;
  void PrepareFrameLevel1(const cv::Mat& level1, const cv::Mat& valid_mask, PreparedFrame* frame) const;
  void AdoptFrame(PreparedFrame* frame);
  /// Level 0 (the full-resolution rectified image) of the frame prepared by PrepareFrameLevel1; it must stay alive
  /// and unchanged until the last Align on it.
  void SetFrameLevel0(const cv::Mat& cur_rectified) {
    cur_.level[0] = cur_rectified;
    cur_.has_smooth0 = false;
  }
  bool frame_has_level0() const { return !cur_.level[0].empty(); }
  /// The template's pyramid level (8-bit, 1 <= level <= 2).
  const cv::Mat& template_level(int level) const { return key_.level[level]; }

  /// Aligns the prepared frame, coarse to fine over levels coarsest..finest (0 = the dense level-0 set, which
  /// smooths level 0 of the frame on first use), starting from H_init (keyframe -> current, normalized).
  Result Align(const Eigen::Matrix3d& H_init, int coarsest, int finest);

  /// PrepareFrame + Align on level 0 only (the accurate refinement from a good initial guess).
  Result Align(const cv::Mat& cur_rectified, const cv::Mat& valid_mask, const Eigen::Matrix3d& H_init);

  /// Pixels left out because their content is fixed in the image (detail/static_region_mask.hpp): CV_8UC1 at
  /// 1/2^shift of the level-0 size, non-zero = excluded; empty = none. Template pixels on it are not selected
  /// (SetTemplate*), and Align skips a template pixel while its keyframe position or its warped position is on it.
  /// Shares the caller's data (read at each call; the caller keeps it alive and may update it in place).
  void SetExcludedRegion(const cv::Mat& mask, int shift) {
    excluded_ = mask;
    excluded_shift_ = shift;
  }
  /// The prepared frame's pyramid level (8-bit, 1 <= level <= coarsest_level or 2), from PrepareFrame until the
  /// next SetTemplateFromFrame.
  const cv::Mat& frame_level(int level) const { return cur_.level[level]; }

 private:
  static constexpr int kLevels = 4;
  static constexpr int kNormLevel = 2;  // the local mean lives on this level

  struct TemplateLevel {
    std::vector<double> x, y;      // normalized keyframe coordinates
    std::vector<float> value;      // normalized template intensities
    std::vector<Eigen::Matrix<double, 8, 1>> jacobian;  // steepest-descent rows
    // Per-frame workspace, sized with the template.
    std::vector<float> sampled;
    std::vector<double> residual, weight;
    std::vector<unsigned char> used;
    std::vector<unsigned char> key_excluded;  // AlignLevel: the template pixel is on the excluded region
    std::vector<double> abs_residual;

    /// Appends a template pixel at normalized (xn, yn) with intensity `intensity` and its gradient (gu, gv)
    /// with respect to normalized coordinates (the steepest-descent row of the 8-DOF homography).
    void Add(double xn, double yn, float intensity, double gu, double gv);
    /// Sizes the per-frame workspace to the template (once it is complete).
    void SizeWorkspace();
  };
  struct Geometry {  // per-level masks derived from the valid mask (constant for a tracker)
    const unsigned char* source = nullptr;
    cv::Size size;
    std::array<cv::Mat, kLevels> mask;  // 255 where a level pixel's smoothing support is valid
    std::array<std::vector<int>, kLevels> row_lo, row_hi;  // mask rows as intervals (RowIntervals, .cpp)
    cv::Mat norm_mask_f;                // kNormLevel, float 0/1
    cv::Mat norm_den;                   // kNormLevel, normalized-convolution denominator
    cv::Mat mask0_integral;             // integral image of mask[0] (CV_32S): the dense set's view test
  };
  struct Image {  // one image (template or frame) in pyramid form
    std::array<cv::Mat, kLevels> level;  // [0]: 8-bit source view; [1..]: 8-bit pyrDown
    cv::Mat smooth0;                     // level 0 normalized, float, -1 = hot spot or saturated (on demand)
    bool has_smooth0 = false;
    cv::Mat masked, norm_tmp, local;     // kNormLevel: float local mean, 0 = unusable
  };

  void PrepareGeometry(const cv::Mat& valid_mask);
  void BuildImage(const cv::Mat& rectified, Image* image);
  void BuildFromLevel1(Image* image);  // levels 2.. and the local mean from level 1
  void BuildFromLevel1(Image* image, std::vector<std::uint16_t>* row, cv::Mat* box_tmp,
                       std::vector<float>* levels_sample) const;  // the same with the caller's scratch
  void EnsureSmooth0(Image* image);
  double LocalMean(const Image& image, double u0, double v0) const;
  void BuildTemplate();  // all levels from key_ (level 0: its inputs only, the set is built by Align)
  void PrepareDenseTemplate();  // the dense set's inputs: key_.smooth0 and the unusable mask bad0_
  // The dense set: the blocks whose pixels can land in the frame's view under view_H (with kDenseMarginPx), or
  // every block (view_H null). Same pixels, values and order as the full set's, less the blocks left out.
  void BuildDenseTemplate(const Eigen::Matrix3d* view_H);
  void PrepareDenseLevel(const Eigen::Matrix3d& H);  // before a level-0 alignment starting at H
  bool DenseViewLeft(const Eigen::Matrix3d& H) const;  // an iterate moved too far for the compacted set
  void BuildTemplateLevel(int level);
  bool AlignLevel(int level, int max_iterations, double epsilon_px, Eigen::Matrix3d* H, Result* result);

  PhotometricAlignerOptions options_;
  Eigen::Vector2d center_px_ = Eigen::Vector2d::Zero();
  double focal_px_ = 1.0;
  int levels_used_ = 3;
  Geometry geometry_;
  Image key_, cur_;
  std::array<TemplateLevel, kLevels> levels_;
  // SetTemplate workspace.
  cv::Mat saturated_, g2_rows_;  // g2_rows_: squared gradients of one block row (BuildTemplateLevel)
  cv::Mat bad0_, g2_rows0_;  // level 0 (BuildDenseTemplate): kept apart so no keyframe reallocates them
  // bad0_: the keyframe's level-0 pixels that are never selected (saturated or hot spot, 3x3; the excluded region
  // as it was at SetTemplate*), kept with key_.smooth0 until the next template. dense_: which dense set is built.
  struct DenseState {
    bool built = false;      // levels_[0] holds a set for this template
    bool full = false;       // ... with every block (valid for any view)
    bool left_view = false;  // AlignLevel stopped: an iterate left the set's margin
    std::array<Eigen::Vector2d, 9> guard_key_px, guard_start_px;  // guard points (keyframe px), under the start H
  };
  DenseState dense_;
  std::vector<unsigned char> block_keep_;  // BuildDenseTemplate: blocks of one block row kept
  bool has_template_ = false;
  std::vector<std::pair<float, cv::Point>> candidates_;
  std::vector<float> levels_sample_;
  std::vector<std::uint16_t> pyramid_row_;
  cv::Mat box_tmp_;
  NormalizeWorkspace normalize_;
  double gain_ = 1.0, offset_ = 0.0;
  cv::Mat excluded_;  // SetExcludedRegion
  int excluded_shift_ = 0;
  // Level-0 pixel on excluded_ (inline: AlignLevel tests each template pixel's landing position with it).
  bool Excluded(double u0, double v0) const {
    if (!(u0 >= 0.0 && v0 >= 0.0)) return false;
    const int iu = ExcludedIndex(static_cast<int>(u0 + 0.5)), iv = ExcludedIndex(static_cast<int>(v0 + 0.5));
    return iu < excluded_.cols && iv < excluded_.rows && excluded_.ptr<unsigned char>(iv)[iu] != 0;
  }
  // excluded_ index of level-0 index i (its pixel j is centred on level-0 pixel 2^shift j: the nearest one).
  int ExcludedIndex(int i) const {
    return excluded_shift_ > 0 ? (i + (1 << (excluded_shift_ - 1))) >> excluded_shift_ : i;
  }
};

struct PhotometricAligner::PreparedFrame {
  Image image;
  std::vector<std::uint16_t> row;
  cv::Mat box_tmp;
  std::vector<float> levels_sample;
  bool ready = false;  ///< holds a prepared frame not yet adopted
};

}  // namespace optix::detail
