// The guidance view of optix-track --display / --render, after the thesis GUI (section 2.2.4.4, Fig. 25-27):
// the current base pose as a square with crosshairs in the centre (forward = up), saved positions as circles with
// crosshairs and a heading line, the active target red (green within tolerance), and around it the position
// tolerance disc (dark grey, 5 mm) and the yaw tolerance wedge (light grey, +-3.1 deg).
#pragma once

#include "optix/tracker.hpp"

#include <opencv2/core.hpp>

#include <vector>

namespace optix::track {

struct GuidanceViewOptions {
  int size_px = 480;                   ///< square view, px
  double position_tolerance_mm = 5.0;  ///< radius of the dark grey disc
  double yaw_tolerance_deg = 3.1;      ///< half-angle of the light grey wedge
};

/// Draws the view (CV_8UC3 BGR, size_px square). The view is centred on and aligned with the current base.
cv::Mat RenderGuidanceView(const TrackerResult& result, const std::vector<SavedPositionInfo>& saved,
                           const GuidanceViewOptions& options);

/// The guidance view beside the camera frame (scaled to the view's height): what --render writes.
cv::Mat ComposeSideBySide(const cv::Mat& camera_grey, const cv::Mat& guidance_view);

}  // namespace optix::track
