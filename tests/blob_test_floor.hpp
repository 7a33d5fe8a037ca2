// A seeded blob texture for the PhotometricAligner unit tests: uniform noise blurred to blobs (sigma 2 px) and
// stretched to grey levels 30..220 (nothing saturated), width x height px.
#pragma once

#include <opencv2/core.hpp>
#include <opencv2/imgproc.hpp>

#include <cstdint>

namespace optix::test {

inline cv::Mat BlobFloor(int width_px, int height_px, std::uint64_t seed) {
  cv::Mat noise(height_px, width_px, CV_8UC1);
  cv::RNG rng(seed);
  rng.fill(noise, cv::RNG::UNIFORM, 0, 256);
  cv::Mat floor;
  cv::GaussianBlur(noise, floor, cv::Size(0, 0), 2.0);
  cv::normalize(floor, floor, 30, 220, cv::NORM_MINMAX);
  return floor;
}

}  // namespace optix::test
