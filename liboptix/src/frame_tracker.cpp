// FrameTracker: optix keyframe tracker and the thesis baseline (frame_tracker.hpp).
#include "optix/frame_tracker.hpp"

#include "detail/alignment_checks.hpp"
#include "detail/floor_scale_estimator.hpp"
#include "detail/keyframe_tilt.hpp"
#include "detail/photometric_aligner.hpp"
#include "detail/planar_motion.hpp"
#include "detail/static_region_mask.hpp"
#include "optix/rectifier.hpp"

#include <opencv2/calib3d.hpp>
#include <opencv2/features2d.hpp>
#include <opencv2/imgproc.hpp>

#include <Eigen/Dense>

#include <algorithm>
#include <array>
#include <chrono>
#include <cmath>
#include <cstring>
#include <future>
#include <optional>
#include <sstream>
#include <stdexcept>

#include <time.h>  // clock_gettime (thread CPU time of the keyframe worker)

namespace optix {

const char* TrackStatusName(TrackStatus status) {
  switch (status) {
    case TrackStatus::kOk: return "ok";
    case TrackStatus::kDegraded: return "degraded";
    case TrackStatus::kLost: return "lost";
  }
  return "unknown";
}

const char* TrackPathName(TrackPath path) {
  switch (path) {
    case TrackPath::kNone: return "none";
    case TrackPath::kDirect: return "direct";
    case TrackPath::kFeatures: return "features";
  }
  return "unknown";
}

const char* TrackerModeName(TrackerMode mode) {
  switch (mode) {
    case TrackerMode::kOptix: return "optix";
    case TrackerMode::kThesis: return "thesis";
  }
  return "unknown";
}

bool FrameTrackerOptions::IsValid(std::string* error) const {
  auto fail = [&](const std::string& message) {
    if (error) *error = message;
    return false;
  };
  auto finite_positive = [](double v) { return std::isfinite(v) && v > 0.0; };
  if (!std::isfinite(mm_per_px) || mm_per_px < 0.0) return fail("mm_per_px must be >= 0 (0 = automatic)");
  if (mask_erosion_px < 0 || mask_erosion_px > 50) return fail("mask_erosion_px must be in 0..50");
  std::string sub;
  if (!features.IsValid(&sub)) return fail(sub);
  if (thesis_max_features < 10) return fail("thesis_max_features must be >= 10");
  if (!(ratio > 0.0 && ratio <= 1.0)) return fail("ratio must be in (0, 1]");
  if (max_hamming < 1 || max_hamming > 256) return fail("max_hamming must be in 1..256");
  if (!(std::isfinite(feature_max_mm_per_px) && feature_max_mm_per_px >= 0.0))
    return fail("feature_max_mm_per_px must be >= 0 (0 = the rectified image)");
  if (!finite_positive(guided_search_radius_mm)) return fail("guided_search_radius_mm must be > 0");
  if (!finite_positive(ransac_threshold_px)) return fail("ransac_threshold_px must be > 0");
  if (ransac_max_iterations < 1) return fail("ransac_max_iterations must be >= 1");
  if (photometric_max_iterations < 1) return fail("photometric_max_iterations must be >= 1");
  if (!finite_positive(photometric_epsilon_px)) return fail("photometric_epsilon_px must be > 0");
  if (!finite_positive(photometric_max_correction_px)) return fail("photometric_max_correction_px must be > 0");
  if (photometric_block_px < 1 || photometric_block_px > 64) return fail("photometric_block_px must be in 1..64");
  if (photometric_pixels_per_block < 1 || photometric_pixels_per_block > photometric_block_px * photometric_block_px)
    return fail("photometric_pixels_per_block must be in 1..photometric_block_px^2");
  if (photometric_normalization_radius_px < 0 || photometric_normalization_radius_px > 200)
    return fail("photometric_normalization_radius_px must be in 0..200");
  if (!(keyframe_min_overlap > 0.0 && keyframe_min_overlap < 1.0)) return fail("keyframe_min_overlap must be in (0, 1)");
  if (keyframe_min_inliers < 0) return fail("keyframe_min_inliers must be >= 0");
  if (deferred_keyframe_frames < 0 || deferred_keyframe_frames > 10)
    return fail("deferred_keyframe_frames must be in 0..10");
  if (!(floor_estimate_leak >= 0.0 && floor_estimate_leak <= 1.0)) return fail("floor_estimate_leak must be in [0, 1]");
  if (!(std::isfinite(floor_mean_window_mm) && floor_mean_window_mm >= 0.0))
    return fail("floor_mean_window_mm must be >= 0");
  if (!finite_positive(max_floor_distance_change_mm)) return fail("max_floor_distance_change_mm must be > 0");
  if (!finite_positive(direct_max_floor_distance_step))
    return fail("direct_max_floor_distance_step must be > 0");
  if (!finite_positive(max_tilt_change_deg)) return fail("max_tilt_change_deg must be > 0");
  if (!finite_positive(tilt_wobble_deg)) return fail("tilt_wobble_deg must be > 0");
  if (!finite_positive(tilt_walk_deg_per_sqrt_m)) return fail("tilt_walk_deg_per_sqrt_m must be > 0");
  if (!finite_positive(homography_noise_px)) return fail("homography_noise_px must be > 0");
  if (!(relative_tilt_min_chi2 >= 0.0) || !std::isfinite(relative_tilt_min_chi2))
    return fail("relative_tilt_min_chi2 must be >= 0");
  if (min_inliers < 3) return fail("min_inliers must be >= 3");
  if (ok_inliers < min_inliers) return fail("ok_inliers must be >= min_inliers");
  if (!finite_positive(max_ok_residual_px)) return fail("max_ok_residual_px must be > 0");
  if (!(min_ok_textured_fraction >= 0.0 && min_ok_textured_fraction <= 1.0))
    return fail("min_ok_textured_fraction must be in [0, 1]");
  if (!finite_positive(max_step_mm)) return fail("max_step_mm must be > 0");
  if (!(direct_min_inlier_fraction >= 0.0 && direct_min_inlier_fraction <= 1.0))
    return fail("direct_min_inlier_fraction must be in [0, 1]");
  if (feature_check_interval < 0) return fail("feature_check_interval must be >= 0");
  if (direct_pixels < 100 || direct_pixels > 1000000) return fail("direct_pixels must be in 100..1000000");
  if (!finite_positive(direct_max_prior_deviation_px)) return fail("direct_max_prior_deviation_px must be > 0");
  if (!(min_warp_zncc >= -1.0 && min_warp_zncc <= 1.0)) return fail("min_warp_zncc must be in [-1, 1]");
  if (!(min_warp_zncc_ratio >= 0.0 && min_warp_zncc_ratio <= 1.0)) return fail("min_warp_zncc_ratio must be in [0, 1]");
  if (!(min_warp_agreeing_fraction >= 0.0 && min_warp_agreeing_fraction <= 1.0))
    return fail("min_warp_agreeing_fraction must be in [0, 1]");
  if (!(min_warp_contrast_ratio >= 0.0 && min_warp_contrast_ratio <= 1.0))
    return fail("min_warp_contrast_ratio must be in [0, 1]");
  if (!(max_second_motion_support >= 0.0 && max_second_motion_support <= 1.0))
    return fail("max_second_motion_support must be in [0, 1]");
  return true;
}

namespace {

// Coarsest pyramid level of the direct alignment (level 2: a quarter of the rectified resolution).
constexpr int kDirectCoarsestLevel = 2;
// The direct frame's warp check uses one keyframe block in 4 or 2 where that still leaves this many textured
// blocks (detail::WarpAgreementOptions::subsample_min_blocks; issue 8: it was a third of a 1288x964 direct frame).
// Shares over 1000 evenly spread blocks carry a standard error of at most 1.6 %; images with fewer blocks (644x482
// and below) are checked on every block.
constexpr int kDirectCheckMinBlocks = 1000;
// A frame's relative tilt beyond the wobble prior's 99.9 % region (chi-square, 2 degrees of freedom) is not a
// wobble: an occluder or a second motion pulled the alignment (detail::GatedRelativeTilt).
constexpr double kMaxRelativeTiltPriorChi2 = 13.8;
// The aligner's homography covariance treats its pixels' residuals as independent; smoothing and resampling
// correlate them over a few pixels. Noise-only frames (bench_drift clean rotation, no wobble) give chi2 mean
// 1.1-1.6, max 4.2 with this factor and the homography_noise_px floor (the covariance alone, factor 1: mean 6-29,
// too small on terrazzo, where the resampling error, not sensor noise, dominates).
constexpr double kRelativeTiltNoiseScale = 2.0;

// Constant-velocity extrapolation of the last frame step to a new frame interval.
SE2 ScaleMotion(const SE2& step, double factor) { return SE2::Exp(factor * step.Log()); }

// Wall-clock stage timer (TrackTiming).
class Stopwatch {
 public:
  double ms() const {
    return std::chrono::duration<double, std::milli>(std::chrono::steady_clock::now() - start_).count();
  }

 private:
  std::chrono::steady_clock::time_point start_ = std::chrono::steady_clock::now();
};

}  // namespace

namespace detail {

// A deferred keyframe switch (FrameTracker::Impl, "Deferred keyframe switch"): the candidate frame and the tracker
// state at it (inputs, copied at the candidate), and what the switch work measured on it (outputs).
struct KeyframeJob {
  // Inputs.
  bool from_half = false;        // Track / TrackHalf: raw frame + half-resolution rectification; else rectified
  cv::Mat raw, half, rectified;  // rectified: the job's full-resolution rectification when from_half
  cv::Mat excluded_copy, excluded;  // the fixed-in-image mask at the candidate (excluded empty: none active)
  int excluded_level = 0;
  cv::Mat check_mask;  // the warp check's full-resolution valid mask (fixed while the job is pending)
  SE2 T_direct;        // the candidate's direct result (keyframe -> candidate) and its homography H_cur_key
  Eigen::Matrix3d H_direct = Eigen::Matrix3d::Identity();
  SE2 T_key_prev;      // tracker state before the candidate
  double prev_floor_distance_mm = 0.0;
  Eigen::Vector2d prev_tilt_rad = Eigen::Vector2d::Zero();
  double reference_zncc = 0.0;
  // Outputs.
  bool measured = false;  // features fitted, level 0 aligned, new template built (else: switch synchronously)
  FrameFeatures features;
  std::vector<FeatureMatch> matches;
  RigidFitResult fit;
  std::string second_motion;  // SecondMotion's reason (empty: none)
  PlanarMotion init;          // the feature fit's planar motion (FrameMotion's start)
  PhotometricAligner::Result aligned;
  WarpAgreement agreement;
  cv::Mat key_image, check_tmp;  // the candidate smoothed for the warp check: the new keyframe's key_image
  WarpAgreementWorkspace check_workspace;
  double cpu_ms = 0.0;  // thread CPU time of RunJob
  // At the adoption (JobAcceptable): the refined motion of the candidate in the old keyframe.
  PlanarMotion refined_motion;
  SE2 T_refined;
};

}  // namespace detail

struct FrameTracker::Impl {
  CameraCalibration calibration;
  FrameTrackerOptions options;
  FloorCamera camera;
  std::unique_ptr<Rectifier> rectifier;  // optix mode
  cv::Mat thesis_map1, thesis_map2;       // thesis mode undistortion maps
  cv::Mat full_mask;                      // thesis mode: every pixel valid
  cv::Mat photometric_mask;               // optix mode: valid mask eroded for the smoothing kernel
  double lambda_mm_per_px = 0.0;          // thesis scale
  Eigen::Vector2d principal_px = Eigen::Vector2d::Zero();
  double focal_px = 1.0;                  // optix virtual focal length, px
  Eigen::Vector2d half_extent = Eigen::Vector2d(0.5, 0.5);

  FeatureExtractor extractor;
  detail::PhotometricAligner aligner;
  cv::Ptr<cv::ORB> thesis_orb;

