// The pyramid alignment that ends a direct frame on level 1 (PhotometricAligner::Align(H, 2, 1)) must not bias a
// sub-pixel shift periodically in its level-1 phase (issue 4: the direct frames' scale lag). Bilinear sampling of
// level 1 (and Keys bicubic, which has the same phase response) moved fine floor texture by up to ~0.1 level-0 px
// at a quarter-pixel phase; the cubic B-spline sampling (PhotometricAlignerOptions::bspline_level1) removes most of
// it. The frames are rendered analytically (a sum of sinusoids, exact at any shift): resampling a texture with
// cv::warpAffine would add an interpolation bias of its own.
#include <catch2/catch.hpp>

#include "detail/photometric_aligner.hpp"

#include <Eigen/Dense>

#include <algorithm>
#include <cmath>
#include <random>
#include <vector>

namespace {

using optix::detail::PhotometricAligner;
using optix::detail::PhotometricAlignerOptions;

constexpr int kW = 644, kH = 482;  // bench_drift's size
constexpr double kFocal = 360.0;
constexpr double kPi = 3.14159265358979323846;

// A floor texture of random plane waves with spatial frequencies up to max_cycles_per_px (level-0 px), 25 grey
// levels standard deviation about 120, seeded.
class WaveFloor {
 public:
  WaveFloor(double max_cycles_per_px, int count, unsigned seed) {
    std::mt19937 rng(seed);
    std::uniform_real_distribution<double> uniform(0.0, 1.0);
    const double min_f = 0.01;
    for (int k = 0; k < count; ++k) {
      // Uniform over the annulus of the frequency plane.
      const double f = std::sqrt(min_f * min_f + uniform(rng) * (max_cycles_per_px * max_cycles_per_px - min_f * min_f));
      const double angle = 2.0 * kPi * uniform(rng);
      waves_.push_back({2.0 * kPi * f * std::cos(angle), 2.0 * kPi * f * std::sin(angle), 2.0 * kPi * uniform(rng)});
    }
    amplitude_ = 25.0 / std::sqrt(0.5 * count);
  }
  // The floor seen offset by (du, dv) level-0 px: pixel (u, v) shows floor point (u + du, v + dv), 8-bit.
  cv::Mat Render(double du, double dv) const {
    const std::size_t n = waves_.size();
    std::vector<double> cos_u(static_cast<std::size_t>(kW) * n), sin_u(cos_u.size()), cos_v(n), sin_v(n);
    for (int u = 0; u < kW; ++u)
      for (std::size_t k = 0; k < n; ++k) {
        const double a = waves_[k].wu * (u + du) + waves_[k].phase;
        cos_u[u * n + k] = std::cos(a);
        sin_u[u * n + k] = std::sin(a);
      }
    cv::Mat image(kH, kW, CV_8UC1);
    for (int v = 0; v < kH; ++v) {
      for (std::size_t k = 0; k < n; ++k) {
        cos_v[k] = std::cos(waves_[k].wv * (v + dv));
        sin_v[k] = std::sin(waves_[k].wv * (v + dv));
      }
      unsigned char* row = image.ptr<unsigned char>(v);
      for (int u = 0; u < kW; ++u) {
        double s = 0.0;
        for (std::size_t k = 0; k < n; ++k) s += cos_u[u * n + k] * cos_v[k] - sin_u[u * n + k] * sin_v[k];
        row[u] = cv::saturate_cast<unsigned char>(120.0 + amplitude_ * s);
      }
    }
    return image;
  }

