#include "optix/keyframe_map.hpp"

#include "optix/features.hpp"

#include <algorithm>
#include <cmath>
#include <numeric>
#include <random>
#include <stdexcept>

namespace optix {

namespace {
// Grid cell (cx, cy) -> one 64-bit key. Packed as unsigned: left-shifting a negative signed value is undefined.
std::int64_t PackCell(std::int64_t cx, std::int64_t cy) {
  const std::uint64_t key = (static_cast<std::uint64_t>(cx) << 32) ^ (static_cast<std::uint64_t>(cy) & 0xffffffffULL);
  return static_cast<std::int64_t>(key);
}
}  // namespace

void CompactFeatures(const FrameFeatures& features, int max_features, std::vector<Eigen::Vector2f>* points_cam_mm,
                     cv::Mat* descriptors) {
  const int n = static_cast<int>(features.points_cam_mm.size());
  if (features.descriptors.rows != n || (n > 0 && features.descriptors.cols != 32))
    throw std::invalid_argument("CompactFeatures: descriptors must be N x 32 matching points_cam_mm");
  std::vector<int> chosen;
  if (max_features <= 0 || n <= max_features) {
    chosen.resize(n);
    std::iota(chosen.begin(), chosen.end(), 0);
  } else {
    Eigen::Vector2d lo = features.points_cam_mm[0], hi = lo;
    for (const auto& p : features.points_cam_mm) {
      lo = lo.cwiseMin(p);
      hi = hi.cwiseMax(p);
    }
    constexpr int kGrid = 4;
    const Eigen::Vector2d span = (hi - lo).cwiseMax(Eigen::Vector2d(1e-6, 1e-6));
    std::vector<std::vector<int>> cells(kGrid * kGrid);
    for (int i = 0; i < n; ++i) {
      const Eigen::Vector2d f = (features.points_cam_mm[i] - lo).cwiseQuotient(span) * kGrid;
      const int cx = std::clamp(static_cast<int>(f.x()), 0, kGrid - 1);
      const int cy = std::clamp(static_cast<int>(f.y()), 0, kGrid - 1);
      cells[cy * kGrid + cx].push_back(i);
    }
    const bool has_response = features.keypoints_px.size() == static_cast<std::size_t>(n);
    for (auto& cell : cells) {
      if (has_response)
        std::stable_sort(cell.begin(), cell.end(), [&](int a, int b) {
          return features.keypoints_px[a].response > features.keypoints_px[b].response;
        });
    }
    for (std::size_t round = 0; static_cast<int>(chosen.size()) < max_features; ++round) {
      bool any = false;
      for (const auto& cell : cells) {
        if (round < cell.size()) {
          chosen.push_back(cell[round]);
          any = true;
          if (static_cast<int>(chosen.size()) == max_features) break;
        }
      }
      if (!any) break;
    }
    std::sort(chosen.begin(), chosen.end());
  }
  points_cam_mm->resize(chosen.size());
  *descriptors = cv::Mat(static_cast<int>(chosen.size()), 32, CV_8U);
  for (std::size_t k = 0; k < chosen.size(); ++k) {
    (*points_cam_mm)[k] = features.points_cam_mm[chosen[k]].cast<float>();
    features.descriptors.row(chosen[k]).copyTo(descriptors->row(static_cast<int>(k)));
  }
}

FrameFeatures ToFrameFeatures(const std::vector<Eigen::Vector2f>& points_cam_mm, const cv::Mat& descriptors) {
  FrameFeatures features;
  features.points_cam_mm.reserve(points_cam_mm.size());
  features.keypoints_px.reserve(points_cam_mm.size());
  for (const auto& p : points_cam_mm) {
    features.points_cam_mm.push_back(p.cast<double>());
    features.keypoints_px.emplace_back(cv::Point2f(p.x(), p.y()), 31.0f);
  }
  features.descriptors = descriptors;
  return features;
}

bool KeyframeMapOptions::IsValid(std::string* error) const {
  auto fail = [error](const char* message) {
    if (error != nullptr) *error = message;
    return false;
  };
  if (!(std::isfinite(grid_cell_mm) && grid_cell_mm > 0.0)) return fail("KeyframeMapOptions.grid_cell_mm must be > 0");
  if (lsh_tables < 1 || lsh_tables > 16) return fail("KeyframeMapOptions.lsh_tables must be in 1..16");
  if (lsh_key_bits < 8 || lsh_key_bits > 24) return fail("KeyframeMapOptions.lsh_key_bits must be in 8..24");
  if (lsh_max_bucket_size < 1) return fail("KeyframeMapOptions.lsh_max_bucket_size must be >= 1");
  return true;
}

KeyframeMap::KeyframeMap(const KeyframeMapOptions& options, const SE2& T_base_cam)
    : options_(options), T_base_cam_(T_base_cam) {
  std::string error;
  if (!options_.IsValid(&error)) throw std::invalid_argument(error);
  std::mt19937_64 rng(options_.lsh_seed);
  lsh_bits_.resize(options_.lsh_tables);
  lsh_buckets_.resize(options_.lsh_tables);
  for (int t = 0; t < options_.lsh_tables; ++t) {
    std::vector<int> all(256);
    std::iota(all.begin(), all.end(), 0);
    for (int k = 0; k < options_.lsh_key_bits; ++k) {  // partial Fisher-Yates: distinct bits per table
      std::uniform_int_distribution<int> pick(k, 255);
      std::swap(all[k], all[pick(rng)]);
    }
    lsh_bits_[t].assign(all.begin(), all.begin() + options_.lsh_key_bits);
    lsh_buckets_[t].resize(std::size_t{1} << options_.lsh_key_bits);
  }
}

std::int64_t KeyframeMap::CellKey(const Eigen::Vector2d& position_mm) const {
  const std::int64_t cx = static_cast<std::int64_t>(std::floor(position_mm.x() / options_.grid_cell_mm));
  const std::int64_t cy = static_cast<std::int64_t>(std::floor(position_mm.y() / options_.grid_cell_mm));
  return PackCell(cx, cy);
}

std::uint32_t KeyframeMap::HashKey(const std::uint8_t* descriptor, int table) const {
  std::uint32_t key = 0;
  for (int bit : lsh_bits_[table]) key = (key << 1) | ((descriptor[bit >> 3] >> (bit & 7)) & 1u);
  return key;
}

Eigen::Vector2d KeyframeMap::CameraPosition(const Keyframe& keyframe) const {
  return (keyframe.T_world_base * T_base_cam_).translation_mm();
}

void KeyframeMap::IndexSpatially(int index) {
  const std::int64_t key = CellKey(CameraPosition(keyframes_[index]));
  cell_of_[index] = key;
  grid_[key].push_back(index);
}

void KeyframeMap::UnindexSpatially(int index) {
  auto it = grid_.find(cell_of_[index]);
  if (it == grid_.end()) return;
  auto& cell = it->second;
  cell.erase(std::remove(cell.begin(), cell.end(), index), cell.end());
  if (cell.empty()) grid_.erase(it);
}

int KeyframeMap::Add(Keyframe keyframe) {
  if (keyframe.descriptors.rows != static_cast<int>(keyframe.points_cam_mm.size()) ||
      (keyframe.descriptors.rows > 0 && (keyframe.descriptors.cols != 32 || keyframe.descriptors.type() != CV_8U)))
    throw std::invalid_argument("KeyframeMap::Add: descriptors must be CV_8U N x 32 matching points_cam_mm");
  if (!keyframe.T_world_base.IsFinite() || !keyframe.T_odom_base.IsFinite())
    throw std::invalid_argument("KeyframeMap::Add: pose is not finite");
  if (keyframe.id < 0) keyframe.id = next_id_;
  if (Contains(keyframe.id)) throw std::invalid_argument("KeyframeMap::Add: id " + std::to_string(keyframe.id) + " in use");
  if (!keyframe.descriptors.isContinuous()) keyframe.descriptors = keyframe.descriptors.clone();
  next_id_ = std::max(next_id_, keyframe.id + 1);
  const int index = static_cast<int>(keyframes_.size());
  const int id = keyframe.id;
  keyframes_.push_back(std::move(keyframe));
  index_of_[id] = index;
  cell_of_.push_back(0);
  IndexSpatially(index);
  const Keyframe& stored = keyframes_.back();
  for (int row = 0; row < stored.descriptors.rows; ++row) {
    const std::uint8_t* d = stored.descriptors.ptr<std::uint8_t>(row);
    for (int t = 0; t < options_.lsh_tables; ++t) {
      auto& bucket = lsh_buckets_[t][HashKey(d, t)];
      if (bucket.empty() || bucket.back() != index) bucket.push_back(index);  // one vote per keyframe and bucket
    }
  }
  votes_.push_back(0);
  return id;
}

void KeyframeMap::SetPose(int id, const SE2& T_world_base) {
  const int index = index_of_.at(id);
  keyframes_[index].T_world_base = T_world_base;
  // A pose-graph correction moves most keyframes by far less than a cell: re-index only those that change cell.
  if (CellKey(CameraPosition(keyframes_[index])) == cell_of_[index]) return;
  UnindexSpatially(index);
  IndexSpatially(index);
}

const Keyframe& KeyframeMap::keyframe(int id) const { return keyframes_[index_of_.at(id)]; }

std::vector<KeyframeCandidate> KeyframeMap::QueryNear(const Eigen::Vector2d& camera_position_world_mm,
                                                      double radius_mm) const {
  std::vector<KeyframeCandidate> result;
  if (!(radius_mm >= 0.0) || !camera_position_world_mm.allFinite()) return result;
  const double cell = options_.grid_cell_mm;
  const std::int64_t x0 = static_cast<std::int64_t>(std::floor((camera_position_world_mm.x() - radius_mm) / cell));
  const std::int64_t x1 = static_cast<std::int64_t>(std::floor((camera_position_world_mm.x() + radius_mm) / cell));
  const std::int64_t y0 = static_cast<std::int64_t>(std::floor((camera_position_world_mm.y() - radius_mm) / cell));
  const std::int64_t y1 = static_cast<std::int64_t>(std::floor((camera_position_world_mm.y() + radius_mm) / cell));
  if ((x1 - x0 + 1) * (y1 - y0 + 1) > 1000000) return result;  // absurd radius: caller should use appearance
  for (std::int64_t cx = x0; cx <= x1; ++cx) {
    for (std::int64_t cy = y0; cy <= y1; ++cy) {
      auto it = grid_.find(PackCell(cx, cy));
      if (it == grid_.end()) continue;
      for (int index : it->second) {
        const double d = (CameraPosition(keyframes_[index]) - camera_position_world_mm).norm();
        if (d <= radius_mm) result.push_back({keyframes_[index].id, 0, d});
      }
    }
  }
  std::sort(result.begin(), result.end(),
            [](const KeyframeCandidate& a, const KeyframeCandidate& b) { return a.distance_mm < b.distance_mm; });
  return result;
}

std::vector<KeyframeCandidate> KeyframeMap::QueryAppearance(const cv::Mat& descriptors, int max_candidates,
                                                            int min_votes) const {
  std::vector<KeyframeCandidate> result;
  if (descriptors.empty() || descriptors.cols != 32 || descriptors.type() != CV_8U || max_candidates <= 0) return result;
  std::vector<int> touched;
  for (int row = 0; row < descriptors.rows; ++row) {
    const std::uint8_t* d = descriptors.ptr<std::uint8_t>(row);
    for (int t = 0; t < options_.lsh_tables; ++t) {
      const auto& bucket = lsh_buckets_[t][HashKey(d, t)];
      if (static_cast<int>(bucket.size()) > options_.lsh_max_bucket_size) continue;
      for (std::int32_t index : bucket) {
        if (votes_[index]++ == 0) touched.push_back(index);
      }
    }
  }
  for (int index : touched) {
    if (votes_[index] >= min_votes) result.push_back({keyframes_[index].id, votes_[index], 0.0});
    votes_[index] = 0;
  }
  const std::size_t keep = std::min<std::size_t>(result.size(), static_cast<std::size_t>(max_candidates));
  std::partial_sort(result.begin(), result.begin() + keep, result.end(),
                    [](const KeyframeCandidate& a, const KeyframeCandidate& b) {
                      return a.votes != b.votes ? a.votes > b.votes : a.id < b.id;
                    });
  result.resize(keep);
  return result;
}

std::size_t KeyframeMap::MemoryBytes() const {
  std::size_t bytes = 0;
  for (const Keyframe& k : keyframes_) bytes += sizeof(Keyframe) + k.size() * (sizeof(Eigen::Vector2f) + 32);
  for (const auto& table : lsh_buckets_) {
    bytes += table.size() * sizeof(std::vector<std::int32_t>);
    for (const auto& bucket : table) bytes += bucket.capacity() * sizeof(std::int32_t);
  }
  bytes += grid_.size() * 64 + keyframes_.size() * 32;
  return bytes;
}

}  // namespace optix
