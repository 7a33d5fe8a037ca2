// FrameTracker: relative motion of the camera over the floor from consecutive frames (thesis section 2.2.4.2).
//
// Two modes on the same interface:
//   kOptix  (default) rectified straight-down floor image (Rectifier), grid-bucketed single-level ORB in the lens
//           valid mask, tracking against a keyframe, constant-velocity prior for guided matching, two-point
//           RANSAC + least squares in floor mm, sub-pixel photometric SE(2) refinement against the keyframe,
//           online floor distance / tilt estimation, and a per-frame status. Per frame (direct_tracking) only
//           the photometric alignment against the keyframe runs, coarse to fine from the motion prior; features and
//           the dense refinement run for keyframe switches, recovery, failed checks and a periodic check.
//   kThesis the thesis baseline, faithfully: plain undistortion maps with the same K (floor tilt ignored), ORB with
//           about 1000 features on the default pyramid, brute-force Hamming 2-NN, ratio 0.8,
//           estimateAffinePartial2D (scale ignored), frame to frame, eq. 22-23, translation scaled by
//           lambda = floor_distance_mm / sqrt(fx * fy) and converted to the cam frame (X = +u, Y = -v).
//
// Output: T_prev_cur, the motion of the cam floor frame since the previous non-lost frame (mm, rad), to be
// composed onto PoseAccumulator::AddCameraMotion. p_prev = T_prev_cur * p_cur for a fixed floor point.
#pragma once

#include "optix/camera.hpp"
#include "optix/features.hpp"
#include "optix/types.hpp"

#include <Eigen/Core>
#include <opencv2/core.hpp>

#include <memory>
#include <string>

namespace optix {

enum class TrackerMode { kOptix, kThesis };
enum class TrackStatus {
  kOk,        ///< motion measured with full confidence
  kDegraded,  ///< motion measured, but with few inliers / high residual / partial occlusion; still accumulated
  kLost       ///< no motion measured; T_prev_cur is identity, the pose is held; the tracker re-acquires itself
};

/// "ok", "degraded", "lost".
const char* TrackStatusName(TrackStatus status);
/// "optix", "thesis".
const char* TrackerModeName(TrackerMode mode);

struct FrameTrackerOptions {
  TrackerMode mode = TrackerMode::kOptix;

  // ---- Rectified image (optix mode) ----
  /// Floor sampling of the rectified image, mm/px; 0: floor_distance_mm / sqrt(fx * fy).
  double mm_per_px = 0.0;
  /// Pixels eroded from the lens-valid mask border.
  int mask_erosion_px = 2;

  // ---- Features ----
  /// Optix mode feature extractor (grid bucketing, single pyramid level).
  FeatureExtractorOptions features;
  /// Thesis mode: ORB features per frame (thesis shows ~950), default 8-level pyramid.
  int thesis_max_features = 1000;
  /// Lowe ratio (thesis eq. 18). Used by both modes.
  double ratio = 0.8;
  /// Optix mode: maximal Hamming distance of an accepted match, bits.
  int max_hamming = 64;
  /// Optix mode: features are detected and described on the rectified image's half-resolution level (the
  /// aligner's pyramid level 1; keypoints in rectified px) where that level still samples the floor at this or
  /// finer, mm/px, and each of its feature grid cells is at least two descriptor patches (features.patch_size_px)
  /// wide and high (a small image keeps its features on the rectified image); else on the rectified image. The extractor's FAST circle and ORB patch then cover the same floor
  /// whatever the camera's resolution (thesis camera at 170 mm: 1288x964 0.235 mm/px, features on level 1 at
  /// 0.47; 644x482 0.47 mm/px, features on the rectified image as before), and a feature frame that needs no
  /// dense level-0 refinement (a re-acquisition, a periodic check) needs no full-resolution image (issue 8: the
  /// relocalization frame's detection and full-resolution rectification). A keyframe map saved with one setting
  /// does not match frames described with the other at the same camera resolution. 0: always the rectified image.
  double feature_max_mm_per_px = 0.5;

  // ---- Motion prior / guided matching (optix mode) ----
  /// Use a constant-velocity prediction of the frame's motion to guide matching.
  bool use_motion_prior = true;
  /// Guided-matching radius around the predicted position, mm. Covers the prediction error (acceleration
  /// between frames); about 8 mm handles 0.5 g at 30 fps with margin.
  double guided_search_radius_mm = 8.0;
  /// When guided matching fails, retry unguided (full brute force).
  bool unguided_fallback = true;

