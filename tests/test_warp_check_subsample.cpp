// detail::MeasureWarpAgreement's block subsampling (WarpAgreementOptions::subsample_min_blocks, issue 8): on an
// image with many textured blocks it uses one block in 4 of the grid and reaches the decisions of the full check;
// on an image with too few it uses every block, bit for bit the full check.
#include "detail/alignment_checks.hpp"

#include <catch2/catch.hpp>
#include <opencv2/imgproc.hpp>

#include <Eigen/Dense>

namespace {

using optix::detail::MeasureWarpAgreement;
using optix::detail::WarpAgreement;
using optix::detail::WarpAgreementOptions;
using optix::detail::WarpAgreementWorkspace;

// Options of the tracker's direct-frame check on pyramid level 1 (frame_tracker.cpp, Impl::WarpAgreement).
WarpAgreementOptions Level1Options(int subsample_min_blocks) {
  WarpAgreementOptions o;
  o.block_px = 8;
  o.sample_step_px = 1;
  o.min_shift_gradient *= 2.0;
  o.max_block_shift_px *= 0.5;
  o.outlier_shift_px *= 0.5;
  o.subsample_min_blocks = subsample_min_blocks;
  return o;
}

cv::Mat Texture(int width, int height, std::uint64_t seed) {
  cv::Mat noise(height, width, CV_8UC1);
  cv::RNG rng(seed);
  rng.fill(noise, cv::RNG::UNIFORM, 0, 256);
  cv::Mat smooth;
  cv::GaussianBlur(noise, smooth, cv::Size(0, 0), 1.2);
  return smooth;
}

// The normalized homography x_cur = H x_key of a rotation by yaw_rad about the centre and a shift (px), and the
// frame rendered through it (bilinear).
struct Pair {
  cv::Mat key, cur, mask;
  Eigen::Vector2d center;
  double focal = 0.0;
};

Eigen::Matrix3d Motion(double yaw_rad, double du_px, double dv_px, double focal) {
  Eigen::Matrix3d H = Eigen::Matrix3d::Identity();
  H(0, 0) = H(1, 1) = std::cos(yaw_rad);
  H(0, 1) = -std::sin(yaw_rad);
  H(1, 0) = std::sin(yaw_rad);
  H(0, 2) = du_px / focal;
  H(1, 2) = dv_px / focal;
  return H;
}

Pair MakePair(int width, int height, const Eigen::Matrix3d& H_cur_key, std::uint64_t seed) {
  Pair p;
  p.key = Texture(width, height, seed);
  p.center = Eigen::Vector2d(0.5 * width, 0.5 * height);
  p.focal = 0.6 * width;
  Eigen::Matrix3d K;
  K << p.focal, 0.0, p.center.x(), 0.0, p.focal, p.center.y(), 0.0, 0.0, 1.0;
  const Eigen::Matrix3d M = K * H_cur_key * K.inverse();  // key px -> cur px
  cv::Mat Mcv(3, 3, CV_64F);
  for (int r = 0; r < 3; ++r)
    for (int c = 0; c < 3; ++c) Mcv.at<double>(r, c) = M(r, c);
  cv::warpPerspective(p.key, p.cur, Mcv, p.key.size(), cv::INTER_LINEAR, cv::BORDER_REPLICATE);
  p.mask = cv::Mat(height, width, CV_8UC1, cv::Scalar(255));
  return p;
}

bool Agrees(const WarpAgreement& a) { return optix::detail::WarpAgrees(a, 0.0, optix::detail::WarpAgreementRule{}); }

}  // namespace

