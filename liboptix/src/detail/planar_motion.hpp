// Planar motion from a homography between two rectified (virtual straight-down) floor views.
//
// Model (normalized rectified coordinates, see photometric_aligner.hpp): each frame's rectified view is the true
// nadir view of the floor at that frame's height d_i, seen through a small unknown camera rotation G(tilt_i) (the
// wobble not covered by the calibration):  x_i = G(tilt_i) n_i,  n_i = F * p_i / d_i  with F = diag(1, -1) (image v
// is floor -Y) and p_i the floor point in cam frame i. A floor motion p_key = T_key_cur p_cur then gives
//   H_key_cur = G(tilt_key) * S(sigma, theta, t) * G(tilt_cur)^-1,   sigma = d_cur / d_key,
// where S is a similarity of the nadir views. Given the keyframe's tilt, the 8-DOF measured homography fixes the
// motion (theta, t), the height ratio sigma and the current tilt (6 unknowns, least squares over the view).
// The metric motion follows: yaw = -theta, translation = d_key * F * t.
#pragma once

#include "optix/types.hpp"

#include <Eigen/Core>
#include <Eigen/Dense>

#include <array>

namespace optix::detail {

/// Rotation homography of a small camera tilt (rotation vector (wx, wy, 0), rad) in normalized coordinates.
Eigen::Matrix3d TiltHomography(const Eigen::Vector2d& tilt_rad);

struct PlanarMotion {
  double theta_rad = 0.0;                          ///< image-plane rotation of the nadir views
  double sigma = 1.0;                              ///< d_cur / d_key
  Eigen::Vector2d t = Eigen::Vector2d::Zero();     ///< nadir-view translation, normalized
  Eigen::Vector2d tilt_cur_rad = Eigen::Vector2d::Zero();
  double rms_px = 0.0;                             ///< model-fit RMS over the view, px
};

/// S(sigma, theta, t) = [sigma R(theta) t; 0 1].
Eigen::Matrix3d SimilarityHomography(const PlanarMotion& motion);

/// Point x (normalized) mapped by the homography H.
Eigen::Vector2d ApplyHomography(const Eigen::Matrix3d& H, const Eigen::Vector2d& x);

/// The view sampled for the model fits: a kHomographyGridSize^2 grid of normalized points (`samples`) and their
/// images under H_key_cur (`targets`). The grid spans the part of the current view (+-half_extent) that overlaps
/// the keyframe view (the bounding box of the keyframe view mapped by H_key_cur^-1, clipped to the view), where
/// the homography was measured; outside it the homography is an extrapolation whose projective part is noise
/// (fitting it there biased the keyframe floor-distance chain by ~1e-4 per switch on low-contrast floors). The
/// whole view when the overlap is under a fifth of it along an axis. Fixed size: no allocation per frame.
constexpr int kHomographyGridSize = 5;
using HomographyGrid = std::array<Eigen::Vector2d, kHomographyGridSize * kHomographyGridSize>;
void SampleHomographyGrid(const Eigen::Matrix3d& H_key_cur, const Eigen::Vector2d& half_extent,
                          HomographyGrid* samples, HomographyGrid* targets);

/// Gauss-Newton on N fixed-size parameters *p with central-difference Jacobians (step h); parameters whose `free`
/// flag is false stay where they start. Stops after max_iterations, at a step shorter than step_tolerance or at a
/// non-finite step. Returns the last normal matrix J^T J (held parameters: unit rows and columns). No allocation.
template <int N, typename ResidualFn>
Eigen::Matrix<double, N, N> GaussNewtonFixedSize(const ResidualFn& residuals, const bool (&free)[N], double h,
                                                 int max_iterations, double step_tolerance,
                                                 Eigen::Matrix<double, N, 1>* p) {
  using Params = Eigen::Matrix<double, N, 1>;
  using Residuals = decltype(residuals(*p));
  Eigen::Matrix<double, N, N> A = Eigen::Matrix<double, N, N>::Identity();
  for (int it = 0; it < max_iterations; ++it) {
    const Residuals r0 = residuals(*p);
    Eigen::Matrix<double, Residuals::RowsAtCompileTime, N> J;
    for (int c = 0; c < N; ++c) {
      if (!free[c]) {
        J.col(c).setZero();
        continue;
      }
      Params pp = *p, pm = *p;
      pp(c) += h;
      pm(c) -= h;
      J.col(c) = (residuals(pp) - residuals(pm)) / (2.0 * h);
    }
    A = J.transpose() * J;
    Params g = J.transpose() * r0;
    for (int c = 0; c < N; ++c) {
      if (free[c]) continue;
      A.row(c).setZero();
      A.col(c).setZero();
      A(c, c) = 1.0;
      g(c) = 0.0;
    }
    const Params step = A.ldlt().solve(-g);
    if (!step.allFinite()) break;
    *p += step;
    if (step.norm() < step_tolerance) break;
  }
  return A;
}

/// Least-squares fit of the model to H_key_cur over a grid covering +-half_extent (normalized). `init` supplies the
/// starting point and the fixed values of parameters not estimated. focal_px converts the RMS to pixels.
PlanarMotion FitPlanarMotion(const Eigen::Matrix3d& H_key_cur, const Eigen::Vector2d& tilt_key_rad,
                             const PlanarMotion& init, const Eigen::Vector2d& half_extent, double focal_px,
                             bool estimate_scale, bool estimate_tilt);

/// The frame's tilt relative to the keyframe's, w_cur - w_key, from the data alone (FitPlanarMotion with the tilt
/// free) and its information: the 2x2 inverse covariance of the relative tilt with theta, sigma and t marginalised
/// (Schur complement of the fit's normal matrix), for homography_noise_px of noise on each grid point, rad^-2.
/// chi2 = relative^T information relative: ~2 (chi-square, 2 degrees of freedom) where the frame's tilt equals the
/// keyframe's, large where the perspective row measures a relative tilt beyond its noise.
struct RelativeTiltEstimate {
  PlanarMotion motion;                                      ///< the fit with the frame's tilt free
  Eigen::Vector2d relative_rad = Eigen::Vector2d::Zero();   ///< motion.tilt_cur_rad - tilt_key_rad
  Eigen::Matrix2d information = Eigen::Matrix2d::Zero();    ///< rad^-2
  double chi2 = 0.0;
};
RelativeTiltEstimate FitRelativeTilt(const Eigen::Matrix3d& H_key_cur, const Eigen::Vector2d& tilt_key_rad,
                                     const PlanarMotion& init, const Eigen::Vector2d& half_extent, double focal_px,
                                     double homography_noise_px, bool estimate_scale);

/// The same fit with the noise measured by the alignment itself (the tracker's per-frame noise model): the
/// relative tilt's covariance is that of homography_noise_px of independent noise on each grid point (a floor: the
/// rendering / resampling error that the residuals do not show, ~0.05 px on level 0) plus homography_covariance
/// carried through the grid fit, times noise_scale^2. homography_covariance: of the 8 parameters p of an error on
/// the keyframe side of H_key_cur (H_key_cur_true = (I + D(p)) H_key_cur, D(p) = [p0 p1 p2; p3 p4 p5; p6 p7 0],
/// normalized coordinates: PhotometricAligner::Result::covariance); noise_scale >= 1 covers the pixels' noise
/// correlation (smoothing, resampling) that this covariance, computed as if independent, leaves out. Its part is
/// carried exactly: the grid targets' 50x50 covariance (rank 8) into the least-squares parameters. So the
/// information follows each frame's texture contrast, sensor noise, overlap and level, where the fixed grid noise
/// alone does not (bench_drift clean rotation speckle, direct frames: noise-only chi2 mean 5.3, 4 of 79 frames
/// >= 13.8 under it; with this model mean 1.1, max 3.6).
RelativeTiltEstimate FitRelativeTilt(const Eigen::Matrix3d& H_key_cur, const Eigen::Vector2d& tilt_key_rad,
                                     const PlanarMotion& init, const Eigen::Vector2d& half_extent, double focal_px,
                                     double homography_noise_px,
                                     const Eigen::Matrix<double, 8, 8>& homography_covariance, double noise_scale,
                                     bool estimate_scale);

/// The same fit with the keyframe's tilt not held but known to its estimate's spread: w_key ~ N(tilt_key_rad,
/// tilt_key_cov) (the keyframe tilt chain's posterior, KeyframeTiltChain::cov), marginalised. Held at a wrong
/// w_key (error e), the fit above splits the difference between the two things the homography says about the tilt:
/// its perspective row measures w_cur - w_key, its anisotropic affine part (t w_cur^T, ~|t| |w| across the view)
/// w_cur itself; so on long keyframe steps it pulls the relative tilt by a share of e (about half of it at
/// |t| ~ 0.4 view widths), and d times that pull enters the frame's translation (keyframe_tilt.hpp). With w_key
/// free under its prior the affine part corrects the pair's common absolute tilt instead and the perspective row
/// alone sets the relative tilt. The estimate, information and chi2 are those of w_cur - w_key with w_key
/// marginalised; motion.tilt_cur_rad = tilt_key_rad + relative_rad (the motion at the held keyframe tilt).
/// tilt_key_cov symmetric positive semi-definite, rad^2 (zero: held, the fit above).
RelativeTiltEstimate FitRelativeTiltWithKeyPrior(const Eigen::Matrix3d& H_key_cur, const Eigen::Vector2d& tilt_key_rad,
                                                 const Eigen::Matrix2d& tilt_key_cov, const PlanarMotion& init,
                                                 const Eigen::Vector2d& half_extent, double focal_px,
                                                 double homography_noise_px,
                                                 const Eigen::Matrix<double, 8, 8>& homography_covariance,
                                                 double noise_scale, bool estimate_scale);

/// The relative tilt a frame's motion is measured with (frame_tracker.cpp, every frame): zero unless the data make
/// it significant (estimate.chi2 >= min_chi2), then the posterior mean under the prior N(0, prior_sigma_rad^2 I)
/// (the wobble change expected since the keyframe, KeyframeTiltChain::ChangeSigma; +infinity: the data alone,
/// <= 0: zero). Zero too where it is implausible as a wobble: beyond max_prior_chi2 of N(0, prior^2 I +
/// information^-1), or of N(previous_rad, step_sigma_rad^2 I + information^-1) (previous_rad: the relative tilt
/// the previous frame was measured with; step_sigma_rad: the wobble change expected over the frame step; the
/// wobble is smooth along the path): an occluder or a second motion pulling the alignment makes the perspective
/// row large and jumpy. Zero is what a frame pair on a floor that does not wobble gets: the fitted relative tilt is then
/// noise (~1e-4 rad, d * 1e-4 of view shift, over the 0.02 px pair tolerance), while the wobble's own (up to
/// ~5e-3 rad between keyframe and frame) is far beyond it.
Eigen::Vector2d GatedRelativeTilt(const RelativeTiltEstimate& estimate, double prior_sigma_rad, double min_chi2,
                                  double max_prior_chi2, const Eigen::Vector2d& previous_rad, double step_sigma_rad);

/// Metric floor motion p_key = T_key_cur p_cur from the nadir-view similarity and the keyframe height.
SE2 PlanarMotionToFloor(const PlanarMotion& motion, double floor_distance_key_mm);
/// Inverse of PlanarMotionToFloor for sigma = 1 (initial guesses from a floor motion).
PlanarMotion FloorToPlanarMotion(const SE2& T_key_cur, double floor_distance_key_mm);

}  // namespace optix::detail