  // Tracking state.
  detail::FloorScaleEstimator floor_scale{detail::FloorScaleEstimatorOptions{}};  // set in the constructor
  detail::KeyframeTiltChain tilt_chain;  // set in the constructor
  bool has_keyframe = false;
  FrameFeatures key_features;
  double key_floor_distance_mm = 0.0;
  Eigen::Vector2d key_tilt_rad = Eigen::Vector2d::Zero();
  SE2 T_key_prev;  // previous non-lost frame in the keyframe
  double prev_floor_distance_mm = 0.0;
  Eigen::Vector2d prev_tilt_rad = Eigen::Vector2d::Zero();
  std::optional<SE2> last_step;  // T_prev_cur of the last tracked frame (velocity prior)
  double last_step_dt_s = 0.0;
  std::optional<TimestampNs> prev_t_ns;  // previous non-lost frame
  int lost_frames = 0;
  FrameFeatures cur_features;
  // Features on the aligner's pyramid level 1 (options.feature_max_mm_per_px; set at construction) and the valid
  // mask there (the rectifier's at the even pixels, which level 1's pixels are centred on).
  bool features_on_level1 = false;
  cv::Mat feature_mask_level1;

  // Per-frame path: buffers reused frame to frame (no allocation in the steady state, tests/test_hot_path_alloc).
  cv::Mat track_buffer;                         // Track(): the rectified frame
  // Track() in optix mode rectifies straight into half resolution (the direct path's pyramid level 1,
  // Rectifier::RectifyHalf) and the full-resolution image only when the frame goes on to the feature path
  // (FullResolution). half_raw: the raw frame during such a call, else null.
  cv::Mat half_buffer, half_scratch, half_mask;  // half_mask: photometric_mask at the even pixels (level 1)
  const cv::Mat* half_raw = nullptr;
  const cv::Mat* half_frame = nullptr;          // the half-resolution frame during such a call
  double full_rectify_ms = 0.0;                 // FullResolution time of the current call
  int frames_since_features = 0;                // direct frames since the last feature frame
  bool frame_prepared = false;                  // the aligner holds the current frame's pyramid (TrackOptix)
  double keyframe_ms = 0.0;                     // MakeKeyframe time of the current call (TrackTiming)
  std::array<cv::Mat, 3> moved_descriptors;     // direct frames: keyframe descriptors in view (ring, see below)
  // Absolute warp check (detail/alignment_checks.hpp): keyframe and frame smoothed (binomial, sigma 1 px), and the
  // mean ZNCC of the last frame that features and photometry both verified (0: none yet).
  cv::Mat key_image, check_buffer, check_tmp;
  detail::WarpAgreementWorkspace check_workspace;
  bool check_prepared = false;  // check_buffer holds this frame
  double reference_zncc = 0.0;
  // Content fixed in the image (options.mask_fixed_in_image; detail/static_region_mask.hpp), on the aligner's
  // pyramid level 2; static_valid: the valid view there (eroded by that level's smoothing support).
  detail::StaticRegionMask static_mask;
  cv::Mat static_valid;
  // The warp check's valid masks without the fixed-in-image pixels (full resolution, level 1): a drape's blocks do
  // not follow the floor, so they would fail a right warp. Taken from the mask at each keyframe switch (after the
  // mask changed) and rebuilt on first use: fixed for a keyframe's life, so the check's keyframe side stays cached.
  cv::Mat check_mask_full, check_mask_half;
  bool mask_changed = false, check_full_stale = false, check_half_stale = false;

  Impl(const CameraCalibration& calib, const FrameTrackerOptions& opts)
      : calibration(calib), options(opts), camera(calib), extractor(opts.features),
        aligner(AlignerOptions(opts)) {}

  static detail::PhotometricAlignerOptions AlignerOptions(const FrameTrackerOptions& o) {
    detail::PhotometricAlignerOptions a;
    a.max_iterations = o.photometric_max_iterations;
    a.epsilon_px = o.photometric_epsilon_px;
    a.block_px = o.photometric_block_px;
    a.pixels_per_block = o.photometric_pixels_per_block;
    a.normalization_radius_px = o.photometric_normalization_radius_px;
    a.pyramid_pixels = o.direct_pixels;
    a.bspline_level1 = o.bspline_level1;
    return a;
  }

  void ResetState() {
    has_keyframe = false;
    key_features.clear();
    key_floor_distance_mm = calibration.floor_distance_mm;
    key_tilt_rad.setZero();
    T_key_prev = SE2();
    prev_floor_distance_mm = calibration.floor_distance_mm;
    prev_tilt_rad.setZero();
    last_step.reset();
    last_step_dt_s = 0.0;
    prev_t_ns.reset();
    lost_frames = 0;
    cur_features.clear();
    frames_since_features = 0;
    reference_zncc = 0.0;
    static_mask.Reset();
    check_full_stale = check_half_stale = true;
    DropJob();
    force_switch = false;
  }

  // A tracked frame is offered to the fixed-in-image statistics (it becomes a sample once most of the view changed
  // since the last one; its pyramid level is in the aligner while frame_prepared).
  void UpdateStaticMask() {
    if (!options.mask_fixed_in_image || static_valid.empty() || !frame_prepared) return;
    if (static_mask.Offer(aligner.frame_level(static_mask.level()), static_valid) && static_mask.active()) {
      aligner.SetExcludedRegion(static_mask.mask(), static_mask.level());
      mask_changed = true;
    }
  }

  // valid less the fixed-in-image pixels into *out (valid's size, 1/2^shift of the rectified view).
  void MaskFixed(const cv::Mat& valid, int shift, cv::Mat* out) const {
    const cv::Mat& fixed = static_mask.mask();
    const int down = static_mask.level() - shift, half = down > 0 ? 1 << (down - 1) : 0;
    out->create(valid.size(), CV_8UC1);
    for (int v = 0; v < valid.rows; ++v) {
      const unsigned char* in = valid.ptr<unsigned char>(v);
      const unsigned char* f = fixed.ptr<unsigned char>(std::min((v + half) >> down, fixed.rows - 1));
      unsigned char* o = out->ptr<unsigned char>(v);
      for (int u = 0; u < valid.cols; ++u) o[u] = f[std::min((u + half) >> down, fixed.cols - 1)] ? 0 : in[u];
    }
  }
  // The warp check's valid mask at full resolution (shift 0) or level 1 (shift 1).
  const cv::Mat& CheckMask(int shift) {
    const cv::Mat& valid = shift == 0 ? photometric_mask : half_mask;
    if (!options.mask_fixed_in_image || !static_mask.active()) return valid;
    bool& stale = shift == 0 ? check_full_stale : check_half_stale;
    cv::Mat& out = shift == 0 ? check_mask_full : check_mask_half;
    if (stale || out.size() != valid.size()) MaskFixed(valid, shift, &out);  // (no keyframe since activation: now)
    stale = false;
    return out;
  }

  detail::WarpAgreementRule WarpRule() const {
    detail::WarpAgreementRule rule;
    rule.min_zncc = options.min_warp_zncc;
    rule.min_zncc_ratio = options.min_warp_zncc_ratio;
    rule.min_agreeing_fraction = options.min_warp_agreeing_fraction;
    rule.min_contrast_ratio = options.min_warp_contrast_ratio;
    return rule;
  }
  // Agreement of the keyframe and this frame (smoothed once per frame into check_buffer) through H_cur_key.
  detail::WarpAgreement WarpAgreement(const cv::Mat& rectified, const Eigen::Matrix3d& H_cur_key) {
    if (half_raw != nullptr && !aligner.frame_has_level0()) {
      // A direct frame of Track(): the same check on pyramid level 1 of keyframe and frame, in its px (blocks and
      // sample step halved: the same keyframe sample points; pyrDown's smoothing is SmoothForCheck's binomial).
      // Shift thresholds in level-1 px (gradients per level-1 px are twice as steep); results in level-0 px.
      detail::WarpAgreementOptions o;
      o.block_px = std::max(2, o.block_px / 2);
      o.sample_step_px = std::max(1, o.sample_step_px / 2);
      o.min_shift_gradient *= 2.0;
      o.max_block_shift_px *= 0.5;
      o.outlier_shift_px *= 0.5;
      o.subsample_min_blocks = kDirectCheckMinBlocks;
      detail::WarpAgreement a = detail::MeasureWarpAgreement(aligner.template_level(1), *half_frame, CheckMask(1),
                                                             H_cur_key, 0.5 * principal_px, 0.5 * focal_px, o,
                                                             &check_workspace);
      a.shift_px *= 2.0;
      a.residual_shift_px *= 2.0;
      return a;
    }
    if (!check_prepared) {
      detail::SmoothForCheck(rectified, &check_buffer, &check_tmp);
      check_prepared = true;
    }
    return detail::MeasureWarpAgreement(key_image, check_buffer, CheckMask(0), H_cur_key, principal_px, focal_px,
                                        detail::WarpAgreementOptions{}, &check_workspace);
  }

  // The full-resolution rectified frame into track_buffer (the aligner's level 0) when a Track() call needs it.
  void FullResolution() {
    if (half_raw == nullptr || aligner.frame_has_level0()) return;
    const Stopwatch watch;
    rectifier->Rectify(*half_raw, &track_buffer);
    aligner.SetFrameLevel0(track_buffer);
    full_rectify_ms = watch.ms();
  }

  // A frame's features into *features: on the rectified image, or (features_on_level1) on level1, the frame's
  // pyramid level 1, with keypoints (position, size) in rectified px.
  void DetectFeatures(const cv::Mat& rectified, const cv::Mat& level1, FrameFeatures* features) const {
    if (!features_on_level1) {
      extractor.ExtractFloor(*rectifier, rectified, features);
      return;
    }
    extractor.Extract(level1, feature_mask_level1, features);
    for (cv::KeyPoint& kp : features->keypoints_px) {
      kp.pt *= 2.0f;
      kp.size *= 2.0f;
    }
    AssignFloorPoints(*rectifier, features);
  }

  TrackResult TrackOptix(const cv::Mat& rectified, TimestampNs t_ns);
  TrackResult TrackThesis(const cv::Mat& rectified, TimestampNs t_ns);
  void MakeKeyframe(const cv::Mat& rectified, double floor_distance_mm, const Eigen::Vector2d& tilt_rad);
  double Overlap(const SE2& T_key_cur) const;
  double InlierCoverage(const FrameFeatures& features, const std::vector<FeatureMatch>& matches,
                        const std::vector<int>& inliers) const;
  Eigen::Vector3d FloorNormalCam(const Eigen::Vector2d& tilt_rad) const;
  detail::PlanarMotion FrameMotion(const Eigen::Matrix3d& H_key_cur, const detail::PlanarMotion& init,
                                   const Eigen::Matrix<double, 8, 8>& homography_covariance, int finest_level) const;
  // The homography's motion in the feature fit's geometry, the one to compare with a feature fit
  // (photometric_max_correction_px): keyframe and frame both on the calibrated floor (tilt 0), as RectifiedToFloor
  // maps the features, so both take the wobble's view shift into the translation alike. With the keyframe's tilt
  // instead, a keyframe tilt e off the calibration moved the comparison by ~|t| |e| (t: the step in view widths;
  // 2 px at tests/test_switch_check's wobble, where the keyframe tilt follows the wobble), which rejected right
  // refinements of switch frames.
  SE2 FeatureGeometryMotion(const Eigen::Matrix3d& H_key_cur, const detail::PlanarMotion& init) const;
  void MoveKeyFeaturesToCurrent(const SE2& T_key_cur);
  // Photometric initial guess in the keyframe (normalized homography cur <- key, H_cur_key) for a floor motion
  // guess, with the previous frame's floor distance and tilt.
  Eigen::Matrix3d HomographyGuess(const SE2& T_key_cur_guess, double prev_floor_mm, const Eigen::Vector2d& prev_tilt,
                                  detail::PlanarMotion* init) const;
  // Largest image displacement between two floor motions of the keyframe view, px (translation + yaw at the
  // view's corner).
  double DifferencePx(const SE2& a, const SE2& b) const;
  // Two motions in one view: the matches RANSAC left out hold a second rigid motion of comparable support (a
  // moving textured object, half the view sliding). The fitted motion may follow either, or the photometric
  // refinement a compromise: not a confident pose. Returns the degraded reason, empty when none.
  std::string SecondMotion(const FrameFeatures& features, const std::vector<FeatureMatch>& matches,
                           const RigidFitResult& fit, const RigidFitOptions& fit_options) const;

