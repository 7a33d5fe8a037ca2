// OPTIX core types: the SE(2) pose, and the conventions every component follows.
//
// CONVENTIONS (stated once; docs/conventions.md repeats them for users)
//
// Frames
//   world  origin where tracking started; X to the right and Y forward (away from a user standing at the back
//          of the C-arm), Z up. Yaw is counter-clockwise seen from above (thesis section 2.2.4.2).
//   base   attached to the C-arm base, same axes as world when tracking starts.
//   cam    the camera's floor frame: origin at the foot point of the optical centre on the floor (the
//          perpendicular projection), X along image +u projected onto the floor, Y along image -v (up in the
//          image) projected onto the floor. It is what the camera "sees" as a planar frame.
//   optical the 3-D OpenCV camera frame: x = image u, y = image v, z = optical axis toward the floor.
//
// Pose naming
//   T_a_b maps points from frame b into frame a:  p_a = T_a_b * p_b   (Sophus / Basalt style).
//   Composition chains names: T_world_cam = T_world_base * T_base_cam. Never name a pose just "pose" or "T".
//
// Units
//   Inside the library: millimetres and radians, always suffixed (_mm, _rad, _px, _ns, _s) where a name could
//   be ambiguous. At user-facing edges (files, CLI, CSV): millimetres and degrees (_deg).
//   Yaw values are wrapped to (-pi, pi] (or (-180, 180] degrees).
#pragma once

#include <Eigen/Core>
#include <Eigen/Geometry>

#include <cmath>
#include <cstdint>

namespace optix {

constexpr double kPi = 3.14159265358979323846;

inline double DegToRad(double deg) { return deg * (kPi / 180.0); }
inline double RadToDeg(double rad) { return rad * (180.0 / kPi); }

/// Wraps an angle to (-pi, pi].
inline double WrapAngleRad(double angle_rad) {
  double wrapped = std::remainder(angle_rad, 2.0 * kPi);  // in [-pi, pi]
  if (wrapped <= -kPi) wrapped += 2.0 * kPi;
  return wrapped;
}

/// Wraps an angle to (-180, 180].
inline double WrapAngleDeg(double angle_deg) {
  double wrapped = std::remainder(angle_deg, 360.0);
  if (wrapped <= -180.0) wrapped += 360.0;
  return wrapped;
}

/// A rigid motion of the plane: rotation by yaw_rad, then translation by (x_mm, y_mm).
/// As T_a_b it maps p_b to p_a = R(yaw) * p_b + t.
class SE2 {
 public:
  SE2() = default;
  SE2(double x_mm, double y_mm, double yaw_rad) : t_mm_(x_mm, y_mm), yaw_rad_(WrapAngleRad(yaw_rad)) {}
  SE2(const Eigen::Vector2d& t_mm, double yaw_rad) : t_mm_(t_mm), yaw_rad_(WrapAngleRad(yaw_rad)) {}

  /// Builds from user-facing units (millimetres, degrees).
  static SE2 FromMmDeg(double x_mm, double y_mm, double yaw_deg) { return SE2(x_mm, y_mm, DegToRad(yaw_deg)); }

  /// Exponential map of se(2): tangent (vx_mm, vy_mm, w_rad) -> SE2 (exact, not a first-order approximation).
  static SE2 Exp(const Eigen::Vector3d& tangent) {
    const double w = tangent.z();
    double a = 1.0, b = 0.0;  // V = [a -b; b a]
    if (std::abs(w) > 1e-9) {
      a = std::sin(w) / w;
      b = (1.0 - std::cos(w)) / w;
    } else {
      a = 1.0 - w * w / 6.0;
      b = w / 2.0;
    }
    const Eigen::Vector2d t(a * tangent.x() - b * tangent.y(), b * tangent.x() + a * tangent.y());
    return SE2(t, w);
  }

  /// Logarithm: inverse of Exp, with the rotation part in (-pi, pi].
  Eigen::Vector3d Log() const {
    const double w = yaw_rad_;
    double a = 1.0, b = 0.0;
    if (std::abs(w) > 1e-9) {
      a = std::sin(w) / w;
      b = (1.0 - std::cos(w)) / w;
    } else {
      a = 1.0 - w * w / 6.0;
      b = w / 2.0;
    }
    // Inverse of [a -b; b a] is [a b; -b a] / (a^2 + b^2).
    const double det = a * a + b * b;
    const Eigen::Vector2d v((a * t_mm_.x() + b * t_mm_.y()) / det, (-b * t_mm_.x() + a * t_mm_.y()) / det);
    return Eigen::Vector3d(v.x(), v.y(), w);
  }

  double x_mm() const { return t_mm_.x(); }
  double y_mm() const { return t_mm_.y(); }
  double yaw_rad() const { return yaw_rad_; }
  double yaw_deg() const { return RadToDeg(yaw_rad_); }
  const Eigen::Vector2d& translation_mm() const { return t_mm_; }

  Eigen::Matrix2d rotation() const {
    const double c = std::cos(yaw_rad_), s = std::sin(yaw_rad_);
    Eigen::Matrix2d r;
    r << c, -s, s, c;
    return r;
  }

  /// Homogeneous 3x3 matrix [R t; 0 0 1].
  Eigen::Matrix3d matrix() const {
    Eigen::Matrix3d m = Eigen::Matrix3d::Identity();
    m.topLeftCorner<2, 2>() = rotation();
    m.topRightCorner<2, 1>() = t_mm_;
    return m;
  }

  /// Composition: (T_a_b * T_b_c) = T_a_c.
  SE2 operator*(const SE2& other) const { return SE2(t_mm_ + rotation() * other.t_mm_, yaw_rad_ + other.yaw_rad_); }

  /// Acts on a point: p_a = T_a_b * p_b.
  Eigen::Vector2d operator*(const Eigen::Vector2d& p) const { return rotation() * p + t_mm_; }

  /// T_b_a from T_a_b.
  SE2 inverse() const { return SE2(-(rotation().transpose() * t_mm_), -yaw_rad_); }

  /// Geodesic interpolation on SE(2): Interpolate(a, b, 0) = a, Interpolate(a, b, 1) = b,
  /// constant body velocity in between (the path a rigid body takes under constant twist).
  static SE2 Interpolate(const SE2& a, const SE2& b, double fraction) {
    return a * Exp(fraction * (a.inverse() * b).Log());
  }

  /// True when all values are finite.
  bool IsFinite() const { return t_mm_.allFinite() && std::isfinite(yaw_rad_); }

 private:
  Eigen::Vector2d t_mm_ = Eigen::Vector2d::Zero();
  double yaw_rad_ = 0.0;  // always wrapped to (-pi, pi]
};

/// Timestamp in nanoseconds (monotonic clock for live sources, frame time for files).
using TimestampNs = std::int64_t;

}  // namespace optix
