// Calibrator: everything a technician measures once per camera and mount (thesis sections 2.2.3 and 2.3.3).
//
//   1. Intrinsics (thesis 2.2.3.1, Zhang 2000 through cv::calibrateCamera): K and the plumb-bob distortion from
//      checkerboard views, with per-view reprojection errors, automatic rejection of outlier views (with the
//      reason), a coverage report (the distortion model is only trustworthy where corners were seen) and the
//      invertible region of the lens model (FloorCamera::max_valid_radius).
//   2. Floor geometry from the crash-dummy-symbol scale target (thesis 2.2.3.2): the thesis pipeline with its
//      exact parameters gives lambda (mm per pixel); sub-pixel symbol centres (saddle-point refinement) and the
//      pose of the square from all four centres give floor_distance_mm and floor_normal_cam (the camera's tilt),
//      with an uncertainty over several images.
//   3. Floor geometry from a checkerboard lying on the floor: floor_distance_mm and floor_normal_cam directly.
//   4. Straight-line check (thesis 2.3.3, eq. 38): RMSE of edge points to their best-fit line before and after
//      undistortion.
//
// Frames (types.hpp): optical frame x = image u, y = image v, z = optical axis toward the floor. Expected
// failures (no board, too few views, ...) are statuses in the results; exceptions only for misuse. Nothing here
// prints.
#pragma once

#include "optix/camera.hpp"

#include <Eigen/Core>
#include <opencv2/core.hpp>

#include <array>
#include <string>
#include <vector>

namespace optix {

/// An input image and the name used in messages (usually its file name).
struct CalibrationImage {
  std::string name;
  cv::Mat image;  ///< 8-bit grey or BGR
};

enum class CalibrationStatus {
  kOk,             ///< result usable
  kInvalidInput,   ///< empty / unreadable image, mixed image sizes, bad options
  kNoTargetFound,  ///< the target was found in no image
  kTooFewViews,    ///< fewer usable views than required (after outlier rejection)
  kFailed,         ///< the estimation ran but the result is not trustworthy (message says why)
};

/// "ok", "invalid input", "no target found", "too few views", "failed".
const char* CalibrationStatusName(CalibrationStatus status);

// ---------------------------------------------------------------------------------------------------------------
// Checkerboard detection
// ---------------------------------------------------------------------------------------------------------------

struct ChessboardDetectionOptions {
  int cols = 0;  ///< inner corners along a row (> 1)
  int rows = 0;  ///< inner corners along a column (> 1)
  /// Try cv::findChessboardCornersSB first (robust to blur, sub-pixel by itself); fall back to the classic
  /// cv::findChessboardCorners + cornerSubPix when it fails.
  bool use_sector_based = true;
  bool use_classic_fallback = true;
  /// Half window of the final cornerSubPix (both detectors), px; 0 = from the corner spacing (a fifth, 2..7;
  /// larger windows are biased by perspective and lens curvature).
  int subpix_half_window_px = 0;

  bool IsValid(std::string* error) const;
};

struct ChessboardDetection {
  bool found = false;
  std::string detector;                 ///< "sector-based" or "classic" (empty when not found)
  std::vector<cv::Point2f> corners_px;  ///< cols * rows corners, row by row, sub-pixel (distorted image)
};

/// Finds the inner corners of a cols x rows checkerboard. image: 8-bit grey or BGR.
ChessboardDetection DetectChessboard(const cv::Mat& image, const ChessboardDetectionOptions& options);

// ---------------------------------------------------------------------------------------------------------------
// 1. Intrinsics
// ---------------------------------------------------------------------------------------------------------------

struct IntrinsicsOptions {
  ChessboardDetectionOptions detection;
  double square_mm = 0.0;  ///< checkerboard square side, mm (> 0); sets the unit of the poses only
  /// Distortion coefficients estimated: 4 (k1 k2 p1 p2), 5 (+ k3, thesis eq. 11-15) or 8 (rational model).
  int num_distortion_coefficients = 5;
  /// Views needed after outlier rejection (Zhang needs >= 3; more views constrain distortion better).
  int min_views = 6;
  /// A view is rejected when its RMS reprojection error exceeds max(outlier_abs_px, outlier_factor * median of
  /// the views' RMS). Rejection is iterative (worst view first, then recalibrate).
  double outlier_factor = 3.0;
  double outlier_abs_px = 0.5;
  /// The final RMS above which the calibration is refused (status kFailed), px.
  double max_rms_px = 1.0;
  /// Coverage grid over the image for the report (cells across and down).
  int coverage_cols = 8;
  int coverage_rows = 6;
  /// A warning (not a refusal) when the one-sigma standard deviation of cx or cy exceeds this, px: the views do
  /// not pin the principal point. Zhang's method needs close views (board filling most of the image, tilted) for
  /// that; with distant views only, cx/cy are uncertain by ~0.5 px even when the RMS is small.
  double max_principal_point_std_px = 0.25;
  /// A view whose inner corners span at least this fraction of the image width or height counts as "close" (a
  /// 9x6 board of 10x7 squares filling 80 % of the image width spans about 55 % with its inner corners).
  double close_view_fraction = 0.5;

