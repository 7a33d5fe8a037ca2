#include "guidance_view.hpp"

#include <opencv2/imgproc.hpp>

#include <algorithm>
#include <cmath>
#include <cstdio>

namespace optix::track {
namespace {

const cv::Scalar kBackground(40, 40, 40);
const cv::Scalar kDarkZone(90, 90, 90);
const cv::Scalar kLightZone(150, 150, 150);
const cv::Scalar kSaved(230, 230, 230);
const cv::Scalar kTarget(40, 40, 230);
const cv::Scalar kOnTarget(60, 200, 60);
const cv::Scalar kCurrent(255, 200, 0);
const cv::Scalar kText(240, 240, 240);

std::string Format(const char* format, double a, double b = 0.0, double c = 0.0) {
  char text[160];
  std::snprintf(text, sizeof(text), format, a, b, c);
  return text;
}

}  // namespace

cv::Mat RenderGuidanceView(const TrackerResult& result, const std::vector<SavedPositionInfo>& saved,
                           const GuidanceViewOptions& options) {
  const int size = std::max(200, options.size_px);
  cv::Mat view(size, size, CV_8UC3, kBackground);
  const SE2 T_base_world = result.T_world_base.inverse();
  const cv::Point2d centre(size / 2.0, size / 2.0);

  // Scale: the farthest saved position (or the target, when one is active) fits; never closer than 20 mm, so the
  // 5 mm disc stays readable when the base is on target.
  double range_mm = 20.0;
  for (const SavedPositionInfo& s : saved) {
    const double d = (T_base_world * s.T_world_base).translation_mm().norm();
    if (!result.guidance.has_target || s.name == result.guidance.target_name) range_mm = std::max(range_mm, 1.25 * d);
  }
  range_mm = std::min(range_mm, 20000.0);
  const double px_per_mm = (size / 2.0 - 30.0) / range_mm;
  // Base frame (X right, Y forward) -> view pixels (forward is up).
  auto to_px = [&](const Eigen::Vector2d& p_base_mm) {
    return cv::Point2d(centre.x + p_base_mm.x() * px_per_mm, centre.y - p_base_mm.y() * px_per_mm);
  };
  auto to_pt = [](const cv::Point2d& p) { return cv::Point(cvRound(p.x), cvRound(p.y)); };

  const double marker_px = 14.0;
  for (const SavedPositionInfo& s : saved) {
    const SE2 T_base_saved = T_base_world * s.T_world_base;
    const cv::Point2d c = to_px(T_base_saved.translation_mm());
    const bool is_target = result.guidance.has_target && s.name == result.guidance.target_name;
    const cv::Scalar colour = is_target ? (result.guidance.on_target ? kOnTarget : kTarget) : kSaved;
    // Forward direction of the saved pose, in view pixels.
    const Eigen::Vector2d forward = T_base_saved.rotation() * Eigen::Vector2d(0.0, 1.0);
    const cv::Point2d dir(forward.x(), -forward.y());
    if (is_target) {
      const double zone_px = std::max(3.0, options.position_tolerance_mm * px_per_mm);
      const double wedge_px = std::max(4.0 * marker_px, zone_px * 3.0);
      const double heading_deg = std::atan2(dir.y, dir.x) * 180.0 / kPi;
      cv::ellipse(view, to_pt(c), cv::Size(cvRound(wedge_px), cvRound(wedge_px)), heading_deg,
                  -options.yaw_tolerance_deg, options.yaw_tolerance_deg, kLightZone, cv::FILLED, cv::LINE_AA);
      cv::circle(view, to_pt(c), cvRound(zone_px), kDarkZone, cv::FILLED, cv::LINE_AA);
    }
    cv::circle(view, to_pt(c), cvRound(marker_px), colour, 2, cv::LINE_AA);
    const cv::Point2d side(-dir.y, dir.x);
    cv::line(view, to_pt(c - side * marker_px * 1.4), to_pt(c + side * marker_px * 1.4), colour, 1, cv::LINE_AA);
    cv::line(view, to_pt(c - dir * marker_px * 1.4), to_pt(c + dir * marker_px * 1.4), colour, 1, cv::LINE_AA);
    cv::line(view, to_pt(c), to_pt(c + dir * marker_px * 2.5), colour, 2, cv::LINE_AA);  // heading
    cv::putText(view, s.name, to_pt(c + cv::Point2d(marker_px + 4, -marker_px)), cv::FONT_HERSHEY_SIMPLEX, 0.45,
                colour, 1, cv::LINE_AA);
  }

  // Current base: a square with crosshairs, forward up.
  const int half = 10;
  cv::rectangle(view, cv::Point(cvRound(centre.x) - half, cvRound(centre.y) - half),
                cv::Point(cvRound(centre.x) + half, cvRound(centre.y) + half), kCurrent, 2, cv::LINE_AA);
  cv::line(view, cv::Point(cvRound(centre.x) - 2 * half, cvRound(centre.y)),
           cv::Point(cvRound(centre.x) + 2 * half, cvRound(centre.y)), kCurrent, 1, cv::LINE_AA);
  cv::line(view, cv::Point(cvRound(centre.x), cvRound(centre.y) - 3 * half),
           cv::Point(cvRound(centre.x), cvRound(centre.y) + 2 * half), kCurrent, 1, cv::LINE_AA);

  // Text panel.
  const SE2& pose = result.T_world_base;
  int y = 18;
  auto text = [&](const std::string& s, const cv::Scalar& colour) {
    cv::putText(view, s, cv::Point(8, y), cv::FONT_HERSHEY_SIMPLEX, 0.45, colour, 1, cv::LINE_AA);
    y += 18;
  };
  text(Format("x %.1f mm  y %.1f mm  yaw %.2f deg", pose.x_mm(), pose.y_mm(), pose.yaw_deg()), kText);
  text(std::string(TrackStatusName(result.status)) + "  " + LocalizationModeName(result.mode) + "  inliers " +
           std::to_string(result.num_inliers),
       result.status == TrackStatus::kLost ? kTarget : kText);
  if (result.guidance.has_target) {
    const Guidance& g = result.guidance;
    text("target " + g.target_name + (g.on_target ? "  ON TARGET" : ""), g.on_target ? kOnTarget : kTarget);
    text(Format("move %.1f mm right, %.1f mm forward, turn %.2f deg", g.base_delta_mm.x(), g.base_delta_mm.y(),
                g.yaw_delta_deg()),
         kText);
  }
  // Scale bar: 50 px.
  cv::line(view, cv::Point(8, size - 14), cv::Point(58, size - 14), kText, 2);
  cv::putText(view, Format("%.1f mm", 50.0 / px_per_mm), cv::Point(64, size - 10), cv::FONT_HERSHEY_SIMPLEX, 0.4,
              kText, 1, cv::LINE_AA);
  return view;
}

cv::Mat ComposeSideBySide(const cv::Mat& camera_grey, const cv::Mat& guidance_view) {
  cv::Mat camera_bgr;
  if (camera_grey.empty()) {
    camera_bgr = cv::Mat(guidance_view.rows, guidance_view.rows, CV_8UC3, cv::Scalar(0, 0, 0));
  } else {
    cv::Mat scaled;
    const double scale = static_cast<double>(guidance_view.rows) / camera_grey.rows;
    cv::resize(camera_grey, scaled, cv::Size(), scale, scale, cv::INTER_AREA);
    cv::cvtColor(scaled, camera_bgr, camera_grey.channels() == 1 ? cv::COLOR_GRAY2BGR : cv::COLOR_BGRA2BGR);
  }
  cv::Mat out;
  cv::hconcat(camera_bgr, guidance_view, out);
  // Even sizes keep video encoders happy.
  return out(cv::Rect(0, 0, out.cols & ~1, out.rows & ~1)).clone();
}

}  // namespace optix::track