  // ---- Robust fit ----
  /// RANSAC inlier threshold, rectified px (converted to mm with mm_per_px).
  double ransac_threshold_px = 1.5;
  int ransac_max_iterations = 300;

  // ---- Photometric refinement (optix mode) ----
  /// Sub-pixel inverse-compositional SE(2) Lucas-Kanade of the current frame against the keyframe.
  bool photometric_refinement = true;
  /// Iterations per pyramid level.
  int photometric_max_iterations = 30;
  /// Stop when the update is below this, px (translation) / px-equivalent at the image radius (rotation); the
  /// dense level 0 (keyframe switch, first pair). 1e-3: the updates shrink ~10x per iteration there, so what is
  /// left is ~1e-4 px (1288x964 switches: poses within 3e-6 mm of 1e-4's, one iteration fewer; issue 8).
  double photometric_epsilon_px = 1e-3;
  /// Reject the photometric result when it moves further than this from the feature fit, px.
  double photometric_max_correction_px = 2.0;
  /// Pixel selection: the photometric_pixels_per_block strongest-gradient pixels of every block of
  /// photometric_block_px x photometric_block_px keyframe pixels (more pixels: less noise, more time).
  int photometric_block_px = 4;
  int photometric_pixels_per_block = 2;
  /// Radius of the local-mean normalization that removes camera-fixed illumination (vignetting), px; 0 = off.
  int photometric_normalization_radius_px = 12;

  // ---- Direct per-frame tracking (optix mode) ----
  /// Track a frame by direct photometric alignment against the keyframe alone (coarse to fine on a small pyramid,
  /// started from the constant-velocity prior), without features. Features (detection, guided matching, RANSAC)
  /// and the dense refinement run only where they are needed: the first frames of a keyframe (no prior yet), a
  /// keyframe switch (so every keyframe-to-keyframe step, the only estimate that accumulates, is measured and
  /// cross-checked by both), a failed direct check, and every feature_check_interval frames. false: every frame
  /// runs features + dense refinement (the session-1 pipeline).
  bool direct_tracking = true;
  /// A direct frame is accepted when the share of its used template pixels within the Huber threshold is at least
  /// this (0..1), enough template pixels land in the valid view, and its motion differs from the prior by at most
  /// guided_search_radius_mm (at the view's corners); otherwise the frame runs features.
  double direct_min_inlier_fraction = 0.6;
  /// Features run at least every this many frames even while direct tracking passes its checks (a periodic
  /// consistency check of the direct estimate against the feature fit). 0: only where needed.
  int feature_check_interval = 30;
  /// Template pixels of the direct alignment on pyramid level 1 (half resolution; level 2 keeps a quarter).
  int direct_pixels = 8000;
  /// Pyramid level 1 (where a direct frame ends) is sampled with the cubic B-spline, the template's values and
  /// gradients from the same spline (detail::PhotometricAlignerOptions::bspline_level1); false: bilinearly, whose
  /// phase error biased a direct frame's shift periodically in its level-1 sub-pixel phase (up to ~0.09 px on
  /// fine texture: the direct frames' scale lag, issue 4).
  bool bspline_level1 = true;
  /// A direct result further than this from the constant-velocity prediction (px at the view's corners) is a
  /// sudden jump (kidnapping, a violated prior): the frame runs features (guided, then unguided).
  double direct_max_prior_deviation_px = 3.0;
  /// Detect image regions whose content is fixed in the image (a drape or sheet hanging in front of the lens, the
  /// light's specular hot spots: it moves with the camera, not with the floor) and leave them out of the keyframe
  /// template, the photometric alignment and the features (liboptix/src/detail/static_region_mask.hpp: per pixel,
  /// the share of the image gradient's energy that stays put while the floor moves, over about 8 frames, each taken
  /// once most of the view has changed since the last). Such content otherwise pulls the alignment toward zero
  /// motion. Nothing is flagged before 6 such frames, nor while the camera stands still.
  bool mask_fixed_in_image = true;

