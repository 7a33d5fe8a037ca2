// Calibrator, part 4: the straight-line check (thesis section 2.3.3, eq. 38).
#include "optix/calibrator.hpp"

#include "detail/calibrator_common.hpp"

#include <Eigen/Dense>
#include <opencv2/imgproc.hpp>

#include <algorithm>
#include <cmath>
#include <iomanip>
#include <sstream>

namespace optix {
namespace {

double SampleBilinear(const cv::Mat& image, double x, double y) {
  const int x0 = static_cast<int>(std::floor(x)), y0 = static_cast<int>(std::floor(y));
  if (x0 < 0 || y0 < 0 || x0 + 1 >= image.cols || y0 + 1 >= image.rows) return 0.0;
  const double fx = x - x0, fy = y - y0;
  const float* a = image.ptr<float>(y0);
  const float* b = image.ptr<float>(y0 + 1);
  return (1 - fy) * ((1 - fx) * a[x0] + fx * a[x0 + 1]) + fy * ((1 - fx) * b[x0] + fx * b[x0 + 1]);
}

// Sub-pixel points of the longest edge: Canny pixels of the largest connected edge, each moved to the peak of
// the gradient magnitude along the gradient direction (parabola through three samples).
std::vector<Eigen::Vector2d> LongestEdgePoints(const cv::Mat& grey, const LineCheckOptions& options,
                                               const FloorCamera& lens) {
  cv::Mat smoothed;
  grey.convertTo(smoothed, CV_32FC1);
  if (options.smoothing_sigma_px > 0.0) {
    cv::GaussianBlur(smoothed, smoothed, cv::Size(0, 0), options.smoothing_sigma_px);
  }
  cv::Mat gx, gy, magnitude;
  cv::Sobel(smoothed, gx, CV_32F, 1, 0, 3, 1.0 / 8.0);
  cv::Sobel(smoothed, gy, CV_32F, 0, 1, 3, 1.0 / 8.0);
  cv::magnitude(gx, gy, magnitude);
  double max_magnitude = 0.0;
  cv::minMaxLoc(magnitude, nullptr, &max_magnitude);
  if (!(max_magnitude > 1.0)) return {};

  cv::Mat smoothed8, edges;
  smoothed.convertTo(smoothed8, CV_8UC1);
  cv::Mat dx16, dy16;
  cv::Sobel(smoothed8, dx16, CV_16S, 1, 0, 3);
  cv::Sobel(smoothed8, dy16, CV_16S, 0, 1, 3);
  // Thresholds relative to the strongest edge (Sobel 3x3 is 8x the unit gradient).
  cv::Canny(dx16, dy16, edges, 0.2 * 8.0 * max_magnitude, 0.4 * 8.0 * max_magnitude, true);
  cv::Mat labels, stats, centroids;
  const int count = cv::connectedComponentsWithStats(edges, labels, stats, centroids, 8, CV_32S);
  int best = -1, best_area = 0;
  for (int label = 1; label < count; ++label) {
    if (stats.at<int>(label, cv::CC_STAT_AREA) > best_area) {
      best_area = stats.at<int>(label, cv::CC_STAT_AREA);
      best = label;
    }
  }
  std::vector<Eigen::Vector2d> points;
  if (best < 0) return points;
  const double border = options.border_px;
  for (int y = 0; y < labels.rows; ++y) {
    const int* row = labels.ptr<int>(y);
    for (int x = 0; x < labels.cols; ++x) {
      if (row[x] != best) continue;
      const Eigen::Vector2d g(gx.at<float>(y, x), gy.at<float>(y, x));
      if (!(g.norm() > 1e-6)) continue;
      const Eigen::Vector2d direction = g.normalized();
      const double m0 = magnitude.at<float>(y, x);
      const double minus = SampleBilinear(magnitude, x - direction.x(), y - direction.y());
      const double plus = SampleBilinear(magnitude, x + direction.x(), y + direction.y());
      const double curvature = minus - 2.0 * m0 + plus;
      if (!(curvature < 0.0)) continue;
      const double offset = 0.5 * (minus - plus) / curvature;
      if (std::abs(offset) > 1.0) continue;
      const Eigen::Vector2d p = Eigen::Vector2d(x, y) + offset * direction;
      if (p.x() < border || p.y() < border || p.x() > grey.cols - 1 - border || p.y() > grey.rows - 1 - border) continue;
      // Away from the invalid lens region, where the image is not the scene.
      Eigen::Vector3d ray;
      bool valid = true;
      const Eigen::Vector2d probes[5] = {p, p + Eigen::Vector2d(border, 0), p - Eigen::Vector2d(border, 0),
                                         p + Eigen::Vector2d(0, border), p - Eigen::Vector2d(0, border)};
      for (const Eigen::Vector2d& probe : probes) valid = valid && lens.PixelToRay(probe, &ray);
      if (valid) points.push_back(p);
    }
  }
  return points;
}

}  // namespace

bool LineCheckOptions::IsValid(std::string* error) const {
  auto fail = [&](const std::string& message) {
    if (error) *error = message;
    return false;
  };
  if (!(smoothing_sigma_px >= 0.0)) return fail("smoothing_sigma_px must be >= 0");
  if (!(border_px >= 1.0)) return fail("border_px must be >= 1");
  if (min_points < 3) return fail("min_points must be >= 3");
  return true;
}

double LineFitRmse(const std::vector<Eigen::Vector2d>& points) {
  if (points.size() < 2) return 0.0;
  Eigen::Vector2d mean = Eigen::Vector2d::Zero();
  for (const Eigen::Vector2d& p : points) mean += p;
  mean /= static_cast<double>(points.size());
  Eigen::Matrix2d covariance = Eigen::Matrix2d::Zero();
  for (const Eigen::Vector2d& p : points) covariance += (p - mean) * (p - mean).transpose();
  covariance /= static_cast<double>(points.size());
  // The smallest eigenvalue is the mean squared perpendicular distance to the best-fit (total least squares) line.
  const Eigen::SelfAdjointEigenSolver<Eigen::Matrix2d> solver(covariance);
  return std::sqrt(std::max(0.0, solver.eigenvalues()(0)));
}

LineCheckResult CheckStraightLines(const std::vector<CalibrationImage>& images, const CameraCalibration& camera,
                                   const LineCheckOptions& options) {
  LineCheckResult result;
  if (!detail::CheckStepInputs(options, images, camera, &result)) return result;
  const FloorCamera lens = detail::LensCamera(camera);
  std::vector<double> before, after;
  for (const CalibrationImage& image : images) {
    LineImageReport report;
    report.name = image.name;
    report.points_px = LongestEdgePoints(detail::ToGrey8(image.image), options, lens);
    report.num_points = static_cast<int>(report.points_px.size());
    if (report.num_points < options.min_points) {
      report.message = "longest edge has " + std::to_string(report.num_points) + " usable points (need " +
                       std::to_string(options.min_points) + ")";
    } else {
      std::vector<Eigen::Vector2d> ideal;
      for (const Eigen::Vector2d& p : report.points_px) {
        Eigen::Vector3d ray;
        if (lens.PixelToRay(p, &ray)) ideal.push_back((camera.camera_matrix * ray).head<2>());
      }
      report.found = true;
      report.rmse_before_px = LineFitRmse(report.points_px);
      report.rmse_after_px = LineFitRmse(ideal);
      before.push_back(report.rmse_before_px);
      after.push_back(report.rmse_after_px);
    }
    result.images.push_back(report);
  }
  if (before.empty()) {
    result.status = CalibrationStatus::kNoTargetFound;
    result.message = "no straight edge found in any of the " + std::to_string(images.size()) + " image(s)";
    return result;
  }
  detail::MeanStd(before, &result.mean_rmse_before_px, &result.std_rmse_before_px);
  detail::MeanStd(after, &result.mean_rmse_after_px, &result.std_rmse_after_px);
  result.num_used_images = static_cast<int>(before.size());
  std::ostringstream message;
  message << std::fixed << std::setprecision(3) << "line RMSE " << result.mean_rmse_before_px << " px before, "
          << result.mean_rmse_after_px << " px after undistortion (" << before.size() << " image(s))";
  result.message = message.str();
  result.status = CalibrationStatus::kOk;
  return result;
}

}  // namespace optix
