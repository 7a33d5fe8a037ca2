// detail::RefineCornersSubPix (issue 8: the feature extractor's sub-pixel refinement without cv::cornerSubPix's
// per-iteration getRectSubPix call) gives cv::cornerSubPix's results bit for bit: on the FAST corners of seeded
// floor textures (terrazzo and speckle sampled as the tracker sees them, and smoothed noise), on points whose
// window reaches the image border (sampled by getRectSubPix itself), on a flat patch (singular normal matrix) and on
// an edge (the refinement wanders off and the initial point is kept), for window half-sizes 1..4.
#include "detail/corner_subpix.hpp"

#include "optix/sim/floor_texture.hpp"

#include <catch2/catch.hpp>
#include <opencv2/features2d.hpp>
#include <opencv2/imgproc.hpp>

#include <cstring>
#include <vector>

namespace {

// The floor texture sampled at mm_per_px on a width x height grid, as 8-bit grey (0.47 mm/px: the tracker's
// feature level for the thesis camera).
cv::Mat FloorImage(optix::sim::TextureKind kind, int width, int height, double mm_per_px) {
  optix::sim::TextureOptions options;
  options.kind = kind;
  options.seed = 5;
  const auto texture = optix::sim::MakeFloorTexture(options);
  cv::Mat image(height, width, CV_8UC1);
  std::vector<double> x(width), y(width);
  std::vector<float> value(width);
  for (int v = 0; v < height; ++v) {
    for (int u = 0; u < width; ++u) {
      x[u] = 100.0 + u * mm_per_px;
      y[u] = -50.0 + v * mm_per_px;
    }
    texture->Sample(x.data(), y.data(), width, value.data());
    for (int u = 0; u < width; ++u) image.at<unsigned char>(v, u) = cv::saturate_cast<unsigned char>(255.0f * value[u]);
  }
  return image;
}

cv::Mat SmoothNoise(int width, int height, double sigma, std::uint64_t seed) {
  cv::Mat noise(height, width, CV_8UC1);
  cv::RNG rng(seed);
  rng.fill(noise, cv::RNG::UNIFORM, 0, 256);
  cv::Mat smooth;
  cv::GaussianBlur(noise, smooth, cv::Size(0, 0), sigma);
  return smooth;
}

std::vector<cv::Point2f> FastCorners(const cv::Mat& image, int threshold) {
  std::vector<cv::KeyPoint> keypoints;
  cv::FAST(image, keypoints, threshold, true);
  std::vector<cv::Point2f> corners;
  for (const cv::KeyPoint& kp : keypoints) corners.push_back(kp.pt);
  return corners;
}

// Corners refined by both; returns how many differ in any bit, and how many moved at all.
struct Comparison {
  int differ = 0, moved = 0, total = 0;
};
Comparison Compare(const cv::Mat& image, const std::vector<cv::Point2f>& corners, int window_px) {
  std::vector<cv::Point2f> ours = corners, theirs = corners;
  optix::detail::RefineCornersSubPix(image, window_px, 10, 0.01, &ours);
  cv::cornerSubPix(image, theirs, cv::Size(window_px, window_px), cv::Size(-1, -1),
                   cv::TermCriteria(cv::TermCriteria::COUNT | cv::TermCriteria::EPS, 10, 0.01));
  Comparison c;
  c.total = static_cast<int>(corners.size());
  for (std::size_t i = 0; i < corners.size(); ++i) {
    if (std::memcmp(&ours[i], &theirs[i], sizeof(cv::Point2f)) != 0) ++c.differ;
    if (theirs[i] != corners[i]) ++c.moved;
  }
  return c;
}

}  // namespace

TEST_CASE("RefineCornersSubPix equals cv::cornerSubPix on the FAST corners of floor textures") {
  const cv::Mat images[] = {FloorImage(optix::sim::TextureKind::kTerrazzo, 400, 300, 0.47),
                            FloorImage(optix::sim::TextureKind::kSpeckle, 400, 300, 0.47),
                            SmoothNoise(400, 300, 1.2, 7), SmoothNoise(400, 300, 2.0, 8)};
  for (const cv::Mat& image : images) {
    const std::vector<cv::Point2f> corners = FastCorners(image, 8);
    REQUIRE(corners.size() > 200);
    for (int window_px : {1, 2, 3, 4}) {
      const Comparison c = Compare(image, corners, window_px);
      INFO("window " << window_px << ": " << c.differ << " of " << c.total << " differ");
      CHECK(c.differ == 0);
      // The refinement moved corners (the rest converged too far off and were kept); window 2 is the extractor's.
      CHECK(c.moved > (window_px == 2 ? c.total / 10 : 0));
    }
  }
}

TEST_CASE("RefineCornersSubPix equals cv::cornerSubPix where the window reaches the border") {
  const cv::Mat image = SmoothNoise(120, 90, 1.5, 11);
  std::vector<cv::Point2f> corners;
  for (float t : {0.0f, 0.3f, 1.0f, 2.5f, 3.7f, 5.2f}) {
    corners.emplace_back(t, 45.3f);
    corners.emplace_back(119.0f - t, 30.6f);
    corners.emplace_back(60.2f, t);
    corners.emplace_back(20.7f, 89.0f - t);
    corners.emplace_back(t, t);
  }
  for (int window_px : {1, 2, 4}) {
    const Comparison c = Compare(image, corners, window_px);
    INFO("window " << window_px << ": " << c.differ << " of " << c.total << " differ");
    CHECK(c.differ == 0);
    CHECK(c.moved > 0);
  }
}

TEST_CASE("RefineCornersSubPix equals cv::cornerSubPix on a flat patch and on an edge") {
  cv::Mat image(80, 80, CV_8UC1, cv::Scalar(90));
  image(cv::Rect(40, 0, 40, 80)).setTo(200);  // a vertical edge at u = 39.5; flat elsewhere
  const std::vector<cv::Point2f> corners = {{15.0f, 40.0f}, {15.4f, 22.7f}, {39.0f, 40.0f}, {41.3f, 10.2f}};
  const Comparison c = Compare(image, corners, 2);
  CHECK(c.differ == 0);
  std::vector<cv::Point2f> refined = corners;
  optix::detail::RefineCornersSubPix(image, 2, 10, 0.01, &refined);
  CHECK(refined[0] == corners[0]);  // flat: the normal matrix is singular, the point stays
}

TEST_CASE("RefineCornersSubPix rejects invalid input") {
  std::vector<cv::Point2f> corners = {{10.0f, 10.0f}};
  CHECK_THROWS_AS(optix::detail::RefineCornersSubPix(cv::Mat(), 2, 10, 0.01, &corners), std::invalid_argument);
  CHECK_THROWS_AS(optix::detail::RefineCornersSubPix(cv::Mat(20, 20, CV_32F), 2, 10, 0.01, &corners),
                  std::invalid_argument);
  CHECK_THROWS_AS(optix::detail::RefineCornersSubPix(cv::Mat(20, 20, CV_8U), 0, 10, 0.01, &corners),
                  std::invalid_argument);
  CHECK_THROWS_AS(optix::detail::RefineCornersSubPix(cv::Mat(20, 20, CV_8U), 2, 10, 0.01, nullptr),
                  std::invalid_argument);
}
