// Sub-pixel refinement of corner keypoints: the gradient-orthogonality iteration of cv::cornerSubPix, with its
// per-iteration window sampling done in place (no cv::getRectSubPix call, no Mat per iteration). The feature
// extractor's refinement (features.cpp), which was a quarter of a relocalization frame's instructions at 1288x964.
#pragma once

#include <opencv2/core.hpp>

#include <vector>

namespace optix::detail {

/// Refines corners (px, in place) on a CV_8UC1 image exactly as
/// cv::cornerSubPix(image, corners, Size(window_px, window_px), Size(-1, -1),
///                  TermCriteria(COUNT | EPS, max_iterations, epsilon_px))
/// does (OpenCV 4.6): every result bit for bit the same (the same float / double operations in the same order;
/// tests/test_corner_subpix compares the two). A window that reaches the image border is sampled by
/// cv::getRectSubPix itself. Preconditions: window_px in 1..10, max_iterations >= 1, corners inside the image.
void RefineCornersSubPix(const cv::Mat& image, int window_px, int max_iterations, double epsilon_px,
                         std::vector<cv::Point2f>* corners);

}  // namespace optix::detail