 private:
  struct Wave {
    double wu, wv, phase;  // rad per px, rad
  };
  std::vector<Wave> waves_;
  double amplitude_ = 0.0;
};

struct PhaseSweep {
  double peak_px = 0.0;  // largest |error - mean error| over the phases, level-0 px
  double worst_px = 0.0;
};

// Aligns frames displaced by 16 level-0 px plus a level-1 phase of k / 8 (along v, the travel of a straight path,
// or diagonally) against the undisplaced keyframe on levels 2..1, from a start 0.5 px off; the error of the
// displacement at the view centre.
PhaseSweep Sweep(const WaveFloor& floor, bool bspline, bool diagonal) {
  PhotometricAlignerOptions options;
  options.bspline_level1 = bspline;
  PhotometricAligner aligner(options);
  const cv::Mat valid(kH, kW, CV_8UC1, cv::Scalar(255));
  aligner.SetTemplate(floor.Render(0.0, 0.0), valid, Eigen::Vector2d(kW / 2.0, kH / 2.0), kFocal);
  std::vector<double> errors;
  PhaseSweep sweep;
  for (int k = 0; k < 8; ++k) {
    const double dv = -(16.0 + 2.0 * k / 8.0), du = diagonal ? 0.5 * dv : 0.0;
    const cv::Mat frame = floor.Render(du, dv);
    aligner.PrepareFrame(frame, valid);
    // A keyframe point x appears at x - (du, dv) in the frame.
    Eigen::Matrix3d H_true = Eigen::Matrix3d::Identity();
    H_true(0, 2) = -du / kFocal;
    H_true(1, 2) = -dv / kFocal;
    Eigen::Matrix3d H_init = H_true;
    H_init(0, 2) += 0.4 / kFocal;
    H_init(1, 2) -= 0.3 / kFocal;
    const PhotometricAligner::Result r = aligner.Align(H_init, 2, 1);
    REQUIRE(r.success);
    const Eigen::Matrix3d H = r.H_cur_key / r.H_cur_key(2, 2);
    const double eu = (H(0, 2) - H_true(0, 2)) * kFocal, ev = (H(1, 2) - H_true(1, 2)) * kFocal;
    // The component along the displacement (the scale lag of a straight path).
    const double along = diagonal ? (0.5 * eu + ev) / std::hypot(0.5, 1.0) : ev;
    errors.push_back(along);
    sweep.worst_px = std::max(sweep.worst_px, std::hypot(eu, ev));
  }
  double mean = 0.0;
  for (const double e : errors) mean += e / static_cast<double>(errors.size());
  for (const double e : errors) sweep.peak_px = std::max(sweep.peak_px, std::abs(e - mean));
  return sweep;
}

}  // namespace

TEST_CASE("Level-1 alignment has no sub-pixel phase bias (B-spline sampling)", "[photometric][direct]") {
  // Content up to 0.1 and 0.2 cycles per level-0 px (0.2 / 0.4 per level-1 px; the simulator's terrazzo reaches
  // about 0.2). Level 0 (blur_sigma_px 1) gives 0.004 / 0.013 px peak on the same frames.
  struct Case {
    double max_cycles_per_px, bound_px;
  };
  for (const Case c : {Case{0.1, 0.008}, Case{0.2, 0.035}}) {
    const WaveFloor floor(c.max_cycles_per_px, 80, 3);
    for (const bool diagonal : {false, true}) {
      const PhaseSweep bspline = Sweep(floor, true, diagonal);
      const PhaseSweep bilinear = Sweep(floor, false, diagonal);
      INFO("content up to " << c.max_cycles_per_px << " cycles/px, " << (diagonal ? "diagonal" : "along v")
                            << ": phase-periodic error peak B-spline " << bspline.peak_px << " px (worst "
                            << bspline.worst_px << "), bilinear " << bilinear.peak_px << " px (worst "
                            << bilinear.worst_px << ")");
      CHECK(bspline.peak_px < c.bound_px);
      CHECK(bspline.worst_px < 1.5 * c.bound_px);
      // The sweep sees the bias it guards against: bilinear sampling of level 1 shows it (0.03 / 0.09 px).
      CHECK(bilinear.peak_px > 3.0 * bspline.peak_px);
    }
  }
}
