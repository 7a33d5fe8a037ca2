// PhotometricAligner's view-compacted dense level-0 set (issue 8): aligning with only the keyframe blocks that
// can land in the frame's view gives the results of the whole set bit for bit, also when the iterates move far
// enough from the start for the set's margin (the level is then rerun on the whole set) and when a later
// alignment on the same template starts elsewhere.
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

// A seeded blob texture, larger than the view.
cv::Mat Floor() { return optix::test::BlobFloor(3 * kW, 3 * kH, 7); }

// Pixel homography of a similarity (shift in px, rotation, zoom) about the view's centre, and its normalized form.
Eigen::Matrix3d PixelMotion(double dx, double dy, double angle_rad, double zoom) {
  Eigen::Matrix3d T = Eigen::Matrix3d::Identity(), R = Eigen::Matrix3d::Identity(), C = Eigen::Matrix3d::Identity();
  C(0, 2) = -kCenter.x(), C(1, 2) = -kCenter.y();
  R << zoom * std::cos(angle_rad), -zoom * std::sin(angle_rad), 0, zoom * std::sin(angle_rad), zoom * std::cos(angle_rad), 0, 0, 0, 1;
  T(0, 2) = kCenter.x() + dx, T(1, 2) = kCenter.y() + dy;
  return T * R * C;
}
Eigen::Matrix3d Normalized(const Eigen::Matrix3d& H_px) {
  Eigen::Matrix3d K = Eigen::Matrix3d::Identity();
  K(0, 0) = K(1, 1) = kFocal, K(0, 2) = kCenter.x(), K(1, 2) = kCenter.y();
  const Eigen::Matrix3d H = K.inverse() * H_px * K;
  return H / H(2, 2);
}

struct Pair {
  cv::Mat key, cur, valid;
  Eigen::Matrix3d H_cur_key;  // normalized, keyframe -> frame
};

// Keyframe and frame views of the floor: the frame sees it moved by (dx, dy) px (a third of the view for the
// large shift), rotated and zoomed slightly.
Pair MakePair(double dx, double dy) {
  static const cv::Mat floor = Floor();
  Pair p;
  const cv::Rect view(kW, kH, kW, kH);
  p.key = floor(view).clone();
  const Eigen::Matrix3d H_px = PixelMotion(dx, dy, 0.02, 1.003);  // keyframe px -> frame px
  // Frame pixel x shows keyframe-frame pixel H_px^-1 x (floor px = that + view origin).
  Eigen::Matrix3d shift = Eigen::Matrix3d::Identity();
  shift(0, 2) = -view.x, shift(1, 2) = -view.y;
  const Eigen::Matrix3d frame_from_floor = H_px * shift;
  cv::Mat M(3, 3, CV_64F);
  for (int r = 0; r < 3; ++r)
    for (int c = 0; c < 3; ++c) M.at<double>(r, c) = frame_from_floor(r, c);
  cv::warpPerspective(floor, p.cur, M, cv::Size(kW, kH), cv::INTER_LINEAR, cv::BORDER_REPLICATE);
  p.valid = cv::Mat(kH, kW, CV_8UC1, cv::Scalar(0));
  cv::circle(p.valid, cv::Point(kW / 2, kH / 2), kH / 2 + 40, cv::Scalar(255), -1);  // a lens-like valid region
  cv::rectangle(p.valid, cv::Rect(0, 0, kW, 6), cv::Scalar(0), -1);
  p.H_cur_key = Normalized(H_px);
  return p;
}

void RequireSame(const PhotometricAligner::Result& a, const PhotometricAligner::Result& b) {
  REQUIRE(a.success == b.success);
  REQUIRE(a.iterations == b.iterations);
  REQUIRE(a.num_pixels == b.num_pixels);
  REQUIRE(a.num_inliers == b.num_inliers);
  REQUIRE(a.rms == b.rms);  // bit for bit
  REQUIRE(a.gain == b.gain);
  REQUIRE(a.offset == b.offset);
  for (int r = 0; r < 3; ++r)
    for (int c = 0; c < 3; ++c) REQUIRE(a.H_cur_key(r, c) == b.H_cur_key(r, c));
}

// Start homography: the true motion moved by (ex, ey) frame px.
Eigen::Matrix3d Start(const Pair& p, double ex, double ey) {
  Eigen::Matrix3d E = Eigen::Matrix3d::Identity();
  E(0, 2) = ex / kFocal, E(1, 2) = ey / kFocal;
  return E * p.H_cur_key;
}

}  // namespace

TEST_CASE("The view-compacted dense set aligns like the whole set, bit for bit", "[photometric][dense_view]") {
  for (const double shift : {8.0, 60.0, 110.0}) {  // little, a fifth and a third of the view left
    const Pair p = MakePair(shift, -0.4 * shift);
    PhotometricAlignerOptions compact_options, whole_options;
    compact_options.block_px = whole_options.block_px = 4;
    compact_options.pixels_per_block = whole_options.pixels_per_block = 2;
    whole_options.compact_dense_set = false;
    PhotometricAligner compact(compact_options), whole(whole_options);
    for (PhotometricAligner* a : {&compact, &whole}) {
      a->SetTemplate(p.key, p.valid, kCenter, kFocal);
      a->PrepareFrame(p.cur, p.valid);
    }
    // Near starts (the set built for the first is reused), then one 7 px off: its iterates move more than the
    // 4 px guard from the set's start, so the level is rerun on the whole set.
    for (const auto& e : {Eigen::Vector2d(0.8, -0.5), Eigen::Vector2d(-1.5, 1.0), Eigen::Vector2d(7.0, -3.0)}) {
      const PhotometricAligner::Result rc = compact.Align(Start(p, e.x(), e.y()), 0, 0);
      const PhotometricAligner::Result rw = whole.Align(Start(p, e.x(), e.y()), 0, 0);
      INFO("shift " << shift << " start error " << e.transpose() << ": " << rc.num_template_pixels << " of "
                    << rw.num_template_pixels << " template pixels, " << rc.iterations << " iterations");
      REQUIRE(rw.success);
      RequireSame(rc, rw);
      // And it is right (the centre's displacement, px).
      REQUIRE(std::abs(rc.H_cur_key(0, 2) - p.H_cur_key(0, 2)) * kFocal < 0.25);
      REQUIRE(std::abs(rc.H_cur_key(1, 2) - p.H_cur_key(1, 2)) * kFocal < 0.25);
      if (shift > 100.0 && e.norm() < 5.0) REQUIRE(rc.num_template_pixels < 0.8 * rw.num_template_pixels);
    }
  }
}

TEST_CASE("A dense set built for one view serves a start elsewhere only through the whole set", "[photometric][dense_view]") {
  // The first alignment builds the set for a frame moved by a third of the view; the second starts at the
  // identity (25+ px away): the set is rebuilt for it, and both match the whole set.
  const Pair far = MakePair(110.0, -40.0), near = MakePair(2.0, 1.0);
  PhotometricAlignerOptions whole_options;
  whole_options.compact_dense_set = false;
  PhotometricAligner compact{PhotometricAlignerOptions()}, whole(whole_options);
  for (PhotometricAligner* a : {&compact, &whole}) a->SetTemplate(far.key, far.valid, kCenter, kFocal);
  for (const Pair* p : {&far, &near}) {
    compact.PrepareFrame(p->cur, p->valid);
    whole.PrepareFrame(p->cur, p->valid);
    RequireSame(compact.Align(Start(*p, 0.5, 0.5), 0, 0), whole.Align(Start(*p, 0.5, 0.5), 0, 0));
  }
}