  // ---- Absolute warp check (optix mode; liboptix/src/detail/alignment_checks.hpp) ----
  /// A frame is ok only when keyframe and frame agree through the estimated motion: over textured 16 x 16 px
  /// blocks (both images smoothed, sigma 1 px) the mean zero-mean normalized cross-correlation is at least
  /// min_warp_zncc (-1..1) and at least min_warp_zncc_ratio (0..1) times that of the last frame verified by
  /// features and photometry, and at least min_warp_agreeing_fraction (0..1) of the blocks reach ZNCC 0.5; the
  /// blocks' own residual shifts (one Lucas-Kanade step each) leave a common correction of at most 1 px and at most
  /// 45 % of them disagree with it beyond their noise (a second motion in view: an image-fixed textured sheet in the
  /// keyframe, a moving object). A direct frame failing it runs features; a feature frame failing it is degraded.
  double min_warp_zncc = 0.5;
  double min_warp_zncc_ratio = 0.75;
  double min_warp_agreeing_fraction = 0.75;
  /// ... and the frame's texture contrast through the warp is at least this fraction (0..1) of the keyframe's (a
  /// low-contrast, blurred or defocused frame measures its motion with proportionally more noise).
  double min_warp_contrast_ratio = 0.5;
  /// Feature path: a second rigid motion among the matches RANSAC left out, with at least this share (0..1) of the
  /// first motion's inliers and more than 2 ransac_threshold_px away from it, makes the frame degraded (two motions
  /// in one view: a moving textured object, half the view sliding). 0 turns the check off.
  double max_second_motion_support = 0.2;

  // ---- Keyframes (optix mode) ----
  /// Switch keyframe when the overlap of the current view with the keyframe drops below this fraction (0..1).
  double keyframe_min_overlap = 0.65;
  /// Switch keyframe when the inliers against it drop below this count (well above min_inliers, so the switch
  /// happens while the frame is still measured well).
  int keyframe_min_inliers = 50;
  /// Deferred keyframe switch (issue 8: the switch's cost off the tracking thread). A frame measured by the direct
  /// path whose view overlaps the keyframe less than keyframe_min_overlap (a switch is due) becomes the candidate
  /// for the next keyframe, instead of switching on the feature path: its pose is the direct one, and
  /// its switch work (features, guided matching and RANSAC against the keyframe, the dense level-0 refinement, the
  /// warp check, the new template) runs as one job on a copy of the frame, inline or on a worker thread
  /// (keyframe_worker), while the following frames are still tracked (direct) against the old keyframe; the
  /// deferred_keyframe_frames-th frame after the candidate adopts it (the floor chains updated as at a switch, that
  /// frame's pose re-expressed through the refined step). The job reads nothing that changes meanwhile, so results
  /// do not depend on keyframe_worker or timing. A candidate whose job fails any check of a switch frame (or a frame
  /// that needs the feature path while it is pending) is dropped and the switch made synchronously, as with 0.
  /// 0: every switch synchronous (features, refinement and template on the frame that switches); 0..10. Off (0)
  /// by default until bench_drift shows it no worse (--variants sync-switch compares on the same frames): a first
  /// version that chose the candidate 3 frames before the due switch made 29 keyframes instead of 22 on straight
  /// 644x482 terrazzo and drifted more (0.0064 -> 0.0100 % clean); see tracker-coordination.md.
  int deferred_keyframe_frames = 0;
  /// Run the deferred switch's job on a worker thread (one per switch, joined at the adopting frame) instead of
  /// inline at the candidate frame. The same results either way.
  bool keyframe_worker = false;

