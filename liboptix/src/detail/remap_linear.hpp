// Bilinear remap of an 8-bit grey image through OpenCV's fixed-point maps: the per-frame rectification of
// Rectifier::RectifyHalf and Rectifier::Rectify (issue 8).
#pragma once

#include <opencv2/core.hpp>

namespace optix::detail {

/// cv::remap(src, *dst, map_xy, map_a, cv::INTER_LINEAR, cv::BORDER_CONSTANT, 0) bit for bit, for CV_8UC1 src and
/// the fixed-point maps of cv::convertMaps (map_xy CV_16SC2: the integer source pixel; map_a CV_16UC1: the
/// fraction index, 1/32 px per axis), without OpenCV's per-call block buffers and inlier scan: one pass per output
/// pixel. The weights are OpenCV's: (32 - fx)(32 - fy), fx (32 - fy), (32 - fx) fy, fx fy times 32 (exact in its
/// float table), the sum rounded by 2^14 and shifted by 15; a pixel whose four neighbours are all outside src is 0,
/// one with some outside reads 0 for those. *dst is (re)allocated to the map size only when that changes; dst may
/// be src (then src is copied first, as cv::remap does). Throws std::invalid_argument on other types or sizes.
void RemapLinear8U(const cv::Mat& src, const cv::Mat& map_xy, const cv::Mat& map_a, cv::Mat* dst);

}  // namespace optix::detail
