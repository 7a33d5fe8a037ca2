// Floor features: ORB keypoints on the rectified floor image, their floor positions, descriptor matching and a
// robust rigid 2-D fit. Shared by the FrameTracker (frame to keyframe) and the LoopCloser (frame to stored
// place), so both see the floor through the same detector and the same estimator.
//
// Frames and units: keypoints are in rectified pixels (Rectifier: u = cx + X / s, v = cy - Y / s); floor points
// are in the cam frame in mm (types.hpp). A rigid fit returns T_a_b in floor mm: p_a = T_a_b * p_b.
#pragma once

#include "optix/types.hpp"

#include <Eigen/Core>
#include <opencv2/core.hpp>

#include <cstdint>
#include <memory>
#include <string>
#include <vector>

namespace optix {

class Rectifier;

/// Features of one frame. All three containers have the same length and index order.
struct FrameFeatures {
  /// Floor point of each keypoint in the cam frame of that frame, mm.
  std::vector<Eigen::Vector2d> points_cam_mm;
  /// Keypoints in the rectified image, px (sub-pixel where the extractor refines them).
  std::vector<cv::KeyPoint> keypoints_px;
  /// CV_8U, N x 32: one 256-bit ORB descriptor per row.
  cv::Mat descriptors;

  std::size_t size() const { return keypoints_px.size(); }
  bool empty() const { return keypoints_px.empty(); }
  void clear();
};

struct FeatureExtractorOptions {
  /// Upper bound on the number of features per frame (over all grid cells). Range 10..100000.
  int max_features = 1000;
  /// Grid bucketing: the image is split into grid_cols x grid_rows cells and each cell keeps at most
  /// max_features / (cells) of its strongest corners, so features cover the whole floor view. 1 x 1 disables it.
  int grid_cols = 8;
  int grid_rows = 6;
  /// FAST intensity threshold (grey levels, 1..255). Cells that find too few corners retry at
  /// min_fast_threshold, so low-contrast floors still give features.
  int fast_threshold = 12;
  int min_fast_threshold = 4;
  /// Pyramid levels; 1 (a single level) where the floor scale is fixed, which is the rectified case.
  int num_levels = 1;
  /// Scale between pyramid levels (> 1), used only when num_levels > 1.
  double scale_factor = 1.2;
  /// ORB patch size (px, odd, >= 7); also the border kept free of keypoints in addition to the mask.
  int patch_size_px = 31;
  /// Refine each keypoint to sub-pixel with cv::cornerSubPix (px window half-size; 0 disables).
  int subpixel_window_px = 2;

  /// True when every field is in range; otherwise writes a one-line reason naming the field.
  bool IsValid(std::string* error) const;
};

/// ORB detection with grid bucketing inside a mask. Stateless after construction; Extract is thread-safe.
class FeatureExtractor {
 public:
  /// Throws std::invalid_argument when !options.IsValid().
  explicit FeatureExtractor(const FeatureExtractorOptions& options);

  const FeatureExtractorOptions& options() const { return options_; }

  /// Detects and describes features in an 8-bit grey image. mask: empty (whole image) or CV_8UC1 of the image
  /// size, non-zero where pixels are valid; keypoints whose descriptor patch touches an invalid pixel are dropped.
  /// Fills keypoints_px and descriptors; points_cam_mm is left empty (see AssignFloorPoints).
  void Extract(const cv::Mat& image, const cv::Mat& mask, FrameFeatures* features) const;

  /// Extract on a rectified floor image with the rectifier's valid mask, then AssignFloorPoints.
  void ExtractFloor(const Rectifier& rectifier, const cv::Mat& rectified, FrameFeatures* features) const;

  /// Computes now what the first Extract with this mask (images of image_size) would compute first: the mask
  /// eroded by the descriptor patch, the costliest step of that call. Optional (a tracker calls it at
  /// construction, so its first frame does not pay it). mask: empty or CV_8UC1 of image_size. Thread-safe.
  void PrepareMask(cv::Size image_size, const cv::Mat& mask) const;