  // ---- Online floor geometry (optix mode) ----
  /// Estimate the floor distance online from the scale change between keyframe and frame.
  bool estimate_floor_distance = true;
  /// Estimate the camera tilt online from the projective part of the keyframe-frame homography and correct the
  /// translation for it. Off by default: tilt wobble shifts the view by d * tilt, an error that does not
  /// accumulate (each keyframe measurement telescopes), while the tilt estimate's noise (~1e-4 rad per pair at
  /// this field of view) would add d * 1e-4 per frame.
  bool estimate_tilt = false;
  /// With estimate_tilt off: measure each frame's tilt relative to the keyframe's (the wobble's view shift
  /// d * (w_cur - w_key), up to ~1 mm at +-0.15 deg, the largest error on a wobbling floor) where the data make it
  /// significant: the relative tilt fitted to the keyframe-frame homography is used when its chi-square against
  /// its own covariance reaches relative_tilt_min_chi2, shrunk by the wobble change expected since the keyframe
  /// (the keyframe tilt chain's measured walk rate: ~0 on a floor that does not wobble), and only while it is
  /// plausible as that change (within the 99.9 % region of the wobble prior plus its noise); otherwise the frame
  /// keeps the keyframe's tilt, as with this option off. The covariance is measured per frame: the photometric
  /// alignment's Gauss-Newton covariance of the homography (texture contrast, sensor noise, overlap), carried
  /// through the model fit, over a floor of homography_noise_px per grid point (twice that on pyramid level 1:
  /// direct frames). Needs estimate_keyframe_tilt. See detail::FitRelativeTilt / GatedRelativeTilt
  /// (liboptix/src/detail/planar_motion.hpp). With this noise model clean-floor frames stay below the gate
  /// (bench_drift clean rows identical with it on) and test_tracker_drape_onset passes with it on. A switch frame
  /// compares its refinement with the feature fit through the motion with the keyframe's tilt (the feature fit
  /// takes the wobble's view shift into its translation), so switches across a large wobble change keep their
  /// refinement and tilt fit. The relative tilt is fitted with the keyframe's tilt free under the tilt chain's
  /// posterior (held at its mean, the first keyframe's error pulled long steps' relative tilt by ~57 % of it), and
  /// the wobble prior's walk is at most tilt_walk_deg_per_sqrt_m (a sheet sliding over half the view,
  /// tests/test_tracker_safety's two-motion case, inflated the measured walk 4x and the gate then passed its pull).
  /// On by default: on the same frames (bench_drift --variants reltilt-off, 644x482 realistic seed 1, final % on
  /// vs off; the full table in docs/results.md) it removes most of the wobble's view shift on turning paths
  /// (random terrazzo 0.073 vs 0.156 %, four-points leg 0.20 vs 0.64 %, rotation leg 0.05 vs 0.23 %); on
  /// straight@400 the final error goes either way (seeds 1-6, terrazzo 0.194 / 0.068 / 0.273 / 0.309 / 0.025 /
  /// 0.066 vs 0.158 / 0.096 / 0.308 / 0.224 / 0.043 / 0.112 %; the envelope lower on every seed): there the path's
  /// error is the floor wave's scale error (the absolute distance is unobservable) plus, with the tilt held, the
  /// wobble's view shift d (w_end - w_start), which adds or cancels by chance. Clean-floor rows are identical.
  bool estimate_relative_tilt = true;
  /// Significance a frame's relative tilt must reach to be used (chi-square, 2 degrees of freedom; 13.8: 0.1 % of
  /// noise-only frames pass); >= 0.
  double relative_tilt_min_chi2 = 13.8;
  /// Each keyframe's online tilt is pulled toward the calibration by this fraction (0..1), so the chain of
  /// keyframe-to-keyframe tilts cannot random-walk away. Used only with estimate_keyframe_tilt off (with it on,
  /// the pull comes from tilt_wobble_deg).
  double floor_estimate_leak = 0.05;
  /// At each keyframe switch, fit the absolute tilt of the keyframe and of the new frame jointly to the
  /// keyframe-frame homography (all 8 of its parameters), the keyframe's tilt under a prior chained from the
  /// previous switch. A wrong keyframe tilt e biases each keyframe's scale and yaw by about |t| |e| (t: the
  /// keyframe step in view widths); the same term (an anisotropic/shear part of the homography, not a
  /// similarity) makes the absolute tilt observable. The new frame's tilt is fitted here whatever estimate_tilt
  /// says (the wobble changes over a keyframe step, tilt_walk_deg_per_sqrt_m); it seeds only the next keyframe,
  /// not this frame's motion.
  /// See liboptix/src/detail/keyframe_tilt.hpp.
  bool estimate_keyframe_tilt = true;
  /// Spread (1 sigma, per axis) of the true camera tilt about the calibrated mount: the prior of the first
  /// keyframe's tilt and the spread the keyframe tilt chain reverts to, deg; > 0. +-0.15 deg of wobble as the base
  /// rolls is normal.
  double tilt_wobble_deg = 0.15;
  /// How fast the wobble changes with travel, nominal: a random walk of the tilt per sqrt(metre) travelled,
  /// deg / sqrt(m) (1 sigma per axis; over s metres the tilt changes by about tilt_walk_deg_per_sqrt_m * sqrt(s)
  /// while that is well under tilt_wobble_deg, reverting to the mount beyond). The walk is the process noise of the
  /// keyframe tilt chain and sets the prior sigma of the new frame's tilt relative to the keyframe's in the joint
  /// fit (the wobble change expected over the step), so the relative tilt's noise (~1e-4 rad per switch) is weighed
  /// against it instead of being chained raw. This value is used until the first switch; from then on the rate is
  /// measured from the relative tilts the switches see beyond their noise (over the last ~700 mm): ~0 on a floor
  /// that does not wobble (the relative tilt is held near zero), the floor's own rate where it does. Default: a
  /// +-0.15 deg wobble with a wavelength of 300-400 mm changes by about its amplitude over a quarter wavelength
  /// (~90 mm): 0.15 deg / sqrt(0.09 m) = 0.5; > 0. See liboptix/src/detail/keyframe_tilt.hpp.
  double tilt_walk_deg_per_sqrt_m = 0.5;
  /// Noise of the refined keyframe-frame homography at each point of a 5x5 grid over the view, px; > 0: weighs
  /// the homography against the tilt prior in the joint fit (larger: the prior counts more).
  double homography_noise_px = 0.05;
  /// The keyframe chain measures the floor distance relative to the first keyframe; its absolute level is set so
  /// that its mean over the last floor_mean_window_mm of travelled path equals the calibrated distance (the
  /// calibration is the distance above the floor's mean height), mm. 0: anchored at the first keyframe.
  /// See liboptix/src/detail/floor_scale_estimator.hpp.
  double floor_mean_window_mm = 3000.0;
  /// Each keyframe switch's measured height ratio enters the floor-distance chain weighed by its variance (the
  /// keyframe tilt fit's) against the floor's rate of change, measured online from the switches (a random walk in
  /// the distance travelled): on a flat floor the chain holds the distance instead of random-walking with the
  /// ratios' noise, on an undulating floor it follows the measured ratios. false: each ratio chained as measured.
  /// See liboptix/src/detail/floor_scale_estimator.hpp.
  bool floor_chain_filter = true;
  /// Largest accepted deviation of the online floor distance from the calibration, mm.
  double max_floor_distance_change_mm = 10.0;
  /// Largest change of the floor distance from the previous frame that a frame measured by the direct path alone
  /// may show, as a fraction of the floor distance. Rolling moves the camera by hundredths of a millimetre between
  /// frames (a floor wave of +-1 mm over ~300 mm; a cable under a wheel over several frames), and the estimate's
  /// noise is a few tenths of a percent at 160x120. A larger step means the alignment traded translation for scale:
  /// content fixed in the image (a drape that appeared in the keyframe) pulled the fit. Such a frame goes on to the
  /// feature path.
  double direct_max_floor_distance_step = 0.015;
  /// Largest accepted deviation of the online tilt from the calibration, deg.
  double max_tilt_change_deg = 2.0;

