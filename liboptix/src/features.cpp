// Floor features: bucketed single-level ORB, guided matching and the robust rigid fit (features.hpp).
#include "optix/features.hpp"

#include "optix/rectifier.hpp"

#include "detail/corner_subpix.hpp"
#include "detail/hamming_match.hpp"

#include <opencv2/features2d.hpp>
#include <opencv2/imgproc.hpp>

#include <algorithm>
#include <cmath>
#include <cstdint>
#include <cstring>
#include <limits>
#include <mutex>
#include <random>
#include <stdexcept>

namespace optix {

void FrameFeatures::clear() {
  points_cam_mm.clear();
  keypoints_px.clear();
  descriptors.release();
}

bool FeatureExtractorOptions::IsValid(std::string* error) const {
  auto fail = [&](const char* message) {
    if (error) *error = message;
    return false;
  };
  if (max_features < 10 || max_features > 100000) return fail("features.max_features must be in 10..100000");
  if (grid_cols < 1 || grid_rows < 1 || grid_cols * grid_rows > max_features)
    return fail("features.grid_cols/grid_rows must be >= 1 and give at most max_features cells");
  if (fast_threshold < 1 || fast_threshold > 255) return fail("features.fast_threshold must be in 1..255");
  if (min_fast_threshold < 1 || min_fast_threshold > fast_threshold)
    return fail("features.min_fast_threshold must be in 1..fast_threshold");
  if (num_levels < 1 || num_levels > 16) return fail("features.num_levels must be in 1..16");
  if (!(scale_factor > 1.0) || scale_factor > 4.0) return fail("features.scale_factor must be in (1, 4]");
  if (patch_size_px < 7 || patch_size_px % 2 == 0) return fail("features.patch_size_px must be odd and >= 7");
  if (subpixel_window_px < 0 || subpixel_window_px > 10) return fail("features.subpixel_window_px must be in 0..10");
  return true;
}

struct FeatureExtractor::UsableCache {
  std::mutex mutex;
  cv::Mat mask;    // the mask it was computed for (a copy)
  cv::Size size;   // image size it was computed for
  cv::Mat usable;  // CV_8UC1 of the image size
};

FeatureExtractor::FeatureExtractor(const FeatureExtractorOptions& options)
    : options_(options), usable_cache_(std::make_shared<UsableCache>()) {
  std::string error;
  if (!options_.IsValid(&error)) throw std::invalid_argument("invalid feature extractor options: " + error);
}

namespace {

// Intensity-centroid orientation (ORB's oFAST), degrees as cv::KeyPoint::angle wants. The moments are sums of
// integers, so they are accumulated exactly in integers (a double sum of them is exact too, in any order: the
// same moments as a double accumulation, in a loop the compiler vectorizes).
float IntensityCentroidAngleDeg(const cv::Mat& image, const cv::Point& centre, int radius) {
  std::int64_t m10 = 0, m01 = 0;
  for (int dy = -radius; dy <= radius; ++dy) {
    const unsigned char* row = image.ptr<unsigned char>(centre.y + dy) + centre.x;
    const int half = static_cast<int>(std::sqrt(static_cast<double>(radius * radius - dy * dy)));
    int sum = 0, weighted = 0;
    for (int dx = -half; dx <= half; ++dx) {
      sum += row[dx];
      weighted += dx * row[dx];
    }
    m10 += weighted;
    m01 += static_cast<std::int64_t>(dy) * sum;
  }
  double angle = std::atan2(static_cast<double>(m01), static_cast<double>(m10)) * 180.0 / kPi;
  if (angle < 0.0) angle += 360.0;
  return static_cast<float>(angle);
}

// Two 8-bit single-channel images of one size hold the same bytes (row by row: no temporary image per call).
bool SameBytes(const cv::Mat& a, const cv::Mat& b) {
  for (int r = 0; r < a.rows; ++r)
    if (std::memcmp(a.ptr(r), b.ptr(r), static_cast<std::size_t>(a.cols)) != 0) return false;
  return true;
}

}  // namespace

void FeatureExtractor::PrepareMask(cv::Size image_size, const cv::Mat& mask) const {
  if (image_size.width <= 0 || image_size.height <= 0)
    throw std::invalid_argument("FeatureExtractor::PrepareMask: image size must be positive");
  if (!mask.empty() && (mask.type() != CV_8UC1 || mask.size() != image_size))
    throw std::invalid_argument("FeatureExtractor::PrepareMask: mask must be CV_8UC1 of the image size");
  (void)Usable(image_size, mask);
}

cv::Mat FeatureExtractor::Usable(cv::Size size, const cv::Mat& mask) const {
  const int radius = options_.patch_size_px / 2 + 1;
  // Keypoints whose descriptor patch (rotated, so a disc of the patch's half diagonal) stays in valid pixels.
  const int guard = static_cast<int>(std::ceil(radius * std::sqrt(2.0))) + 1;
  UsableCache& cache = *usable_cache_;
  std::lock_guard<std::mutex> lock(cache.mutex);
  const bool same_mask = cache.size == size && cache.mask.size() == mask.size() &&
                         (mask.empty() || SameBytes(cache.mask, mask));
  if (!same_mask || cache.usable.empty()) {
    cv::Mat fresh(size, CV_8UC1, cv::Scalar(0));
    if (size.width > 2 * guard && size.height > 2 * guard) {
      cv::Mat inner = fresh(cv::Rect(guard, guard, size.width - 2 * guard, size.height - 2 * guard));
      if (mask.empty()) {
        inner.setTo(255);
      } else {
        cv::Mat eroded;
        cv::erode(mask, eroded,
                  cv::getStructuringElement(cv::MORPH_ELLIPSE, cv::Size(2 * guard + 1, 2 * guard + 1)),
                  cv::Point(-1, -1), 1, cv::BORDER_CONSTANT, cv::Scalar(0));
        eroded(cv::Rect(guard, guard, size.width - 2 * guard, size.height - 2 * guard)).copyTo(inner);
      }
    }
    cache.mask = mask.clone();
    cache.size = size;
    cache.usable = fresh;
  }
  return cache.usable;  // a new mask replaces (not overwrites) it
}

void FeatureExtractor::Extract(const cv::Mat& image, const cv::Mat& mask, FrameFeatures* features) const {
  if (features == nullptr) throw std::invalid_argument("FeatureExtractor::Extract: features is null");
  if (image.empty() || image.type() != CV_8UC1)
    throw std::invalid_argument("FeatureExtractor::Extract: image must be a non-empty 8-bit grey image");
  if (!mask.empty() && (mask.type() != CV_8UC1 || mask.size() != image.size()))
    throw std::invalid_argument("FeatureExtractor::Extract: mask must be CV_8UC1 of the image size");
  features->clear();

  const cv::Mat usable = Usable(image.size(), mask);  // shared, read-only below

  const int cells = options_.grid_cols * options_.grid_rows;
  const int per_cell = std::max(1, options_.max_features / cells);
  std::vector<cv::KeyPoint> selected;
  selected.reserve(static_cast<std::size_t>(options_.max_features));
  for (int gy = 0; gy < options_.grid_rows; ++gy) {
    for (int gx = 0; gx < options_.grid_cols; ++gx) {
      const int x0 = gx * image.cols / options_.grid_cols, x1 = (gx + 1) * image.cols / options_.grid_cols;
      const int y0 = gy * image.rows / options_.grid_rows, y1 = (gy + 1) * image.rows / options_.grid_rows;
      const cv::Rect cell(x0, y0, x1 - x0, y1 - y0);
      if (cv::countNonZero(usable(cell)) == 0) continue;
      // FAST needs 3 px of context around each candidate.
      const cv::Rect context = (cell + cv::Size(6, 6) - cv::Point(3, 3)) & cv::Rect(0, 0, image.cols, image.rows);
      std::vector<cv::KeyPoint> candidates;
      // FAST with non-maximum suppression at threshold t keeps exactly the corners of threshold t0 < t whose
      // score is >= t (a corner's suppressor scores higher, so it is there too): when a cell has per_cell corners
      // at 4 x fast_threshold, the strongest per_cell of fast_threshold are among them. Textured floors give
      // hundreds of corners per cell at fast_threshold, whose scoring and suppression were most of the extraction
      // (1288x964 terrazzo: 57,000 corners, 16 of 20 ms); the higher threshold first keeps that to a few thousand.
      const int high_threshold = std::min(255, 4 * options_.fast_threshold);
      for (int threshold : {high_threshold, options_.fast_threshold, options_.min_fast_threshold}) {
        candidates.clear();
        std::vector<cv::KeyPoint> raw;
        cv::FAST(image(context), raw, threshold, true);
        for (cv::KeyPoint& kp : raw) {
          kp.pt.x += static_cast<float>(context.x);
          kp.pt.y += static_cast<float>(context.y);
          const cv::Point p(cvRound(kp.pt.x), cvRound(kp.pt.y));
          if (!cell.contains(p) || usable.at<unsigned char>(p) == 0) continue;
          candidates.push_back(kp);
        }
        if (static_cast<int>(candidates.size()) >= per_cell || threshold == options_.min_fast_threshold) break;
      }
      if (static_cast<int>(candidates.size()) > per_cell) {
        std::nth_element(candidates.begin(), candidates.begin() + per_cell, candidates.end(),
                         [](const cv::KeyPoint& a, const cv::KeyPoint& b) { return a.response > b.response; });
        candidates.resize(static_cast<std::size_t>(per_cell));
      }
      selected.insert(selected.end(), candidates.begin(), candidates.end());
    }
  }
  if (selected.empty()) return;

  if (options_.subpixel_window_px > 0) {
    std::vector<cv::Point2f> corners;
    corners.reserve(selected.size());
    for (const cv::KeyPoint& kp : selected) corners.push_back(kp.pt);
    const int w = options_.subpixel_window_px;
    // cv::cornerSubPix(image, corners, Size(w, w), Size(-1, -1), TermCriteria(COUNT | EPS, 10, 0.01)), bit for bit,
    // without its per-iteration getRectSubPix call (detail/corner_subpix.hpp).
    detail::RefineCornersSubPix(image, w, 10, 0.01, &corners);
    for (std::size_t i = 0; i < selected.size(); ++i) {
      // Keep the FAST position when the refinement wandered off (an edge rather than a corner).
      if (std::abs(corners[i].x - selected[i].pt.x) <= w && std::abs(corners[i].y - selected[i].pt.y) <= w)
        selected[i].pt = corners[i];
    }
  }
  const int angle_radius = options_.patch_size_px / 2;
  for (cv::KeyPoint& kp : selected) {
    kp.size = static_cast<float>(options_.patch_size_px);
    kp.octave = 0;
    kp.angle = IntensityCentroidAngleDeg(image, cv::Point(cvRound(kp.pt.x), cvRound(kp.pt.y)), angle_radius);
  }

  cv::Ptr<cv::ORB> orb = cv::ORB::create(options_.max_features, static_cast<float>(options_.scale_factor),
                                         options_.num_levels, options_.patch_size_px, 0, 2, cv::ORB::HARRIS_SCORE,
                                         options_.patch_size_px, options_.fast_threshold);
  orb->compute(image, selected, features->descriptors);
  features->keypoints_px = std::move(selected);
}

void AssignFloorPoints(const Rectifier& rectifier, FrameFeatures* features) {
  features->points_cam_mm.resize(features->keypoints_px.size());
  for (std::size_t i = 0; i < features->keypoints_px.size(); ++i) {
    const cv::Point2f& pt = features->keypoints_px[i].pt;
    features->points_cam_mm[i] = rectifier.RectifiedToFloor(Eigen::Vector2d(pt.x, pt.y));
  }
}

void FeatureExtractor::ExtractFloor(const Rectifier& rectifier, const cv::Mat& rectified,
                                    FrameFeatures* features) const {
  Extract(rectified, rectifier.valid_mask(), features);
  AssignFloorPoints(rectifier, features);
}

std::vector<FeatureMatch> MatchFeatures(const FrameFeatures& query, const FrameFeatures& train,
                                        const MatchOptions& options, const SE2& T_train_query_prior) {
  std::vector<FeatureMatch> matches;
  const int nq = query.descriptors.rows, nt = train.descriptors.rows;
  if (nq == 0 || nt == 0) return matches;
  if (query.descriptors.cols != 32 || train.descriptors.cols != 32 || query.descriptors.type() != CV_8U ||
      train.descriptors.type() != CV_8U)
    throw std::invalid_argument("MatchFeatures: descriptors must be N x 32 CV_8U (ORB)");
  const bool guided = options.search_radius_mm > 0.0;
  if (guided && (static_cast<int>(query.points_cam_mm.size()) != nq ||
                 static_cast<int>(train.points_cam_mm.size()) != nt))
    throw std::invalid_argument("MatchFeatures: guided matching needs points_cam_mm for every feature");

  // Best two train candidates for each query (detail/hamming_match.hpp).
  std::vector<detail::BestTwo> found(static_cast<std::size_t>(nq));
  if (!guided) {
    detail::ScanAll(query.descriptors, train.descriptors, found.data());
  } else {
    // Uniform grid over the train points, cell size = search radius.
    const double cell = options.search_radius_mm;
    double min_x = std::numeric_limits<double>::max(), min_y = min_x, max_x = -min_x, max_y = -min_x;
    for (const Eigen::Vector2d& p : train.points_cam_mm) {
      min_x = std::min(min_x, p.x()), min_y = std::min(min_y, p.y());
      max_x = std::max(max_x, p.x()), max_y = std::max(max_y, p.y());
    }
    const int cols = std::max(1, static_cast<int>((max_x - min_x) / cell) + 1);
    const int rows = std::max(1, static_cast<int>((max_y - min_y) / cell) + 1);
    if (static_cast<double>(cols) * rows > 4e6) throw std::invalid_argument("MatchFeatures: search radius too small");
    std::vector<std::vector<int>> grid(static_cast<std::size_t>(cols) * rows);
    for (int t = 0; t < nt; ++t) {
      const int cx = static_cast<int>((train.points_cam_mm[t].x() - min_x) / cell);
      const int cy = static_cast<int>((train.points_cam_mm[t].y() - min_y) / cell);
      grid[static_cast<std::size_t>(cy) * cols + cx].push_back(t);
    }
    const double r2 = options.search_radius_mm * options.search_radius_mm;
    std::vector<int> candidates;
    candidates.reserve(static_cast<std::size_t>(nt));
    for (int q = 0; q < nq; ++q) {
      const Eigen::Vector2d predicted = T_train_query_prior * query.points_cam_mm[q];
      const int cx = static_cast<int>(std::floor((predicted.x() - min_x) / cell));
      const int cy = static_cast<int>(std::floor((predicted.y() - min_y) / cell));
      candidates.clear();
      for (int gy = cy - 1; gy <= cy + 1; ++gy) {
        if (gy < 0 || gy >= rows) continue;
        for (int gx = cx - 1; gx <= cx + 1; ++gx) {
          if (gx < 0 || gx >= cols) continue;
          for (int t : grid[static_cast<std::size_t>(gy) * cols + gx])
            if ((train.points_cam_mm[t] - predicted).squaredNorm() <= r2) candidates.push_back(t);
        }
      }
      detail::ScanCandidates(query.descriptors.ptr<unsigned char>(q), train.descriptors, candidates.data(),
                             static_cast<int>(candidates.size()), &found[q]);
    }
  }

  std::vector<int> reverse_best;
  if (options.cross_check) {
    // Best query for each train among the accepted candidates' distances.
    reverse_best.assign(nt, -1);
    std::vector<int> reverse_d(nt, 1 << 20);
    for (int q = 0; q < nq; ++q) {
      const detail::BestTwo& f = found[q];
      if (f.best >= 0 && f.best_d < reverse_d[f.best]) {
        reverse_d[f.best] = f.best_d;
        reverse_best[f.best] = q;
      }
    }
  }
  for (int q = 0; q < nq; ++q) {
    const detail::BestTwo& f = found[q];
    if (f.best < 0 || f.best_d > options.max_hamming) continue;
    if (options.ratio < 1.0 && f.second_d < (1 << 20) && f.best_d >= options.ratio * f.second_d) continue;
    if (options.cross_check && reverse_best[f.best] != q) continue;
    matches.push_back(FeatureMatch{q, f.best, f.best_d});
  }
  return matches;
}

bool RigidFitOptions::IsValid(std::string* error) const {
  auto fail = [&](const char* message) {
    if (error) *error = message;
    return false;
  };
  if (!(inlier_threshold_mm > 0.0) || !std::isfinite(inlier_threshold_mm))
    return fail("inlier_threshold_mm must be > 0");
  if (max_iterations < 1) return fail("max_iterations must be >= 1");
  if (!(confidence > 0.0 && confidence < 1.0)) return fail("confidence must be in (0, 1)");
  if (min_inliers < 2) return fail("min_inliers must be >= 2");
  if (refine_iterations < 0) return fail("refine_iterations must be >= 0");
  return true;
}

SE2 FitRigid2DLeastSquares(const std::vector<Eigen::Vector2d>& points_a, const std::vector<Eigen::Vector2d>& points_b,
                           const std::vector<double>& weights) {
  if (points_a.size() != points_b.size() || points_a.size() < 2)
    throw std::invalid_argument("FitRigid2DLeastSquares: need >= 2 corresponding points");
  if (!weights.empty() && weights.size() != points_a.size())
    throw std::invalid_argument("FitRigid2DLeastSquares: one weight per correspondence");
  double w_sum = 0.0;
  Eigen::Vector2d mean_a = Eigen::Vector2d::Zero(), mean_b = Eigen::Vector2d::Zero();
  for (std::size_t i = 0; i < points_a.size(); ++i) {
    const double w = weights.empty() ? 1.0 : weights[i];
    w_sum += w;
    mean_a += w * points_a[i];
    mean_b += w * points_b[i];
  }
  if (!(w_sum > 0.0)) throw std::invalid_argument("FitRigid2DLeastSquares: weights sum to zero");
  mean_a /= w_sum;
  mean_b /= w_sum;
  // Optimal angle: atan2(sum w (b x a), sum w (b . a)) over centred points.
  double s_dot = 0.0, s_cross = 0.0;
  for (std::size_t i = 0; i < points_a.size(); ++i) {
    const double w = weights.empty() ? 1.0 : weights[i];
    const Eigen::Vector2d a = points_a[i] - mean_a, b = points_b[i] - mean_b;
    s_dot += w * a.dot(b);
    s_cross += w * (b.x() * a.y() - b.y() * a.x());
  }
  const double yaw = std::atan2(s_cross, s_dot);
  const SE2 rotation_only(0.0, 0.0, yaw);
  return SE2(mean_a - rotation_only.rotation() * mean_b, yaw);
}

RigidFitResult FitRigid2DRobust(const std::vector<Eigen::Vector2d>& points_a,
                                const std::vector<Eigen::Vector2d>& points_b, const RigidFitOptions& options) {
  RigidFitResult result;
  std::string error;
  if (!options.IsValid(&error)) throw std::invalid_argument("FitRigid2DRobust: " + error);
  if (points_a.size() != points_b.size())
    throw std::invalid_argument("FitRigid2DRobust: point lists differ in length");
  const int n = static_cast<int>(points_a.size());
  if (n < options.min_inliers) {
    result.reason = "too few correspondences (" + std::to_string(n) + " < " + std::to_string(options.min_inliers) + ")";
    return result;
  }
  const double thr2 = options.inlier_threshold_mm * options.inlier_threshold_mm;
  std::mt19937_64 rng(options.seed);
  std::uniform_int_distribution<int> pick(0, n - 1);

  auto count_inliers = [&](const SE2& T, std::vector<int>* inliers, double* cost) {
    if (inliers) inliers->clear();
    int count = 0;
    double c = 0.0;
    const Eigen::Matrix2d R = T.rotation();
    for (int i = 0; i < n; ++i) {
      const double e2 = (points_a[i] - (R * points_b[i] + T.translation_mm())).squaredNorm();
      if (e2 < thr2) {
        ++count;
        c += e2;
        if (inliers) inliers->push_back(i);
      } else {
        c += thr2;  // MSAC cost
      }
    }
    if (cost) *cost = c;
    return count;
  };

  double best_cost = std::numeric_limits<double>::max();
  SE2 best_T;
  int best_count = 0;
  int needed = options.max_iterations;
  for (int it = 0; it < needed && it < options.max_iterations; ++it) {
    const int i = pick(rng);
    int j = pick(rng);
    if (i == j) continue;
    const Eigen::Vector2d db = points_b[j] - points_b[i], da = points_a[j] - points_a[i];
    const double lb = db.norm(), la = da.norm();
    if (lb < 1e-6 || std::abs(la - lb) > 2.0 * options.inlier_threshold_mm) continue;  // not rigid
    const double yaw = std::atan2(da.y(), da.x()) - std::atan2(db.y(), db.x());
    const SE2 rot(0.0, 0.0, yaw);
    const SE2 T(0.5 * (points_a[i] + points_a[j]) - rot.rotation() * (0.5 * (points_b[i] + points_b[j])), yaw);
    double cost = 0.0;
    const int count = count_inliers(T, nullptr, &cost);
    if (cost < best_cost) {
      best_cost = cost;
      best_T = T;
      best_count = count;
      const double w = static_cast<double>(count) / n;
      const double p_fail = 1.0 - w * w;
      if (p_fail <= 1e-12) {
        needed = it + 1;
      } else {
        needed = static_cast<int>(std::ceil(std::log(1.0 - options.confidence) / std::log(p_fail)));
      }
    }
  }
  if (best_count < options.min_inliers) {
    result.reason = "too few inliers (" + std::to_string(best_count) + " < " + std::to_string(options.min_inliers) + ")";
    result.T_a_b = best_T;
    return result;
  }
  SE2 T = best_T;
  std::vector<int> inliers;
  count_inliers(T, &inliers, nullptr);
  for (int round = 0; round < options.refine_iterations && static_cast<int>(inliers.size()) >= 2; ++round) {
    std::vector<Eigen::Vector2d> a, b;
    a.reserve(inliers.size());
    b.reserve(inliers.size());
    for (int i : inliers) {
      a.push_back(points_a[i]);
      b.push_back(points_b[i]);
    }
    T = FitRigid2DLeastSquares(a, b);
    count_inliers(T, &inliers, nullptr);
  }
  if (static_cast<int>(inliers.size()) < options.min_inliers) {
    result.reason = "too few inliers after refinement (" + std::to_string(inliers.size()) + ")";
    result.T_a_b = T;
    return result;
  }
  double sum2 = 0.0;
  for (int i : inliers) sum2 += (points_a[i] - T * points_b[i]).squaredNorm();
  result.success = true;
  result.T_a_b = T;
  result.rms_residual_mm = std::sqrt(sum2 / inliers.size());
  result.inliers = std::move(inliers);
  return result;
}

}  // namespace optix
