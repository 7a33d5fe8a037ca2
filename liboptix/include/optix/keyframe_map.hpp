// KeyframeMap: a compact map of all floor travelled, for relocalization after loss or a jump and for loop
// closure (beyond the thesis, its section 4.2 "future work": mosaic-style relocalization).
//
// A keyframe holds the floor points (cam frame, mm, float) and ORB descriptors of one view and the world pose of
// the base when it was seen; no images. Two indexes keep queries fast as the map grows:
//   - a spatial hash grid over the camera foot point in world (QueryNear: keyframes near a pose prior);
//   - an appearance index: locality-sensitive hashing of the 256-bit descriptors into several tables of
//     key_bits-bit keys (each key gathers random descriptor bits); a query votes for the keyframes that share
//     buckets with its descriptors (QueryAppearance: keyframes that look like the view, wherever they are).
// Both return candidates only; the caller verifies them geometrically (features.hpp: match + robust rigid fit).
#pragma once

#include "optix/types.hpp"

#include <Eigen/Core>
#include <opencv2/core.hpp>

#include <cstdint>
#include <string>
#include <unordered_map>
#include <vector>

namespace optix {

struct FrameFeatures;

/// One stored view of the floor.
struct Keyframe {
  int id = -1;
  /// Tracking segment: consecutive keyframes of one uninterrupted relative-tracking run share it; a loss or a
  /// restart starts a new one (odometry edges of the pose graph only join keyframes of one segment).
  int segment = 0;
  /// Best estimate of the base pose in world when the view was taken (updated by pose-graph optimization).
  SE2 T_world_base;
  /// The relative (odometry) estimate of the base at that time, in that segment's odometry frame.
  SE2 T_odom_base;
  TimestampNs t_ns = 0;
  /// Floor points in the keyframe's cam frame, mm; same order as descriptor rows.
  std::vector<Eigen::Vector2f> points_cam_mm;
  /// CV_8U, N x 32 ORB descriptors.
  cv::Mat descriptors;

  std::size_t size() const { return points_cam_mm.size(); }
};

/// Copies up to max_features of a frame's features into a keyframe's compact storage, spread over the view:
/// the points are bucketed in a 4 x 4 grid over their bounding box and the cells are emptied in turn, strongest
/// keypoint response first. max_features <= 0 keeps all.
void CompactFeatures(const FrameFeatures& features, int max_features, std::vector<Eigen::Vector2f>* points_cam_mm,
                     cv::Mat* descriptors);

/// Expands a keyframe's compact features into a FrameFeatures (keypoints_px get pt = floor point, mm, and
/// are meant only for code that needs one keypoint per feature).
FrameFeatures ToFrameFeatures(const std::vector<Eigen::Vector2f>& points_cam_mm, const cv::Mat& descriptors);

struct KeyframeMapOptions {
  /// Spatial grid cell, mm (> 0). About the radius of a typical QueryNear keeps a query to a 3 x 3 block.
  double grid_cell_mm = 40.0;
  /// Appearance index: number of hash tables (1..16) and bits per key (8..24). More tables find more true
  /// matches (recall); more bits make buckets smaller (speed) but each key stricter.
  int lsh_tables = 6;
  int lsh_key_bits = 16;
  /// Buckets holding more entries than this are skipped at query time (descriptors common to much of the
  /// floor carry no information; bounds the query time). >= 1.
  int lsh_max_bucket_size = 2000;
  /// Seed of the random choice of descriptor bits per table (fixed so a saved map reloads identically).
  std::uint64_t lsh_seed = 0x0b7e15162u;

  bool IsValid(std::string* error) const;
};

struct KeyframeCandidate {
  int id = -1;
  int votes = 0;            ///< QueryAppearance: descriptors sharing a bucket with the keyframe
  double distance_mm = 0.0; ///< QueryNear: camera foot point distance to the query position
};

class KeyframeMap {
 public:
  /// T_base_cam: the camera mounting (calibration), to place each keyframe's camera foot point in the grid.
  /// Throws std::invalid_argument when !options.IsValid().
  KeyframeMap(const KeyframeMapOptions& options, const SE2& T_base_cam);

  /// Adds a keyframe (descriptors CV_8U N x 32 matching points_cam_mm). id < 0 assigns the next free id; an
  /// explicit id must be unused. Returns the id. Throws std::invalid_argument on inconsistent input.
  int Add(Keyframe keyframe);

  /// Moves a keyframe (after pose-graph optimization) and reindexes it spatially.
  void SetPose(int id, const SE2& T_world_base);

  bool Contains(int id) const { return index_of_.count(id) != 0; }
  /// Position of keyframe id in keyframes() (the map only appends, so it never changes), -1 when unknown.
  int IndexOf(int id) const {
    const auto it = index_of_.find(id);
    return it == index_of_.end() ? -1 : it->second;
  }
  /// Throws std::out_of_range for an unknown id.
  const Keyframe& keyframe(int id) const;
  const std::vector<Keyframe>& keyframes() const { return keyframes_; }
  std::size_t size() const { return keyframes_.size(); }
  bool empty() const { return keyframes_.empty(); }
  int next_id() const { return next_id_; }
  const SE2& T_base_cam() const { return T_base_cam_; }
  const KeyframeMapOptions& options() const { return options_; }

  /// World position of a keyframe's camera foot point, mm.
  Eigen::Vector2d CameraPosition(const Keyframe& keyframe) const;

  /// Keyframes whose camera foot point lies within radius_mm of camera_position_world_mm, nearest first.
  std::vector<KeyframeCandidate> QueryNear(const Eigen::Vector2d& camera_position_world_mm, double radius_mm) const;

  /// The max_candidates keyframes with most appearance votes (and at least min_votes), most votes first.
  /// Not thread-safe (uses the map's vote scratch space): one query at a time per map.
  std::vector<KeyframeCandidate> QueryAppearance(const cv::Mat& descriptors, int max_candidates, int min_votes) const;

  /// Bytes held by keyframes and indexes (approximate), for reports.
  std::size_t MemoryBytes() const;

 private:
  std::int64_t CellKey(const Eigen::Vector2d& position_mm) const;
  std::uint32_t HashKey(const std::uint8_t* descriptor, int table) const;
  void IndexSpatially(int index);
  void UnindexSpatially(int index);

  KeyframeMapOptions options_;
  SE2 T_base_cam_;
  std::vector<Keyframe> keyframes_;
  std::unordered_map<int, int> index_of_;  // id -> index into keyframes_
  int next_id_ = 0;
  std::unordered_map<std::int64_t, std::vector<int>> grid_;   // cell -> keyframe indexes
  std::vector<std::int64_t> cell_of_;                          // keyframe index -> its cell
  std::vector<std::vector<int>> lsh_bits_;                     // table -> descriptor bit positions
  std::vector<std::vector<std::vector<std::int32_t>>> lsh_buckets_;  // table -> key -> keyframe indexes
  mutable std::vector<std::int32_t> votes_;                    // scratch, one per keyframe
};

}  // namespace optix