  // ---- Status ----
  /// Fewer inliers than this: lost.
  int min_inliers = 12;
  /// Fewer inliers than this (but >= min_inliers): degraded.
  int ok_inliers = 40;
  /// Residual (RMS transfer error of inliers) above this, px: degraded.
  double max_ok_residual_px = 1.5;
  /// Fraction of the valid view that must carry texture (not blank / saturated / occluded) for ok (0..1).
  double min_ok_textured_fraction = 0.5;
  /// Largest plausible motion between two frames, mm; larger fits are treated as failures.
  double max_step_mm = 60.0;

  /// True when every field is in range; otherwise writes a one-line reason naming the field.
  bool IsValid(std::string* error) const;
};

/// Which computation measured a frame's motion (TrackTiming::path).
enum class TrackPath {
  kNone,      ///< nothing measured (first frame, lost frame)
  kDirect,    ///< optix: direct photometric alignment against the keyframe only (no features this frame)
  kFeatures,  ///< optix: features + RANSAC + dense photometric refinement; thesis: ORB + BF + affine fit
};
/// "none", "direct", "features".
const char* TrackPathName(TrackPath path);

/// Where a frame's time went, wall-clock milliseconds (steady_clock). Stages that did not run are 0.
struct TrackTiming {
  TrackPath path = TrackPath::kNone;
  double rectify_ms = 0.0;      ///< remap (filled by Track; TrackRectified cannot know it and leaves 0)
  double detect_ms = 0.0;       ///< feature detection + description
  double match_ms = 0.0;        ///< descriptor matching
  double fit_ms = 0.0;          ///< robust rigid fit (RANSAC + least squares)
  double photometric_ms = 0.0;  ///< pyramid, direct alignment, dense refinement, planar-motion fit
  double keyframe_ms = 0.0;     ///< new keyframe: photometric template (optix mode)
  /// Thread CPU time of the deferred keyframe job adopted at this frame when it ran on the worker thread
  /// (FrameTrackerOptions::keyframe_worker), ms; 0 otherwise (inline, it is part of the candidate frame's time).
  double keyframe_worker_cpu_ms = 0.0;
  double total_ms = 0.0;        ///< the whole call (Track: rectification included)
};

struct TrackResult {
  TrackStatus status = TrackStatus::kLost;
  /// Why the status is not ok (empty when ok), e.g. "too few features (3 < 12)".
  std::string reason;
  /// Cam-frame motion since the previous non-lost frame (mm, rad): p_prev = T_prev_cur * p_cur. Identity when
  /// lost. Compose onto PoseAccumulator::AddCameraMotion.
  SE2 T_prev_cur;
  /// Cam-frame pose of this frame relative to the current keyframe (optix mode; thesis: = T_prev_cur).
  SE2 T_key_cur;
  /// Features detected in this frame (0 on direct frames, timing.path == kDirect).
  int num_features = 0;
  /// Descriptor matches against the keyframe (0 on direct frames).
  int num_matches = 0;
  /// Feature path: RANSAC inliers. Direct frames: photometric inlier pixels (template pixels within the Huber
  /// threshold on the finest direct level), so the count is on a different scale (thousands).
  int num_inliers = 0;
  /// RMS transfer error of the inliers, mm (direct frames: 0, see photometric_rms).
  double residual_mm = 0.0;
  /// Photometric RMS intensity residual of the refinement, grey levels (negative when not run).
  double photometric_rms = -1.0;
  /// True when this frame became the new keyframe (first frame and re-acquisitions included).
  bool keyframe_changed = false;
  /// Online estimates of the floor geometry (equal to the calibration when not estimated).
  double floor_distance_mm = 0.0;
  Eigen::Vector3d floor_normal_cam = Eigen::Vector3d(0.0, 0.0, 1.0);
  /// Timestamp of the frame.
  TimestampNs t_ns = 0;
  /// Per-stage timing and the path that ran.
  TrackTiming timing;
};

class FrameTracker {
 public:
  /// Throws std::invalid_argument when the calibration or the options are invalid.
  FrameTracker(const CameraCalibration& calibration, const FrameTrackerOptions& options);
  ~FrameTracker();
  FrameTracker(FrameTracker&&) noexcept;
  FrameTracker& operator=(FrameTracker&&) noexcept;
  FrameTracker(const FrameTracker&) = delete;
  FrameTracker& operator=(const FrameTracker&) = delete;

