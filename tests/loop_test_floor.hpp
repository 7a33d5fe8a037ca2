// Synthetic floors for the LoopCloser tests: random point features with ORB-like 256-bit descriptors at known
// world positions, so views from known poses have exactly known correspondences (COLMAP-style synthesized data).
#pragma once

#include "optix/camera.hpp"
#include "optix/features.hpp"
#include "optix/types.hpp"

#include <Eigen/Core>
#include <opencv2/core.hpp>

#include <algorithm>
#include <cmath>
#include <random>
#include <vector>

namespace optix::test {

/// A plausible calibration: 640 x 480, camera foot point 0.1 mm/px, mounted at (0, 0) in the base.
inline CameraCalibration TestCalibration() {
  CameraCalibration c;
  c.image_width = 640;
  c.image_height = 480;
  c.camera_matrix << 1000.0, 0.0, 320.0, 0.0, 1000.0, 240.0, 0.0, 0.0, 1.0;
  c.floor_distance_mm = 100.0;
  c.T_base_cam = SE2(0.0, 0.0, 0.0);
  c.isocentre_in_base_mm = Eigen::Vector2d(0.0, 800.0);
  return c;
}

class SyntheticFloor {
 public:
  /// density: features per mm^2 over a square of half-size extent_mm centred on the origin.
  SyntheticFloor(std::uint64_t seed, double extent_mm, double density = 0.25) : rng_(seed) {
    const int n = static_cast<int>(density * 4.0 * extent_mm * extent_mm);
    std::uniform_real_distribution<double> pos(-extent_mm, extent_mm);
    std::uniform_int_distribution<int> byte(0, 255);
    points_.reserve(n);
    descriptors_ = cv::Mat(n, 32, CV_8U);
    for (int i = 0; i < n; ++i) {
      points_.emplace_back(pos(rng_), pos(rng_));
      for (int k = 0; k < 32; ++k) descriptors_.at<unsigned char>(i, k) = static_cast<unsigned char>(byte(rng_));
    }
    // A coarse grid index to pick visible points fast.
    extent_mm_ = extent_mm;
    cells_ = static_cast<int>(std::ceil(2.0 * extent_mm / kCellMm));
    grid_.assign(static_cast<std::size_t>(cells_) * cells_, {});
    for (int i = 0; i < n; ++i) grid_[Cell(points_[i])].push_back(i);
  }

  /// The view of a camera whose floor frame is T_world_cam: points within a half_width x half_height rectangle,
  /// with position noise (mm) and bit_flips random descriptor bits changed. occluded_fraction of the view's
  /// area (a band at the left) is replaced by features of a different texture.
  FrameFeatures View(const SE2& T_world_cam, std::uint64_t view_seed, double noise_mm = 0.01, int bit_flips = 12,
                     double occluded_fraction = 0.0, double half_width_mm = 32.0, double half_height_mm = 24.0) const {
    std::mt19937_64 rng(view_seed);
    std::normal_distribution<double> noise(0.0, noise_mm);
    std::uniform_int_distribution<int> bit(0, 255), byte(0, 255);
    std::uniform_real_distribution<double> unit(0.0, 1.0);
    FrameFeatures f;
    std::vector<cv::Mat> rows;
    const SE2 T_cam_world = T_world_cam.inverse();
    const double r = std::hypot(half_width_mm, half_height_mm);
    const double occlusion_edge = -half_width_mm + 2.0 * half_width_mm * occluded_fraction;
    auto add = [&](const Eigen::Vector2d& p_cam, const unsigned char* descriptor) {
      cv::Mat row(1, 32, CV_8U);
      std::copy(descriptor, descriptor + 32, row.ptr<unsigned char>());
      for (int k = 0; k < bit_flips; ++k) {
        const int b = bit(rng);
        row.at<unsigned char>(0, b / 8) ^= static_cast<unsigned char>(1u << (b % 8));
      }
      f.points_cam_mm.push_back(p_cam + Eigen::Vector2d(noise(rng), noise(rng)));
      f.keypoints_px.emplace_back(cv::Point2f(static_cast<float>(p_cam.x()), static_cast<float>(p_cam.y())), 31.0f, -1.0f,
                                  static_cast<float>(unit(rng)));
      rows.push_back(row);
    };
    const Eigen::Vector2d c = T_world_cam.translation_mm();
    const int x0 = CellCoord(c.x() - r), x1 = CellCoord(c.x() + r), y0 = CellCoord(c.y() - r), y1 = CellCoord(c.y() + r);
    for (int cy = y0; cy <= y1; ++cy) {
      for (int cx = x0; cx <= x1; ++cx) {
        for (int i : grid_[static_cast<std::size_t>(cy) * cells_ + cx]) {
          const Eigen::Vector2d p_cam = T_cam_world * points_[i];
          if (std::abs(p_cam.x()) > half_width_mm || std::abs(p_cam.y()) > half_height_mm) continue;
          if (p_cam.x() < occlusion_edge) continue;
          add(p_cam, descriptors_.ptr<unsigned char>(i));
        }
      }
    }
    // Occluder (paper, drapes): its own random texture over the occluded band.
    const int occluder_features = static_cast<int>(0.25 * (occlusion_edge + half_width_mm) * 2.0 * half_height_mm);
    std::uniform_real_distribution<double> ox(-half_width_mm, occlusion_edge), oy(-half_height_mm, half_height_mm);
    for (int k = 0; k < occluder_features; ++k) {
      unsigned char d[32];
      for (auto& b : d) b = static_cast<unsigned char>(byte(rng));
      add(Eigen::Vector2d(ox(rng), oy(rng)), d);
    }
    if (!rows.empty()) cv::vconcat(rows, f.descriptors);
    else f.descriptors = cv::Mat(0, 32, CV_8U);
    return f;
  }

 private:
  static constexpr double kCellMm = 20.0;
  int CellCoord(double v) const {
    return std::clamp(static_cast<int>(std::floor((v + extent_mm_) / kCellMm)), 0, cells_ - 1);
  }
  std::size_t Cell(const Eigen::Vector2d& p) const {
    return static_cast<std::size_t>(CellCoord(p.y())) * cells_ + CellCoord(p.x());
  }

  mutable std::mt19937_64 rng_;
  std::vector<Eigen::Vector2d> points_;
  cv::Mat descriptors_;
  double extent_mm_ = 0.0;
  int cells_ = 1;
  std::vector<std::vector<int>> grid_;
};

}  // namespace optix::test
