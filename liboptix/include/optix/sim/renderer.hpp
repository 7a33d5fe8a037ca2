// Renderer: what the floor camera sees. One frame = the floor texture integrated over each pixel's footprint
// (supersampling through the exact FloorCamera model) and over the exposure (motion blur), then optics blur,
// ring-light vignetting, image-fixed specular hot spots and occluders, exposure gain, and sensor noise.
//
// Geometry: the sub-pixel sample at distorted pixel q sees the floor point
//   p_world = T_world_cam(t) * PixelToFloor(q)         (FloorCamera of the calibration passed for this frame)
// with pixel centres at integer coordinates (OpenCV convention); pixel (u, v) integrates [u-1/2, u+1/2] x
// [v-1/2, v+1/2] with supersampling x supersampling stratified samples. Samples whose ray is outside the lens
// model's invertible region see nothing (black, as a dark vignetted lens rim); the tracker masks them anyway.
#pragma once

#include "optix/camera.hpp"
#include "optix/sim/floor_texture.hpp"
#include "optix/types.hpp"

#include <opencv2/core.hpp>

#include <cstdint>
#include <string>
#include <vector>

namespace optix::sim {

/// A specular reflection of the ring light, fixed in the image (it moves with the camera, not the floor).
struct HotSpot {
  double u_px = 0.0, v_px = 0.0;  ///< centre, distorted pixel coordinates
  double sigma_px = 20.0;         ///< Gaussian radius
  double peak = 0.6;              ///< added signal at the centre, as a fraction of the white level
};

struct RenderOptions {
  /// Stratified samples per pixel along each axis (total supersampling^2 per pixel per time sample).
  int supersampling = 3;
  /// Motion blur: the exposure is split into time samples so that no point moves more than max_blur_step_px
  /// between two of them; at most max_time_samples (1 disables motion blur: the mid-exposure pose is used).
  int max_time_samples = 8;
  double max_blur_step_px = 0.75;
  /// Cap on samples per pixel (space x time). Beyond it, each time sample uses an interleaved subset of the spatial
  /// samples (every spatial sample still sees the exposure evenly): faster motion blur, slightly noisier. 0 = none.
  int max_samples_per_pixel = 27;
  /// Optics blur (defocus + lens PSF) as a Gaussian, px; 0 disables.
  double optics_blur_sigma_px = 0.5;
  /// Ring-light vignetting: fraction of illumination lost at the image corner (radial falloff ~ r^2, r^4); 0 off.
  double vignetting = 0.3;
  /// Mean grey value (8-bit DN) of reflectance 1 at the image centre at gain 1.
  double white_level_dn = 200.0;
  /// Exposure x lighting gain of this frame (flicker, auto-exposure): multiplies the signal.
  double gain = 1.0;
  /// Sensor: electrons at 255 DN (shot noise ~ sqrt(signal)); 0 disables shot noise.
  double full_well_electrons = 10000.0;
  /// Sensor read noise, electrons RMS; 0 disables.
  double read_noise_electrons = 12.0;
  /// Image-fixed specular hot spots, added before noise.
  std::vector<HotSpot> hot_spots;
  /// Image-fixed occluder (e.g. a drape hanging in front of the lens): CV_32FC1 alpha in [0, 1] of the image size
  /// and CV_32FC1 reflectance of the occluder; empty = none. Composited before optics blur.
  cv::Mat occluder_alpha;
  cv::Mat occluder_reflectance;
  /// Worker threads (cv::parallel_for_). 1 = the calling thread only. The image does not depend on it.
  int threads = 1;

  /// True when usable; otherwise a one-line reason naming the field.
  bool IsValid(std::string* error) const;
};

/// Renders one CV_8UC1 frame of calib_at_this_frame's image size.
///   texture: the floor, world frame.
///   calib_at_this_frame: the camera as it really is during this exposure (floor distance, tilt, lens).
///   T_world_cam_start/end: the camera floor frame in the world at the start and the end of the exposure; in
///     between the camera follows SE2::Interpolate (constant twist).
///   noise_seed: seeds the sensor noise; the same arguments give the same bytes.
/// Throws std::invalid_argument on invalid calibration or options. The lens's rays are computed once per lens and
/// supersampling and cached (a few MB per megapixel and sample), so the first frame of a lens is slower.
cv::Mat RenderFrame(const FloorTexture& texture, const CameraCalibration& calib_at_this_frame,
                    const SE2& T_world_cam_start, const SE2& T_world_cam_end, const RenderOptions& options,
                    std::uint64_t noise_seed);

/// Renders the noise-free, blur-free mean reflectance per pixel (CV_32FC1, NaN where any sample of the pixel misses
/// the floor) at one pose: the exact integral the frame starts from. For tests and ground truth.
cv::Mat RenderReflectance(const FloorTexture& texture, const CameraCalibration& calib, const SE2& T_world_cam,
                          int supersampling, int threads = 1);

/// 255 where every sample of the pixel sees the floor through the valid lens region, 0 elsewhere.
cv::Mat RenderValidMask(const CameraCalibration& calib, int supersampling);

}  // namespace optix::sim
