// Binomial 5-tap smoothing of an 8-bit image: the prefilter of Rectifier::RectifyHalf and of the warp checks.
#pragma once

#include <opencv2/core.hpp>

namespace optix::detail {

/// Binomial [1 4 6 4 1] / 16 smoothing per axis (about a Gaussian of sigma 1 px) of a CV_8UC1 image into *dst
/// (CV_8UC1, same size), border replicated, rounded to the nearest grey level. tmp: CV_16UC1 scratch of the image
/// size; both are reallocated only when the size changes. The interior loops carry no clamps, so the compiler
/// vectorizes them.
void Binomial5(const cv::Mat& src, cv::Mat* dst, cv::Mat* tmp);

}  // namespace optix::detail