  bool IsValid(std::string* error) const;
};

struct ViewReport {
  std::string name;
  bool found = false;       ///< board detected
  std::string detector;     ///< which detector found it
  bool used = false;        ///< in the final calibration
  double rms_px = -1.0;     ///< RMS reprojection error in the final (or rejecting) calibration; -1 if none
  std::string reason;       ///< why it is not used (empty when used)
  /// Angle between the board normal and the optical axis, degrees (used views; -1 otherwise).
  double board_tilt_deg = -1.0;
  /// Larger of the corners' bounding-box width / image width and height / image height (found views).
  double span_fraction = 0.0;
  std::vector<cv::Point2f> corners_px;
};

struct CoverageReport {
  int cols = 0, rows = 0;
  std::vector<int> corners_per_cell;  ///< row-major cols * rows counts of corners of the used views
  double covered_fraction = 0.0;      ///< fraction of cells with at least one corner
  /// Largest ideal normalized radius (undistorted x/z, y/z) of a used corner: the distortion model is
  /// supported by data only inside it.
  double max_corner_radius = 0.0;
  /// Largest normalized radius of the image (its farthest corner pixel), for comparison.
  double image_radius = 0.0;
  /// Used views whose corners span at least IntrinsicsOptions::close_view_fraction of the image, and used views
  /// with the board tilted by 20 degrees or more.
  int num_close_views = 0;
  int num_tilted_views = 0;
};

struct IntrinsicsResult {
  CalibrationStatus status = CalibrationStatus::kFailed;
  std::string message;                   ///< one line; the reason when status != kOk
  std::vector<std::string> warnings;     ///< non-fatal issues (poor coverage, model not invertible in the image)
  /// K, distortion, image size, avg_reprojection_error_px. floor_distance_mm is left at 0 (unknown here).
  CameraCalibration calibration;
  double rms_px = -1.0;                  ///< overall RMS reprojection error of the used views
  std::vector<ViewReport> views;         ///< one per input image, input order
  int num_used_views = 0;
  CoverageReport coverage;
  /// FloorCamera::max_valid_radius of the result (ideal normalized radius where the model stops being invertible;
  /// infinity when it never does) and whether every image pixel lies inside it.
  double max_valid_radius = 0.0;
  bool whole_image_valid = false;
  /// One-sigma standard deviations from cv::calibrateCameraExtended (the covariance of the fit scaled by the
  /// residual variance): fx, fy, cx, cy, then one per distortion coefficient (k1, k2, p1, p2[, k3[, k4, k5, k6]]).
  std::vector<double> std_dev;
  /// False when std_dev of cx or cy exceeds IntrinsicsOptions::max_principal_point_std_px (a warning says why).
  bool principal_point_constrained = false;

