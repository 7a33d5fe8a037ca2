// FloorCamera: OpenCV plumb-bob lens model and the floor plane (camera.hpp).
#include "optix/camera.hpp"

#include <Eigen/Dense>

#include <cmath>
#include <limits>
#include <sstream>
#include <stdexcept>

namespace optix {
namespace {

struct Distortion {
  double k1 = 0, k2 = 0, p1 = 0, p2 = 0, k3 = 0, k4 = 0, k5 = 0, k6 = 0;
};

Distortion Unpack(const std::vector<double>& d) {
  Distortion out;
  if (d.size() >= 4) {
    out.k1 = d[0];
    out.k2 = d[1];
    out.p1 = d[2];
    out.p2 = d[3];
  }
  if (d.size() >= 5) out.k3 = d[4];
  if (d.size() >= 8) {
    out.k4 = d[5];
    out.k5 = d[6];
    out.k6 = d[7];
  }
  return out;
}

// Radial factor of the rational model at squared radius r2.
double RadialFactor(const Distortion& d, double r2) {
  const double num = 1.0 + r2 * (d.k1 + r2 * (d.k2 + r2 * d.k3));
  const double den = 1.0 + r2 * (d.k4 + r2 * (d.k5 + r2 * d.k6));
  return num / den;
}

// g(r) = r * radial(r^2): distorted radius as a function of ideal radius (tangential terms aside).
double RadialMap(const Distortion& d, double r) { return r * RadialFactor(d, r * r); }

Eigen::Vector2d Distort(const Distortion& d, const Eigen::Vector2d& xy) {
  const double x = xy.x(), y = xy.y();
  const double r2 = x * x + y * y;
  const double radial = RadialFactor(d, r2);
  return {x * radial + 2.0 * d.p1 * x * y + d.p2 * (r2 + 2.0 * x * x),
          y * radial + d.p1 * (r2 + 2.0 * y * y) + 2.0 * d.p2 * x * y};
}

Eigen::Matrix2d DistortJacobian(const Distortion& d, const Eigen::Vector2d& xy) {
  constexpr double kH = 1e-7;
  Eigen::Matrix2d j;
  for (int c = 0; c < 2; ++c) {
    Eigen::Vector2d step = Eigen::Vector2d::Zero();
    step[c] = kH;
    j.col(c) = (Distort(d, xy + step) - Distort(d, xy - step)) / (2.0 * kH);
  }
  return j;
}

// First ideal radius where dg/dr stops being positive (the model folds back there), or infinity.
double ComputeMaxValidRadius(const Distortion& d) {
  constexpr double kMaxSearch = 20.0;  // normalized radius; far beyond any real lens's field of view
  constexpr double kStep = 1e-3;
  auto derivative = [&](double r) { return (RadialMap(d, r + 1e-7) - RadialMap(d, r - 1e-7)) / 2e-7; };
  double previous = 0.0;
  for (double r = kStep; r <= kMaxSearch; r += kStep) {
    if (derivative(r) <= 0.0) {
      double lo = previous, hi = r;  // derivative(lo) > 0 >= derivative(hi)
      for (int i = 0; i < 60; ++i) {
        const double mid = 0.5 * (lo + hi);
        (derivative(mid) > 0.0 ? lo : hi) = mid;
      }
      return lo;
    }
    previous = r;
  }
  return std::numeric_limits<double>::infinity();
}

}  // namespace

bool CameraCalibration::IsValid(std::string* error) const {
  auto fail = [&](const std::string& message) {
    if (error) *error = message;
    return false;
  };
  if (image_width <= 0 || image_height <= 0) return fail("image_width and image_height must be positive");
  if (!camera_matrix.allFinite()) return fail("camera_matrix has non-finite values");
  if (!(camera_matrix(0, 0) > 0.0) || !(camera_matrix(1, 1) > 0.0))
    return fail("camera_matrix focal lengths fx, fy must be positive");
  if (camera_matrix(1, 0) != 0.0 || camera_matrix(2, 0) != 0.0 || camera_matrix(2, 1) != 0.0 ||
      camera_matrix(2, 2) != 1.0)
    return fail("camera_matrix must have the form [fx s cx; 0 fy cy; 0 0 1]");
  const std::size_t n = distortion_coefficients.size();
  if (n != 0 && n != 4 && n != 5 && n != 8)
    return fail("distortion_coefficients must have 0, 4, 5 or 8 values (has " + std::to_string(n) + ")");
  for (double c : distortion_coefficients)
    if (!std::isfinite(c)) return fail("distortion_coefficients has non-finite values");
  if (!std::isfinite(floor_distance_mm) || !(floor_distance_mm > 0.0))
    return fail("floor_distance_mm must be positive and finite");
  if (!floor_normal_cam.allFinite() || std::abs(floor_normal_cam.norm() - 1.0) > 1e-3)
    return fail("floor_normal_cam must be a unit vector");
  // The camera must look roughly down: more than 30 degrees of tilt is a mounting error, not a calibration.
  if (floor_normal_cam.z() < std::cos(DegToRad(30.0)))
    return fail("floor_normal_cam is tilted more than 30 degrees from the optical axis");
  if (!T_base_cam.IsFinite()) return fail("T_base_cam has non-finite values");
  if (!isocentre_in_base_mm.allFinite()) return fail("isocentre_in_base_mm has non-finite values");
  return true;
}

FloorCamera::FloorCamera(const CameraCalibration& calibration) : calibration_(calibration) {
  std::string error;
  if (!calibration_.IsValid(&error)) throw std::invalid_argument("invalid camera calibration: " + error);
  calibration_.floor_normal_cam.normalize();
  K_inv_ = calibration_.camera_matrix.inverse();

  const Eigen::Vector3d n = calibration_.floor_normal_cam;
  const Eigen::Vector3d e_x = (Eigen::Vector3d::UnitX() - n.x() * n).normalized();
  const Eigen::Vector3d e_v = n.cross(e_x);  // image +v projected on the floor
  R_optical_floor_.col(0) = e_x;
  R_optical_floor_.col(1) = -e_v;
  R_optical_floor_.col(2) = -n;
  max_valid_radius_ = ComputeMaxValidRadius(Unpack(calibration_.distortion_coefficients));
}

Eigen::Vector2d FloorCamera::DistortNormalized(const Eigen::Vector2d& xy) const {
  return Distort(Unpack(calibration_.distortion_coefficients), xy);
}

bool FloorCamera::IsNormalizedValid(const Eigen::Vector2d& xy) const {
  if (!xy.allFinite()) return false;
  if (!(xy.norm() < max_valid_radius_)) return false;
  const Distortion d = Unpack(calibration_.distortion_coefficients);
  return DistortJacobian(d, xy).determinant() > 0.0;
}

bool FloorCamera::UndistortNormalized(const Eigen::Vector2d& distorted_xy, Eigen::Vector2d* xy) const {
  const Distortion d = Unpack(calibration_.distortion_coefficients);
  const double rd = distorted_xy.norm();
  if (!std::isfinite(rd)) return false;
  // Radial initial guess: solve g(r) = rd on the monotonic branch [0, r_max) by bisection.
  Eigen::Vector2d guess = distorted_xy;
  if (rd > 0.0) {
    double hi = std::isfinite(max_valid_radius_) ? max_valid_radius_ : 1e3;
    if (RadialMap(d, hi) < rd) {
      // Beyond the largest distorted radius the lens model produces: the ray is not recoverable unless
      // tangential terms make up the difference; Newton below decides.
      guess = distorted_xy * (hi / rd) * 0.999;
    } else {
      double lo = 0.0;
      for (int i = 0; i < 60; ++i) {
        const double mid = 0.5 * (lo + hi);
        (RadialMap(d, mid) < rd ? lo : hi) = mid;
      }
      guess = distorted_xy * (0.5 * (lo + hi) / rd);
    }
  }
  // Newton polish with the full model (radial + tangential).
  Eigen::Vector2d x = guess;
  for (int iteration = 0; iteration < 20; ++iteration) {
    const Eigen::Vector2d residual = Distort(d, x) - distorted_xy;
    if (residual.norm() < 1e-14) break;
    const Eigen::Matrix2d j = DistortJacobian(d, x);
    if (!(std::abs(j.determinant()) > 1e-12)) return false;
    x -= j.inverse() * residual;
    if (!x.allFinite()) return false;
  }
  if ((Distort(d, x) - distorted_xy).norm() > 1e-9) return false;
  if (!IsNormalizedValid(x)) return false;
  *xy = x;
  return true;
}

bool FloorCamera::ProjectOptical(const Eigen::Vector3d& p_optical_mm, Eigen::Vector2d* pixel) const {
  if (!(p_optical_mm.z() > 0.0)) return false;
  const Eigen::Vector2d xy = p_optical_mm.head<2>() / p_optical_mm.z();
  if (!IsNormalizedValid(xy)) return false;
  const Eigen::Vector2d xd = DistortNormalized(xy);
  const Eigen::Matrix3d& k = calibration_.camera_matrix;
  *pixel = Eigen::Vector2d(k(0, 0) * xd.x() + k(0, 1) * xd.y() + k(0, 2), k(1, 1) * xd.y() + k(1, 2));
  return true;
}

bool FloorCamera::PixelToRay(const Eigen::Vector2d& pixel, Eigen::Vector3d* ray) const {
  const Eigen::Vector3d normalized = K_inv_ * Eigen::Vector3d(pixel.x(), pixel.y(), 1.0);
  Eigen::Vector2d xy;
  if (!UndistortNormalized(normalized.head<2>(), &xy)) return false;
  *ray = Eigen::Vector3d(xy.x(), xy.y(), 1.0);
  return true;
}

bool FloorCamera::IsInImage(const Eigen::Vector2d& pixel) const {
  return pixel.x() >= -0.5 && pixel.y() >= -0.5 && pixel.x() < calibration_.image_width - 0.5 &&
         pixel.y() < calibration_.image_height - 0.5;
}

Eigen::Vector3d FloorCamera::FloorToOptical(const Eigen::Vector2d& p_cam_mm) const {
  return calibration_.floor_distance_mm * calibration_.floor_normal_cam + R_optical_floor_.col(0) * p_cam_mm.x() +
         R_optical_floor_.col(1) * p_cam_mm.y();
}

bool FloorCamera::FloorToPixel(const Eigen::Vector2d& p_cam_mm, Eigen::Vector2d* pixel) const {
  Eigen::Vector2d candidate;
  if (!ProjectOptical(FloorToOptical(p_cam_mm), &candidate)) return false;
  if (!IsInImage(candidate)) return false;
  *pixel = candidate;
  return true;
}

bool FloorCamera::PixelToFloor(const Eigen::Vector2d& pixel, Eigen::Vector2d* p_cam_mm) const {
  Eigen::Vector3d ray;
  if (!PixelToRay(pixel, &ray)) return false;
  const Eigen::Vector3d& n = calibration_.floor_normal_cam;
  const double denominator = n.dot(ray);
  if (!(denominator > 1e-9)) return false;
  const Eigen::Vector3d p = ray * (calibration_.floor_distance_mm / denominator);
  const Eigen::Vector3d from_foot = p - calibration_.floor_distance_mm * n;
  *p_cam_mm = Eigen::Vector2d(from_foot.dot(R_optical_floor_.col(0)), from_foot.dot(R_optical_floor_.col(1)));
  return true;
}

}  // namespace optix
