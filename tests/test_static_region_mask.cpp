// Content fixed in the image (detail/static_region_mask.hpp, FrameTrackerOptions::mask_fixed_in_image): a textured
// sheet and a specular hot spot fixed in the rectified image over a moving terrazzo floor are flagged (the sheet's
// region > 90 % covered, < 2 % of the floor flagged), and the tracker's drift with them stays bounded.
#include "detail/photometric_aligner.hpp"
#include "detail/static_region_mask.hpp"
#include "optix/frame_tracker.hpp"
#include "optix/sim/floor_texture.hpp"
#include "optix/sim/renderer.hpp"

#include "sim_test_cameras.hpp"

#include <catch2/catch.hpp>

#include <opencv2/imgproc.hpp>

#include <algorithm>
#include <cmath>
#include <cstdio>
#include <string>

using namespace optix;

namespace {

struct Run {
  double final_error_mm = 0.0, path_mm = 0.0;
  double sheet_covered = 0.0, floor_flagged = 0.0;  // shares of the sheet's / the floor's level-2 pixels flagged
  int lost = 0;
  int degraded_late = 0;  // frames degraded by the warp check once the mask is in use (from frame 16 on)
  std::string late_reason;
};

// 48 frames of a terrazzo floor under a camera moving 3 mm + 1 mm and 0.15 deg per frame, with a textured sheet
// over the left 30 % of the rectified view and a hot spot (+70 grey levels, sigma 8 px) fixed in the image.
Run RunSheetSequence(bool mask_fixed_in_image) {
  const CameraCalibration calib = sim::testing::TrackerTestCamera();
  FrameTrackerOptions options;
  options.mask_fixed_in_image = mask_fixed_in_image;
  FrameTracker tracker(calib, options);
  sim::TextureOptions texture_options;
  texture_options.kind = sim::TextureKind::kTerrazzo;
  texture_options.seed = 5;
  texture_options.texel_mm = 0.15;
  const auto floor = sim::MakeFloorTexture(texture_options);
  texture_options.kind = sim::TextureKind::kEpoxyFlake;
  texture_options.seed = 105;
  const auto sheet_texture = sim::MakeFloorTexture(texture_options);
  sim::RenderOptions render;
  render.supersampling = 1;
  render.max_time_samples = 1;
  cv::Mat sheet;
  tracker.Rectify(sim::RenderFrame(*sheet_texture, calib, SE2(), SE2(), render, 77), &sheet);
  const cv::Mat& valid = tracker.valid_mask();
  const cv::Rect sheet_rect(0, 0, static_cast<int>(0.3 * valid.cols), valid.rows);
  const cv::Point2d hot(0.65 * valid.cols, 0.5 * valid.rows);
  constexpr double kHotSigma = 8.0, kHotPeak = 70.0;

  const SE2 T_world_cam0(120.0, -40.0, 0.3);
  const SE2 step(3.0, 1.0, DegToRad(0.15));
  SE2 T_world_cam = T_world_cam0, T_world_est = T_world_cam0;
  Run run;
  cv::Mat rectified;
  for (int k = 0; k < 48; ++k) {
    if (k > 0) T_world_cam = T_world_cam * step;
    tracker.Rectify(sim::RenderFrame(*floor, calib, T_world_cam, T_world_cam, render, 1000 + k), &rectified);
    sheet(sheet_rect).copyTo(rectified(sheet_rect));
    for (int v = 0; v < rectified.rows; ++v) {
      unsigned char* row = rectified.ptr<unsigned char>(v);
      for (int u = 0; u < rectified.cols; ++u) {
        const double r2 = ((u - hot.x) * (u - hot.x) + (v - hot.y) * (v - hot.y)) / (kHotSigma * kHotSigma);
        if (r2 < 30.0) row[u] = cv::saturate_cast<unsigned char>(row[u] + kHotPeak * std::exp(-0.5 * r2));
      }
    }
    const TrackResult r = tracker.TrackRectified(rectified, 33333333LL * k);
    if (r.status == TrackStatus::kLost) ++run.lost;
    if (k >= 16 && r.status == TrackStatus::kDegraded && r.reason.find("images disagree") != std::string::npos) {
      ++run.degraded_late;
      run.late_reason = r.reason;
    }
    T_world_est = T_world_est * r.T_prev_cur;
  }
  run.path_mm = 47.0 * step.translation_mm().norm();
  run.final_error_mm = (T_world_cam.translation_mm() - T_world_est.translation_mm()).norm();

  // Mask against the truth on level 2, inside the view away from its edge (the mask's own valid region).
  const cv::Mat& mask = tracker.fixed_in_image_mask();
  if (!mask_fixed_in_image) {
    CHECK(mask.empty());
    return run;
  }
  REQUIRE(!mask.empty());
  cv::Mat inner;
  cv::erode(valid, inner, cv::getStructuringElement(cv::MORPH_RECT, cv::Size(25, 25)));
  int sheet_px = 0, sheet_hit = 0, floor_px = 0, floor_hit = 0;
  for (int i = 0; i < mask.rows; ++i) {
    for (int j = 0; j < mask.cols; ++j) {
      const int u = 4 * j, v = 4 * i;
      if (u >= inner.cols || v >= inner.rows || !inner.at<unsigned char>(v, u)) continue;
      const bool flagged = mask.at<unsigned char>(i, j) != 0;
      if (u < sheet_rect.br().x - 2) {
        ++sheet_px;
        sheet_hit += flagged;
      } else if (u > sheet_rect.br().x + 4 * 4 && std::hypot(u - hot.x, v - hot.y) > 4.0 * kHotSigma) {
        // Floor: beyond the sheet edge's and the hot spot's dilated neighbourhood.
        ++floor_px;
        floor_hit += flagged;
      }
    }
  }
  REQUIRE(sheet_px > 0);
  REQUIRE(floor_px > 0);
  run.sheet_covered = static_cast<double>(sheet_hit) / sheet_px;
  run.floor_flagged = static_cast<double>(floor_hit) / floor_px;
  // The hot spot's slope is flagged too.
  const int hi = static_cast<int>(std::lround(hot.y / 4.0)), hj = static_cast<int>(std::lround((hot.x + kHotSigma) / 4));
  CHECK(mask.at<unsigned char>(hi, hj) != 0);
  return run;
}

}  // namespace

