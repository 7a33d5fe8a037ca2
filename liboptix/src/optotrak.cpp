// Optotrak import (see optotrak.hpp; thesis section 2.3.4.3, eqs. 39-52).
#include "optix/optotrak.hpp"

#include "detail/text_fields.hpp"

#include <Eigen/Geometry>
#include <Eigen/SVD>

#include <algorithm>
#include <cerrno>
#include <cmath>
#include <cstring>
#include <fstream>
#include <random>
#include <sstream>
#include <stdexcept>

namespace optix {
namespace {

[[noreturn]] void Fail(const std::string& path, std::size_t line, const std::string& problem) {
  std::ostringstream msg;
  msg << path;
  if (line > 0) msg << ':' << line;
  msg << ": " << problem;
  throw TrajectoryIoError(msg.str());
}

/// Least-squares plane through a set of points; throws when degenerate.
FloorPlane FitOnce(const std::vector<Eigen::Vector3d>& points) {
  Eigen::Vector3d centroid = Eigen::Vector3d::Zero();
  for (const Eigen::Vector3d& p : points) centroid += p;
  centroid /= static_cast<double>(points.size());
  Eigen::MatrixXd centred(static_cast<Eigen::Index>(points.size()), 3);
  for (std::size_t i = 0; i < points.size(); ++i) centred.row(static_cast<Eigen::Index>(i)) = points[i] - centroid;
  Eigen::JacobiSVD<Eigen::MatrixXd> svd(centred, Eigen::ComputeThinV);
  const Eigen::Vector3d sv = svd.singularValues();
  // Collinear points: the second singular value vanishes relative to the first.
  if (!(sv(1) > 1e-6 * sv(0)) || !(sv(0) > 0.0)) {
    throw std::invalid_argument("FitFloorPlane: the floor points are collinear or coincident");
  }
  FloorPlane plane;
  plane.normal = svd.matrixV().col(2).normalized();
  plane.point_mm = centroid;
  plane.inliers = points.size();
  return plane;
}

/// Reads a CSV file with a required header; calls row(fields, line_no) with the named columns in order.
template <typename RowFn>
void ReadNamedCsv(const std::string& path, const std::vector<std::string>& names, RowFn row) {
  std::ifstream in(path);
  if (!in) Fail(path, 0, std::string("cannot open for reading: ") + std::strerror(errno));
  std::string line;
  std::size_t line_no = 0;
  std::vector<std::size_t> column;
  bool have_header = false;
  while (std::getline(in, line)) {
    ++line_no;
    detail::StripCarriageReturn(&line);
    const std::string trimmed = detail::Trim(line);
    if (trimmed.empty() || trimmed[0] == '#') continue;
    const std::vector<std::string> fields = detail::SplitCsv(trimmed);
    if (!have_header) {
      for (const std::string& name : names) {
        auto it = std::find(fields.begin(), fields.end(), name);
        if (it == fields.end()) {
          std::string expected;
          for (const std::string& n : names) expected += (expected.empty() ? "" : ",") + n;
          Fail(path, line_no, "header lacks column '" + name + "' (expected '" + expected + "')");
        }
        column.push_back(static_cast<std::size_t>(it - fields.begin()));
      }
      have_header = true;
      continue;
    }
    const std::size_t needed = *std::max_element(column.begin(), column.end()) + 1;
    if (fields.size() < needed) {
      Fail(path, line_no, "expected at least " + std::to_string(needed) + " fields, found " +
                              std::to_string(fields.size()));
    }
    std::vector<std::string> picked;
    for (std::size_t c : column) picked.push_back(fields[c]);
    row(picked, line_no);
  }
  if (in.bad()) Fail(path, line_no, "read error");
  if (!have_header) Fail(path, 0, "empty file: expected a header line");
}

}  // namespace

Eigen::Vector3d FloorPlane::Project(const Eigen::Vector3d& p_mm) const {
  // Eq. 39 with N a row vector: P (I - N^T N) + Q (N^T N) = P - ((P - Q) . N) N.
  return p_mm - (p_mm - point_mm).dot(normal) * normal;
}

double FloorPlane::Distance(const Eigen::Vector3d& p_mm) const { return (p_mm - point_mm).dot(normal); }

FloorPlane FitFloorPlane(const std::vector<Eigen::Vector3d>& points_mm, const FloorFitOptions& options) {
  if (points_mm.size() < 3) throw std::invalid_argument("FitFloorPlane: needs at least 3 floor points");
  for (const Eigen::Vector3d& p : points_mm) {
    if (!p.allFinite()) throw std::invalid_argument("FitFloorPlane: a floor point is not finite");
  }
  if (options.max_rounds < 0) throw std::invalid_argument("FitFloorPlane: max_rounds must be >= 0");
  std::vector<Eigen::Vector3d> inliers = points_mm;
  FloorPlane plane = FitOnce(points_mm);
  if (options.inlier_tolerance_mm > 0.0) {
    // MSAC over point triples (like pcfitplane, but deterministic): all triples for small sets, a fixed-seed
    // sample of them otherwise. A least-squares fit alone would let one lifted probe point tilt the plane.
    const double tol = options.inlier_tolerance_mm;
    auto cost_of = [&](const Eigen::Vector3d& normal, const Eigen::Vector3d& point) {
      double cost = 0.0;
      for (const Eigen::Vector3d& p : points_mm) cost += std::min(std::pow((p - point).dot(normal), 2), tol * tol);
      return cost;
    };
    const std::size_t n = points_mm.size();
    double best_cost = cost_of(plane.normal, plane.point_mm);
    FloorPlane best = plane;
    auto try_triple = [&](std::size_t a, std::size_t b, std::size_t c) {
      const Eigen::Vector3d normal = (points_mm[b] - points_mm[a]).cross(points_mm[c] - points_mm[a]);
      if (normal.norm() < 1e-9) return;
      const double cost = cost_of(normal.normalized(), points_mm[a]);
      if (cost < best_cost) {
        best_cost = cost;
        best.normal = normal.normalized();
        best.point_mm = points_mm[a];
      }
    };
    const std::size_t kMaxTriples = 20000;
    if (n * (n - 1) * (n - 2) / 6 <= kMaxTriples) {
      for (std::size_t a = 0; a < n; ++a)
        for (std::size_t b = a + 1; b < n; ++b)
          for (std::size_t c = b + 1; c < n; ++c) try_triple(a, b, c);
    } else {
      std::mt19937 rng(20170615u);
      std::uniform_int_distribution<std::size_t> pick(0, n - 1);
      for (std::size_t k = 0; k < kMaxTriples; ++k) try_triple(pick(rng), pick(rng), pick(rng));
    }
    plane = best;
    // Refit by least squares on the inliers until the inlier set stops changing.
    for (int round = 0; round <= options.max_rounds; ++round) {
      std::vector<Eigen::Vector3d> kept;
      for (const Eigen::Vector3d& p : points_mm) {
        if (std::abs(plane.Distance(p)) <= tol) kept.push_back(p);
      }
      if (kept.size() < 3) break;
      const bool same = kept.size() == inliers.size() && round > 0;
      inliers = kept;
      try {
        plane = FitOnce(inliers);
      } catch (const std::invalid_argument&) {
        break;  // collinear inliers: keep the triple's plane
      }
      if (same) break;
    }
  }
  double sum_sq = 0.0;
  for (const Eigen::Vector3d& p : inliers) sum_sq += plane.Distance(p) * plane.Distance(p);
  plane.inliers = inliers.size();
  plane.rms_residual_mm = std::sqrt(sum_sq / static_cast<double>(inliers.size()));
  plane.max_residual_mm = 0.0;
  for (const Eigen::Vector3d& p : points_mm) plane.max_residual_mm = std::max(plane.max_residual_mm, std::abs(plane.Distance(p)));
  return plane;
}

void OrientTowards(FloorPlane* plane, const Eigen::Vector3d& above_mm) {
  if (plane->Distance(above_mm) < 0.0) plane->normal = -plane->normal;
}

bool OptotrakOptions::IsValid(std::string* error) const {
  auto fail = [error](const std::string& why) {
    if (error) *error = why;
    return false;
  };
  if (!(min_marker_separation_mm > 0.0)) return fail("min_marker_separation_mm must be > 0");
  if (!(min_marker_angle_deg > 0.0 && min_marker_angle_deg < 90.0)) return fail("min_marker_angle_deg must be in (0, 90)");
  if (!std::isfinite(heading_offset_deg)) return fail("heading_offset_deg must be finite");
  if (reference_point_mm && !reference_point_mm->allFinite()) return fail("reference_point_mm must be finite");
  return true;
}

std::vector<TrajectorySample> OptotrakToTrajectory(const std::vector<OptotrakSample>& samples,
                                                   const FloorPlane& plane, const OptotrakOptions& options) {
  std::string why;
  if (!options.IsValid(&why)) throw std::invalid_argument("OptotrakOptions: " + why);
  if (samples.empty()) throw std::invalid_argument("OptotrakToTrajectory: no marker samples");
  const Eigen::Vector3d up = plane.normal.normalized();
  const double c = std::cos(DegToRad(options.heading_offset_deg));
  const double s = std::sin(DegToRad(options.heading_offset_deg));
  const double min_sin = std::sin(DegToRad(options.min_marker_angle_deg));

  // Local frame of one sample (eqs. 39-47), its axes rotated by the heading offset about k.
  auto frame_of = [&](const OptotrakSample& sample, Eigen::Matrix3d* R_G_local, Eigen::Vector3d* p1) {
    const Eigen::Vector3d P1 = plane.Project(sample.markers_mm[0]);
    const Eigen::Vector3d P2 = plane.Project(sample.markers_mm[1]);
    const Eigen::Vector3d P3 = plane.Project(sample.markers_mm[2]);
    const Eigen::Vector3d X = P1 - P2;        // eq. 40
    const Eigen::Vector3d Y_prime = P1 - P3;  // eq. 41
    if (X.norm() < options.min_marker_separation_mm || Y_prime.norm() < options.min_marker_separation_mm) {
      throw std::invalid_argument("OptotrakToTrajectory: frame " + std::to_string(sample.frame) +
                                  ": markers closer than min_marker_separation_mm after projection");
    }
    Eigen::Vector3d Z = X.cross(Y_prime);     // eq. 42: normal to the floor after projection
    if (Z.norm() < min_sin * X.norm() * Y_prime.norm()) {
      throw std::invalid_argument("OptotrakToTrajectory: frame " + std::to_string(sample.frame) +
                                  ": the three markers are nearly collinear");
    }
    // The labelling decides whether X x Y' points up or down; keep k up so yaw is counter-clockwise from above.
    if (Z.dot(up) < 0.0) Z = -Z;
    const Eigen::Vector3d Y = Z.cross(X);     // eq. 43
    const Eigen::Vector3d i = X.normalized(), j = Y.normalized(), k = Z.normalized();  // eqs. 44-46
    R_G_local->col(0) = c * i + s * j;        // eq. 47, with the base's heading offset applied
    R_G_local->col(1) = -s * i + c * j;
    R_G_local->col(2) = k;
    *p1 = P1;
  };

  Eigen::Matrix3d R_G_0;
  Eigen::Vector3d p1_0;
  frame_of(samples.front(), &R_G_0, &p1_0);
  const Eigen::Vector3d origin_0 =
      options.reference_point_mm ? plane.Project(*options.reference_point_mm) : p1_0;
  // The reference point is rigid with the markers: its coordinates in the local frame (eq. 48).
  const Eigen::Vector3d r_local = R_G_0.transpose() * (origin_0 - p1_0);

  std::vector<TrajectorySample> trajectory;
  trajectory.reserve(samples.size());
  for (const OptotrakSample& sample : samples) {
    Eigen::Matrix3d R_G_i;
    Eigen::Vector3d p1_i;
    frame_of(sample, &R_G_i, &p1_i);
    const Eigen::Vector3d origin_i = p1_i + R_G_i * r_local;
    // T_0i = T_G0^-1 T_Gi (eq. 50); planar by construction (eq. 51).
    const Eigen::Matrix3d R_0_i = R_G_0.transpose() * R_G_i;
    const Eigen::Vector3d t_0_i = R_G_0.transpose() * (origin_i - origin_0);
    TrajectorySample out;
    out.frame = sample.frame;
    out.t_s = sample.t_s;
    out.T_world_base = SE2(t_0_i.x(), t_0_i.y(), std::atan2(R_0_i(1, 0), R_0_i(0, 0)));  // theta, eq. 51
    trajectory.push_back(out);
  }
  return trajectory;
}

std::vector<OptotrakSample> ReadOptotrakMarkersCsv(const std::string& path, std::size_t* rows_skipped) {
  std::vector<std::string> names = {"frame", "t_s"};
  for (int m = 1; m <= 3; ++m) {
    for (const char* axis : {"x", "y", "z"}) names.push_back("m" + std::to_string(m) + "_" + axis + "_mm");
  }
  std::vector<OptotrakSample> samples;
  std::size_t skipped = 0;
  ReadNamedCsv(path, names, [&](const std::vector<std::string>& f, std::size_t line_no) {
    OptotrakSample sample;
    if (!detail::ParseInt64(f[0], &sample.frame) || sample.frame < 0) {
      Fail(path, line_no, "frame '" + f[0] + "' is not a non-negative integer");
    }
    if (!detail::ParseDouble(f[1], &sample.t_s) || !std::isfinite(sample.t_s)) {
      Fail(path, line_no, "t_s '" + f[1] + "' is not a number");
    }
    bool complete = true;
    for (int k = 0; k < 9; ++k) {
      const std::string& text = f[static_cast<std::size_t>(2 + k)];
      double v = 0.0;
      if (text.empty()) {
        complete = false;
        continue;
      }
      if (!detail::ParseDouble(text, &v)) {
        Fail(path, line_no, names[static_cast<std::size_t>(2 + k)] + " '" + text + "' is not a number");
      }
      if (!std::isfinite(v)) complete = false;
      sample.markers_mm[static_cast<std::size_t>(k / 3)](k % 3) = v;
    }
    if (!complete) {
      ++skipped;
      return;
    }
    samples.push_back(sample);
  });
  if (rows_skipped) *rows_skipped = skipped;
  return samples;
}

std::vector<Eigen::Vector3d> ReadFloorPointsCsv(const std::string& path) {
  std::vector<Eigen::Vector3d> points;
  ReadNamedCsv(path, {"x_mm", "y_mm", "z_mm"}, [&](const std::vector<std::string>& f, std::size_t line_no) {
    Eigen::Vector3d p;
    for (int k = 0; k < 3; ++k) {
      if (!detail::ParseDouble(f[static_cast<std::size_t>(k)], &p(k)) || !std::isfinite(p(k))) {
        Fail(path, line_no, "coordinate '" + f[static_cast<std::size_t>(k)] + "' is not a finite number");
      }
    }
    points.push_back(p);
  });
  return points;
}

}  // namespace optix
