// Calibrator, part 1: checkerboard detection and intrinsic calibration (thesis section 2.2.3.1, Zhang 2000).
#include "optix/calibrator.hpp"

#include "detail/calibrator_common.hpp"

#include <opencv2/calib3d.hpp>
#include <opencv2/imgproc.hpp>

#include <algorithm>
#include <cfloat>
#include <cmath>
#include <iomanip>
#include <limits>
#include <sstream>

namespace optix {
namespace {

std::string Format(double value, int precision = 3) {
  std::ostringstream out;
  out << std::fixed << std::setprecision(precision) << value;
  return out.str();
}

// Smallest distance between row/column neighbours: the corner spacing in pixels.
double MinCornerSpacing(const std::vector<cv::Point2f>& corners, int cols, int rows) {
  double spacing = std::numeric_limits<double>::infinity();
  for (int j = 0; j < rows; ++j) {
    for (int i = 0; i < cols; ++i) {
      const cv::Point2f& p = corners[j * cols + i];
      if (i + 1 < cols) spacing = std::min(spacing, cv::norm(p - corners[j * cols + i + 1]));
      if (j + 1 < rows) spacing = std::min(spacing, cv::norm(p - corners[(j + 1) * cols + i]));
    }
  }
  return spacing;
}

struct CalibrationRun {
  double rms_px = 0.0;
  cv::Mat K, D, std_dev;
  std::vector<double> view_rms;  // per used view
  std::vector<cv::Mat> rvecs, tvecs;
};

bool RunCalibration(const std::vector<std::vector<cv::Point3f>>& object, const std::vector<std::vector<cv::Point2f>>& image,
                    const cv::Size& size, const IntrinsicsOptions& options, CalibrationRun* run, std::string* error) {
  int flags = 0;
  if (options.num_distortion_coefficients == 4) flags |= cv::CALIB_FIX_K3;
  if (options.num_distortion_coefficients == 8) flags |= cv::CALIB_RATIONAL_MODEL;
  cv::Mat std_extrinsics, per_view;
  try {
    run->rms_px = cv::calibrateCamera(object, image, size, run->K, run->D, run->rvecs, run->tvecs, run->std_dev,
                                      std_extrinsics, per_view, flags,
                                      cv::TermCriteria(cv::TermCriteria::COUNT + cv::TermCriteria::EPS, 100, DBL_EPSILON));
  } catch (const cv::Exception& e) {
    *error = std::string("cv::calibrateCamera failed: ") + e.what();
    return false;
  }
  run->view_rms.assign(per_view.begin<double>(), per_view.end<double>());
  if (!std::isfinite(run->rms_px) || !cv::checkRange(run->K) || !cv::checkRange(run->D)) {
    *error = "cv::calibrateCamera returned non-finite values";
    return false;
  }
  return true;
}

double Median(std::vector<double> values) {
  std::sort(values.begin(), values.end());
  const size_t n = values.size();
  return n % 2 ? values[n / 2] : 0.5 * (values[n / 2 - 1] + values[n / 2]);
}

}  // namespace

bool ChessboardDetectionOptions::IsValid(std::string* error) const {
  auto fail = [&](const std::string& message) {
    if (error) *error = message;
    return false;
  };
  if (cols < 2 || rows < 2) return fail("board must have at least 2x2 inner corners (COLSxROWS counts inner corners)");
  if (!use_sector_based && !use_classic_fallback) return fail("enable at least one checkerboard detector");
  if (subpix_half_window_px < 0) return fail("subpix_half_window_px must be >= 0");
  return true;
}

bool IntrinsicsOptions::IsValid(std::string* error) const {
  auto fail = [&](const std::string& message) {
    if (error) *error = message;
    return false;
  };
  if (!detection.IsValid(error)) return false;
  if (!(square_mm > 0.0) || !std::isfinite(square_mm)) return fail("square_mm must be > 0");
  if (num_distortion_coefficients != 4 && num_distortion_coefficients != 5 && num_distortion_coefficients != 8)
    return fail("num_distortion_coefficients must be 4, 5 or 8");
  if (min_views < 3) return fail("min_views must be >= 3 (Zhang's method needs three views)");
  if (!(outlier_factor > 1.0)) return fail("outlier_factor must be > 1");
  if (!(outlier_abs_px > 0.0)) return fail("outlier_abs_px must be > 0");
  if (!(max_rms_px > 0.0)) return fail("max_rms_px must be > 0");
  if (coverage_cols < 1 || coverage_rows < 1) return fail("coverage grid must be at least 1x1");
  if (!(max_principal_point_std_px > 0.0)) return fail("max_principal_point_std_px must be > 0");
  if (!(close_view_fraction > 0.0 && close_view_fraction <= 1.0)) return fail("close_view_fraction must be in (0, 1]");
  return true;
}

std::vector<std::string> IntrinsicsParameterNames(int num_distortion_coefficients) {
  static const char* const kNames[] = {"fx", "fy", "cx", "cy", "k1", "k2", "p1", "p2", "k3", "k4", "k5", "k6"};
  const int n = 4 + std::max(0, std::min(8, num_distortion_coefficients));
  return std::vector<std::string>(kNames, kNames + n);
}

ChessboardDetection DetectChessboard(const cv::Mat& image, const ChessboardDetectionOptions& options) {
  ChessboardDetection detection;
  const cv::Mat grey = detail::ToGrey8(image);
  if (grey.empty() || !options.IsValid(nullptr)) return detection;
  const cv::Size pattern(options.cols, options.rows);
  std::vector<cv::Point2f> corners;
  // Both detectors end with cornerSubPix: on rendered boards with known truth it halves the sector-based
  // detector's own corner error (0.1 -> 0.05 px).
  auto refine = [&](std::vector<cv::Point2f>* points) {
    int half = options.subpix_half_window_px;
    if (half == 0) {
      half = static_cast<int>(MinCornerSpacing(*points, options.cols, options.rows) / 5.0);
      half = std::max(2, std::min(7, half));
    }
    cv::cornerSubPix(grey, *points, cv::Size(half, half), cv::Size(-1, -1),
                     cv::TermCriteria(cv::TermCriteria::COUNT + cv::TermCriteria::EPS, 50, 1e-3));
  };
  const size_t expected = static_cast<size_t>(options.cols) * options.rows;
  if (options.use_sector_based) {
    // Sector-based detector (Duda & Frese 2018): robust to blur, noise and low contrast.
    if (cv::findChessboardCornersSB(grey, pattern, corners, cv::CALIB_CB_NORMALIZE_IMAGE) && corners.size() == expected) {
      refine(&corners);
      detection.found = true;
      detection.detector = "sector-based";
      detection.corners_px = corners;
      return detection;
    }
  }
  if (options.use_classic_fallback) {
    corners.clear();
    if (cv::findChessboardCorners(grey, pattern, corners, cv::CALIB_CB_ADAPTIVE_THRESH | cv::CALIB_CB_NORMALIZE_IMAGE) &&
        corners.size() == expected) {
      refine(&corners);
      detection.found = true;
      detection.detector = "classic";
      detection.corners_px = corners;
    }
  }
  return detection;
}

IntrinsicsResult CalibrateIntrinsics(const std::vector<CalibrationImage>& images, const IntrinsicsOptions& options) {
  IntrinsicsResult result;
  std::string error;
  if (!options.IsValid(&error)) {
    result.status = CalibrationStatus::kInvalidInput;
    result.message = "invalid options: " + error;
    return result;
  }
  if (images.empty()) {
    result.status = CalibrationStatus::kInvalidInput;
    result.message = "no images given";
    return result;
  }
  cv::Size size;
  if (!detail::CheckImages(images, &size, &result.message)) {
    result.status = CalibrationStatus::kInvalidInput;
    return result;
  }

  // Detection.
  const int cols = options.detection.cols, rows = options.detection.rows;
  std::vector<cv::Point3f> board;
  for (int j = 0; j < rows; ++j) {
    for (int i = 0; i < cols; ++i) {
      board.emplace_back(static_cast<float>(i * options.square_mm), static_cast<float>(j * options.square_mm), 0.f);
    }
  }
  int found = 0;
  for (const CalibrationImage& image : images) {
    ViewReport view;
    view.name = image.name;
    const ChessboardDetection detection = DetectChessboard(image.image, options.detection);
    view.found = detection.found;
    view.detector = detection.detector;
    view.corners_px = detection.corners_px;
    if (view.found) {
      float min_x = FLT_MAX, min_y = FLT_MAX, max_x = -FLT_MAX, max_y = -FLT_MAX;
      for (const cv::Point2f& p : view.corners_px) {
        min_x = std::min(min_x, p.x);
        max_x = std::max(max_x, p.x);
        min_y = std::min(min_y, p.y);
        max_y = std::max(max_y, p.y);
      }
      view.span_fraction = std::max((max_x - min_x) / image.image.cols, (max_y - min_y) / image.image.rows);
    }
    if (!view.found) view.reason = "no " + std::to_string(cols) + "x" + std::to_string(rows) + " checkerboard found";
    found += view.found ? 1 : 0;
    result.views.push_back(view);
  }
  const std::string board_name = std::to_string(cols) + "x" + std::to_string(rows);
  if (found == 0) {
    result.status = CalibrationStatus::kNoTargetFound;
    result.message = "no " + board_name + " checkerboard found in any of the " + std::to_string(images.size()) +
                     " images (the board size counts inner corners: a board of 10x7 squares is 9x6)";
    return result;
  }
  if (found < options.min_views) {
    result.status = CalibrationStatus::kTooFewViews;
    result.message = "checkerboard found in only " + std::to_string(found) + " of " + std::to_string(images.size()) +
                     " images; need at least " + std::to_string(options.min_views);
    return result;
  }

  // Calibration with iterative rejection of the worst view.
  std::vector<int> used;  // indices into result.views
  for (size_t i = 0; i < result.views.size(); ++i) {
    if (result.views[i].found) used.push_back(static_cast<int>(i));
  }
  CalibrationRun run;
  for (;;) {
    std::vector<std::vector<cv::Point3f>> object(used.size(), board);
    std::vector<std::vector<cv::Point2f>> pixels;
    for (int index : used) pixels.push_back(result.views[index].corners_px);
    if (!RunCalibration(object, pixels, size, options, &run, &error)) {
      result.status = CalibrationStatus::kFailed;
      result.message = error;
      return result;
    }
    const double median = Median(run.view_rms);
    const double threshold = std::max(options.outlier_abs_px, options.outlier_factor * median);
    const auto worst = std::max_element(run.view_rms.begin(), run.view_rms.end());
    if (*worst <= threshold) break;
    if (static_cast<int>(used.size()) <= options.min_views) {
      result.warnings.push_back("view '" + result.views[used[worst - run.view_rms.begin()]].name +
                                "' has RMS " + Format(*worst) + " px (above the outlier threshold " +
                                Format(threshold) + " px) but is kept: no more views to spare");
      break;
    }
    ViewReport& view = result.views[used[worst - run.view_rms.begin()]];
    view.rms_px = *worst;
    view.reason = "outlier: RMS reprojection error " + Format(*worst) + " px > threshold " + Format(threshold) +
                  " px (" + Format(options.outlier_factor, 1) + " x median " + Format(median) +
                  " px); the board moved, bent or was mis-detected";
    used.erase(used.begin() + (worst - run.view_rms.begin()));
  }
  for (size_t k = 0; k < used.size(); ++k) {
    ViewReport& view = result.views[used[k]];
    view.used = true;
    view.rms_px = run.view_rms[k];
    cv::Matx33d rotation;
    cv::Rodrigues(run.rvecs[k], rotation);
    view.board_tilt_deg = RadToDeg(std::acos(std::min(1.0, std::abs(rotation(2, 2)))));
  }
  result.num_used_views = static_cast<int>(used.size());
  result.rms_px = run.rms_px;

  CameraCalibration& calibration = result.calibration;
  calibration.image_width = size.width;
  calibration.image_height = size.height;
  for (int r = 0; r < 3; ++r) {
    for (int c = 0; c < 3; ++c) calibration.camera_matrix(r, c) = run.K.at<double>(r, c);
  }
  calibration.camera_matrix(1, 0) = calibration.camera_matrix(2, 0) = calibration.camera_matrix(2, 1) = 0.0;
  calibration.camera_matrix(2, 2) = 1.0;
  const int num_coefficients = options.num_distortion_coefficients;
  calibration.distortion_coefficients.assign(run.D.begin<double>(), run.D.begin<double>() + num_coefficients);
  calibration.avg_reprojection_error_px = run.rms_px;
  calibration.floor_distance_mm = 0.0;
  const int num_std = std::min(static_cast<int>(run.std_dev.total()), 4 + num_coefficients);
  result.std_dev.assign(run.std_dev.begin<double>(), run.std_dev.begin<double>() + num_std);

  if (!detail::CheckIntrinsics(calibration, &error)) {
    result.status = CalibrationStatus::kFailed;
    result.message = "calibration produced unusable intrinsics: " + error;
    return result;
  }
  const FloorCamera lens = detail::LensCamera(calibration);

  // Rejected views: their error under the final calibration (pose from the final intrinsics).
  for (ViewReport& view : result.views) {
    if (!view.found || view.used) continue;
    cv::Mat rvec, tvec;
    std::vector<cv::Point2f> projected;
    if (cv::solvePnP(board, view.corners_px, run.K, run.D, rvec, tvec)) {
      cv::projectPoints(board, rvec, tvec, run.K, run.D, projected);
      double sum_sq = 0.0;
      for (size_t i = 0; i < projected.size(); ++i) {
        const cv::Point2f d = projected[i] - view.corners_px[i];
        sum_sq += d.dot(d);
      }
      view.rms_px = std::sqrt(sum_sq / projected.size());
    }
  }

  // Coverage and the valid region.
  CoverageReport& coverage = result.coverage;
  coverage.cols = options.coverage_cols;
  coverage.rows = options.coverage_rows;
  coverage.corners_per_cell.assign(static_cast<size_t>(coverage.cols) * coverage.rows, 0);
  for (const ViewReport& view : result.views) {
    if (!view.used) continue;
    for (const cv::Point2f& p : view.corners_px) {
      const int cx = std::min(coverage.cols - 1, std::max(0, static_cast<int>(p.x * coverage.cols / size.width)));
      const int cy = std::min(coverage.rows - 1, std::max(0, static_cast<int>(p.y * coverage.rows / size.height)));
      ++coverage.corners_per_cell[static_cast<size_t>(cy) * coverage.cols + cx];
      Eigen::Vector3d ray;
      if (lens.PixelToRay(Eigen::Vector2d(p.x, p.y), &ray)) {
        coverage.max_corner_radius = std::max(coverage.max_corner_radius, ray.head<2>().norm());
      }
    }
  }
  for (const ViewReport& view : result.views) {
    if (!view.used) continue;
    if (view.span_fraction >= options.close_view_fraction) ++coverage.num_close_views;
    if (view.board_tilt_deg >= 20.0) ++coverage.num_tilted_views;
  }
  const int covered = static_cast<int>(std::count_if(coverage.corners_per_cell.begin(), coverage.corners_per_cell.end(),
                                                     [](int n) { return n > 0; }));
  coverage.covered_fraction = static_cast<double>(covered) / coverage.corners_per_cell.size();

  result.max_valid_radius = lens.max_valid_radius();
  result.whole_image_valid = true;
  const double w = size.width - 1.0, h = size.height - 1.0;
  for (int k = 0; k <= 200; ++k) {  // the image border: where the model fails first for barrel lenses
    const double f = k / 200.0;
    for (const Eigen::Vector2d& pixel : {Eigen::Vector2d(f * w, 0.0), Eigen::Vector2d(f * w, h),
                                         Eigen::Vector2d(0.0, f * h), Eigen::Vector2d(w, f * h)}) {
      Eigen::Vector3d ray;
      if (lens.PixelToRay(pixel, &ray)) {
        coverage.image_radius = std::max(coverage.image_radius, ray.head<2>().norm());
      } else {
        result.whole_image_valid = false;
      }
    }
  }
  if (!result.whole_image_valid) {
    result.warnings.push_back("the lens model is not invertible beyond normalized radius " +
                              Format(result.max_valid_radius) + ": the outer parts of the image will be masked");
  }
  if (coverage.covered_fraction < 0.6) {
    result.warnings.push_back("corners cover only " + Format(100.0 * coverage.covered_fraction, 0) +
                              " % of the image grid: add views with the board near the image edges and corners");
  }
  if (coverage.max_corner_radius < 0.85 * coverage.image_radius) {
    result.warnings.push_back("corners reach normalized radius " + Format(coverage.max_corner_radius) +
                              " of the image's " + Format(coverage.image_radius) +
                              ": the distortion beyond is extrapolated");
  }

  // The principal point is the parameter Zhang's method pins worst: its one-sigma uncertainty (from the
  // covariance of the fit) tells whether the view set constrains it, independent of how small the RMS is.
  const double std_cx = result.std_dev.size() > 3 ? result.std_dev[2] : 0.0;
  const double std_cy = result.std_dev.size() > 3 ? result.std_dev[3] : 0.0;
  result.principal_point_constrained = result.std_dev.size() > 3 && std_cx <= options.max_principal_point_std_px &&
                                       std_cy <= options.max_principal_point_std_px;
  if (!result.principal_point_constrained) {
    result.warnings.push_back(
        "the views do not pin the principal point (std cx " + Format(std_cx) + " px, cy " + Format(std_cy) +
        " px > " + Format(options.max_principal_point_std_px, 2) + " px; " + std::to_string(coverage.num_close_views) +
        " close views): add views with the board so close that it fills most of the image (its inner corners spanning "
        "at least " + Format(100.0 * options.close_view_fraction, 0) +
        " % of it), tilted 15-45 degrees in different directions");
  }
  // k3 (and the rational terms) are only determined by corners far from the centre; an insignificant k3 is
  // extrapolated, not measured.
  if (num_coefficients >= 5 && result.std_dev.size() > 8) {
    const double k3 = calibration.distortion_coefficients[4], std_k3 = result.std_dev[8];
    if (std_k3 > std::abs(k3)) {
      result.warnings.push_back("k3 = " + Format(k3, 4) + " +- " + Format(std_k3, 4) +
                                " is not determined by these views (corners reach normalized radius " +
                                Format(coverage.max_corner_radius) + " of " + Format(coverage.image_radius) +
                                "): use --model 4, or add views with corners near the image corners");
    }
  }

  if (run.rms_px > options.max_rms_px) {
    result.status = CalibrationStatus::kFailed;
    result.message = "RMS reprojection error " + Format(run.rms_px) + " px exceeds " + Format(options.max_rms_px) +
                     " px: the views disagree (a focus or zoom change between images, a bent board, or mis-detected corners)";
    return result;
  }
  result.status = CalibrationStatus::kOk;
  result.message = "calibrated from " + std::to_string(result.num_used_views) + " of " +
                   std::to_string(images.size()) + " views, RMS " + Format(run.rms_px) + " px";
  return result;
}

}  // namespace optix