TEST_CASE("A textured sheet fixed in the image is masked and does not bias the tracker", "[static_region][tracker]") {
  const Run on = RunSheetSequence(true);
  const Run off = RunSheetSequence(false);
  char line[300];
  std::snprintf(line, sizeof line,
                "sheet covered %.1f %%, floor flagged %.2f %%; final error %.3f mm on / %.3f mm off over %.0f mm",
                100 * on.sheet_covered, 100 * on.floor_flagged, on.final_error_mm, off.final_error_mm, on.path_mm);
  WARN(line);
  CHECK(on.sheet_covered > 0.90);
  CHECK(on.floor_flagged < 0.02);
  CHECK(on.lost == 0);
  // Once the sheet is masked its blocks are left out of the warp check too (they do not follow the floor): the
  // frames are not degraded by "images disagree through the fitted motion" (was 32 of 32).
  INFO("frames degraded by the warp check from frame 16 on: " << on.degraded_late << " (last: " << on.late_reason << ")");
  CHECK(on.degraded_late == 0);
  // Bound: 0.3 % of the path (issue 4's occluded target is 0.2 % on full-length sequences).
  CHECK(on.final_error_mm < 0.003 * on.path_mm);
}

TEST_CASE("Only frames whose view changed are samples; fixed pixels are flagged, changing ones not",
          "[static_region]") {
  detail::StaticRegionOptions options;
  detail::StaticRegionMask m(options);
  cv::RNG rng(12);
  cv::Mat image(60, 80, CV_8UC1), valid(60, 80, CV_8UC1, cv::Scalar(255));
  rng.fill(image, cv::RNG::UNIFORM, 0, 255);
  const cv::Mat fixed = image(cv::Rect(0, 0, 24, 60)).clone();  // the left 30 %: fixed in the image
  // A standing camera: the first frame is a sample, the same frame again is not (nothing changed).
  CHECK(m.Offer(image, valid));
  for (int k = 0; k < 10; ++k) CHECK_FALSE(m.Offer(image, valid));
  CHECK_FALSE(m.active());
  CHECK(m.flagged_fraction() == 0.0);
  // A moving "floor" (fresh content every frame) beside the fixed part.
  for (int k = 0; k < 12; ++k) {
    rng.fill(image, cv::RNG::UNIFORM, 0, 255);
    fixed.copyTo(image(cv::Rect(0, 0, 24, 60)));
    CHECK(m.Offer(image, valid));
    CHECK(m.changed_share() > 0.5);
  }
  REQUIRE(m.active());
  int fixed_hit = 0, fixed_px = 0, moving_hit = 0, moving_px = 0;
  for (int v = 2; v < 58; ++v) {
    for (int u = 2; u < 78; ++u) {
      const bool flagged = m.mask().at<unsigned char>(v, u) != 0;
      if (u < 22) {
        ++fixed_px;
        fixed_hit += flagged;
      } else if (u > 24 + options.dilate_px + 1) {
        ++moving_px;
        moving_hit += flagged;
      }
    }
  }
  CHECK(fixed_hit > 0.95 * fixed_px);
  CHECK(moving_hit < 0.02 * moving_px);
  CHECK(m.Flagged(4.0 * 10, 4.0 * 30));
  CHECK_FALSE(m.Flagged(4.0 * 60, 4.0 * 30));
  // Features on flagged pixels are dropped (points and descriptors kept in step).
  FrameFeatures f;
  f.keypoints_px = {cv::KeyPoint(40.0f, 120.0f, 7.0f), cv::KeyPoint(240.0f, 120.0f, 7.0f)};
  f.points_cam_mm = {Eigen::Vector2d(1, 1), Eigen::Vector2d(2, 2)};
  f.descriptors = cv::Mat(2, 32, CV_8U);
  f.descriptors.row(0).setTo(1);
  f.descriptors.row(1).setTo(2);
  m.FilterFeatures(&f);
  REQUIRE(f.size() == 1);
  CHECK(f.points_cam_mm[0].x() == 2.0);
  CHECK(f.descriptors.rows == 1);
  CHECK(f.descriptors.at<unsigned char>(0, 5) == 2);
  m.Reset();
  CHECK_FALSE(m.active());
  CHECK_FALSE(m.Flagged(4.0 * 10, 4.0 * 30));
}