  /// Rectifies (optix: straight-down square-pixel floor view; thesis: plain undistortion) one raw 8-bit grey frame
  /// of the calibrated size. Thread-safe and independent of tracking state, so a pipeline may rectify frame k+1
  /// while TrackRectified runs on frame k. Throws std::invalid_argument on a wrong size or type.
  void Rectify(const cv::Mat& raw_grey, cv::Mat* rectified) const;

  /// Tracks one frame produced by Rectify. Frames must come in time order.
  TrackResult TrackRectified(const cv::Mat& rectified, TimestampNs t_ns);

  /// Rectify + TrackRectified (into an internal buffer, reused frame to frame; fills timing.rectify_ms). Optix
  /// mode: RectifyHalf + TrackHalf (below).
  TrackResult Track(const cv::Mat& raw_grey, TimestampNs t_ns);

  /// Optix mode (else std::logic_error): the two stages of Track, for a pipeline on two threads. RectifyHalf
  /// rectifies a raw frame straight into half resolution (Rectifier::RectifyHalf: the direct path's pyramid level
  /// 1; *half and *scratch reused); it only reads the tracker's maps, so it may run on another thread while this
  /// tracker tracks an earlier frame. TrackHalf tracks that frame: a direct frame never needs more than the half
  /// image; a frame that goes on to the feature path is rectified at full resolution from raw_grey then
  /// (timing.rectify_ms), so raw_grey must be the frame the half image came from and stay unchanged during the
  /// call. A direct frame costs about a quarter less than through Rectify + TrackRectified, whose pyramid comes
  /// from the full-resolution image (results agree to the alignment's noise, not bit for bit): use one of the two
  /// ways for a tracker's whole run. Throws std::invalid_argument on wrong sizes or types.
  void RectifyHalf(const cv::Mat& raw_grey, cv::Mat* half, cv::Mat* scratch) const;
  TrackResult TrackHalf(const cv::Mat& raw_grey, const cv::Mat& half, TimestampNs t_ns);

