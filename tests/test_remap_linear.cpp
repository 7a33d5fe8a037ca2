// detail::RemapLinear8U (issue 8: the per-frame rectification without cv::remap's per-call buffers) against
// cv::remap with the same fixed-point maps, bit for bit: seeded random images and maps whose source pixels reach
// past every edge (all four neighbours inside, some, none), maps from cv::convertMaps of float maps, and a
// Rectifier-like map with invalid pixels (-10).
#include "detail/remap_linear.hpp"

#include <catch2/catch.hpp>
#include <opencv2/imgproc.hpp>

#include <cstdint>
#include <random>

namespace {

cv::Mat RandomImage(int width, int height, std::mt19937* rng) {
  cv::Mat image(height, width, CV_8UC1);
  std::uniform_int_distribution<int> grey(0, 255);
  for (int v = 0; v < height; ++v)
    for (int u = 0; u < width; ++u) image.at<unsigned char>(v, u) = static_cast<unsigned char>(grey(*rng));
  return image;
}

// Float maps over [-3, size + 2) (source pixels past every edge), every 7th pixel -10 (invalid in the rectifier).
void RandomFloatMaps(cv::Size map_size, cv::Size src_size, std::mt19937* rng, cv::Mat* map_x, cv::Mat* map_y) {
  std::uniform_real_distribution<float> x(-3.0f, src_size.width + 2.0f), y(-3.0f, src_size.height + 2.0f);
  map_x->create(map_size, CV_32FC1);
  map_y->create(map_size, CV_32FC1);
  int k = 0;
  for (int v = 0; v < map_size.height; ++v) {
    for (int u = 0; u < map_size.width; ++u, ++k) {
      map_x->at<float>(v, u) = k % 7 == 0 ? -10.0f : x(*rng);
      map_y->at<float>(v, u) = k % 7 == 0 ? -10.0f : y(*rng);
    }
  }
}

int DifferentPixels(const cv::Mat& a, const cv::Mat& b) {
  REQUIRE(a.size() == b.size());
  REQUIRE(a.type() == b.type());
  return cv::countNonZero(a != b);
}

}  // namespace

TEST_CASE("RemapLinear8U equals cv::remap (INTER_LINEAR, BORDER_CONSTANT 0) on fixed-point maps", "[remap]") {
  std::mt19937 rng(20261214);
  for (const cv::Size src_size : {cv::Size(97, 61), cv::Size(2, 2), cv::Size(644, 482)}) {
    const cv::Mat src = RandomImage(src_size.width, src_size.height, &rng);
    const cv::Size map_size(83, 57);
    cv::Mat map_x, map_y, map_xy, map_a;
    RandomFloatMaps(map_size, src_size, &rng, &map_x, &map_y);
    cv::convertMaps(map_x, map_y, map_xy, map_a, CV_16SC2);
    cv::Mat expected, actual;
    cv::remap(src, expected, map_xy, map_a, cv::INTER_LINEAR, cv::BORDER_CONSTANT, 0);
    optix::detail::RemapLinear8U(src, map_xy, map_a, &actual);
    CHECK(DifferentPixels(expected, actual) == 0);
  }
}

TEST_CASE("RemapLinear8U covers every fraction index and every edge case", "[remap]") {
  // Every source pixel (and one beyond each edge) with every one of the 1024 fraction indices.
  std::mt19937 rng(7);
  const cv::Mat src = RandomImage(19, 13, &rng);
  const int fractions = 32 * 32;
  cv::Mat map_xy(fractions, (src.cols + 2) * (src.rows + 2), CV_16SC2), map_a(map_xy.size(), CV_16UC1);
  for (int a = 0; a < fractions; ++a) {
    int k = 0;
    for (int y = -1; y <= src.rows; ++y) {
      for (int x = -1; x <= src.cols; ++x, ++k) {
        map_xy.at<cv::Vec2s>(a, k) = cv::Vec2s(static_cast<short>(x), static_cast<short>(y));
        map_a.at<unsigned short>(a, k) = static_cast<unsigned short>(a);
      }
    }
  }
  cv::Mat expected, actual;
  cv::remap(src, expected, map_xy, map_a, cv::INTER_LINEAR, cv::BORDER_CONSTANT, 0);
  optix::detail::RemapLinear8U(src, map_xy, map_a, &actual);
  CHECK(DifferentPixels(expected, actual) == 0);
  // The output buffer is reused when it has the size.
  const unsigned char* data = actual.data;
  optix::detail::RemapLinear8U(src, map_xy, map_a, &actual);
  CHECK(actual.data == data);
}

TEST_CASE("RemapLinear8U rejects wrong types; works in place", "[remap]") {
  const cv::Mat src(8, 8, CV_8UC1, cv::Scalar(9));
  cv::Mat map_xy(4, 4, CV_16SC2, cv::Scalar(1, 1)), map_a(4, 4, CV_16UC1, cv::Scalar(0)), out;
  CHECK_THROWS_AS(optix::detail::RemapLinear8U(cv::Mat(8, 8, CV_32FC1), map_xy, map_a, &out), std::invalid_argument);
  CHECK_THROWS_AS(optix::detail::RemapLinear8U(src, cv::Mat(4, 4, CV_32FC2), map_a, &out), std::invalid_argument);
  CHECK_THROWS_AS(optix::detail::RemapLinear8U(src, map_xy, cv::Mat(3, 4, CV_16UC1), &out), std::invalid_argument);
  CHECK_THROWS_AS(optix::detail::RemapLinear8U(src, map_xy, map_a, nullptr), std::invalid_argument);
  optix::detail::RemapLinear8U(src, map_xy, map_a, &out);
  CHECK(cv::countNonZero(out != 9) == 0);
  // In place (cv::remap's behaviour: on a copy of the source).
  cv::Mat same = src.clone();
  optix::detail::RemapLinear8U(same, map_xy, map_a, &same);
  CHECK(same.size() == map_xy.size());
  CHECK(cv::countNonZero(same != 9) == 0);
}