// The level-0 normalization's local mean leaves out the excluded (fixed-in-image) pixels. A rendered pair with
// known truth: a low-contrast floor (smooth noise, 10 grey levels rms) moved 100 px across the edge of a dark drape
// fixed in the image over the left 30 % (wavy soft edge, shaded folds), the drape excluded (its region dilated by
// 8 px, as the tracker's mask is). With the drape inside the normalization window, the floor pixels next to it
// were divided by a local mean lowered by a factor fixed in the image, which the moving floor carried as an
// image-fixed pattern: zoom error 3.3e-4 and 0.015 px of translation (the keyframe floor-distance chain's bias under
// bench_drift's occluded condition); without it, < 3e-5 and < 0.003 px.
TEST_CASE("Level-0 alignment next to an excluded drape is unbiased (local mean without the drape)",
          "[static_region][photometric]") {
  constexpr int kW = 644, kH = 482;
  constexpr double kFocal = 360.0;
  cv::RNG rng(7);
  cv::Mat big(kH + 200, kW + 200, CV_32F);
  rng.fill(big, cv::RNG::NORMAL, 0.0, 1.0);
  cv::GaussianBlur(big, big, cv::Size(0, 0), 1.5);
  cv::Scalar mean, stddev;
  cv::meanStdDev(big, mean, stddev);
  big = 120.0 + (big - mean[0]) * (10.0 / stddev[0]);
  // Frame k shows the floor offset by (du, dv) px: image(x) = floor(x + 100 + offset).
  const auto render = [&](double du, double dv) {
    const cv::Mat shift = (cv::Mat_<double>(2, 3) << 1, 0, 100 + du, 0, 1, 100 + dv);
    cv::Mat out;
    cv::warpAffine(big, out, shift, cv::Size(kW, kH), cv::INTER_CUBIC | cv::WARP_INVERSE_MAP);
    return out;
  };
  for (const cv::Point2d motion : {cv::Point2d(-100.0, 0.0), cv::Point2d(-60.0, 60.0)}) {
    cv::Mat key_f = render(0.0, 0.0), cur_f = render(motion.x, motion.y);
    cv::Mat excluded(kH, kW, CV_8UC1, cv::Scalar(0));
    for (int v = 0; v < kH; ++v) {
      const double edge = 0.3 * kW + 10.0 * std::sin(v / 40.0);
      for (int u = 0; u < kW; ++u) {
        const double alpha = std::clamp((edge - u) / 6.0 + 0.5, 0.0, 1.0);
        for (cv::Mat* image : {&key_f, &cur_f}) {
          float& p = image->at<float>(v, u);
          p = static_cast<float>((1.0 - alpha) * p + alpha * (40.0 + 8.0 * std::sin(v / 7.0)));
        }
        if (u < edge + 8.0) excluded.at<unsigned char>(v, u) = 255;
      }
    }
    cv::Mat key, cur;
    key_f.convertTo(key, CV_8U);
    cur_f.convertTo(cur, CV_8U);
    const cv::Mat valid(kH, kW, CV_8UC1, cv::Scalar(255));
    detail::PhotometricAligner aligner{detail::PhotometricAlignerOptions()};
    aligner.SetExcludedRegion(excluded, 0);
    aligner.SetTemplate(key, valid, Eigen::Vector2d(kW / 2.0, kH / 2.0), kFocal);
    // A keyframe point x appears at x - offset in the frame.
    Eigen::Matrix3d H_true = Eigen::Matrix3d::Identity();
    H_true(0, 2) = -motion.x / kFocal;
    H_true(1, 2) = -motion.y / kFocal;
    Eigen::Matrix3d H_init = H_true;
    H_init(0, 2) += 0.3 / kFocal;
    H_init(1, 2) -= 0.3 / kFocal;
    const detail::PhotometricAligner::Result r = aligner.Align(cur, valid, H_init);
    REQUIRE(r.success);
    const Eigen::Matrix3d error = r.H_cur_key - H_true;
    INFO("motion (" << motion.x << ", " << motion.y << ") px: zoom error " << error(0, 0) << " / " << error(1, 1)
                    << ", translation error " << error(0, 2) * kFocal << " / " << error(1, 2) * kFocal << " px");
    CHECK(std::abs(error(0, 0)) < 5e-5);
    CHECK(std::abs(error(1, 1)) < 5e-5);
    CHECK(std::hypot(error(0, 2), error(1, 2)) * kFocal < 0.004);
  }
}
