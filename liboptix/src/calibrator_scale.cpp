// Calibrator, part 2: the crash-dummy-symbol scale target (thesis section 2.2.3.2) and its refinement.
#include "optix/calibrator.hpp"

#include "detail/calibrator_common.hpp"

#include <Eigen/Dense>
#include <opencv2/imgproc.hpp>

#include <algorithm>
#include <cmath>
#include <iomanip>
#include <numeric>
#include <sstream>

namespace optix {
namespace {

std::string Format(double value, int precision = 3) {
  std::ostringstream out;
  out << std::fixed << std::setprecision(precision) << value;
  return out.str();
}

// Thesis steps 3-6 for one circle: mask, Canny, Hough lines, intersection of the two quadrant boundaries.
bool CircleCentreFromLines(const cv::Mat& grey, const cv::Vec3f& circle, const ScaleTargetOptions& options,
                           int votes, Eigen::Vector2d* centre) {
  cv::Mat mask = cv::Mat::zeros(grey.size(), CV_8UC1);
  const cv::Point c(cvRound(circle[0]), cvRound(circle[1]));
  cv::circle(mask, c, cvRound(circle[2]), cv::Scalar(255), cv::FILLED);
  cv::Mat masked = cv::Mat::zeros(grey.size(), CV_8UC1);
  grey.copyTo(masked, mask);
  // Only the circle's bounding box can hold edges: work there (same result, far less work).
  const int r = cvRound(circle[2]) + 2;
  const cv::Rect box = cv::Rect(c.x - r, c.y - r, 2 * r + 1, 2 * r + 1) & cv::Rect(0, 0, grey.cols, grey.rows);
  if (box.area() <= 0) return false;
  cv::Mat edges;
  cv::Canny(masked(box), edges, options.canny_low, options.canny_high);
  std::vector<cv::Vec3f> lines;  // (rho, theta, votes), strongest first
  cv::HoughLines(edges, lines, options.lines_rho_px, DegToRad(options.lines_theta_deg), votes);
  // The two strongest lines through the symbol (within half a radius of the circle's centre) that cross at a
  // clear angle are the quadrant boundaries; tangents of the ring do not pass near the centre.
  const Eigen::Vector2d local_centre(circle[0] - box.x, circle[1] - box.y);
  const double near_px = 0.5 * circle[2];
  int first = -1, second = -1;
  for (int i = 0; i < static_cast<int>(lines.size()); ++i) {
    const double rho = lines[i][0], theta = lines[i][1];
    const double distance = std::abs(local_centre.x() * std::cos(theta) + local_centre.y() * std::sin(theta) - rho);
    if (distance > near_px) continue;
    if (first < 0) {
      first = i;
      continue;
    }
    double difference = std::abs(theta - lines[first][1]);
    difference = std::min(difference, kPi - difference);
    if (difference > DegToRad(30.0)) {
      second = i;
      break;
    }
  }
  if (first < 0 || second < 0) return false;
  const double r1 = lines[first][0], t1 = lines[first][1], r2 = lines[second][0], t2 = lines[second][1];
  Eigen::Matrix2d A;
  A << std::cos(t1), std::sin(t1), std::cos(t2), std::sin(t2);
  const Eigen::Vector2d p = A.inverse() * Eigen::Vector2d(r1, r2);
  *centre = p + Eigen::Vector2d(box.x, box.y);
  return centre->allFinite();
}

// Bilinear sample of a CV_32FC1 image (clamped at the border).
double Sample(const cv::Mat& image, double x, double y) {
  x = std::max(0.0, std::min(x, image.cols - 1.001));
  y = std::max(0.0, std::min(y, image.rows - 1.001));
  const int x0 = static_cast<int>(x), y0 = static_cast<int>(y);
  const double fx = x - x0, fy = y - y0;
  const float* a = image.ptr<float>(y0);
  const float* b = image.ptr<float>(y0 + 1);
  return (1 - fy) * ((1 - fx) * a[x0] + fx * a[x0 + 1]) + fy * ((1 - fx) * b[x0] + fx * b[x0 + 1]);
}

// Saddle-point refinement (Lucchese & Mitra 2002): fit I(x, y) = a x^2 + b xy + c y^2 + d x + e y + f to the
// smoothed image on a grid centred on the current estimate and move to the fit's stationary point, until it
// stops moving. On the converged, centred window the point symmetry of the X junction makes the estimate
// unbiased by the window placement.
bool RefineSaddle(const cv::Mat& smoothed, int half_window, Eigen::Vector2d* centre) {
  Eigen::Vector2d estimate = *centre;
  const int n = 2 * half_window + 1;
  Eigen::MatrixXd A(n * n, 6);
  int row = 0;
  for (int dy = -half_window; dy <= half_window; ++dy) {
    for (int dx = -half_window; dx <= half_window; ++dx, ++row) {
      A.row(row) << dx * dx, dx * dy, dy * dy, dx, dy, 1.0;
    }
  }
  const Eigen::MatrixXd pseudo_inverse = (A.transpose() * A).ldlt().solve(A.transpose());
  for (int iteration = 0; iteration < 30; ++iteration) {
    Eigen::VectorXd values(n * n);
    row = 0;
    for (int dy = -half_window; dy <= half_window; ++dy) {
      for (int dx = -half_window; dx <= half_window; ++dx, ++row) {
        values(row) = Sample(smoothed, estimate.x() + dx, estimate.y() + dy);
      }
    }
    const Eigen::VectorXd q = pseudo_inverse * values;
    Eigen::Matrix2d hessian;
    hessian << 2.0 * q(0), q(1), q(1), 2.0 * q(2);
    if (!(hessian.determinant() < 0.0)) return false;  // not a saddle
    const Eigen::Vector2d step = -hessian.inverse() * Eigen::Vector2d(q(3), q(4));
    if (!step.allFinite()) return false;
    estimate += step.cwiseMax(-1.0).cwiseMin(1.0);
    if ((estimate - *centre).norm() > half_window) return false;  // wandered off the junction
    if (step.norm() < 1e-4) break;
  }
  *centre = estimate;
  return true;
}

// Orders four points by their angle about the mean (increasing atan2(v, u): one turn in image coordinates).
std::array<int, 4> AngularOrder(const std::vector<Eigen::Vector2d>& points) {
  Eigen::Vector2d mean = Eigen::Vector2d::Zero();
  for (const Eigen::Vector2d& p : points) mean += p / static_cast<double>(points.size());
  std::array<int, 4> order{0, 1, 2, 3};
  std::sort(order.begin(), order.end(), [&](int a, int b) {
    return std::atan2(points[a].y() - mean.y(), points[a].x() - mean.x()) <
           std::atan2(points[b].y() - mean.y(), points[b].x() - mean.x());
  });
  return order;
}

}  // namespace

bool ScaleTargetOptions::IsValid(std::string* error) const {
  auto fail = [&](const std::string& message) {
    if (error) *error = message;
    return false;
  };
  if (!(target_side_mm > 0.0) || !std::isfinite(target_side_mm)) return fail("target_side_mm must be > 0");
  if (!(target_thickness_mm >= 0.0)) return fail("target_thickness_mm must be >= 0");
  if (bilateral_d < 0 || !(bilateral_sigma > 0.0)) return fail("bilateral filter needs d >= 0 and sigma > 0");
  if (!(hough_dp >= 1.0) || !(hough_min_dist_px > 0.0)) return fail("Hough circles need dp >= 1 and min_dist > 0");
  if (hough_min_radius_px < 0 || hough_max_radius_px <= hough_min_radius_px)
    return fail("Hough circles need 0 <= min radius < max radius");
  if (!(hough_canny_high > 0.0) || !(hough_accumulator_threshold > 0.0))
    return fail("Hough circle thresholds must be > 0");
  if (!(canny_low >= 0.0) || !(canny_high > canny_low)) return fail("Canny needs 0 <= low < high");
  if (!(lines_rho_px > 0.0) || !(lines_theta_deg > 0.0) || lines_votes < 1) return fail("Hough lines need rho, theta, votes > 0");
  if (saddle_half_window_px < 0 || !(saddle_sigma_px >= 0.0)) return fail("saddle window and sigma must be >= 0");
  if (!(max_centre_fit_rms_px > 0.0)) return fail("max_centre_fit_rms_px must be > 0");
  if (!(max_side_ratio > 1.0)) return fail("max_side_ratio must be > 1");
  return true;
}

ScaleTargetDetection DetectScaleTarget(const cv::Mat& image, const ScaleTargetOptions& options) {
  ScaleTargetDetection detection;
  detection.centres_thesis_px.fill(Eigen::Vector2d::Zero());
  detection.centres_px.fill(Eigen::Vector2d::Zero());
  const cv::Mat grey = detail::ToGrey8(image);
  if (grey.empty()) {
    detection.message = "empty or unsupported image";
    return detection;
  }
  // Thesis step 1: bilateral filter (d = 4, sigma = 75).
  cv::Mat filtered;
  cv::bilateralFilter(grey, filtered, options.bilateral_d, options.bilateral_sigma, options.bilateral_sigma);
  // Step 2: circular Hough transform (dp = 1.9, min spacing 50 px, max radius 100 px). Steps 3-6 per circle,
  // strongest circles first; the first four that show two crossing lines are the symbols.
  // Where the thesis thresholds find fewer than four symbols (small symbols, a lens that bends the quadrant
  // boundaries), the accumulator and vote thresholds are lowered step by step; the saddle refinement and the
  // square check below make the weaker detections safe.
  std::vector<Eigen::Vector2d> centres;
  std::vector<double> radii;
  for (double relax = 1.0; relax >= 0.39 && centres.size() < 4; relax -= 0.15) {
    centres.clear();
    radii.clear();
    detection.circles.clear();
    cv::HoughCircles(filtered, detection.circles, cv::HOUGH_GRADIENT, options.hough_dp, options.hough_min_dist_px,
                     options.hough_canny_high, options.hough_accumulator_threshold * relax,
                     options.hough_min_radius_px, options.hough_max_radius_px);
    const int votes = std::max(10, static_cast<int>(std::lround(options.lines_votes * relax)));
    for (const cv::Vec3f& circle : detection.circles) {
      Eigen::Vector2d centre;
      if (!CircleCentreFromLines(grey, circle, options, votes, &centre)) continue;
      centres.push_back(centre);
      radii.push_back(circle[2]);
      if (centres.size() == 4) break;
    }
    detection.threshold_scale = relax;
  }
  if (centres.size() < 4) {
    detection.message = "found " + std::to_string(centres.size()) + " of 4 crash-dummy symbols (" +
                        std::to_string(detection.circles.size()) + " Hough circles)";
    return detection;
  }
  const std::array<int, 4> order = AngularOrder(centres);

  // Refinement: saddle point of each symbol's centre on a lightly smoothed copy of the original image.
  cv::Mat smoothed;
  grey.convertTo(smoothed, CV_32FC1);
  if (options.saddle_sigma_px > 0.0) cv::GaussianBlur(smoothed, smoothed, cv::Size(0, 0), options.saddle_sigma_px);
  for (int k = 0; k < 4; ++k) {
    const int i = order[k];
    detection.centres_thesis_px[k] = centres[i];
    detection.radii_px[k] = radii[i];
    int half = options.saddle_half_window_px;
    if (half == 0) half = std::max(3, std::min(15, static_cast<int>(0.3 * radii[i])));
    Eigen::Vector2d refined = centres[i];
    // The fit window (and the smoothing under it) must lie inside the image: clamped samples at the border
    // would pull the saddle point by pixels (a symbol cut by the image edge).
    const double margin = half + 1.0 + std::ceil(3.0 * options.saddle_sigma_px);
    auto inside = [&](const Eigen::Vector2d& p) {
      return p.x() >= margin && p.y() >= margin && p.x() <= grey.cols - 1 - margin && p.y() <= grey.rows - 1 - margin;
    };
    if (!inside(refined) || !RefineSaddle(smoothed, half, &refined) || !inside(refined)) {
      if (!inside(refined)) {
        detection.message = "symbol at (" + Format(centres[i].x(), 1) + ", " + Format(centres[i].y(), 1) +
                            ") px is too close to the image border for sub-pixel refinement: move the target "
                            "toward the image centre";
        return detection;
      }
      detection.message = "symbol at (" + Format(centres[i].x(), 1) + ", " + Format(centres[i].y(), 1) +
                          ") px has no saddle point at its centre (not a crash-dummy symbol?)";
      return detection;
    }
    detection.centres_px[k] = refined;
  }
  detection.found = true;
  return detection;
}

ScaleResult CalibrateScale(const std::vector<CalibrationImage>& images, const CameraCalibration& camera,
                           const ScaleTargetOptions& options) {
  ScaleResult result;
  if (!detail::CheckStepInputs(options, images, camera, &result)) return result;
  const FloorCamera lens = detail::LensCamera(camera);
  const double s = options.target_side_mm;
  // The square's corners in target coordinates, in the same turning sense as AngularOrder in the image (the
  // target's z axis then points away from the camera; FloorFromPlanePose fixes the sign anyway).
  const std::vector<Eigen::Vector3d> model = {{0, 0, 0}, {s, 0, 0}, {s, s, 0}, {0, s, 0}};
  const double sqrt_f = std::sqrt(camera.camera_matrix(0, 0) * camera.camera_matrix(1, 1));

  std::vector<double> distances, lambdas;
  std::vector<Eigen::Vector3d> normals;
  for (const CalibrationImage& image : images) {
    ScaleImageReport report;
    report.name = image.name;
    report.detection = DetectScaleTarget(image.image, options);
    if (report.detection.found) {
      // Thesis step 7 on undistorted centres: mean side of the square in ideal pixels -> lambda (mm / px).
      std::array<Eigen::Vector2d, 4> ideal;
      bool ok = true;
      for (int k = 0; k < 4 && ok; ++k) {
        Eigen::Vector3d ray;
        ok = lens.PixelToRay(report.detection.centres_thesis_px[k], &ray);
        ideal[k] = (camera.camera_matrix * ray).head<2>();
      }
      std::array<double, 4> sides{};
      for (int k = 0; k < 4 && ok; ++k) sides[k] = (ideal[(k + 1) % 4] - ideal[k]).norm();
      const double shortest = *std::min_element(sides.begin(), sides.end());
      const double longest = *std::max_element(sides.begin(), sides.end());
      if (!ok) {
        report.detection.found = false;
        report.detection.message = "a symbol lies outside the invertible region of the lens model";
      } else if (!(shortest > 0.0) || longest / shortest > options.max_side_ratio) {
        report.detection.found = false;
        report.detection.message = "the four symbols do not form a square (sides " + Format(shortest, 1) + ".." +
                                   Format(longest, 1) + " px)";
      } else {
        report.thesis_side_px = std::accumulate(sides.begin(), sides.end(), 0.0) / 4.0;
        report.thesis_mm_per_px = s / report.thesis_side_px;
      }
    }
    if (report.detection.found) {
      // This project: the square's pose from the four refined centres through the exact lens model.
      const std::vector<Eigen::Vector2d> pixels(report.detection.centres_px.begin(), report.detection.centres_px.end());
      Eigen::Matrix3d R;
      Eigen::Vector3d t;
      if (!detail::EstimatePlanePose(lens, model, pixels, &R, &t, &report.reprojection_rms_px)) {
        report.detection.found = false;
        report.detection.message = "pose of the target could not be computed";
      } else if (report.reprojection_rms_px > options.max_centre_fit_rms_px) {
        // Four centres of a flat square fit a plane pose to a few thousandths of a pixel; a larger residual
        // means a mis-refined centre (glare, a crease, a symbol cut off), which would tilt the floor normal.
        report.detection.found = false;
        report.detection.message = "the four centres do not fit a flat square (rms " +
                                   Format(report.reprojection_rms_px) + " px > " +
                                   Format(options.max_centre_fit_rms_px) + " px): a symbol is mis-detected";
      } else {
        detail::FloorFromPlanePose(R, t, options.target_thickness_mm, &report.floor_distance_mm,
                                   &report.floor_normal_cam);
        report.tilt_deg = detail::TiltDeg(report.floor_normal_cam);
        distances.push_back(report.floor_distance_mm);
        normals.push_back(report.floor_normal_cam);
        lambdas.push_back(report.thesis_mm_per_px);
      }
    }
    result.images.push_back(report);
  }
  if (distances.empty()) {
    result.status = CalibrationStatus::kNoTargetFound;
    result.message = "scale target found in none of the " + std::to_string(images.size()) + " images";
    if (images.size() == 1) result.message += " (" + result.images[0].detection.message + ")";
    return result;
  }
  detail::AggregateFloor(distances, normals, &result);
  detail::MeanStd(lambdas, &result.mm_per_px, &result.mm_per_px_std);
  result.thesis_floor_distance_mm = result.mm_per_px * sqrt_f;
  if (distances.size() < 3) {
    result.warnings.push_back("only " + std::to_string(distances.size()) +
                              " image(s) with the target: use 3 or more at different places in the image to get an "
                              "uncertainty");
  }
  for (const ScaleImageReport& report : result.images) {
    if (!report.detection.found) result.warnings.push_back("'" + report.name + "' skipped: " + report.detection.message);
  }
  if (result.tilt_deg > 30.0) {
    result.status = CalibrationStatus::kFailed;
    result.message = "measured camera tilt " + Format(result.tilt_deg, 1) + " deg is not a floor-facing mount";
    return result;
  }
  result.status = CalibrationStatus::kOk;
  result.message = "floor distance " + Format(result.floor_distance_mm) + " mm from " +
                   std::to_string(distances.size()) + " image(s)";
  return result;
}

}  // namespace optix
