// PhotometricAligner level 0 and saturated pixels (specular highlights): a template pixel is never selected next to
// a saturated keyframe pixel, and a frame sample whose bilinear support touches a saturated frame pixel is not
// used, while the alignment still recovers the motion. Both are read from the normalized level-0 image, where
// Normalize marks saturated pixels unusable (-1) like hot spots (issue 8: one image per sample instead of two).
#include <catch2/catch.hpp>

#include "blob_test_floor.hpp"
#include "detail/photometric_aligner.hpp"

#include <opencv2/imgproc.hpp>

#include <Eigen/Dense>

#include <cmath>

namespace {

using optix::detail::PhotometricAligner;
using optix::detail::PhotometricAlignerOptions;

constexpr int kW = 320, kH = 240;
constexpr double kFocal = 400.0;
const Eigen::Vector2d kCenter(kW / 2.0, kH / 2.0);

// A seeded blob texture (grey levels 30..220: nothing saturated), larger than the view.
cv::Mat Floor() { return optix::test::BlobFloor(2 * kW, 2 * kH, 11); }

// Keyframe: the floor's view at (kW / 2, kH / 2); frame: the same floor shifted by (dx, dy) px.
void Views(double dx, double dy, cv::Mat* key, cv::Mat* cur) {
  static const cv::Mat floor = Floor();
  *key = floor(cv::Rect(kW / 2, kH / 2, kW, kH)).clone();
  const cv::Mat M = (cv::Mat_<double>(2, 3) << 1, 0, dx - kW / 2.0, 0, 1, dy - kH / 2.0);
  cv::warpAffine(floor, *cur, M, cv::Size(kW, kH), cv::INTER_LINEAR, cv::BORDER_REPLICATE);
}

// Highlights: saturated discs (grey level 255) of radius 9 px at seeded positions inside the view.
void AddHighlights(cv::Mat* image, int seed) {
  cv::RNG rng(static_cast<std::uint64_t>(seed));
  for (int k = 0; k < 6; ++k)
    cv::circle(*image, cv::Point(rng.uniform(40, kW - 40), rng.uniform(40, kH - 40)), 9, cv::Scalar(255), -1);
}

PhotometricAligner::Result AlignLevel0(const cv::Mat& key, const cv::Mat& cur, const cv::Mat& valid,
                                       const Eigen::Matrix3d& H_start) {
  PhotometricAlignerOptions options;
  options.block_px = 4;
  options.pixels_per_block = 2;
  options.epsilon_px = 1e-3;
  PhotometricAligner aligner(options);
  aligner.SetTemplate(key, valid, kCenter, kFocal);
  aligner.PrepareFrame(cur, valid);
  return aligner.Align(H_start, 0, 0);
}

// Normalized homography of a pure shift of (dx, dy) px.
Eigen::Matrix3d Shift(double dx, double dy) {
  Eigen::Matrix3d H = Eigen::Matrix3d::Identity();
  H(0, 2) = dx / kFocal, H(1, 2) = dy / kFocal;
  return H;
}

double ShiftErrorPx(const PhotometricAligner::Result& r, double dx, double dy) {
  return kFocal * std::hypot(r.H_cur_key(0, 2) - dx / kFocal, r.H_cur_key(1, 2) - dy / kFocal);
}

}  // namespace

TEST_CASE("Level 0 leaves out saturated pixels of keyframe and frame", "[photometric][saturation]") {
  const double dx = 6.3, dy = -4.6;
  cv::Mat key, cur;
  Views(dx, dy, &key, &cur);
  const cv::Mat valid(kH, kW, CV_8UC1, cv::Scalar(255));
  const Eigen::Matrix3d start = Shift(dx + 0.8, dy - 0.6);
  const PhotometricAligner::Result clean = AlignLevel0(key, cur, valid, start);
  REQUIRE(clean.success);
  CHECK(ShiftErrorPx(clean, dx, dy) < 0.02);

  SECTION("highlights in the frame: the samples that touch them are not used") {
    cv::Mat lit = cur.clone();
    AddHighlights(&lit, 3);
    const PhotometricAligner::Result r = AlignLevel0(key, lit, valid, start);
    REQUIRE(r.success);
    CHECK(r.num_template_pixels == clean.num_template_pixels);  // the template is the same
    // Six discs of ~250 px (~290 px of 2 x 2 support each) hold about 2 template pixels per 16 px: some 200 samples
    // fewer; used, they would all be counted (the frame stays valid there).
    CHECK(r.num_pixels <= clean.num_pixels - 100);
    CHECK(ShiftErrorPx(r, dx, dy) < 0.02);
  }
  SECTION("highlights in the keyframe: no template pixel next to them") {
    cv::Mat lit = key.clone();
    AddHighlights(&lit, 5);
    const PhotometricAligner::Result r = AlignLevel0(lit, cur, valid, start);
    REQUIRE(r.success);
    // The discs and the ring next to them (~330 px each) lose their template pixels (some 240); their strong edges
    // would otherwise be selected.
    CHECK(r.num_template_pixels <= clean.num_template_pixels - 100);
    CHECK(ShiftErrorPx(r, dx, dy) < 0.02);
  }
}
