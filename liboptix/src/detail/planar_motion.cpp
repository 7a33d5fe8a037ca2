// Planar motion from a rectified-view homography (planar_motion.hpp).
#include "detail/planar_motion.hpp"

#include <Eigen/Dense>
#include <Eigen/Geometry>

#include <algorithm>
#include <array>
#include <cmath>
#include <limits>

namespace optix::detail {

Eigen::Matrix3d TiltHomography(const Eigen::Vector2d& tilt_rad) {
  const Eigen::Vector3d w(tilt_rad.x(), tilt_rad.y(), 0.0);
  const double angle = w.norm();
  if (angle < 1e-15) return Eigen::Matrix3d::Identity();
  return Eigen::AngleAxisd(angle, w / angle).toRotationMatrix();
}

Eigen::Matrix3d SimilarityHomography(const PlanarMotion& motion) {
  const double c = motion.sigma * std::cos(motion.theta_rad), s = motion.sigma * std::sin(motion.theta_rad);
  Eigen::Matrix3d S;
  S << c, -s, motion.t.x(), s, c, motion.t.y(), 0.0, 0.0, 1.0;
  return S;
}

namespace {

using Params = Eigen::Matrix<double, 6, 1>;  // theta, log sigma, tx, ty, tilt_x, tilt_y

PlanarMotion FromParams(const Params& p) {
  PlanarMotion m;
  m.theta_rad = p(0);
  m.sigma = std::exp(p(1));
  m.t = Eigen::Vector2d(p(2), p(3));
  m.tilt_cur_rad = Eigen::Vector2d(p(4), p(5));
  return m;
}

}  // namespace

Eigen::Vector2d ApplyHomography(const Eigen::Matrix3d& H, const Eigen::Vector2d& x) {
  const Eigen::Vector3d y = H * Eigen::Vector3d(x.x(), x.y(), 1.0);
  return y.head<2>() / y.z();
}

void SampleHomographyGrid(const Eigen::Matrix3d& H_key_cur, const Eigen::Vector2d& half_extent,
                          HomographyGrid* samples, HomographyGrid* targets) {
  constexpr int n = kHomographyGridSize;
  // The homography is measured only where keyframe and frame overlap; elsewhere it is an extrapolation whose
  // projective part is noise. So the grid spans the overlap: the current view intersected with the bounding box
  // of the keyframe view mapped into it (the whole view when that leaves less than a fifth of it per axis).
  Eigen::Vector2d lo = -half_extent, hi = half_extent;
  const Eigen::Matrix3d H_cur_key = H_key_cur.inverse();
  Eigen::Vector2d key_lo(1e9, 1e9), key_hi(-1e9, -1e9);
  bool finite = H_cur_key.allFinite();
  for (int c = 0; c < 4 && finite; ++c) {
    const Eigen::Vector2d corner((c & 1 ? 1.0 : -1.0) * half_extent.x(), (c & 2 ? 1.0 : -1.0) * half_extent.y());
    const Eigen::Vector3d y = H_cur_key * Eigen::Vector3d(corner.x(), corner.y(), 1.0);
    finite = std::isfinite(y.x() / y.z()) && std::isfinite(y.y() / y.z()) && y.z() > 0.0;
    key_lo = key_lo.cwiseMin(y.head<2>() / y.z());
    key_hi = key_hi.cwiseMax(y.head<2>() / y.z());
  }
  if (finite) {
    const Eigen::Vector2d o_lo = lo.cwiseMax(key_lo), o_hi = hi.cwiseMin(key_hi);
    if (((o_hi - o_lo).array() >= 0.4 * half_extent.array()).all()) {
      lo = o_lo;
      hi = o_hi;
    }
  }
  const Eigen::Vector2d centre = 0.5 * (lo + hi), half = 0.5 * (hi - lo);
  for (int i = 0; i < n; ++i) {
    for (int j = 0; j < n; ++j) {
      const Eigen::Vector2d x(centre.x() + (2.0 * i / (n - 1) - 1.0) * half.x(),
                              centre.y() + (2.0 * j / (n - 1) - 1.0) * half.y());
      (*samples)[i * n + j] = x;
      (*targets)[i * n + j] = ApplyHomography(H_key_cur, x);
    }
  }
}

namespace {

// Gauss-Newton fit of G_key * S(p) * G(tilt_cur)^T to H_key_cur on the homography grid over half_extent, from init,
// with the parameters whose free[] entry is false held. Sets *p and *rms_px (grid rms in pixels); returns the normal
// matrix at the solution. Fixed sizes throughout: this runs once per tracked frame and must not allocate
// (tests/test_hot_path_alloc).
constexpr int kGridPoints = kHomographyGridSize * kHomographyGridSize;
using GridJacobian = Eigen::Matrix<double, 2 * kGridPoints, 6>;

// With grid_jacobian / grid_targets: also the residuals' Jacobian at the solution (held parameters: zero columns)
// and the grid's targets.
Eigen::Matrix<double, 6, 6> FitGridMotion(const Eigen::Matrix3d& H_key_cur, const Eigen::Vector2d& tilt_key_rad,
                                          const PlanarMotion& init, const Eigen::Vector2d& half_extent,
                                          double focal_px, const bool (&free)[6], Params* p, double* rms_px,
                                          GridJacobian* grid_jacobian = nullptr,
                                          HomographyGrid* grid_targets = nullptr) {
  constexpr int m = kGridPoints;
  using Residuals = Eigen::Matrix<double, 2 * m, 1>;
  HomographyGrid samples, targets;
  SampleHomographyGrid(H_key_cur, half_extent, &samples, &targets);
  const Eigen::Matrix3d G_key = TiltHomography(tilt_key_rad);
  auto residuals = [&](const Params& q) {
    const Eigen::Matrix3d H = G_key * SimilarityHomography(FromParams(q)) * TiltHomography(q.tail<2>()).transpose();
    Residuals r;
    for (int k = 0; k < m; ++k) r.segment<2>(2 * k) = ApplyHomography(H, samples[k]) - targets[k];
    return r;
  };
  *p << init.theta_rad, std::log(init.sigma), init.t.x(), init.t.y(), init.tilt_cur_rad.x(), init.tilt_cur_rad.y();
  const Eigen::Matrix<double, 6, 6> A = GaussNewtonFixedSize(residuals, free, 1e-6, 12, 1e-12, p);
  *rms_px = focal_px * std::sqrt(residuals(*p).squaredNorm() / m);
  if (grid_jacobian != nullptr) {
    for (int c = 0; c < 6; ++c) {
      if (!free[c]) {
        grid_jacobian->col(c).setZero();
        continue;
      }
      Params pp = *p, pm = *p;
      pp(c) += 1e-6;
      pm(c) -= 1e-6;
      grid_jacobian->col(c) = (residuals(pp) - residuals(pm)) / 2e-6;
    }
  }
  if (grid_targets != nullptr) *grid_targets = targets;
  return A;
}

// The relative tilt and chi2 of *out from its information; all zero where anything is not finite.
void SetRelativeTilt(const Params& p, const Eigen::Vector2d& tilt_key_rad, const Eigen::Matrix2d& information,
                     RelativeTiltEstimate* out) {
  out->relative_rad = out->motion.tilt_cur_rad - tilt_key_rad;
  out->information = information;
  out->chi2 = out->relative_rad.dot(out->information * out->relative_rad);
  if (!p.allFinite() || !out->information.allFinite() || !std::isfinite(out->chi2)) {
    out->relative_rad.setZero();
    out->information.setZero();
    out->chi2 = 0.0;
  }
}

}  // namespace

PlanarMotion FitPlanarMotion(const Eigen::Matrix3d& H_key_cur, const Eigen::Vector2d& tilt_key_rad,
                             const PlanarMotion& init, const Eigen::Vector2d& half_extent, double focal_px,
                             bool estimate_scale, bool estimate_tilt) {
  const bool free[6] = {true, estimate_scale, true, true, estimate_tilt, estimate_tilt};
  Params p;
  double rms_px = 0.0;
  FitGridMotion(H_key_cur, tilt_key_rad, init, half_extent, focal_px, free, &p, &rms_px);
  PlanarMotion out = FromParams(p);
  out.rms_px = rms_px;
  return out;
}

RelativeTiltEstimate FitRelativeTilt(const Eigen::Matrix3d& H_key_cur, const Eigen::Vector2d& tilt_key_rad,
                                     const PlanarMotion& init, const Eigen::Vector2d& half_extent, double focal_px,
                                     double homography_noise_px, bool estimate_scale) {
  const bool free[6] = {true, estimate_scale, true, true, true, true};
  Params p;
  double rms_px = 0.0;
  const Eigen::Matrix<double, 6, 6> A =
      FitGridMotion(H_key_cur, tilt_key_rad, init, half_extent, focal_px, free, &p, &rms_px);
  RelativeTiltEstimate out;
  out.motion = FromParams(p);
  out.motion.rms_px = rms_px;
  // Marginal information of the tilt: Schur complement of the other parameters (held ones have unit rows and no
  // coupling), grid residuals in noise units.
  const Eigen::Matrix4d A_oo = A.topLeftCorner<4, 4>();
  const Eigen::Matrix<double, 4, 2> A_or = A.topRightCorner<4, 2>();
  const double scale = focal_px / homography_noise_px;
  SetRelativeTilt(p, tilt_key_rad,
                  scale * scale * (A.bottomRightCorner<2, 2>() - A_or.transpose() * A_oo.ldlt().solve(A_or)), &out);
  return out;
}

RelativeTiltEstimate FitRelativeTilt(const Eigen::Matrix3d& H_key_cur, const Eigen::Vector2d& tilt_key_rad,
                                     const PlanarMotion& init, const Eigen::Vector2d& half_extent, double focal_px,
                                     double homography_noise_px,
                                     const Eigen::Matrix<double, 8, 8>& homography_covariance, double noise_scale,
                                     bool estimate_scale) {
  const bool free[6] = {true, estimate_scale, true, true, true, true};
  Params p;
  double rms_px = 0.0;
  GridJacobian J;
  HomographyGrid targets;
  FitGridMotion(H_key_cur, tilt_key_rad, init, half_extent, focal_px, free, &p, &rms_px, &J, &targets);
  RelativeTiltEstimate out;
  out.motion = FromParams(p);
  out.motion.rms_px = rms_px;
  // The targets' error y -> (I + D(e)) y to first order: dy = E(y) e, E(y) the 2x8 derivative of the dehomogenized
  // point (the aligner's steepest-descent structure, photometric_aligner.cpp TemplateLevel::Add).
  Eigen::Matrix<double, 2 * kGridPoints, 8> E;
  for (int k = 0; k < kGridPoints; ++k) {
    const double x = targets[k].x(), y = targets[k].y();
    E.row(2 * k) << x, y, 1.0, 0.0, 0.0, 0.0, -x * x, -x * y;
    E.row(2 * k + 1) << 0.0, 0.0, 0.0, x, y, 1.0, -x * y, -y * y;
  }
  // Least squares dp = -(J^T J)^-1 J^T dy (held parameters: unit rows, zero columns of J), so the parameters'
  // covariance is K C K^T with K = (J^T J)^-1 J^T E.
  Eigen::Matrix<double, 6, 6> JtJ = J.transpose() * J;
  for (int c = 0; c < 6; ++c) {
    if (free[c]) continue;
    JtJ.row(c).setZero();
    JtJ.col(c).setZero();
    JtJ(c, c) = 1.0;
  }
  const Eigen::Matrix<double, 6, 8> K = JtJ.ldlt().solve(J.transpose() * E);
  const Eigen::Matrix<double, 2, 8> K_tilt = K.bottomRows<2>();
  // Plus the floor: homography_noise_px of independent noise on each grid point ((J^T J)^-1 sigma^2).
  const double grid_sigma = homography_noise_px / focal_px;
  const Eigen::Matrix2d tilt_cov =
      noise_scale * noise_scale * K_tilt * homography_covariance * K_tilt.transpose() +
      grid_sigma * grid_sigma * Eigen::Matrix<double, 6, 6>(JtJ.inverse()).bottomRightCorner<2, 2>();
  // A covariance with no spread (no alignment measured it) carries no information.
  const double det = tilt_cov.determinant();
  SetRelativeTilt(p, tilt_key_rad, det > 0.0 && std::isfinite(det) ? Eigen::Matrix2d(tilt_cov.inverse())
                                                                    : Eigen::Matrix2d::Zero(), &out);
  return out;
}

RelativeTiltEstimate FitRelativeTiltWithKeyPrior(const Eigen::Matrix3d& H_key_cur, const Eigen::Vector2d& tilt_key_rad,
                                                 const Eigen::Matrix2d& tilt_key_cov, const PlanarMotion& init,
                                                 const Eigen::Vector2d& half_extent, double focal_px,
                                                 double homography_noise_px,
                                                 const Eigen::Matrix<double, 8, 8>& homography_covariance,
                                                 double noise_scale, bool estimate_scale) {
  // theta, log sigma, tx, ty, relative tilt r = w_cur - w_key (2), keyframe tilt correction c = w_key -
  // tilt_key_rad (2). Grid residuals in units of the floor noise, then the prior on c, whitened.
  constexpr int m = kGridPoints;
  using Q = Eigen::Matrix<double, 8, 1>;
  using Residuals = Eigen::Matrix<double, 2 * m + 2, 1>;
  HomographyGrid samples, targets;
  SampleHomographyGrid(H_key_cur, half_extent, &samples, &targets);
  const double grid_sigma = homography_noise_px / focal_px;
  const Eigen::Matrix2d key_cov = 0.5 * (tilt_key_cov + tilt_key_cov.transpose());
  const bool key_free = key_cov.determinant() > 0.0 && key_cov.allFinite();
  const Eigen::Matrix2d key_whiten =
      key_free ? Eigen::Matrix2d(key_cov.llt().matrixL().solve(Eigen::Matrix2d::Identity()))
               : Eigen::Matrix2d::Zero();
  auto residuals = [&](const Q& q) {
    PlanarMotion motion;
    motion.theta_rad = q(0);
    motion.sigma = std::exp(q(1));
    motion.t = Eigen::Vector2d(q(2), q(3));
    const Eigen::Vector2d w_key = tilt_key_rad + q.segment<2>(6);
    const Eigen::Matrix3d H = TiltHomography(w_key) * SimilarityHomography(motion) *
                              TiltHomography(w_key + q.segment<2>(4)).transpose();
    Residuals r;
    for (int k = 0; k < m; ++k) r.segment<2>(2 * k) = (ApplyHomography(H, samples[k]) - targets[k]) / grid_sigma;
    r.tail<2>() = key_whiten * q.segment<2>(6);
    return r;
  };
  Q q;
  const Eigen::Vector2d relative_init = init.tilt_cur_rad - tilt_key_rad;
  q << init.theta_rad, std::log(init.sigma), init.t.x(), init.t.y(), relative_init.x(), relative_init.y(), 0.0, 0.0;
  const bool free[8] = {true, estimate_scale, true, true, true, true, key_free, key_free};
  GaussNewtonFixedSize(residuals, free, 1e-7, 12, 1e-12, &q);
  // Jacobian at the solution (held parameters: zero columns), for the covariance below.
  Eigen::Matrix<double, 2 * m + 2, 8> J;
  for (int c = 0; c < 8; ++c) {
    if (!free[c]) {
      J.col(c).setZero();
      continue;
    }
    Q qp = q, qm = q;
    qp(c) += 1e-7;
    qm(c) -= 1e-7;
    J.col(c) = (residuals(qp) - residuals(qm)) / 2e-7;
  }
  Eigen::Matrix<double, 8, 8> A = J.transpose() * J;
  for (int c = 0; c < 8; ++c) {
    if (free[c]) continue;
    A.row(c).setZero();
    A.col(c).setZero();
    A(c, c) = 1.0;
  }
  // The grid targets' error as in FitRelativeTilt: floor noise (whitened: identity) plus the aligner's covariance
  // carried through dy = E(y) e; the prior rows carry the prior's own spread (identity, whitened). So the
  // parameters' covariance is A^-1 (A + J_g^T E C E^T J_g noise_scale^2 / grid_sigma^2) A^-1.
  Eigen::Matrix<double, 2 * m, 8> E;
  for (int k = 0; k < m; ++k) {
    const double x = targets[k].x(), y = targets[k].y();
    E.row(2 * k) << x, y, 1.0, 0.0, 0.0, 0.0, -x * x, -x * y;
    E.row(2 * k + 1) << 0.0, 0.0, 0.0, x, y, 1.0, -x * y, -y * y;
  }
  const Eigen::Matrix<double, 8, 8> JtE = J.topRows<2 * m>().transpose() * E;
  const double s = noise_scale / grid_sigma;
  const Eigen::Matrix<double, 8, 8> A_inv = A.inverse();
  const Eigen::Matrix<double, 8, 8> covariance =
      A_inv + s * s * A_inv * JtE * homography_covariance * JtE.transpose() * A_inv;
  const Eigen::Matrix2d tilt_cov = covariance.block<2, 2>(4, 4);
  RelativeTiltEstimate out;
  out.motion.theta_rad = q(0);
  out.motion.sigma = std::exp(q(1));
  out.motion.t = Eigen::Vector2d(q(2), q(3));
  out.motion.tilt_cur_rad = tilt_key_rad + q.segment<2>(4);
  const Residuals r = residuals(q);
  out.motion.rms_px = homography_noise_px * std::sqrt(r.head<2 * m>().squaredNorm() / m);
  Params p;
  p << q.head<6>();
  const double det = tilt_cov.determinant();
  SetRelativeTilt(p.allFinite() && q.allFinite() ? p : Params::Constant(std::numeric_limits<double>::quiet_NaN()),
                  tilt_key_rad,
                  det > 0.0 && std::isfinite(det) ? Eigen::Matrix2d(tilt_cov.inverse()) : Eigen::Matrix2d::Zero(), &out);
  return out;
}

Eigen::Vector2d GatedRelativeTilt(const RelativeTiltEstimate& estimate, double prior_sigma_rad, double min_chi2,
                                  double max_prior_chi2, const Eigen::Vector2d& previous_rad, double step_sigma_rad) {
  if (!(estimate.chi2 >= min_chi2) || !(prior_sigma_rad > 0.0)) return Eigen::Vector2d::Zero();
  if (std::isinf(prior_sigma_rad)) return estimate.relative_rad;
  // Plausible under the prior: r ~ N(0, prior^2 I + information^-1) for a wobble, and r - previous ~
  // N(0, step^2 I + information^-1) (the wobble is smooth along the path); far beyond either the homography
  // measured something else (an occluder or a second motion pulling the alignment).
  const Eigen::Matrix2d noise = estimate.information.inverse();
  const auto beyond = [&](const Eigen::Vector2d& r, double sigma) {
    const Eigen::Matrix2d spread = sigma * sigma * Eigen::Matrix2d::Identity() + noise;
    return !(r.dot(spread.ldlt().solve(r)) <= max_prior_chi2);
  };
  if (beyond(estimate.relative_rad, prior_sigma_rad) ||
      beyond(estimate.relative_rad - previous_rad, std::max(step_sigma_rad, 0.0)))
    return Eigen::Vector2d::Zero();
  // Posterior mean: (I + P)^-1 I r with the prior information P = Id / prior_sigma^2.
  const Eigen::Matrix2d posterior =
      estimate.information + Eigen::Matrix2d::Identity() / (prior_sigma_rad * prior_sigma_rad);
  return posterior.ldlt().solve(estimate.information * estimate.relative_rad);
}

SE2 PlanarMotionToFloor(const PlanarMotion& motion, double floor_distance_key_mm) {
  return SE2(floor_distance_key_mm * motion.t.x(), -floor_distance_key_mm * motion.t.y(), -motion.theta_rad);
}

PlanarMotion FloorToPlanarMotion(const SE2& T_key_cur, double floor_distance_key_mm) {
  PlanarMotion m;
  m.theta_rad = -T_key_cur.yaw_rad();
  m.sigma = 1.0;
  m.t = Eigen::Vector2d(T_key_cur.x_mm() / floor_distance_key_mm, -T_key_cur.y_mm() / floor_distance_key_mm);
  return m;
}

}  // namespace optix::detail