  bool ok() const { return status == CalibrationStatus::kOk; }
};

/// Names of the entries of IntrinsicsResult::std_dev for a model with num_distortion_coefficients (4, 5 or 8):
/// "fx", "fy", "cx", "cy", "k1", "k2", "p1", "p2", "k3", "k4", "k5", "k6".
std::vector<std::string> IntrinsicsParameterNames(int num_distortion_coefficients);

/// Calibrates K and distortion from checkerboard images (thesis section 2.2.3.1).
IntrinsicsResult CalibrateIntrinsics(const std::vector<CalibrationImage>& images, const IntrinsicsOptions& options);

// ---------------------------------------------------------------------------------------------------------------
// 2. Scale target (crash-dummy symbols)
// ---------------------------------------------------------------------------------------------------------------

/// The thesis pipeline's parameters (section 2.2.3.2) and those of the refinement that follows it.
struct ScaleTargetOptions {
  double target_side_mm = 0.0;      ///< distance between adjacent symbol centres, measured with calipers (> 0)
  double target_thickness_mm = 0.0; ///< thickness of the target sheet (its face is this far above the floor)
  // Thesis step 1: bilateral filter.
  int bilateral_d = 4;
  double bilateral_sigma = 75.0;    ///< sigma colour and sigma space
  // Thesis step 2: circular Hough transform.
  double hough_dp = 1.9;
  double hough_min_dist_px = 50.0;
  int hough_max_radius_px = 100;
  int hough_min_radius_px = 0;
  double hough_canny_high = 100.0;         ///< OpenCV's default (the thesis leaves it at the default)
  double hough_accumulator_threshold = 100.0; ///< OpenCV's default
  // Thesis step 5: Canny and linear Hough inside each circle.
  double canny_low = 5.0;
  double canny_high = 200.0;
  double lines_rho_px = 1.0;
  double lines_theta_deg = 1.0;
  int lines_votes = 65;
  // Refinement (this project): saddle-point centres and the pose of the square.
  /// Half size of the window of the quadratic saddle fit, px; 0 = 0.3 * the detected circle radius (3..15).
  int saddle_half_window_px = 0;
  /// Gaussian pre-smoothing of the saddle fit, px.
  double saddle_sigma_px = 1.0;
  /// A detection is rejected when its four sides differ by more than this ratio (longest / shortest, on the
  /// undistorted centres) - the target is a square.
  double max_side_ratio = 1.25;
  /// An image is rejected when its four refined centres fit the pose of a flat square worse than this (RMS, px):
  /// a mis-refined centre would tilt the measured floor normal.
  double max_centre_fit_rms_px = 0.1;

  bool IsValid(std::string* error) const;
};

struct ScaleTargetDetection {
  bool found = false;
  std::string message;                             ///< why not, when !found
  std::vector<cv::Vec3f> circles;                  ///< all Hough circles (x, y, r) px
  /// The four symbol centres counter-clockwise in the image (as seen), from the thesis line intersections.
  std::array<Eigen::Vector2d, 4> centres_thesis_px;
  /// The same centres after saddle-point refinement (distorted image pixels).
  std::array<Eigen::Vector2d, 4> centres_px;
  /// Radius of each symbol's Hough circle, px.
  std::array<double, 4> radii_px{};
  /// 1 when the thesis thresholds (Hough accumulator, line votes) found the four symbols; smaller when they had
  /// to be lowered (by this factor) to find them.
  double threshold_scale = 1.0;
};

/// Thesis steps 1-6 on one image, then the saddle-point refinement of each centre. image: 8-bit grey or BGR.
ScaleTargetDetection DetectScaleTarget(const cv::Mat& image, const ScaleTargetOptions& options);

struct ScaleImageReport {
  std::string name;
  ScaleTargetDetection detection;
  /// Thesis result: mean side of the square on the undistorted thesis centres, px, and lambda = side_mm / that.
  double thesis_side_px = 0.0;
  double thesis_mm_per_px = 0.0;
  /// This project's result from the refined centres: pose of the square -> floor plane.
  double floor_distance_mm = 0.0;
  Eigen::Vector3d floor_normal_cam = Eigen::Vector3d(0, 0, 1);
  double tilt_deg = 0.0;
  double reprojection_rms_px = 0.0;  ///< of the four centres under the fitted pose
};

struct FloorGeometryResult {
  CalibrationStatus status = CalibrationStatus::kFailed;
  std::string message;
  std::vector<std::string> warnings;
  /// Mean over the images (normal: normalized mean).
  double floor_distance_mm = 0.0;
  Eigen::Vector3d floor_normal_cam = Eigen::Vector3d(0, 0, 1);
  double tilt_deg = 0.0;  ///< angle between the optical axis and the floor normal
  /// Sample standard deviation of the distance over the images (0 with one image) and the standard error of the
  /// mean distance (std / sqrt(n)).
  double floor_distance_std_mm = 0.0;
  double floor_distance_uncertainty_mm = 0.0;
  /// RMS angle of the per-image normals about their mean, degrees (0 with one image).
  double tilt_std_deg = 0.0;
  /// Lambda: the thesis's mm per pixel (scale target) or floor_distance / sqrt(fx fy) (checkerboard), and its std.
  double mm_per_px = 0.0;
  double mm_per_px_std = 0.0;
  /// The floor distance implied by the thesis lambda alone (lambda * sqrt(fx fy)), for comparison.
  double thesis_floor_distance_mm = 0.0;
  int num_used_images = 0;

