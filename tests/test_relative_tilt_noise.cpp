// The per-frame relative tilt's noise model (issue 4; detail::FitRelativeTilt with the aligner's covariance,
// PhotometricAligner::Result::covariance). The significance gate (FrameTrackerOptions::relative_tilt_min_chi2)
// needs noise-only frames to give chi-square ~ its 2 degrees of freedom on every texture and frame step: a fixed
// grid noise (homography_noise_px) is right for one contrast only, so on a low-contrast floor noise frames passed
// the gate (bench_drift rotation speckle clean: max error 0.04 -> 0.14 mm with the gate on).
#include "detail/photometric_aligner.hpp"
#include "detail/planar_motion.hpp"

#include <catch2/catch.hpp>
#include <opencv2/core.hpp>
#include <opencv2/imgproc.hpp>

#include <Eigen/Core>
#include <Eigen/Dense>

#include <cmath>
#include <vector>

using optix::detail::FitRelativeTilt;
using optix::detail::PhotometricAligner;
using optix::detail::PhotometricAlignerOptions;
using optix::detail::PlanarMotion;
using optix::detail::RelativeTiltEstimate;

namespace {

constexpr int kW = 644, kH = 482;
constexpr double kFocalPx = 850.0;  // bench_drift's 644x482 view
constexpr double kMinChi2 = 13.8;   // FrameTrackerOptions::relative_tilt_min_chi2 (0.1 % of chi-square 2)

struct GateCounts {
  int pairs = 0;
  int passed_measured = 0;  // chi2 >= kMinChi2 with the aligner's covariance
  int passed_fixed = 0;     // ... with the fixed 0.05 px grid noise (x2 on level 1)
  double mean_chi2_measured = 0.0;
};

// Noise-only pairs: a blurred random floor of the given contrast (grey-level sd) shifted by pure translations
// (no tilt, no zoom), each frame with its own sensor noise (sd 2 grey levels). Aligned as the tracker does: direct
// frames on pyramid levels 2..1, keyframe switches on the dense level 0.
GateCounts NoiseOnlyPairs(double contrast, double noise_sd, int finest_level) {
  cv::RNG rng(17);
  cv::Mat big(kH + 300, kW + 300, CV_32F);
  rng.fill(big, cv::RNG::NORMAL, 0.0, 1.0);
  cv::GaussianBlur(big, big, cv::Size(0, 0), 1.5);
  cv::Scalar mean, stddev;
  cv::meanStdDev(big, mean, stddev);
  big = 120.0 + (big - mean[0]) * (contrast / stddev[0]);
  const auto render = [&](double du, double dv) {
    const cv::Mat shift = (cv::Mat_<double>(2, 3) << 1, 0, 150 + du, 0, 1, 150 + dv);
    cv::Mat warped, noise(kH, kW, CV_32F), out;
    cv::warpAffine(big, warped, shift, cv::Size(kW, kH), cv::INTER_CUBIC | cv::WARP_INVERSE_MAP);
    rng.fill(noise, cv::RNG::NORMAL, 0.0, noise_sd);
    cv::Mat(warped + noise).convertTo(out, CV_8U);
    return out;
  };
  const cv::Mat valid(kH, kW, CV_8UC1, cv::Scalar(255));
  const Eigen::Vector2d half_extent(0.5 * kW / kFocalPx, 0.5 * kH / kFocalPx);
  PhotometricAligner aligner{PhotometricAlignerOptions()};
  aligner.SetTemplate(render(0.0, 0.0), valid, Eigen::Vector2d(kW / 2.0, kH / 2.0), kFocalPx);
  GateCounts counts;
  // Frame steps from 3 to 140 px (a quarter to a third of the view: a keyframe switch) in several directions.
  for (const double step_px : {3.0, 12.0, 40.0, 80.0, 140.0}) {
    for (int direction = 0; direction < 6; ++direction) {
      const double angle = direction * 1.047 + 0.3;
      const double du = step_px * std::cos(angle), dv = step_px * std::sin(angle);
      const cv::Mat cur = render(du, dv);
      // A keyframe point x appears at x - offset in the frame.
      Eigen::Matrix3d H_true = Eigen::Matrix3d::Identity();
      H_true(0, 2) = -du / kFocalPx;
      H_true(1, 2) = -dv / kFocalPx;
      Eigen::Matrix3d H_init = H_true;
      H_init(0, 2) += 0.4 / kFocalPx;
      H_init(1, 2) -= 0.3 / kFocalPx;
      aligner.PrepareFrame(cur, valid);
      const PhotometricAligner::Result r = aligner.Align(H_init, finest_level == 0 ? 0 : 2, finest_level);
      REQUIRE(r.success);
      const Eigen::Matrix3d H_key_cur = r.H_cur_key.inverse();
      PlanarMotion init;
      init.t = Eigen::Vector2d(H_key_cur(0, 2), H_key_cur(1, 2));
      const Eigen::Vector2d tilt_key = Eigen::Vector2d::Zero();
      // As the tracker weighs it (frame_tracker.cpp FrameMotion): the fixed grid noise as a floor plus the
      // aligner's covariance, times the correlated-noise factor 2.
      const RelativeTiltEstimate measured = FitRelativeTilt(H_key_cur, tilt_key, init, half_extent, kFocalPx,
                                                            0.05 * (1 << finest_level), r.covariance, 2.0, true);
      const RelativeTiltEstimate fixed =
          FitRelativeTilt(H_key_cur, tilt_key, init, half_extent, kFocalPx, 0.05 * (1 << finest_level), true);
      ++counts.pairs;
      counts.mean_chi2_measured += measured.chi2;
      if (measured.chi2 >= kMinChi2) ++counts.passed_measured;
      if (fixed.chi2 >= kMinChi2) ++counts.passed_fixed;
    }
  }
  counts.mean_chi2_measured /= counts.pairs;
  return counts;
}

}  // namespace

TEST_CASE("Noise-only frame pairs stay below the relative-tilt gate with the aligner's covariance",
          "[keyframe_tilt][photometric]") {
  struct Floor {
    double contrast, noise_sd;
  };
  // Terrazzo-like, speckle-like, and a faint floor under strong sensor noise (where a fixed 0.05 px grid noise is
  // too small for the dense level 0).
  for (const int level : {1, 0}) {
    for (const Floor floor : {Floor{25.0, 2.0}, Floor{4.0, 2.0}, Floor{2.5, 3.0}}) {
      const GateCounts c = NoiseOnlyPairs(floor.contrast, floor.noise_sd, level);
      INFO("level " << level << ", contrast " << floor.contrast << ", noise " << floor.noise_sd << ": " << c.pairs
                    << " pairs, gate passed " << c.passed_measured << " (aligner covariance, mean chi2 "
                    << c.mean_chi2_measured << ") / " << c.passed_fixed << " (fixed grid noise)");
      // chi-square with 2 degrees of freedom: mean 2, P(>= 13.8) = 0.1 %; the model errs on the safe side.
      CHECK(c.passed_measured <= 1);
      CHECK(c.mean_chi2_measured < 4.0);
      // The fixed grid noise alone lets that faint floor's noise through on level 0 (what this model is for).
      if (level == 0 && floor.contrast < 3.0) CHECK(c.passed_fixed >= 3);
    }
  }
}