  // Keyframe switch, steps 4 and 5 (called by the feature path's switch and by AdoptJob).
  struct SwitchGeometry {
    double cur_floor_distance_mm = 0.0;  // this frame's floor distance and tilt (the joint fit's where accepted)
    Eigen::Vector2d cur_tilt_rad = Eigen::Vector2d::Zero();
    std::optional<detail::JointTiltFit> tilt_fit;  // accepted joint fit (its posterior feeds the tilt chain)
    double cur_log_ratio_var = -1.0;  // variance of log(cur / key floor distance) where a fit gave it (< 0: unknown)
  };
  void SwitchTiltFit(const Eigen::Matrix3d& refined_H_key_cur, const detail::PlanarMotion& refined_motion,
                     const SE2& T_key_cur, SwitchGeometry* g);
  double SwitchChains(const SwitchGeometry& g, double key_travel_mm, Eigen::Vector2d* key_tilt);

  // Deferred keyframe switch (options.deferred_keyframe_frames; section "Deferred keyframe switch" below).
  std::unique_ptr<detail::KeyframeJob> job;  // the candidate's inputs and results (buffers reused switch to switch)
  std::unique_ptr<detail::PhotometricAligner> job_aligner;  // the job's: a copy of the old template, then the new
  bool job_pending = false;
  int job_frames = 0;         // frames tracked since the candidate
  bool force_switch = false;  // the feature path switches on this frame (a dropped candidate's fallback)
  std::future<void> job_future;  // keyframe_worker: the running job
  bool CanDefer() const;
  void StartJob(const cv::Mat& rectified, const SE2& T_direct, const Eigen::Matrix3d& H_cur_key_direct,
                const SE2& T_key_prev_before, double prev_floor_before, const Eigen::Vector2d& prev_tilt_before);
  void RunJob();
  void DropJob();
  bool JobAcceptable();
  void AdoptJob(TrackResult* result);
  ~Impl() { DropJob(); }
};

FrameTracker::FrameTracker(const CameraCalibration& calibration, const FrameTrackerOptions& options) {
  std::string error;
  if (!calibration.IsValid(&error)) throw std::invalid_argument("FrameTracker: invalid calibration: " + error);
  if (!options.IsValid(&error)) throw std::invalid_argument("FrameTracker: invalid options: " + error);
  impl_ = std::make_unique<Impl>(calibration, options);
  Impl& s = *impl_;
  const double fx = calibration.camera_matrix(0, 0), fy = calibration.camera_matrix(1, 1);
  s.lambda_mm_per_px = calibration.floor_distance_mm / std::sqrt(fx * fy);
  if (options.mode == TrackerMode::kOptix) {
    RectifierOptions ro;
    ro.mm_per_px = options.mm_per_px;
    ro.mask_erosion_px = options.mask_erosion_px;
    ro.fixed_point_maps = true;  // the same output as float maps (OpenCV samples both on a 1/32 px table)
    s.rectifier = std::make_unique<Rectifier>(s.camera, ro);
    s.principal_px = s.rectifier->center_px();
    s.focal_px = calibration.floor_distance_mm / s.rectifier->mm_per_px();
    s.half_extent = Eigen::Vector2d(0.5 * s.rectifier->width() / s.focal_px, 0.5 * s.rectifier->height() / s.focal_px);
    // Smoothing (3 sigma) plus the bilinear neighbour must stay inside valid pixels.
    cv::erode(s.rectifier->valid_mask(), s.photometric_mask, cv::getStructuringElement(cv::MORPH_RECT, cv::Size(9, 9)),
              cv::Point(-1, -1), 1, cv::BORDER_CONSTANT, cv::Scalar(0));
    // What the first frame would compute first for these masks (the feature extractor's patch erosion, the
    // aligner's level masks and normalization denominator; about 60 ms of CPU at 1288x964), computed here instead.
    const FeatureExtractorOptions& fo = options.features;
    const int level1_cols = (s.rectifier->width() + 1) / 2, level1_rows = (s.rectifier->height() + 1) / 2;
    s.features_on_level1 = options.photometric_refinement && options.feature_max_mm_per_px > 0.0 &&
                           2.0 * s.rectifier->mm_per_px() <= options.feature_max_mm_per_px &&
                           level1_cols / fo.grid_cols >= 2 * fo.patch_size_px &&
                           level1_rows / fo.grid_rows >= 2 * fo.patch_size_px;
    if (s.features_on_level1) {
      const cv::Mat& valid = s.rectifier->valid_mask();
      s.feature_mask_level1.create((valid.rows + 1) / 2, (valid.cols + 1) / 2, CV_8UC1);
      for (int v = 0; v < s.feature_mask_level1.rows; ++v)
        for (int u = 0; u < s.feature_mask_level1.cols; ++u)
          s.feature_mask_level1.at<unsigned char>(v, u) = valid.at<unsigned char>(2 * v, 2 * u);
      s.extractor.PrepareMask(s.feature_mask_level1.size(), s.feature_mask_level1);
    } else {
      s.extractor.PrepareMask(s.rectifier->valid_mask().size(), s.rectifier->valid_mask());
    }
    if (options.photometric_refinement) s.aligner.PrepareMask(s.photometric_mask);
    if (options.photometric_refinement && options.deferred_keyframe_frames > 0) {
      s.job = std::make_unique<detail::KeyframeJob>();
      s.job_aligner = std::make_unique<detail::PhotometricAligner>(Impl::AlignerOptions(options));
      s.job_aligner->PrepareMask(s.photometric_mask);
    }
    s.half_mask.create((s.photometric_mask.rows + 1) / 2, (s.photometric_mask.cols + 1) / 2, CV_8UC1);
    for (int v = 0; v < s.half_mask.rows; ++v)
      for (int u = 0; u < s.half_mask.cols; ++u)
        s.half_mask.at<unsigned char>(v, u) = s.photometric_mask.at<unsigned char>(2 * v, 2 * u);
    if (options.mask_fixed_in_image && options.photometric_refinement) {
      // Level 2 of the aligner's pyramid: a pixel there smooths about 12 rectified px around (4 v, 4 u).
      detail::StaticRegionOptions so;
      const int shift = so.level, scale = 1 << shift;
      cv::Mat eroded;
      cv::erode(s.rectifier->valid_mask(), eroded,
                cv::getStructuringElement(cv::MORPH_RECT, cv::Size(6 * scale + 1, 6 * scale + 1)), cv::Point(-1, -1), 1,
                cv::BORDER_CONSTANT, cv::Scalar(0));
      cv::Size size = eroded.size();
      for (int l = 0; l < shift; ++l) size = cv::Size((size.width + 1) / 2, (size.height + 1) / 2);
      s.static_valid.create(size, CV_8UC1);
      for (int v = 0; v < size.height; ++v)
        for (int u = 0; u < size.width; ++u)
          s.static_valid.at<unsigned char>(v, u) =
              eroded.at<unsigned char>(std::min(scale * v, eroded.rows - 1), std::min(scale * u, eroded.cols - 1));
      s.static_mask = detail::StaticRegionMask(so);
    }
  } else {
    cv::Mat K(3, 3, CV_64F), dist;
    for (int r = 0; r < 3; ++r)
      for (int c = 0; c < 3; ++c) K.at<double>(r, c) = calibration.camera_matrix(r, c);
    dist = cv::Mat(calibration.distortion_coefficients, true).reshape(1, 1);
    if (dist.empty()) dist = cv::Mat::zeros(1, 5, CV_64F);
    const cv::Size size(calibration.image_width, calibration.image_height);
    cv::initUndistortRectifyMap(K, dist, cv::Mat(), K, size, CV_16SC2, s.thesis_map1, s.thesis_map2);
    s.full_mask = cv::Mat(size, CV_8UC1, cv::Scalar(255));
    s.principal_px = Eigen::Vector2d(calibration.camera_matrix(0, 2), calibration.camera_matrix(1, 2));
    s.thesis_orb = cv::ORB::create(options.thesis_max_features);
  }
  detail::FloorScaleEstimatorOptions floor_scale_options;
  floor_scale_options.calibrated_distance_mm = calibration.floor_distance_mm;
  floor_scale_options.mean_window_mm = options.floor_mean_window_mm;
  floor_scale_options.max_change_mm = options.max_floor_distance_change_mm;
  floor_scale_options.filter_chain = options.floor_chain_filter;
  s.floor_scale = detail::FloorScaleEstimator(floor_scale_options);
  s.tilt_chain = detail::KeyframeTiltChain(DegToRad(options.tilt_wobble_deg),
                                           DegToRad(options.tilt_walk_deg_per_sqrt_m) / std::sqrt(1000.0));
  s.ResetState();
}

FrameTracker::~FrameTracker() = default;
FrameTracker::FrameTracker(FrameTracker&&) noexcept = default;
FrameTracker& FrameTracker::operator=(FrameTracker&&) noexcept = default;

void FrameTracker::Rectify(const cv::Mat& raw_grey, cv::Mat* rectified) const {
  // cv::remap into *rectified: reallocated only when its size or type differs (a reused buffer stays put).
  if (rectified == nullptr) throw std::invalid_argument("FrameTracker::Rectify: output is null");
  const Impl& s = *impl_;
  if (s.rectifier) {
    s.rectifier->Rectify(raw_grey, rectified);
    return;
  }
  if (raw_grey.type() != CV_8UC1) throw std::invalid_argument("FrameTracker::Rectify: frame must be 8-bit grey");
  if (raw_grey.cols != s.calibration.image_width || raw_grey.rows != s.calibration.image_height)
    throw std::invalid_argument("FrameTracker::Rectify: frame size differs from the calibration");
  cv::remap(raw_grey, *rectified, s.thesis_map1, s.thesis_map2, cv::INTER_LINEAR, cv::BORDER_CONSTANT, 0);
}

TrackResult FrameTracker::TrackRectified(const cv::Mat& rectified, TimestampNs t_ns) {
  Impl& s = *impl_;
  const cv::Mat& mask = valid_mask();
  if (rectified.type() != CV_8UC1 || rectified.size() != mask.size())
    throw std::invalid_argument("FrameTracker::TrackRectified: image must be 8-bit grey of the rectified size " +
                                std::to_string(mask.cols) + "x" + std::to_string(mask.rows));
  const Stopwatch total;
  s.keyframe_ms = 0.0;
  TrackResult result = s.options.mode == TrackerMode::kOptix ? s.TrackOptix(rectified, t_ns)
                                                             : s.TrackThesis(rectified, t_ns);
  result.t_ns = t_ns;
  result.timing.keyframe_ms = s.keyframe_ms;
  result.timing.total_ms = total.ms();
  return result;
}

void FrameTracker::RectifyHalf(const cv::Mat& raw_grey, cv::Mat* half, cv::Mat* scratch) const {
  if (!impl_->rectifier) throw std::logic_error("FrameTracker::RectifyHalf: optix mode only");
  impl_->rectifier->RectifyHalf(raw_grey, half, scratch);
}

struct FrameTracker::PreparedFrame::Impl {
  cv::Mat half, scratch;
  detail::PhotometricAligner::PreparedFrame pyramid;
};

FrameTracker::PreparedFrame::PreparedFrame() : impl_(std::make_unique<Impl>()) {}
FrameTracker::PreparedFrame::~PreparedFrame() = default;
FrameTracker::PreparedFrame::PreparedFrame(PreparedFrame&&) noexcept = default;
FrameTracker::PreparedFrame& FrameTracker::PreparedFrame::operator=(PreparedFrame&&) noexcept = default;
const cv::Mat& FrameTracker::PreparedFrame::half() const { return impl_->half; }

void FrameTracker::PrepareHalf(const cv::Mat& raw_grey, PreparedFrame* frame) const {
  const Impl& s = *impl_;
  if (!s.rectifier) throw std::logic_error("FrameTracker::PrepareHalf: optix mode only");
  PreparedFrame::Impl& f = *frame->impl_;
  s.rectifier->RectifyHalf(raw_grey, &f.half, &f.scratch);
  if (s.options.photometric_refinement) s.aligner.PrepareFrameLevel1(f.half, s.photometric_mask, &f.pyramid);
}

TrackResult FrameTracker::TrackHalf(const cv::Mat& raw_grey, PreparedFrame* frame, TimestampNs t_ns) {
  if (!impl_->rectifier) throw std::logic_error("FrameTracker::TrackHalf: optix mode only");
  return TrackHalfFrame(raw_grey, frame->impl_->half, frame, t_ns);
}

TrackResult FrameTracker::TrackHalf(const cv::Mat& raw_grey, const cv::Mat& half, TimestampNs t_ns) {
  return TrackHalfFrame(raw_grey, half, nullptr, t_ns);
}

TrackResult FrameTracker::TrackHalfFrame(const cv::Mat& raw_grey, const cv::Mat& half, PreparedFrame* prepared,
                                         TimestampNs t_ns) {
  Impl& s = *impl_;
  if (!s.rectifier) throw std::logic_error("FrameTracker::TrackHalf: optix mode only");
  const Rectifier& r = *s.rectifier;
  if (raw_grey.type() != CV_8UC1 || raw_grey.cols != s.calibration.image_width ||
      raw_grey.rows != s.calibration.image_height)
    throw std::invalid_argument("FrameTracker::TrackHalf: raw frame must be 8-bit grey of the calibrated size");
  if (half.type() != CV_8UC1 || half.cols != (r.width() + 1) / 2 || half.rows != (r.height() + 1) / 2)
    throw std::invalid_argument("FrameTracker::TrackHalf: half image must be 8-bit grey of half the rectified size");
  const Stopwatch total;
  // Rectified straight into half resolution, the direct path's pyramid level 1 (a direct frame never needs more);
  // the full-resolution image only when the frame goes on to the feature path (Impl::FullResolution). Every frame
  // is prepared so, keyframes included: template and frame levels come from the same operator.
  if (s.options.photometric_refinement) {
    if (prepared != nullptr) {
      s.aligner.AdoptFrame(&prepared->impl_->pyramid);  // built by PrepareHalf (on another thread)
    } else {
      s.aligner.PrepareFrameLevel1(half, s.photometric_mask);
    }
  }
  const double prepare_ms = total.ms();
  s.half_raw = s.options.photometric_refinement ? &raw_grey : nullptr;
  s.half_frame = &half;
  s.full_rectify_ms = 0.0;
  struct Release {  // no dangling pointers after the call, whatever it throws
    Impl* impl;
    ~Release() { impl->half_raw = impl->half_frame = nullptr; }
  } release{&s};
  s.keyframe_ms = 0.0;
  if (s.half_raw == nullptr) s.rectifier->Rectify(raw_grey, &s.track_buffer);  // no photometry: full resolution
  TrackResult result = s.TrackOptix(s.track_buffer, t_ns);
  result.t_ns = t_ns;
  result.timing.keyframe_ms = s.keyframe_ms;
  result.timing.rectify_ms = s.full_rectify_ms;
  result.timing.photometric_ms += prepare_ms;
  result.timing.total_ms = total.ms();
  return result;
}

TrackResult FrameTracker::Track(const cv::Mat& raw_grey, TimestampNs t_ns) {
  Impl& s = *impl_;
  if (s.rectifier) {
    // Optix mode: RectifyHalf + TrackHalf.
    const Stopwatch rectify;
    s.rectifier->RectifyHalf(raw_grey, &s.half_buffer, &s.half_scratch);
    const double half_ms = rectify.ms();
    TrackResult result = TrackHalf(raw_grey, s.half_buffer, t_ns);
    result.timing.rectify_ms += half_ms;
    result.timing.total_ms += half_ms;
    return result;
  }
  const Stopwatch rectify;
  Rectify(raw_grey, &impl_->track_buffer);
  const double rectify_ms = rectify.ms();
  TrackResult result = TrackRectified(impl_->track_buffer, t_ns);
  result.timing.rectify_ms = rectify_ms;
  result.timing.total_ms += rectify_ms;
  return result;
}

void FrameTracker::Reset() { impl_->ResetState(); }

const FrameFeatures& FrameTracker::current_features() const { return impl_->cur_features; }
const cv::Mat& FrameTracker::fixed_in_image_mask() const {
  static const cv::Mat kNone;
  return impl_->static_mask.active() ? impl_->static_mask.mask() : kNone;
}
const cv::Mat& FrameTracker::valid_mask() const {
  return impl_->rectifier ? impl_->rectifier->valid_mask() : impl_->full_mask;
}
double FrameTracker::mm_per_px() const {
  return impl_->rectifier ? impl_->rectifier->mm_per_px() : impl_->lambda_mm_per_px;
}
Eigen::Vector2d FrameTracker::RectifiedToFloor(const Eigen::Vector2d& rectified_px) const {
  if (impl_->rectifier) return impl_->rectifier->RectifiedToFloor(rectified_px);
  const double l = impl_->lambda_mm_per_px;
  return Eigen::Vector2d(l * (rectified_px.x() - impl_->principal_px.x()),
                         -l * (rectified_px.y() - impl_->principal_px.y()));
}
const FrameTrackerOptions& FrameTracker::options() const { return impl_->options; }
const CameraCalibration& FrameTracker::calibration() const { return impl_->calibration; }

// ---------------------------------------------------------------------------------------------------------------
// Thesis baseline (section 2.2.4.2, steps 1-11).

TrackResult FrameTracker::Impl::TrackThesis(const cv::Mat& rectified, TimestampNs t_ns) {
  TrackResult result;
  result.floor_distance_mm = calibration.floor_distance_mm;
  result.floor_normal_cam = calibration.floor_normal_cam;
  FrameFeatures features;
  const Stopwatch detect;
  thesis_orb->detectAndCompute(rectified, cv::noArray(), features.keypoints_px, features.descriptors);
  result.timing.detect_ms = detect.ms();
  features.points_cam_mm.reserve(features.keypoints_px.size());
  for (const cv::KeyPoint& kp : features.keypoints_px)
    features.points_cam_mm.emplace_back(lambda_mm_per_px * (kp.pt.x - principal_px.x()),
                                        -lambda_mm_per_px * (kp.pt.y - principal_px.y()));
  result.num_features = static_cast<int>(features.size());
  cur_features = features;
  if (!has_keyframe) {
    if (features.size() < 3) {
      result.reason = "too few features (" + std::to_string(features.size()) + ")";
      return result;
    }
    key_features = std::move(features);
    has_keyframe = true;
    result.status = TrackStatus::kOk;
    result.keyframe_changed = true;
    return result;
  }
  // Step 7-8: brute-force Hamming, two nearest neighbours, ratio 0.8.
  std::vector<cv::Point2f> prev_pts, cur_pts;
  const Stopwatch match;
  if (!features.empty() && !key_features.empty()) {
    cv::BFMatcher matcher(cv::NORM_HAMMING);
    std::vector<std::vector<cv::DMatch>> knn;
    matcher.knnMatch(features.descriptors, key_features.descriptors, knn, 2);
    for (const auto& pair : knn) {
      if (pair.size() < 2 || pair[0].distance >= options.ratio * pair[1].distance) continue;
      // Image coordinates about the principal point (so the motion is about the optical centre's foot point).
      const cv::Point2f c(static_cast<float>(principal_px.x()), static_cast<float>(principal_px.y()));
      cur_pts.push_back(features.keypoints_px[pair[0].queryIdx].pt - c);
      prev_pts.push_back(key_features.keypoints_px[pair[0].trainIdx].pt - c);
    }
  }
  result.num_matches = static_cast<int>(cur_pts.size());
  result.timing.match_ms = match.ms();
  cv::Mat M;
  std::vector<unsigned char> inlier_mask;
  const Stopwatch fit;
  if (cur_pts.size() >= 3) M = cv::estimateAffinePartial2D(cur_pts, prev_pts, inlier_mask);
  result.timing.fit_ms = fit.ms();
  if (M.empty()) {
    // The thesis had no loss handling: the pose is simply not updated and the next frame is compared with this one.
    result.reason = "no rigid transform (" + std::to_string(cur_pts.size()) + " matches)";
    key_features = std::move(features);
    return result;
  }
  result.num_inliers = static_cast<int>(std::count(inlier_mask.begin(), inlier_mask.end(), 1));
  // Eq. 22-23: rotation from atan2(R21, R11), translation (Tx, Ty); the uniform scale is ignored.
  const double yaw_image = std::atan2(M.at<double>(1, 0), M.at<double>(0, 0));
  const double tx_px = M.at<double>(0, 2), ty_px = M.at<double>(1, 2);
  // Image (u right, v down) to cam frame (X = +u, Y = -v): the rotation changes sign, ty flips; lambda scales.
  result.T_prev_cur = SE2(lambda_mm_per_px * tx_px, -lambda_mm_per_px * ty_px, -yaw_image);
  result.T_key_cur = result.T_prev_cur;
  double sum2 = 0.0;
  const double c = std::cos(yaw_image), sn = std::sin(yaw_image);
  for (std::size_t i = 0; i < cur_pts.size(); ++i) {
    if (!inlier_mask[i]) continue;
    const double u = c * cur_pts[i].x - sn * cur_pts[i].y + tx_px - prev_pts[i].x;
    const double v = sn * cur_pts[i].x + c * cur_pts[i].y + ty_px - prev_pts[i].y;
    sum2 += u * u + v * v;
  }
  result.residual_mm = result.num_inliers > 0 ? lambda_mm_per_px * std::sqrt(sum2 / result.num_inliers) : 0.0;
  result.status = TrackStatus::kOk;
  result.timing.path = TrackPath::kFeatures;
  result.keyframe_changed = true;  // frame to frame: every frame is the next reference
  key_features = std::move(features);
  (void)t_ns;
  return result;
}

// ---------------------------------------------------------------------------------------------------------------
// OPTIX tracker.

void FrameTracker::Impl::MakeKeyframe(const cv::Mat& rectified, double floor_distance_mm,
                                      const Eigen::Vector2d& tilt_rad) {
  const Stopwatch watch;
  key_features = cur_features;
  // The aligner already holds this frame's pyramid (and normalized level 0) when an alignment ran on it.
  if (frame_prepared) {
    aligner.SetTemplateFromFrame(principal_px, focal_px);
  } else {
    aligner.SetTemplate(rectified, photometric_mask, principal_px, focal_px);
  }
  frame_prepared = false;
  if (mask_changed) {  // the warp check's masks follow the fixed-in-image mask from this keyframe on
    check_full_stale = check_half_stale = true;
    mask_changed = false;
  }
  if (check_prepared) {
    std::swap(key_image, check_buffer);  // this frame, already smoothed for its warp check (the same operator)
    check_prepared = false;
  } else {
    detail::SmoothForCheck(rectified, &key_image, &check_tmp);
  }
  keyframe_ms += watch.ms();
  key_floor_distance_mm = floor_distance_mm;
  key_tilt_rad = tilt_rad;
  T_key_prev = SE2();
  has_keyframe = true;
}

Eigen::Vector3d FrameTracker::Impl::FloorNormalCam(const Eigen::Vector2d& tilt_rad) const {
  // Online normal: the calibrated one turned by the estimated tilt of the virtual camera. The rectified view is
  // the true nadir view through G(tilt) (planar_motion.hpp: x = G n), i.e. G = R_virtual^T R_true_virtual, so the
  // true virtual z axis (toward the floor, along the normal) is G z in the calibrated virtual frame.
  const Eigen::Matrix3d& R = camera.R_optical_floor();
  const Eigen::Matrix3d G = detail::TiltHomography(tilt_rad);
  // Virtual camera axes in the optical frame: x = floor X, y = -floor Y, z = -floor Z (down).
  Eigen::Matrix3d R_optical_virtual;
  R_optical_virtual << R.col(0), -R.col(1), -R.col(2);
  return (R_optical_virtual * G * Eigen::Vector3d(0, 0, 1)).normalized();
}

detail::PlanarMotion FrameTracker::Impl::FrameMotion(const Eigen::Matrix3d& H_key_cur,
                                                     const detail::PlanarMotion& init,
                                                     const Eigen::Matrix<double, 8, 8>& homography_covariance,
                                                     int finest_level) const {
  // The frame's motion from the keyframe-frame homography: with the keyframe's tilt (estimate_tilt off), unless
  // the relative tilt is significant (estimate_relative_tilt, detail::GatedRelativeTilt); then with it, shrunk by
  // the wobble change the tilt chain expects over the travel from the keyframe (at most the nominal walk's:
  // KeyframeTiltChain::BoundedChangeSigma). The relative tilt is fitted with the keyframe's tilt free under the
  // chain's posterior (detail::FitRelativeTiltWithKeyPrior): held at the chain's mean, the keyframe tilt's error
  // pulled it on long steps (the first keyframe's, known only to the wobble's spread, most).
  const detail::PlanarMotion held = detail::FitPlanarMotion(H_key_cur, key_tilt_rad, init, half_extent, focal_px,
                                                            options.estimate_floor_distance, options.estimate_tilt);
  if (options.estimate_tilt || !options.estimate_relative_tilt || !options.estimate_keyframe_tilt) return held;
  detail::PlanarMotion free_init = held;
  free_init.tilt_cur_rad = prev_tilt_rad;
  // Its noise: the aligner's own covariance of this homography (texture contrast, sensor noise, overlap, level)
  // over a floor of homography_noise_px per grid point (twice that for a homography measured on level 1).
  const detail::RelativeTiltEstimate estimate = detail::FitRelativeTiltWithKeyPrior(
      H_key_cur, key_tilt_rad, tilt_chain.cov(), free_init, half_extent, focal_px,
      options.homography_noise_px * static_cast<double>(1 << finest_level), homography_covariance,
      kRelativeTiltNoiseScale, options.estimate_floor_distance);
  const double travel_mm = key_floor_distance_mm * held.t.norm();
  const double step_mm = (T_key_prev.inverse() * detail::PlanarMotionToFloor(held, key_floor_distance_mm))
                             .translation_mm()
                             .norm();
  const Eigen::Vector2d relative = detail::GatedRelativeTilt(
      estimate, tilt_chain.BoundedChangeSigma(travel_mm), options.relative_tilt_min_chi2, kMaxRelativeTiltPriorChi2,
      prev_tilt_rad - key_tilt_rad, tilt_chain.BoundedChangeSigma(step_mm));
  if (relative.isZero(0.0)) return held;
  detail::PlanarMotion gated_init = estimate.motion;
  gated_init.tilt_cur_rad = key_tilt_rad + relative;
  return detail::FitPlanarMotion(H_key_cur, key_tilt_rad, gated_init, half_extent, focal_px,
                                 options.estimate_floor_distance, /*estimate_tilt=*/false);
}

SE2 FrameTracker::Impl::FeatureGeometryMotion(const Eigen::Matrix3d& H_key_cur,
                                              const detail::PlanarMotion& init) const {
  detail::PlanarMotion flat_init = init;
  flat_init.tilt_cur_rad.setZero();
  return detail::PlanarMotionToFloor(
      detail::FitPlanarMotion(H_key_cur, Eigen::Vector2d::Zero(), flat_init, half_extent, focal_px,
                              options.estimate_floor_distance, /*estimate_tilt=*/false),
      key_floor_distance_mm);
}

Eigen::Matrix3d FrameTracker::Impl::HomographyGuess(const SE2& T_key_cur_guess, double prev_floor_mm,
                                                    const Eigen::Vector2d& prev_tilt,
                                                    detail::PlanarMotion* init) const {
  *init = detail::FloorToPlanarMotion(T_key_cur_guess, key_floor_distance_mm);
  init->sigma = prev_floor_mm / key_floor_distance_mm;
  // With the frame's tilt not estimated it is held at the keyframe's (no relative tilt within a keyframe): the
  // previous frame's tilt is the old keyframe's fit, and holding it against a new keyframe tilt would build a
  // fixed relative tilt into every frame of the keyframe (a yaw bias of ~(t . dw) / 2, keyframe_tilt.hpp).
  init->tilt_cur_rad = options.estimate_tilt ? prev_tilt : key_tilt_rad;
  const Eigen::Matrix3d H_key_cur_init = detail::TiltHomography(key_tilt_rad) * detail::SimilarityHomography(*init) *
                                         detail::TiltHomography(init->tilt_cur_rad).transpose();
  return Eigen::Matrix3d(H_key_cur_init.inverse());
}

double FrameTracker::Impl::DifferencePx(const SE2& a, const SE2& b) const {
  return (a.translation_mm() - b.translation_mm()).norm() / rectifier->mm_per_px() +
         std::abs(WrapAngleRad(a.yaw_rad() - b.yaw_rad())) * focal_px * half_extent.norm();
}

void FrameTracker::Impl::MoveKeyFeaturesToCurrent(const SE2& T_key_cur) {
  // The keyframe's features that lie in the current view, in the current cam frame. Descriptor rows are copied
  // into one of a ring of buffers: a consumer may keep a shallow copy of the previous frame's features (cv::Mat
  // shares data), so a buffer is only reused once nobody else references it, else a fresh one is allocated.
  cur_features.points_cam_mm.clear();
  cur_features.keypoints_px.clear();
  cur_features.descriptors.release();
  const int n = static_cast<int>(key_features.size());
  cv::Mat* storage = nullptr;
  for (cv::Mat& candidate : moved_descriptors) {
    if (candidate.empty() || (candidate.u != nullptr && candidate.u->refcount == 1)) {
      storage = &candidate;
      break;
    }
  }
  if (storage == nullptr) {
    moved_descriptors[0] = cv::Mat();
    storage = &moved_descriptors[0];
  }
  if (storage->rows < n || storage->cols != 32 || storage->type() != CV_8U) storage->create(std::max(n, 1), 32, CV_8U);
  const SE2 T_cur_key = T_key_cur.inverse();
  const cv::Mat& mask = rectifier->valid_mask();
  int rows = 0;
  for (int i = 0; i < n; ++i) {
    const Eigen::Vector2d p = T_cur_key * key_features.points_cam_mm[static_cast<std::size_t>(i)];
    const Eigen::Vector2d q = rectifier->FloorToRectified(p);
    const int qu = static_cast<int>(std::lround(q.x())), qv = static_cast<int>(std::lround(q.y()));
    if (qu < 0 || qv < 0 || qu >= mask.cols || qv >= mask.rows || mask.at<unsigned char>(qv, qu) == 0) continue;
    cv::KeyPoint kp = key_features.keypoints_px[static_cast<std::size_t>(i)];
    kp.pt = cv::Point2f(static_cast<float>(q.x()), static_cast<float>(q.y()));
    cur_features.points_cam_mm.push_back(p);
    cur_features.keypoints_px.push_back(kp);
    std::memcpy(storage->ptr(rows), key_features.descriptors.ptr(i), 32);
    ++rows;
  }
  if (rows > 0) cur_features.descriptors = storage->rowRange(0, rows);
}

double FrameTracker::Impl::Overlap(const SE2& T_key_cur) const {
  // Share of the current view's valid floor that is also in the keyframe's valid view.
  const cv::Mat& mask = rectifier->valid_mask();
  const SE2 T_key_cur_px = T_key_cur;
  int total = 0, shared = 0;
  constexpr int kSteps = 24;
  for (int i = 0; i < kSteps; ++i) {
    for (int j = 0; j < kSteps; ++j) {
      const int u = (2 * i + 1) * mask.cols / (2 * kSteps), v = (2 * j + 1) * mask.rows / (2 * kSteps);
      if (mask.at<unsigned char>(v, u) == 0) continue;
      ++total;
      const Eigen::Vector2d p_key = T_key_cur_px * rectifier->RectifiedToFloor(Eigen::Vector2d(u, v));
      const Eigen::Vector2d q = rectifier->FloorToRectified(p_key);
      const int qu = static_cast<int>(std::lround(q.x())), qv = static_cast<int>(std::lround(q.y()));
      if (qu >= 0 && qv >= 0 && qu < mask.cols && qv < mask.rows && mask.at<unsigned char>(qv, qu)) ++shared;
    }
  }
  return total > 0 ? static_cast<double>(shared) / total : 0.0;
}

double FrameTracker::Impl::InlierCoverage(const FrameFeatures& features, const std::vector<FeatureMatch>& matches,
                                          const std::vector<int>& inliers) const {
  // Grid cells holding at least one inlier, over the cells that hold any valid floor.
  const cv::Mat& mask = rectifier->valid_mask();
  const int gc = options.features.grid_cols, gr = options.features.grid_rows;
  std::vector<char> has_inlier(static_cast<std::size_t>(gc * gr), 0);
  for (int i : inliers) {
    const cv::Point2f& pt = features.keypoints_px[matches[i].query].pt;
    const int cx = std::clamp(static_cast<int>(pt.x * gc / mask.cols), 0, gc - 1);
    const int cy = std::clamp(static_cast<int>(pt.y * gr / mask.rows), 0, gr - 1);
    has_inlier[static_cast<std::size_t>(cy * gc + cx)] = 1;
  }
  int valid_cells = 0, covered = 0;
  for (int cy = 0; cy < gr; ++cy) {
    for (int cx = 0; cx < gc; ++cx) {
      const cv::Rect cell(cx * mask.cols / gc, cy * mask.rows / gr, mask.cols / gc, mask.rows / gr);
      if (cv::countNonZero(mask(cell)) < cell.area() / 2) continue;
      ++valid_cells;
      covered += has_inlier[static_cast<std::size_t>(cy * gc + cx)];
    }
  }
  return valid_cells > 0 ? static_cast<double>(covered) / valid_cells : 0.0;
}

std::string FrameTracker::Impl::SecondMotion(const FrameFeatures& features, const std::vector<FeatureMatch>& matches,
                                             const RigidFitResult& fit, const RigidFitOptions& fit_options) const {
  if (!(options.max_second_motion_support > 0.0 && matches.size() >= fit.inliers.size() + options.min_inliers))
    return std::string();
  std::vector<char> is_inlier(matches.size(), 0);
  for (int i : fit.inliers) is_inlier[static_cast<std::size_t>(i)] = 1;
  std::vector<Eigen::Vector2d> a, b;
  for (std::size_t i = 0; i < matches.size(); ++i) {
    if (is_inlier[i]) continue;
    a.push_back(key_features.points_cam_mm[matches[i].train]);
    b.push_back(features.points_cam_mm[matches[i].query]);
  }
  const RigidFitResult second = FitRigid2DRobust(a, b, fit_options);
  const double support = static_cast<double>(second.inliers.size()) / static_cast<double>(fit.inliers.size());
  const double apart_px = second.success ? DifferencePx(second.T_a_b, fit.T_a_b) : 0.0;
  if (second.success && support >= options.max_second_motion_support && apart_px > 2.0 * options.ransac_threshold_px)
    return "a second motion in view (" + std::to_string(second.inliers.size()) + " matches vs " +
           std::to_string(fit.inliers.size()) + ", " + std::to_string(apart_px) + " px apart)";
  return std::string();
}

void FrameTracker::Impl::SwitchTiltFit(const Eigen::Matrix3d& refined_H_key_cur,
                                       const detail::PlanarMotion& refined_motion, const SE2& T_key_cur,
                                       SwitchGeometry* g) {
  // Step 4 of a keyframe switch: the absolute tilts of the keyframe and of this frame, fitted jointly to the
  // refined homography (keyframe_tilt.hpp). The new keyframe starts from that fit's tilt and distance; this
  // frame's motion stays the one measured with the keyframe's tilt (the joint fit's absolute-tilt noise,
  // ~0.01 deg per pair, would move its yaw by ~0.003 deg), so a wrong tilt biases one keyframe, not the chain.
  if (!options.estimate_keyframe_tilt) return;
  const double key_travel_mm = T_key_cur.translation_mm().norm();
  // The relative tilt from the data alone: its excess over its noise measures how fast the floor wobbles here
  // (the walk's rate, KeyframeTiltChain::AddInnovation), which sets the prior of the fit below.
  const detail::JointTiltFit data_only = detail::FitPlanarMotionJointTilt(
      refined_H_key_cur, tilt_chain.PriorFor(key_travel_mm, /*data_only=*/true), refined_motion, half_extent,
      focal_px, options.homography_noise_px, options.estimate_floor_distance);
  if (data_only.success && data_only.motion.tilt_cur_rad.norm() <= DegToRad(options.max_tilt_change_deg))
    tilt_chain.AddInnovation(data_only, key_travel_mm);
  const detail::JointTiltFit joint = detail::FitPlanarMotionJointTilt(
      refined_H_key_cur, tilt_chain.PriorFor(key_travel_mm), refined_motion, half_extent, focal_px,
      options.homography_noise_px, options.estimate_floor_distance);
  // The relative tilt w_cur - w_key is fitted even with estimate_tilt off: the wobble changes over a keyframe
  // step (~1e-3 rad at 0.15 deg wobble), and holding it at zero made w_cur = w_key, so the chained prior on
  // w_key (its sigma shrinking every switch) froze the tilt estimate while the true tilt moved on; the frozen
  // error then biased the yaw of every switch frame (~t . e / 2), 0.2 deg over 1750 mm straight. Its noise
  // (~1e-4 rad, perspective row) enters only the next keyframe's tilt, not this frame's motion, weighed
  // against the wobble change expected over the step (tilt_walk_deg_per_sqrt_m, keyframe_tilt.hpp).
  const SE2 T_joint = detail::PlanarMotionToFloor(joint.motion, key_floor_distance_mm);
  const double d_mm = joint.motion.sigma * key_floor_distance_mm;
  const bool plausible = joint.success &&
                         std::abs(d_mm - calibration.floor_distance_mm) <= options.max_floor_distance_change_mm &&
                         joint.motion.tilt_cur_rad.norm() <= DegToRad(options.max_tilt_change_deg) &&
                         DifferencePx(T_joint, T_key_cur) <= options.photometric_max_correction_px;
  if (plausible) {
    g->cur_floor_distance_mm = d_mm;
    g->cur_log_ratio_var = joint.log_sigma_var;
    g->cur_tilt_rad = joint.motion.tilt_cur_rad;
    g->tilt_fit = joint;
  }
}

double FrameTracker::Impl::SwitchChains(const SwitchGeometry& g, double key_travel_mm, Eigen::Vector2d* key_tilt) {
  // Step 5 of a keyframe switch, the new keyframe's floor geometry. Floor distance: the chain (its step weighed by
  // the fit's variance against the floor's rate of change) re-referenced to the calibration as the mean
  // (floor_scale_estimator.hpp). Tilt: this frame's, pulled toward the calibrated mount (keyframe_tilt.hpp; else by
  // floor_estimate_leak).
  if (g.tilt_fit) {
    tilt_chain.Update(g.tilt_fit->motion.tilt_cur_rad, g.tilt_fit->tilt_cur_cov);
  } else {
    tilt_chain.Predict(key_travel_mm);  // no tilt fit: the wobble's transition alone
  }
  const double leak = options.floor_estimate_leak;
  *key_tilt = options.estimate_keyframe_tilt ? tilt_chain.tilt_rad() : Eigen::Vector2d((1.0 - leak) * g.cur_tilt_rad);
  return floor_scale.AddKeyframe(g.cur_floor_distance_mm, key_travel_mm, g.cur_log_ratio_var);
}

// ---------------------------------------------------------------------------------------------------------------
// Deferred keyframe switch (options.deferred_keyframe_frames, issue 8). A switch costs ~15x a direct frame
// (features, the dense level-0 refinement, the new template); on the tracking thread it bounds a two-thread
// pipeline's rate. So a direct frame k on which a switch is due (the overlap test) becomes the candidate: its
// switch work runs as one job (RunJob, inline or on a worker thread) on copies of the frame and on what stays fixed
// until the adoption (the keyframe's features, template, smoothed image, floor geometry: nothing changes them
// while a job is pending: every path that would, the feature path, drops the job first). Frames k+1.. are
// tracked against the old keyframe; frame k + deferred_keyframe_frames adopts the candidate (JobAcceptable: the
// checks a switch frame passes on the feature path, on the tracker state at k; AdoptJob: steps 4-5 of a switch,
// the new template swapped in, the frame's pose re-expressed in the new keyframe). Where the chain accumulates,
// T_key_new of the new keyframe is the candidate's dense level-0 result, as for a synchronous switch.

bool FrameTracker::Impl::CanDefer() const {
  return job && aligner.has_template() && !key_image.empty() && !key_features.empty();
}

void FrameTracker::Impl::StartJob(const cv::Mat& rectified, const SE2& T_direct, const Eigen::Matrix3d& H_cur_key_direct,
                                  const SE2& T_key_prev_before, double prev_floor_before,
                                  const Eigen::Vector2d& prev_tilt_before) {
  detail::KeyframeJob& j = *job;
  j.from_half = half_raw != nullptr;
  if (j.from_half) {
    half_raw->copyTo(j.raw);
    half_frame->copyTo(j.half);
  } else {
    rectified.copyTo(j.rectified);
  }
  j.excluded = cv::Mat();
  if (options.mask_fixed_in_image && static_mask.active()) {
    static_mask.mask().copyTo(j.excluded_copy);
    j.excluded = j.excluded_copy;
    j.excluded_level = static_mask.level();
  }
  j.check_mask = CheckMask(0);  // (built now if stale; no one rebuilds it while the job is pending)
  j.T_direct = T_direct;
  j.H_direct = H_cur_key_direct;
  j.T_key_prev = T_key_prev_before;
  j.prev_floor_distance_mm = prev_floor_before;
  j.prev_tilt_rad = prev_tilt_before;
  j.reference_zncc = reference_zncc;
  job_pending = true;
  job_frames = 0;
  if (options.keyframe_worker) {
    job_future = std::async(std::launch::async, [this] { RunJob(); });
  } else {
    RunJob();
  }
}

void FrameTracker::Impl::RunJob() {
  timespec c0{}, c1{};
  clock_gettime(CLOCK_THREAD_CPUTIME_ID, &c0);
  detail::KeyframeJob& j = *job;
  j.measured = false;
  j.second_motion.clear();
  detail::PhotometricAligner& w = *job_aligner;
  const auto finish = [&] {
    clock_gettime(CLOCK_THREAD_CPUTIME_ID, &c1);
    j.cpu_ms = 1e3 * static_cast<double>(c1.tv_sec - c0.tv_sec) + 1e-6 * static_cast<double>(c1.tv_nsec - c0.tv_nsec);
  };
  // The feature path's steps 0-2 of a switch frame: features, guided matching around the direct result, RANSAC.
  // The job's aligner holds the old keyframe's template (a copy) and the candidate's pyramid (features on its
  // level 1 where features_on_level1).
  if (j.from_half) rectifier->Rectify(j.raw, &j.rectified);
  w.CopyTemplateFrom(aligner);
  w.SetExcludedRegion(j.excluded, j.excluded_level);
  if (j.from_half) {
    w.PrepareFrameLevel1(j.half, photometric_mask);
    w.SetFrameLevel0(j.rectified);
  } else {
    w.PrepareFrame(j.rectified, photometric_mask);
  }
  DetectFeatures(j.rectified, w.frame_level(1), &j.features);
  detail::StaticRegionMask::FilterFeatures(j.excluded, j.excluded_level, &j.features);
  RigidFitOptions fit_options;
  fit_options.inlier_threshold_mm = options.ransac_threshold_px * rectifier->mm_per_px();
  fit_options.max_iterations = options.ransac_max_iterations;
  fit_options.min_inliers = options.min_inliers;
  MatchOptions match_options;
  match_options.ratio = options.ratio;
  match_options.max_hamming = options.max_hamming;
  match_options.search_radius_mm = options.guided_search_radius_mm;
  j.matches = MatchFeatures(j.features, key_features, match_options, j.T_direct);
  std::vector<Eigen::Vector2d> a, b;
  a.reserve(j.matches.size());
  b.reserve(j.matches.size());
  for (const FeatureMatch& m : j.matches) {
    a.push_back(key_features.points_cam_mm[m.train]);
    b.push_back(j.features.points_cam_mm[m.query]);
  }
  j.fit = FitRigid2DRobust(a, b, fit_options);
  if (!j.fit.success) return finish();
  j.second_motion = SecondMotion(j.features, j.matches, j.fit, fit_options);
  // Dense level 0 against the old keyframe (a copy of its template), from the direct result where it agrees with
  // the feature fit.
  Eigen::Matrix3d H_init = HomographyGuess(j.fit.T_a_b, j.prev_floor_distance_mm, j.prev_tilt_rad, &j.init);
  if (DifferencePx(j.T_direct, j.fit.T_a_b) <= options.photometric_max_correction_px) H_init = j.H_direct;
  j.aligned = w.Align(H_init, 0, 0);
  if (!j.aligned.success) return finish();
  // The warp check through the refined homography (as the feature path checks an accepted refinement), and the
  // candidate's template.
  detail::SmoothForCheck(j.rectified, &j.key_image, &j.check_tmp);
  j.agreement = detail::MeasureWarpAgreement(key_image, j.key_image, j.check_mask, j.aligned.H_cur_key, principal_px,
                                             focal_px, detail::WarpAgreementOptions{}, &j.check_workspace);
  w.SetTemplateFromFrame(principal_px, focal_px);
  j.measured = true;
  finish();
}

void FrameTracker::Impl::DropJob() {
  if (job_future.valid()) job_future.wait();  // (an exception of the dropped job is dropped with it)
  job_future = std::future<void>();
  job_pending = false;
}

bool FrameTracker::Impl::JobAcceptable() {
  if (job_future.valid()) job_future.get();  // the worker's job (rethrows what it threw)
  detail::KeyframeJob& j = *job;
  if (!j.measured) return false;
  // The candidate's motion as the feature path measures a switch frame, with the tracker state at the candidate
  // (FrameMotion reads the previous frame's pose and tilt: those before the candidate, held here meanwhile).
  const SE2 T_key_prev_now = T_key_prev;
  const Eigen::Vector2d prev_tilt_now = prev_tilt_rad;
  T_key_prev = j.T_key_prev;
  prev_tilt_rad = j.prev_tilt_rad;
  j.refined_motion = FrameMotion(j.aligned.H_cur_key.inverse(), j.init, j.aligned.covariance, 0);
  T_key_prev = T_key_prev_now;
  prev_tilt_rad = prev_tilt_now;
  j.T_refined = detail::PlanarMotionToFloor(j.refined_motion, key_floor_distance_mm);
  const double d_mm = j.refined_motion.sigma * key_floor_distance_mm;
  const double mm_per_px = rectifier->mm_per_px();
  // Only a candidate that the feature path would make an ok keyframe (no degraded reason) is adopted.
  return DifferencePx(FeatureGeometryMotion(j.aligned.H_cur_key.inverse(), j.init), j.fit.T_a_b) <=
             options.photometric_max_correction_px &&
         std::abs(d_mm - calibration.floor_distance_mm) <= options.max_floor_distance_change_mm &&
         j.refined_motion.tilt_cur_rad.norm() <= DegToRad(options.max_tilt_change_deg) &&
         j.aligned.inlier_fraction >= 0.6 && static_cast<int>(j.fit.inliers.size()) >= options.ok_inliers &&
         static_cast<int>(j.fit.inliers.size()) >= options.keyframe_min_inliers &&
         j.fit.rms_residual_mm <= options.max_ok_residual_px * mm_per_px &&
         (j.T_key_prev.inverse() * j.fit.T_a_b).translation_mm().norm() <= options.max_step_mm &&
         InlierCoverage(j.features, j.matches, j.fit.inliers) >= options.min_ok_textured_fraction &&
         j.second_motion.empty() && detail::WarpAgrees(j.agreement, j.reference_zncc, WarpRule());
}

void FrameTracker::Impl::AdoptJob(TrackResult* result) {
  detail::KeyframeJob& j = *job;
  job_pending = false;
  reference_zncc = j.agreement.mean_zncc;  // verified by features and photometry (as a feature frame's)
  // Steps 4-5 of the switch on the candidate's refined homography (the chains see the same switch as when it is
  // made synchronously at the candidate).
  SwitchGeometry geometry;
  geometry.cur_floor_distance_mm = j.refined_motion.sigma * key_floor_distance_mm;
  geometry.cur_tilt_rad = j.refined_motion.tilt_cur_rad;
  SwitchTiltFit(j.aligned.H_cur_key.inverse(), j.refined_motion, j.T_refined, &geometry);
  Eigen::Vector2d key_tilt;
  const double key_distance_mm = SwitchChains(geometry, j.T_refined.translation_mm().norm(), &key_tilt);
  // The candidate becomes the keyframe (its template was built by the job; the old one goes to the job's aligner).
  std::swap(key_features, j.features);
  aligner.SwapTemplate(job_aligner.get());
  std::swap(key_image, j.key_image);
  if (mask_changed) {  // the warp check's masks follow the fixed-in-image mask from this keyframe on
    check_full_stale = check_half_stale = true;
    mask_changed = false;
  }
  key_floor_distance_mm = key_distance_mm;
  key_tilt_rad = key_tilt;
  // This frame, measured in the old keyframe, re-expressed in the new one; its tilt is the new keyframe's (no
  // relative tilt yet).
  const SE2 T_new_cur = j.T_refined.inverse() * result->T_key_cur;
  result->T_key_cur = T_new_cur;
  T_key_prev = T_new_cur;
  prev_tilt_rad = key_tilt_rad;
  MoveKeyFeaturesToCurrent(T_new_cur);
  frames_since_features = 0;
  result->keyframe_changed = true;
  result->timing.keyframe_worker_cpu_ms = options.keyframe_worker ? j.cpu_ms : 0.0;
}

TrackResult FrameTracker::Impl::TrackOptix(const cv::Mat& rectified, TimestampNs t_ns) {
  TrackResult result;
  result.floor_distance_mm = prev_floor_distance_mm;
  result.floor_normal_cam = calibration.floor_normal_cam;
  check_prepared = false;
  const double mm_per_px = rectifier->mm_per_px();
  const double dt_s = prev_t_ns ? 1e-9 * static_cast<double>(t_ns - *prev_t_ns) : 0.0;
  // Photometric initial guess in the keyframe (normalized homography key -> cur) for a floor motion guess.
  auto homography_guess = [&](const SE2& T_key_cur_guess, detail::PlanarMotion* init) {
    return HomographyGuess(T_key_cur_guess, prev_floor_distance_mm, prev_tilt_rad, init);
  };
  auto difference_px = [&](const SE2& a, const SE2& b) { return DifferencePx(a, b); };

  // 0. Direct path: photometric alignment of the frame against the keyframe alone, coarse to fine from the
  //    constant-velocity prediction. Accepted when it passes its checks and the keyframe still covers the view;
  //    otherwise (and for every keyframe switch) the frame goes on to the feature path, guided by its result.
  std::optional<SE2> direct_guess;
  std::optional<Eigen::Matrix3d> direct_H_cur_key;
  frame_prepared = half_raw != nullptr;  // Track(): prepared from the half-resolution frame
  const bool have_prior = options.use_motion_prior && last_step && dt_s > 0.0 && last_step_dt_s > 0.0;
  if (options.direct_tracking && options.photometric_refinement && has_keyframe && have_prior &&
      aligner.has_template()) {
    const Stopwatch watch;
    const SE2 predicted = T_key_prev * ScaleMotion(*last_step, dt_s / last_step_dt_s);
    detail::PlanarMotion init;
    const Eigen::Matrix3d H_init = homography_guess(predicted, &init);
    if (half_raw == nullptr) aligner.PrepareFrame(rectified, photometric_mask);
    frame_prepared = true;
    const detail::PhotometricAligner::Result aligned = aligner.Align(H_init, kDirectCoarsestLevel, 1);
    bool accepted = false;
    SE2 T_direct;
    detail::PlanarMotion motion;
    if (aligned.success) {
      motion = FrameMotion(aligned.H_cur_key.inverse(), init, aligned.covariance, 1);
      T_direct = detail::PlanarMotionToFloor(motion, key_floor_distance_mm);
      const double d_mm = motion.sigma * key_floor_distance_mm;
      const bool plausible =
          std::abs(d_mm - calibration.floor_distance_mm) <= options.max_floor_distance_change_mm &&
          std::abs(d_mm - prev_floor_distance_mm) <= options.direct_max_floor_distance_step * prev_floor_distance_mm &&
          motion.tilt_cur_rad.norm() <= DegToRad(options.max_tilt_change_deg);
      // A result far from the prediction is a sudden jump (kidnapping, a violated prior): the feature path
      // measures it with its unguided fallback.
      const bool near_prior = difference_px(T_direct, predicted) * mm_per_px <= options.guided_search_radius_mm &&
                              difference_px(T_direct, predicted) <= options.direct_max_prior_deviation_px;
      const bool step_ok = (T_key_prev.inverse() * T_direct).translation_mm().norm() <= options.max_step_mm;
      accepted = plausible && near_prior && step_ok &&
                 aligned.inlier_fraction >= options.direct_min_inlier_fraction &&
                 aligned.num_pixels >= aligned.num_template_pixels / 4;
      // Absolute check: the images agree through the warp (a wrong optimum near the prior passes the checks above).
      if (accepted)
        accepted = detail::WarpAgrees(WarpAgreement(rectified, aligned.H_cur_key), reference_zncc, WarpRule());
    }
    result.timing.photometric_ms += watch.ms();
    if (accepted) {
      direct_guess = T_direct;
      direct_H_cur_key = aligned.H_cur_key;
      // While a deferred candidate is pending the frame stays on the keyframe (the candidate's margin covers it)
      // and the periodic check waits for the adoption.
      const bool check_due = !job_pending && options.feature_check_interval > 0 &&
                             frames_since_features + 1 >= options.feature_check_interval;
      // A switch due on a frame the direct path measured: the frame becomes the deferred candidate (CanDefer).
      const bool switch_due = Overlap(T_direct) < options.keyframe_min_overlap;
      const bool defer = !job_pending && !check_due && switch_due && CanDefer();
      bool direct_ok = !check_due && (job_pending || !switch_due || defer);
      const bool adopt_due = direct_ok && job_pending && job_frames + 1 >= options.deferred_keyframe_frames;
      if (adopt_due && !JobAcceptable()) {  // the candidate failed a check: this frame switches synchronously
        DropJob();
        force_switch = true;
        direct_ok = false;
      }
      if (direct_ok) {
        const SE2 T_key_prev_before = T_key_prev;
        const double prev_floor_before = prev_floor_distance_mm;
        const Eigen::Vector2d prev_tilt_before = prev_tilt_rad;
        // Measured by the direct alignment alone: status from the photometric checks (passed: ok).
        result.timing.path = TrackPath::kDirect;
        result.status = TrackStatus::kOk;
        result.num_inliers = aligned.num_inliers;
        result.photometric_rms = aligned.rms;
        result.T_prev_cur = T_key_prev.inverse() * T_direct;
        result.T_key_cur = T_direct;
        result.floor_distance_mm = motion.sigma * key_floor_distance_mm;
        result.floor_normal_cam = FloorNormalCam(motion.tilt_cur_rad);
        MoveKeyFeaturesToCurrent(T_direct);
        last_step = result.T_prev_cur;
        last_step_dt_s = dt_s;
        prev_t_ns = t_ns;
        prev_floor_distance_mm = result.floor_distance_mm;
        prev_tilt_rad = motion.tilt_cur_rad;
        lost_frames = 0;
        T_key_prev = T_direct;
        ++frames_since_features;
        UpdateStaticMask();
        if (adopt_due) {
          AdoptJob(&result);
        } else if (job_pending) {
          ++job_frames;
        } else if (defer) {
          StartJob(rectified, T_direct, aligned.H_cur_key, T_key_prev_before, prev_floor_before, prev_tilt_before);
        }
        return result;
      }
    }
  }

  // Feature path. A deferred candidate is dropped: this frame switches synchronously where a switch is due.
  // Track(): the full-resolution frame is rectified where it is needed (FullResolution): features on it, the dense
  // level 0, a new keyframe; features on level 1 come from the half-resolution frame.
  DropJob();
  frames_since_features = 0;
  result.timing.path = TrackPath::kFeatures;
  {
    if (!features_on_level1) FullResolution();
    const Stopwatch watch;
    if (features_on_level1 && !frame_prepared) {
      aligner.PrepareFrame(rectified, photometric_mask);  // TrackRectified: its level 1 from the rectified frame
      frame_prepared = true;
    }
    DetectFeatures(rectified, aligner.frame_level(1), &cur_features);
    if (options.mask_fixed_in_image) static_mask.FilterFeatures(&cur_features);
    result.timing.detect_ms = watch.ms();
  }
  result.num_features = static_cast<int>(cur_features.size());

  auto lose = [&](const std::string& reason) {
    result.timing.path = TrackPath::kNone;
    result.status = TrackStatus::kLost;
    result.reason = reason;
    result.T_prev_cur = SE2();
    result.T_key_cur = T_key_prev;
    ++lost_frames;
    last_step.reset();
    return result;
  };

  if (!has_keyframe) {
    if (result.num_features < 2 * options.min_inliers)
      return lose("too few features (" + std::to_string(result.num_features) + " < " +
                  std::to_string(2 * options.min_inliers) + ")");
    tilt_chain.Reset();
    FullResolution();
    MakeKeyframe(rectified, floor_scale.Start(), tilt_chain.tilt_rad());
    prev_t_ns = t_ns;
    lost_frames = 0;
    result.status = TrackStatus::kOk;
    result.keyframe_changed = true;
    result.floor_distance_mm = key_floor_distance_mm;
    return result;
  }
  if (result.num_features < options.min_inliers)
    return lose("too few features (" + std::to_string(result.num_features) + " < " +
                std::to_string(options.min_inliers) + ")");

  // 1. Match against the keyframe, guided by the constant-velocity prediction.
  RigidFitOptions fit_options;
  fit_options.inlier_threshold_mm = options.ransac_threshold_px * mm_per_px;
  fit_options.max_iterations = options.ransac_max_iterations;
  fit_options.min_inliers = options.min_inliers;
  MatchOptions match_options;
  match_options.ratio = options.ratio;
  match_options.max_hamming = options.max_hamming;
  std::vector<FeatureMatch> matches;
  RigidFitResult fit;
  auto run_fit = [&](const SE2& prior, double radius_mm) {
    match_options.search_radius_mm = radius_mm;
    const Stopwatch match_watch;
    matches = MatchFeatures(cur_features, key_features, match_options, prior);
    result.timing.match_ms += match_watch.ms();
    const Stopwatch fit_watch;
    std::vector<Eigen::Vector2d> a, b;
    a.reserve(matches.size());
    b.reserve(matches.size());
    for (const FeatureMatch& m : matches) {
      a.push_back(key_features.points_cam_mm[m.train]);
      b.push_back(cur_features.points_cam_mm[m.query]);
    }
    fit = FitRigid2DRobust(a, b, fit_options);
    result.timing.fit_ms += fit_watch.ms();
  };
  bool guided = false;
  if (have_prior) {
    // The direct alignment's result where it ran (a better guess than the constant-velocity prediction).
    const SE2 predicted = direct_guess ? *direct_guess : T_key_prev * ScaleMotion(*last_step, dt_s / last_step_dt_s);
    run_fit(predicted, options.guided_search_radius_mm);
    guided = true;
  }
  if (!guided || (!fit.success && options.unguided_fallback)) {
    run_fit(SE2(), 0.0);
    // An unguided fit (no prior: a first pair, the frame after a loss, a violated prior) matched every feature
    // against the whole keyframe, where the ratio test drops many right matches (a similar descriptor elsewhere in
    // view), so its inliers are far fewer than a guided frame's at the same overlap (bench_loop_closer 644x482: the
    // relocalized frame 48, the same view guided 124), and a keyframe that still covers the view was switched for
    // "few inliers". Matched again around the unguided motion, as a guided frame is: the guided fit replaces it
    // only with at least as many inliers at a motion within the RANSAC threshold of it (around a wrong motion there
    // is no consensus to find).
    if (fit.success) {
      const std::vector<FeatureMatch> unguided_matches = matches;
      const RigidFitResult unguided_fit = fit;
      run_fit(unguided_fit.T_a_b, options.guided_search_radius_mm);
      if (!fit.success || fit.inliers.size() < unguided_fit.inliers.size() ||
          difference_px(fit.T_a_b, unguided_fit.T_a_b) > options.ransac_threshold_px) {
        matches = unguided_matches;
        fit = unguided_fit;
      }
    }
  }
  result.num_matches = static_cast<int>(matches.size());
  result.num_inliers = static_cast<int>(fit.inliers.size());
  if (!fit.success) {
    const bool trackable = result.num_features >= 2 * options.min_inliers;
    if (trackable && lost_frames >= 2) {
      // Re-acquire: the keyframe is out of reach; restart from this frame, holding the pose.
      tilt_chain.Predict(T_key_prev.translation_mm().norm());  // no tilt fit: the travel known up to the loss
      FullResolution();
      MakeKeyframe(rectified, floor_scale.AddKeyframe(prev_floor_distance_mm, 0.0),
                   options.estimate_keyframe_tilt ? tilt_chain.tilt_rad() : prev_tilt_rad);
      prev_t_ns = t_ns;
      lost_frames = 0;
      last_step.reset();
      result.status = TrackStatus::kDegraded;
      result.reason = "re-acquired on a new keyframe (motion while lost is unknown): " + fit.reason;
      result.keyframe_changed = true;
      return result;
    }
    return lose(fit.reason);
  }
  SE2 T_key_cur = fit.T_a_b;
  if ((T_key_prev.inverse() * T_key_cur).translation_mm().norm() > options.max_step_mm &&
      last_step.has_value())
    return lose("implausible step of " + std::to_string((T_key_prev.inverse() * T_key_cur).translation_mm().norm()) +
                " mm");
  result.residual_mm = fit.rms_residual_mm;
  std::vector<std::string> degraded;
  {  // two motions in one view (SecondMotion)
    const std::string second = SecondMotion(cur_features, matches, fit, fit_options);
    if (!second.empty()) degraded.push_back(second);
  }


  // 2. Photometric refinement against the keyframe and the floor geometry it implies.
  double cur_floor_distance_mm = key_floor_distance_mm;
  Eigen::Vector2d cur_tilt_rad = key_tilt_rad;
  std::optional<Eigen::Matrix3d> refined_H_key_cur;  // accepted level-0 homography (keyframe tilt fit)
  detail::PlanarMotion refined_motion;
  if (options.photometric_refinement && aligner.has_template()) {
    const Stopwatch watch;
    const double rectify_before_ms = full_rectify_ms;  // FullResolution below is timed as rectify_ms
    detail::PlanarMotion init;
    Eigen::Matrix3d H_init = homography_guess(T_key_cur, &init);
    // Dense refinement on level 0, started from the direct result where it agrees with the feature fit (closer
    // to the optimum: fewer iterations), else from the feature fit. Either way the result is checked against
    // the feature fit below (photometric_max_correction_px).
    const bool from_direct =
        direct_guess && difference_px(*direct_guess, T_key_cur) <= options.photometric_max_correction_px;
    if (from_direct) H_init = *direct_H_cur_key;
    if (!frame_prepared) aligner.PrepareFrame(rectified, photometric_mask);
    frame_prepared = true;
    // The dense level 0 runs where the estimate carries over or nothing else measured it: a keyframe switch
    // ahead (the test of step 4 on the feature fit; redone on the result below), a first pair, a failed direct
    // check. A periodic check with an accepted direct result and a frame after a loss are relative to the
    // keyframe and carry over nowhere: the pyramid levels refine them, as on a direct frame (levels 1..1 from the
    // direct result, 2..1 from the feature fit).
    const auto switch_ahead = [&](const SE2& T) {
      return force_switch || Overlap(T) < options.keyframe_min_overlap ||
             result.num_inliers < options.keyframe_min_inliers;
    };
    const bool dense = switch_ahead(T_key_cur) || (!from_direct && lost_frames == 0);
    int finest_level = dense ? 0 : 1;  // of the homography measured (its noise, FrameMotion)
    if (dense) FullResolution();
    detail::PhotometricAligner::Result aligned =
        dense ? aligner.Align(H_init, 0, 0) : aligner.Align(H_init, from_direct ? 1 : kDirectCoarsestLevel, 1);
    if (!dense && aligned.success) {
      const SE2 T_check = detail::PlanarMotionToFloor(
          detail::FitPlanarMotion(aligned.H_cur_key.inverse(), key_tilt_rad, init, half_extent, focal_px,
                                  options.estimate_floor_distance, options.estimate_tilt),
          key_floor_distance_mm);
      if (switch_ahead(T_check)) {
        FullResolution();
        aligned = aligner.Align(aligned.H_cur_key, 0, 0);
        finest_level = 0;
      }
    }
    result.timing.photometric_ms += watch.ms() - (full_rectify_ms - rectify_before_ms);
    result.photometric_rms = aligned.rms;
    if (aligned.success) {
      const Eigen::Matrix3d H_key_cur = aligned.H_cur_key.inverse();
      const detail::PlanarMotion motion = FrameMotion(H_key_cur, init, aligned.covariance, finest_level);
      const SE2 T_photo = detail::PlanarMotionToFloor(motion, key_floor_distance_mm);
      // The correction the alignment makes to the feature fit, both in the features' geometry: the feature fit
      // takes the wobble's view shift into its translation, so against the motion measured with the frame's own
      // relative tilt it differs by that shift (d |w_cur - w_key|, ~2.5 px at 644x482 at the wobble's peaks on a
      // keyframe step), which rejected right refinements of switch frames (and with them the tilt chain's update).
      const double correction_px = difference_px(FeatureGeometryMotion(H_key_cur, init), T_key_cur);
      const double d_mm = motion.sigma * key_floor_distance_mm;
      const bool plausible = std::abs(d_mm - calibration.floor_distance_mm) <= options.max_floor_distance_change_mm &&
                             motion.tilt_cur_rad.norm() <= DegToRad(options.max_tilt_change_deg);
      if (correction_px <= options.photometric_max_correction_px && plausible && aligned.inlier_fraction > 0.3) {
        T_key_cur = T_photo;
        cur_floor_distance_mm = d_mm;
        cur_tilt_rad = motion.tilt_cur_rad;
        refined_H_key_cur = H_key_cur;
        refined_motion = motion;
        if (aligned.inlier_fraction < 0.6)
          degraded.push_back("photometric inliers " + std::to_string(static_cast<int>(100 * aligned.inlier_fraction)) +
                             " %");
      } else {
        degraded.push_back("photometric refinement rejected (correction " + std::to_string(correction_px) + " px)");
      }
    } else {
      degraded.push_back("photometric refinement failed");
    }
  }

  // 3. Status.
  if (result.num_inliers < options.ok_inliers)
    degraded.push_back("few inliers (" + std::to_string(result.num_inliers) + " < " +
                       std::to_string(options.ok_inliers) + ")");
  if (result.residual_mm > options.max_ok_residual_px * mm_per_px)
    degraded.push_back("high residual (" + std::to_string(result.residual_mm / mm_per_px) + " px)");
  const double coverage = InlierCoverage(cur_features, matches, fit.inliers);
  if (coverage < options.min_ok_textured_fraction)
    degraded.push_back("inliers cover " + std::to_string(static_cast<int>(100 * coverage)) +
                       " % of the view (occluded or textureless)");
  // Absolute check of the final motion: keyframe and frame agree through its warp (alignment_checks.hpp).
  if (aligner.has_template() && !key_image.empty()) {
    // The check runs on the alignment the motion came from where the refinement was accepted (as the direct path
    // checks its own), else on the feature fit's motion. Not on the refined motion's planar homography: with the
    // frame's tilt not estimated the planar fit leaves the wobble's perspective (~0.2 px at 1288x964) as a
    // non-rigid residual that the check's residual-shift fit counted as inconsistent blocks (every keyframe switch
    // of bench_speed 1288x964 was degraded on a right alignment, 49-64 % of blocks; 10-15 % through the refined
    // homography, 0.005 px residual shift).
    detail::PlanarMotion init;
    const Eigen::Matrix3d H_check =
        refined_H_key_cur ? Eigen::Matrix3d(refined_H_key_cur->inverse()) : homography_guess(T_key_cur, &init);
    const detail::WarpAgreement agreement = WarpAgreement(rectified, H_check);
    if (!detail::WarpAgrees(agreement, reference_zncc, WarpRule())) {
      degraded.push_back("images disagree through the fitted motion (ZNCC " + std::to_string(agreement.mean_zncc) +
                         ", " + std::to_string(static_cast<int>(100 * agreement.agreeing_fraction)) +
                         " % of blocks agree, contrast " + std::to_string(agreement.contrast_ratio) +
                         " of the keyframe's, residual shift " + std::to_string(agreement.residual_shift_px) +
                         " px, " + std::to_string(static_cast<int>(100 * agreement.inconsistent_fraction)) +
                         " % of blocks inconsistent)");
    } else if (degraded.empty()) {
      reference_zncc = agreement.mean_zncc;
    }
  }
  result.status = degraded.empty() ? TrackStatus::kOk : TrackStatus::kDegraded;
  for (std::size_t i = 0; i < degraded.size(); ++i) result.reason += (i ? "; " : "") + degraded[i];

  // 4. Keyframe switch ahead (or a dropped deferred candidate's): the joint tilt fit (SwitchTiltFit).
  const bool switching = force_switch || Overlap(T_key_cur) < options.keyframe_min_overlap ||
                         result.num_inliers < options.keyframe_min_inliers;
  force_switch = false;
  const double key_travel_mm = T_key_cur.translation_mm().norm();
  SwitchGeometry geometry;
  geometry.cur_floor_distance_mm = cur_floor_distance_mm;
  geometry.cur_tilt_rad = cur_tilt_rad;
  if (switching && refined_H_key_cur) SwitchTiltFit(*refined_H_key_cur, refined_motion, T_key_cur, &geometry);
  cur_floor_distance_mm = geometry.cur_floor_distance_mm;
  cur_tilt_rad = geometry.cur_tilt_rad;

  // 5. Motion since the previous non-lost frame, velocity prior, keyframe switch.
  result.T_prev_cur = T_key_prev.inverse() * T_key_cur;
  result.T_key_cur = T_key_cur;
  result.floor_distance_mm = cur_floor_distance_mm;
  result.floor_normal_cam = FloorNormalCam(cur_tilt_rad);
  last_step = result.T_prev_cur;
  last_step_dt_s = dt_s;
  prev_t_ns = t_ns;
  prev_floor_distance_mm = cur_floor_distance_mm;
  prev_tilt_rad = cur_tilt_rad;
  lost_frames = 0;
  UpdateStaticMask();  // before MakeKeyframe takes the frame's pyramid over
  if (switching) {
    Eigen::Vector2d key_tilt;
    const double key_distance_mm = SwitchChains(geometry, key_travel_mm, &key_tilt);
    FullResolution();
    MakeKeyframe(rectified, key_distance_mm, key_tilt);
    result.keyframe_changed = true;
  } else {
    T_key_prev = T_key_cur;
  }
  return result;
}

}  // namespace optix
