// Rendered frame sequences shared by the tracker tests (header-only, tests only).
#pragma once

#include "optix/camera.hpp"
#include "optix/sim/floor_texture.hpp"
#include "optix/sim/renderer.hpp"
#include "optix/types.hpp"

#include <opencv2/core.hpp>

#include <memory>
#include <vector>

namespace optix::sim::testing {

/// The terrazzo floor texture with `seed`.
inline std::unique_ptr<FloorTexture> TerrazzoTexture(int seed) {
  TextureOptions texture_options;
  texture_options.kind = TextureKind::kTerrazzo;
  texture_options.seed = seed;
  return MakeFloorTexture(texture_options);
}

/// Frames of a clean terrazzo floor (texture seed 9, no motion blur) and the camera's true poses.
struct SteppedSequence {
  std::vector<cv::Mat> frames;
  std::vector<SE2> T_world_cam;
};

/// num_frames frames seen by `calib`, the camera starting at (20 mm, 30 mm, -0.2 rad) and moving by `step` (camera
/// frame) from each frame to the next; frame k's sensor noise seed is 100 + k. The default step, 4 mm and 0.3 deg a
/// frame, puts keyframe switches and feature frames inside a few dozen frames at 644x482.
inline SteppedSequence RenderSteppedTerrazzo(const CameraCalibration& calib, int num_frames,
                                             const SE2& step = SE2(1.0, 4.0, DegToRad(0.3))) {
  SteppedSequence s;
  const auto texture = TerrazzoTexture(9);
  RenderOptions render;
  render.max_time_samples = 1;
  render.supersampling = 1;
  SE2 T_world_cam(20.0, 30.0, -0.2);
  for (int k = 0; k < num_frames; ++k) {
    s.frames.push_back(RenderFrame(*texture, calib, T_world_cam, T_world_cam, render, 100 + k));
    s.T_world_cam.push_back(T_world_cam);
    T_world_cam = T_world_cam * step;
  }
  return s;
}

}  // namespace optix::sim::testing
