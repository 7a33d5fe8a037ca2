// FrameTracker with the per-frame relative tilt (FrameTrackerOptions::estimate_relative_tilt): a keyframe switch
// whose wobble changed by more than the refinement's correction limit is still refined, measured with its relative
// tilt and feeds the keyframe tilt chain; the reported floor normal is the frame's.
#include "optix/frame_tracker.hpp"
#include "optix/sim/floor_texture.hpp"
#include "optix/sim/renderer.hpp"

#include "sim_test_cameras.hpp"
#include "sim_test_sequences.hpp"

#include <catch2/catch.hpp>

#include <Eigen/Geometry>

#include <algorithm>
#include <cmath>

using namespace optix;

namespace {

// The calibration with the floor normal turned by a wobble (rotation about the optical x then y axis, rad), as
// sim::Disturbances::CalibrationAt renders it.
CameraCalibration Wobbled(const CameraCalibration& calibration, double wx_rad, double wy_rad) {
  CameraCalibration c = calibration;
  const Eigen::Matrix3d r =
      (Eigen::AngleAxisd(wx_rad, Eigen::Vector3d::UnitX()) * Eigen::AngleAxisd(wy_rad, Eigen::Vector3d::UnitY()))
          .toRotationMatrix();
  c.floor_normal_cam = (r * c.floor_normal_cam).normalized();
  return c;
}

}  // namespace

TEST_CASE("A switch frame whose wobble changed beyond the correction limit is refined with its relative tilt",
          "[frame_tracker][relative_tilt]") {
  const CameraCalibration calib = sim::testing::TrackerTestCamera(0.7);
  const auto texture = sim::testing::TerrazzoTexture(5);
  sim::RenderOptions render;
  render.max_time_samples = 1;
  FrameTrackerOptions options;
  options.estimate_relative_tilt = true;
  FrameTracker tracker(calib, options);
  const double mm_per_px = tracker.mm_per_px();
  // A keyframe step of 40 % of the view across a wobble change of 0.25 deg per axis (0.35 deg in all, more than
  // the +-0.15 deg wobble's usual swing over one step): its view shift, d * 6.2e-3 rad = 1.05 mm, is 2.2 px here,
  // over photometric_max_correction_px (2): a feature fit, which takes the shift into its translation, and the
  // motion measured with the relative tilt differ by that much. The keyframe's tilt is the calibration's (what the
  // tracker assumes for its first keyframe): an unknown keyframe tilt e would bias the relative tilt fitted on a
  // step this long by ~0.8 e (the two share the homography's affine rank-one term t (e_y, -e_x)).
  const SE2 T_world_cam0(120.0, -40.0, DegToRad(10.0));
  const SE2 T_cam0_cam1(0.25 * calib.image_width * mm_per_px, 0.2 * calib.image_height * mm_per_px, DegToRad(3.0));
  const double w = DegToRad(0.25);
  const cv::Mat f0 = sim::RenderFrame(*texture, calib, T_world_cam0, T_world_cam0, render, 1);
  const SE2 T_world_cam1 = T_world_cam0 * T_cam0_cam1;
  const cv::Mat f1 = sim::RenderFrame(*texture, Wobbled(calib, w, -w), T_world_cam1, T_world_cam1, render, 2);
  REQUIRE(tracker.Track(f0, 0).status == TrackStatus::kOk);
  const TrackResult r1 = tracker.Track(f1, 33333333);
  INFO(TrackStatusName(r1.status) << " " << r1.reason);
  // Refined (a rejected refinement is degraded and keeps the feature fit, view shift included).
  CHECK(r1.status == TrackStatus::kOk);
  const SE2 error = T_cam0_cam1.inverse() * r1.T_prev_cur;
  const double error_px = error.translation_mm().norm() / mm_per_px;
  // Without the relative tilt the error is the view shift.
  CHECK(error_px < 0.3);
  // The reported floor normal is the frame's: the calibrated one turned by the keyframe's tilt and the relative
  // tilt (a normal turned the other way would be 0.7 deg off here).
  const Eigen::Vector3d true_normal = Wobbled(calib, w, -w).floor_normal_cam;
  CHECK(RadToDeg(std::acos(std::min(1.0, r1.floor_normal_cam.dot(true_normal)))) < 0.03);
  CHECK(std::abs(error.yaw_deg()) < 0.05);
}