  bool ok() const { return status == CalibrationStatus::kOk; }
};

struct ScaleResult : FloorGeometryResult {
  std::vector<ScaleImageReport> images;  ///< one per input image
};

/// Measures the floor plane from images of the scale target lying on the floor, given the intrinsics in
/// `camera` (its floor fields are ignored). Images where the target is not found are reported and skipped.
ScaleResult CalibrateScale(const std::vector<CalibrationImage>& images, const CameraCalibration& camera,
                           const ScaleTargetOptions& options);

// ---------------------------------------------------------------------------------------------------------------
// 3. Floor checkerboard
// ---------------------------------------------------------------------------------------------------------------

struct FloorBoardOptions {
  ChessboardDetectionOptions detection;
  double square_mm = 0.0;          ///< > 0
  double board_thickness_mm = 0.0; ///< the board's face is this far above the floor

  bool IsValid(std::string* error) const;
};

struct FloorBoardImageReport {
  std::string name;
  bool found = false;
  std::string detector;
  double floor_distance_mm = 0.0;
  Eigen::Vector3d floor_normal_cam = Eigen::Vector3d(0, 0, 1);
  double tilt_deg = 0.0;
  double reprojection_rms_px = 0.0;
};

struct FloorBoardResult : FloorGeometryResult {
  std::vector<FloorBoardImageReport> images;
};

/// Floor distance and tilt from a checkerboard lying flat on the floor (one or more images).
FloorBoardResult CalibrateFloorBoard(const std::vector<CalibrationImage>& images, const CameraCalibration& camera,
                                     const FloorBoardOptions& options);

// ---------------------------------------------------------------------------------------------------------------
// 4. Straight-line check
// ---------------------------------------------------------------------------------------------------------------

struct LineCheckOptions {
  /// Gaussian smoothing before the gradient, px.
  double smoothing_sigma_px = 1.0;
  /// Edge points closer than this to the image border or to the invalid lens region are ignored, px.
  double border_px = 6.0;
  /// Fewest points on the longest edge for an image to count.
  int min_points = 60;

  bool IsValid(std::string* error) const;
};

struct LineImageReport {
  std::string name;
  bool found = false;
  std::string message;
  int num_points = 0;
  /// Thesis eq. 38 with the perpendicular distance to the total-least-squares line (orientation independent).
  double rmse_before_px = 0.0;  ///< on the raw (distorted) image
  double rmse_after_px = 0.0;   ///< after undistortion (pixels of the ideal pinhole camera K)
  std::vector<Eigen::Vector2d> points_px;  ///< sub-pixel edge points used (distorted image)
};

struct LineCheckResult {
  CalibrationStatus status = CalibrationStatus::kFailed;
  std::string message;
  std::vector<LineImageReport> images;
  double mean_rmse_before_px = 0.0, std_rmse_before_px = 0.0;
  double mean_rmse_after_px = 0.0, std_rmse_after_px = 0.0;
  int num_used_images = 0;

  bool ok() const { return status == CalibrationStatus::kOk; }
};

/// Measures how straight the longest edge in each image is before and after undistortion (thesis eq. 38).
LineCheckResult CheckStraightLines(const std::vector<CalibrationImage>& images, const CameraCalibration& camera,
                                   const LineCheckOptions& options);

/// Root mean square perpendicular distance of points to their total-least-squares line (thesis eq. 38).
/// Precondition: >= 2 points.
double LineFitRmse(const std::vector<Eigen::Vector2d>& points);

}  // namespace optix
