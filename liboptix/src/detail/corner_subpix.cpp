// Sub-pixel corner refinement (corner_subpix.hpp).
//
// The iteration (Foerstner's gradient orthogonality): at a corner q, every window pixel p's image gradient g_p is
// orthogonal to p - q, so q solves sum_p w_p g_p g_p^T q = sum_p w_p g_p g_p^T p (w_p: a Gaussian window weight).
// Each step samples the window around the current estimate (bilinear), forms the 2x2 normal matrix and its right
// side from central differences and moves the estimate to the solution; it stops after max_iterations steps, at a
// step below epsilon_px, at a singular matrix or outside the image, and a corner that moved more than the window's
// half-size keeps its initial position. Every floating-point operation is cv::cornerSubPix's (OpenCV 4.6), in its
// order and precision (float samples and differences, double sums), so the results are the same bit for bit.
#include "detail/corner_subpix.hpp"

#include <opencv2/imgproc.hpp>

#include <algorithm>
#include <cfloat>
#include <cmath>
#include <stdexcept>

namespace optix::detail {

namespace {

constexpr int kMaxWindowPx = 10;
constexpr int kMaxSide = 2 * kMaxWindowPx + 3;

// The side x side bilinear window of image centred on centre into patch (row-major), as cv::getRectSubPix forms
// an 8-bit to float window away from the border: each output pixel is the x-weighted sum t of its column pair
// below and right, plus the share (1 - fx) / fx * t of the column to its left (the first column: its own
// weights). Two passes per row that the compiler vectorizes. Returns false near the border (the caller then
// uses cv::getRectSubPix, whose border rule this does not repeat).
bool SampleWindow(const cv::Mat& image, cv::Point2f centre, int side, float* patch) {
  const float left = centre.x - (side - 1) * 0.5f, top = centre.y - (side - 1) * 0.5f;
  const int u0 = cvFloor(left), v0 = cvFloor(top);
  if (u0 < 0 || u0 + side >= image.cols || v0 < 0 || v0 + side >= image.rows) return false;
  const float fx = std::max(left - u0, 0.0001f), fy = top - v0;
  const float w_right_top = fx * (1.f - fy), w_right_bottom = fx * fy;
  const float w_top = 1.f - fy, w_bottom = fy;
  const double carry = (1. - fx) / fx;
  const std::size_t step = image.step;
  const unsigned char* upper = image.ptr<unsigned char>(v0) + u0;
  float column[kMaxSide];
  for (int r = 0; r < side; ++r, upper += step, patch += side) {
    const unsigned char* lower = upper + step;
    for (int j = 0; j < side; ++j) column[j] = w_right_top * upper[j + 1] + w_right_bottom * lower[j + 1];
    patch[0] = (1 - fx) * (w_top * upper[0] + w_bottom * lower[0]) + column[0];
    for (int j = 1; j < side; ++j) patch[j] = static_cast<float>(column[j - 1] * carry) + column[j];
  }
  return true;
}

}  // namespace

void RefineCornersSubPix(const cv::Mat& image, int window_px, int max_iterations, double epsilon_px,
                         std::vector<cv::Point2f>* corners) {
  if (image.empty() || image.type() != CV_8UC1) throw std::invalid_argument("RefineCornersSubPix: CV_8UC1 image");
  if (window_px < 1 || window_px > kMaxWindowPx || max_iterations < 1 || corners == nullptr)
    throw std::invalid_argument("RefineCornersSubPix: window_px must be in 1..10, max_iterations >= 1");
  if (corners->empty()) return;
  const int half = window_px, size = 2 * half + 1, side = size + 2;  // side: the window and a 1 px rim
  const int steps = std::min(max_iterations, 100);                    // cv::cornerSubPix's cap
  const double min_step2 = std::max(epsilon_px, 0.0) * std::max(epsilon_px, 0.0);
  // Per window pixel k (row-major over size x size): the Gaussian weight exp(-x^2) exp(-y^2) of x, y = offset /
  // half (float, as cv::cornerSubPix forms it) and the offsets, as doubles.
  const int n = size * size;
  std::vector<double> table(static_cast<std::size_t>(3) * n);
  double* weight = table.data();
  double* du = weight + n;
  double* dv = du + n;
  for (int i = 0, k = 0; i < size; ++i) {
    const float y = static_cast<float>(i - half) / half;
    const float wy = std::exp(-y * y);
    for (int j = 0; j < size; ++j, ++k) {
      const float x = static_cast<float>(j - half) / half;
      weight[k] = static_cast<float>(wy * std::exp(-x * x));
      du[k] = j - half;
      dv[k] = i - half;
    }
  }
  std::vector<float> samples(static_cast<std::size_t>(side) * side);
  cv::Mat border_window;
  for (cv::Point2f& corner : *corners) {
    const cv::Point2f initial = corner;
    cv::Point2f estimate = initial;
    int step = 0;
    double step2 = 0;
    do {
      const float* window = samples.data();
      if (!SampleWindow(image, estimate, side, samples.data())) {
        cv::getRectSubPix(image, cv::Size(side, side), estimate, border_window, CV_32F);
        window = border_window.ptr<float>();
      }
      // The normal matrix and its right side from the window's central differences (float, as OpenCV forms
      // them), summed in pixel order in double.
      const float* centre = window + side + 1;  // (1, 1): the first pixel with all four neighbours
      double nuu = 0, nuv = 0, nvv = 0, ru = 0, rv = 0;
      for (int i = 0, k = 0; i < size; ++i, centre += side) {
        for (int j = 0; j < size; ++j, ++k) {
          const double g_u = centre[j + 1] - centre[j - 1], g_v = centre[j + side] - centre[j - side];
          const double w = weight[k];
          const double guu = g_u * g_u * w, guv = g_u * g_v * w, gvv = g_v * g_v * w;
          nuu += guu;
          nuv += guv;
          nvv += gvv;
          ru += guu * du[k] + guv * dv[k];
          rv += guv * du[k] + gvv * dv[k];
        }
      }
      const double det = nuu * nvv - nuv * nuv;
      if (std::fabs(det) <= DBL_EPSILON * DBL_EPSILON) break;
      const double inv = 1.0 / det;
      const cv::Point2f next(static_cast<float>(estimate.x + nvv * inv * ru - nuv * inv * rv),
                             static_cast<float>(estimate.y - nuv * inv * ru + nuu * inv * rv));
      step2 = (next.x - estimate.x) * (next.x - estimate.x) + (next.y - estimate.y) * (next.y - estimate.y);
      estimate = next;
      if (estimate.x < 0 || estimate.x >= image.cols || estimate.y < 0 || estimate.y >= image.rows) break;
    } while (++step < steps && step2 > min_step2);
    // Moved beyond the window: no corner there (an edge, a flat patch), the initial position stays.
    if (std::fabs(estimate.x - initial.x) > half || std::fabs(estimate.y - initial.y) > half) estimate = initial;
    corner = estimate;
  }
}

}  // namespace optix::detail
