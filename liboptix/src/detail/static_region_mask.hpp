// Image regions whose content is fixed in the image (it moves with the camera, not with the floor): a drape or a
// sheet hanging in front of the lens, the specular hot spots of the ring light. Such content pulls an alignment
// toward zero motion and hides floor; the tracker excludes it from the photometric template, the alignment and the
// features.
//
// Physics. Seen in image coordinates, the floor's texture moves under the camera while fixed content stays put. Over
// frames whose floor has moved by more than the texture's correlation length from one to the next, the image
// gradient g_t(x) of a floor pixel is a fresh random vector each time, so its temporal mean G(x) tends to zero,
// while that of fixed content stays (its gradient is the same in every frame; a global exposure gain only scales
// it). The share of a pixel's gradient energy that is fixed,
//     r(x) = |G(x)|^2 / E(x),   G = mean_t g_t,  E = mean_t |g_t|^2,
// is ~1 for fixed content (below 1 only by sensor noise) and ~1 / N for the floor after N independent samples,
// whatever the texture, lens, scale or brightness: a pixel with r >= fixed_fraction and |G| >= min_gradient is
// fixed in the image. |G|^2 and E are summed over 3 x 3 pixels (more independent floor samples per decision), kept
// as exponential means (about `window` samples), so the mask follows a drape that is moved.
//
// Samples. A frame becomes a sample only when most of the view has changed since the last sample: at least
// min_changed_share of its textured pixels have a gradient that decorrelated (|g - g_last|^2 >= (|g|^2 +
// |g_last|^2) / 2, which a floor moved by a few px does and fixed content does not). This uses the images alone,
// not the tracker's motion estimate, which fixed content may have pulled to zero; a standing camera adds no samples
// (nothing is flagged), and neither does a view that is mostly fixed (then nothing is flagged either). Pixels of the
// flat inside of a uniform occluder carry no gradient and are never selected by the alignment anyway; the dilation
// (dilate_px) covers the smoothing and local-mean support next to the flagged pixels.
//
// Works on a reduced image (the aligner's pyramid level, 1/2^level of the rectified frame). Allocation-free once
// sized (tests/test_hot_path_alloc).
#pragma once

#include "optix/features.hpp"
#include "optix/types.hpp"

#include <opencv2/core.hpp>

namespace optix::detail {

struct StaticRegionOptions {
  /// Pyramid level of the images given to Offer (the mask is in that level's pixels).
  int level = 2;
  /// A frame is a sample when at least this share (0..1) of its textured pixels changed since the last sample.
  double min_changed_share = 0.3;
  /// Exponential window of the temporal means, samples (the first ones form a plain running mean).
  double window = 8.0;
  /// Samples before the mask is used (before that nothing is flagged).
  int min_samples = 6;
  /// Fixed share of the gradient energy above which a pixel is fixed in the image (0..1).
  double fixed_fraction = 0.6;
  /// Smallest gradient of a flagged (and of a textured) pixel, grey levels per level px (weaker fixed structure,
  /// e.g. the smooth vignetting, is harmless and below the aligner's own gradient threshold).
  double min_gradient = 1.0;
  /// Dilation of the flagged pixels, level px.
  int dilate_px = 2;
};

class StaticRegionMask {
 public:
  explicit StaticRegionMask(const StaticRegionOptions& options = StaticRegionOptions()) : options_(options) {}

  /// Forgets every sample (the mask becomes empty).
  void Reset();
  /// Offers a frame: level_image is the rectified frame at pyramid level options.level (8-bit), valid its valid
  /// mask at that level (255 valid; same size for every call). Returns true when it became a sample (the mask was
  /// updated).
  bool Offer(const cv::Mat& level_image, const cv::Mat& valid);

  /// True once min_samples samples are in (mask() may then flag pixels).
  bool active() const { return samples_ >= options_.min_samples; }
  /// CV_8UC1 at the level's size: 255 where content is fixed in the image; empty before the first sample.
  const cv::Mat& mask() const { return mask_; }
  /// Share of valid level pixels flagged (0 when inactive).
  double flagged_fraction() const { return active() ? flagged_fraction_ : 0.0; }
  /// Share of textured pixels changed since the last sample, as measured by the last Offer.
  double changed_share() const { return changed_share_; }
  int samples() const { return samples_; }
  int level() const { return options_.level; }
  /// Whether rectified (level-0) pixel (u, v) is flagged (false when inactive or outside).
  bool Flagged(double u, double v) const;
  /// Drops the features on flagged pixels (in place, no allocation; descriptors compacted within their rows).
  void FilterFeatures(FrameFeatures* features) const;
  /// The same on a copy of mask() taken while active() (level: level()), for work on another thread while this
  /// mask changes (FrameTracker's deferred keyframe job).
  static void FilterFeatures(const cv::Mat& mask, int level, FrameFeatures* features);

 private:
  void Update(const cv::Mat& valid);

  StaticRegionOptions options_;
  int samples_ = 0;
  double flagged_fraction_ = 0.0, changed_share_ = 0.0;
  cv::Mat cur_gx_, cur_gy_, last_gx_, last_gy_;      // the offered frame's and the last sample's gradients
  cv::Mat gradient_weight_;                          // 1 where a central difference is inside the view
  const unsigned char* valid_source_ = nullptr;
  cv::Mat gx_, gy_, energy_;                         // per-pixel temporal means (float)
  cv::Mat fixed2_, pool_fixed2_, pool_e_, pool_tmp_;  // |G|^2, and |G|^2 and E summed over 3 x 3
  cv::Mat flagged_, dilate_tmp_, mask_;
};

}  // namespace optix::detail