TEST_CASE("Warp check on a lattice of blocks reaches the full check's decisions on a large image",
          "[alignment_checks]") {
  // 644x482: pyramid level 1 of a 1288x964 frame (80 x 60 blocks of 8 px).
  const Eigen::Matrix3d H = Motion(0.01, 3.3, -2.1, 0.6 * 644);
  const Pair p = MakePair(644, 482, H, 5);
  WarpAgreementWorkspace ws_full, ws_sub;
  const WarpAgreementOptions full = Level1Options(0), sub = Level1Options(1000);
  const WarpAgreement a_full = MeasureWarpAgreement(p.key, p.cur, p.mask, H, p.center, p.focal, full, &ws_full);
  const WarpAgreement a_sub = MeasureWarpAgreement(p.key, p.cur, p.mask, H, p.center, p.focal, sub, &ws_sub);
  INFO("blocks full " << a_full.blocks << ", lattice " << a_sub.blocks);
  REQUIRE(a_full.blocks > 4000);
  // One block in 4 (the keyframe has > 4000 textured blocks, so a quarter still leaves >= 1000).
  CHECK(a_sub.blocks >= 1000);
  CHECK(std::abs(a_sub.blocks - a_full.blocks / 4.0) <= 0.05 * a_full.blocks / 4.0);
  CHECK(Agrees(a_full));
  CHECK(Agrees(a_sub));
  CHECK(std::abs(a_sub.mean_zncc - a_full.mean_zncc) < 0.01);
  CHECK(std::abs(a_sub.residual_shift_px - a_full.residual_shift_px) < 0.05);
  // Warps off by 1.5 px, 5 mrad or 3 px: both checks reject them; within the per-block shift's range (the first
  // two) their residual shifts agree to 10 %.
  const Eigen::Matrix3d wrongs[] = {Motion(0.0, 1.5, 0.0, p.focal) * H, Motion(0.005, 0.0, 0.0, p.focal) * H,
                                    Motion(0.0, 0.0, -3.0, p.focal) * H};
  for (int k = 0; k < 3; ++k) {
    const WarpAgreement w_full =
        MeasureWarpAgreement(p.key, p.cur, p.mask, wrongs[k], p.center, p.focal, full, &ws_full);
    const WarpAgreement w_sub = MeasureWarpAgreement(p.key, p.cur, p.mask, wrongs[k], p.center, p.focal, sub, &ws_sub);
    INFO("wrong warp " << k << ": residual shift full " << w_full.residual_shift_px << " px, lattice "
                       << w_sub.residual_shift_px);
    CHECK_FALSE(Agrees(w_full));
    CHECK_FALSE(Agrees(w_sub));
    if (k < 2) CHECK(std::abs(w_sub.residual_shift_px - w_full.residual_shift_px) < 0.1 * w_full.residual_shift_px);
  }
}

TEST_CASE("Warp check uses every block where a lattice would leave too few", "[alignment_checks]") {
  // 322x241: level 1 of a 644x482 frame (40 x 30 blocks): a quarter or a half would leave < 1000.
  const Eigen::Matrix3d H = Motion(-0.02, -1.7, 2.6, 0.6 * 322);
  const Pair p = MakePair(322, 241, H, 9);
  WarpAgreementWorkspace ws_full, ws_sub;
  const WarpAgreement a_full =
      MeasureWarpAgreement(p.key, p.cur, p.mask, H, p.center, p.focal, Level1Options(0), &ws_full);
  const WarpAgreement a_sub =
      MeasureWarpAgreement(p.key, p.cur, p.mask, H, p.center, p.focal, Level1Options(1000), &ws_sub);
  REQUIRE(a_full.blocks > 500);
  CHECK(a_sub.blocks == a_full.blocks);
  CHECK(a_sub.shift_blocks == a_full.shift_blocks);
  CHECK(a_sub.mean_zncc == a_full.mean_zncc);
  CHECK(a_sub.agreeing_fraction == a_full.agreeing_fraction);
  CHECK(a_sub.contrast_ratio == a_full.contrast_ratio);
  CHECK(a_sub.residual_shift_px == a_full.residual_shift_px);
  CHECK(a_sub.inconsistent_fraction == a_full.inconsistent_fraction);
  // A lower floor lets the same image be subsampled: one block in 2 (a checkerboard) where 4 would leave too few.
  WarpAgreementWorkspace ws_half;
  const int textured = static_cast<int>(ws_full.caches[0].key_blocks.size() + ws_full.caches[1].key_blocks.size());
  const WarpAgreement a_half = MeasureWarpAgreement(p.key, p.cur, p.mask, H, p.center, p.focal,
                                                    Level1Options(textured * 2 / 5), &ws_half);
  CHECK(std::abs(a_half.blocks - a_full.blocks / 2.0) <= 0.1 * a_full.blocks / 2.0);
  CHECK(Agrees(a_half));
}
