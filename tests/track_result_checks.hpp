// Catch2 checks shared by the tracker tests that compare two runs frame by frame (header-only, tests only).
#pragma once

#include "optix/frame_tracker.hpp"

#include <catch2/catch.hpp>

namespace optix::testing {

/// Checks that two TrackResults of the same frame agree bit for bit on status, path, keyframe switch and motion.
inline void CheckSameFrameMotion(const TrackResult& r, const TrackResult& e) {
  CHECK(r.status == e.status);
  CHECK(r.timing.path == e.timing.path);
  CHECK(r.keyframe_changed == e.keyframe_changed);
  CHECK(r.T_prev_cur.x_mm() == e.T_prev_cur.x_mm());
  CHECK(r.T_prev_cur.y_mm() == e.T_prev_cur.y_mm());
  CHECK(r.T_prev_cur.yaw_rad() == e.T_prev_cur.yaw_rad());
}

}  // namespace optix::testing