  /// A frame's tracking-independent work for a two-thread pipeline (issue 8): the half-resolution rectification
  /// and the photometric pyramid built on it (levels 2.., local mean). Reused frame to frame (no allocation once
  /// sized); one per pipeline slot.
  class PreparedFrame {
   public:
    PreparedFrame();
    ~PreparedFrame();
    PreparedFrame(PreparedFrame&&) noexcept;
    PreparedFrame& operator=(PreparedFrame&&) noexcept;
    /// The half-resolution rectified frame (Rectifier::RectifyHalf), valid after PrepareHalf.
    const cv::Mat& half() const;

   private:
    friend class FrameTracker;
    struct Impl;
    std::unique_ptr<Impl> impl_;
  };
  /// Optix mode (else std::logic_error): the first stage, RectifyHalf plus the frame's photometric pyramid into
  /// *frame. It only reads the tracker's maps and mask geometry (fixed at construction), so it may run on another
  /// thread while this tracker tracks an earlier frame. TrackHalf(raw_grey, frame, t_ns) then tracks it (the
  /// pyramid is taken over, not rebuilt; *frame gets the previous frame's buffers back): the same results, bit for
  /// bit, as TrackHalf(raw_grey, frame->half(), t_ns) and as Track(raw_grey, t_ns). raw_grey as for TrackHalf.
  /// OpenCV threading: the rectification's cv::remap uses OpenCV's thread pool unless cv::setNumThreads(1); a
  /// two-thread pipeline already occupies two cores with its own threads and should set it (bench_speed does).
  void PrepareHalf(const cv::Mat& raw_grey, PreparedFrame* frame) const;
  TrackResult TrackHalf(const cv::Mat& raw_grey, PreparedFrame* frame, TimestampNs t_ns);

  /// Forgets the keyframe, the motion prior and the online floor estimates; the next frame starts afresh.
  void Reset();

  /// Features of the last tracked frame (points_cam_mm in that frame's cam frame). On a direct frame
  /// (TrackTiming::path == kDirect) no features were detected: these are then the keyframe's features that lie in
  /// the current view, moved into the current cam frame with T_key_cur (same descriptors, positions as accurate as
  /// T_key_cur), so a LoopCloser sees the floor under the camera on every frame.
  const FrameFeatures& current_features() const;

  /// Valid-pixel mask of the rectified image (CV_8UC1, 255 = floor seen through the valid lens region).
  const cv::Mat& valid_mask() const;
  /// Content fixed in the image (FrameTrackerOptions::mask_fixed_in_image): CV_8UC1 at a quarter of the rectified
  /// size (pixel (i, j) centred on rectified pixel (4 j, 4 i)), 255 where it is left out of the alignment and
  /// the features; empty while nothing is detected yet (or the option is off, or thesis mode).
  const cv::Mat& fixed_in_image_mask() const;
  /// Floor sampling of the rectified image, mm/px (thesis mode: lambda).
  double mm_per_px() const;
  /// Rectified pixel -> floor point in the cam frame, mm (thesis mode: X = lambda (u - cx), Y = -lambda (v - cy)).
  Eigen::Vector2d RectifiedToFloor(const Eigen::Vector2d& rectified_px) const;

  const FrameTrackerOptions& options() const;
  const CameraCalibration& calibration() const;

 private:
  // TrackHalf on half, with the pyramid from prepared (PrepareHalf) or built here (prepared null).
  TrackResult TrackHalfFrame(const cv::Mat& raw_grey, const cv::Mat& half, PreparedFrame* prepared,
                             TimestampNs t_ns);
  struct Impl;
  std::unique_ptr<Impl> impl_;
};

}  // namespace optix