 private:
  FeatureExtractorOptions options_;
  // The usable-keypoint mask (mask eroded by the descriptor patch: a large elliptic erosion, the costliest step)
  // of the last mask seen, reused while the same mask comes again (content compared). Guarded: Extract stays
  // thread-safe.
  struct UsableCache;
  cv::Mat Usable(cv::Size size, const cv::Mat& mask) const;  // the cached usable mask for this mask
  std::shared_ptr<UsableCache> usable_cache_;
};

/// Sets points_cam_mm from keypoints_px through the rectifier (exact, linear).
void AssignFloorPoints(const Rectifier& rectifier, FrameFeatures* features);

/// One correspondence: query index into the first feature set, train index into the second.
struct FeatureMatch {
  int query = -1;
  int train = -1;
  int hamming = 0;  ///< descriptor distance, bits (0..256)
};

struct MatchOptions {
  /// Lowe ratio test d1 / d2 < ratio (thesis eq. 18, 0.8). 1 disables it.
  double ratio = 0.8;
  /// Reject matches whose best Hamming distance exceeds this (bits, 0..256).
  int max_hamming = 256;
  /// Keep only mutual nearest neighbours (cross check).
  bool cross_check = false;
  /// Guided matching: when > 0 a query may only match train features whose floor point lies within this
  /// radius (mm) of the predicted position T_train_query * query point. <= 0: unconstrained brute force.
  double search_radius_mm = 0.0;
};

/// Brute-force Hamming matching of query against train, two nearest neighbours + ratio test (thesis
/// section 2.2.4.1.2-3). With search_radius_mm > 0, T_train_query_prior predicts where each query lands (floor mm
/// of the train frame) and only candidates in that radius are compared (guided matching, needs points_cam_mm).
std::vector<FeatureMatch> MatchFeatures(const FrameFeatures& query, const FrameFeatures& train,
                                        const MatchOptions& options, const SE2& T_train_query_prior = SE2());

struct RigidFitOptions {
  /// RANSAC inlier threshold on the point transfer error, mm (> 0).
  double inlier_threshold_mm = 0.5;
  /// Upper bound on RANSAC hypotheses (two-point minimal samples).
  int max_iterations = 500;
  /// Stop early once this probability of having drawn an all-inlier sample is reached (0..1).
  double confidence = 0.999;
  /// Fewer inliers than this is a failure.
  int min_inliers = 6;
  /// Least-squares refinement rounds on the inlier set (each re-selects inliers with the refined motion).
  int refine_iterations = 3;
  /// Seed of the RANSAC sampler (deterministic for a given input).
  std::uint64_t seed = 1;

  bool IsValid(std::string* error) const;
};

struct RigidFitResult {
  bool success = false;
  std::string reason;  ///< why it failed, empty on success
  /// Best rigid motion with points_a ~= T_a_b * points_b, mm and rad.
  SE2 T_a_b;
  std::vector<int> inliers;      ///< indices into the input correspondences
  double rms_residual_mm = 0.0;  ///< RMS transfer error over the inliers
};

/// Closed-form weighted least-squares rigid motion (2-D Kabsch/Umeyama without scale): minimizes
/// sum w_i |a_i - T * b_i|^2. weights empty means all 1. Precondition: a.size() == b.size() >= 2.
SE2 FitRigid2DLeastSquares(const std::vector<Eigen::Vector2d>& points_a, const std::vector<Eigen::Vector2d>& points_b,
                           const std::vector<double>& weights = {});

/// Robust rigid motion between corresponding floor points: two-point RANSAC, then least squares on the inliers
/// (repeated refine_iterations times). Failures (too few points / inliers) are reported in the result.
RigidFitResult FitRigid2DRobust(const std::vector<Eigen::Vector2d>& points_a,
                                const std::vector<Eigen::Vector2d>& points_b, const RigidFitOptions& options);

}  // namespace optix
