// Optotrak import: planar base poses from an optical tracker's 3-D marker positions (thesis section 2.3.4.3).
//
// The thesis measured the C-arm with three active markers taped to its body and digitized >= 6 floor points
// with a probe. The floor plane is fitted to those points; every marker position is projected onto it (eq. 39);
// the three projected markers span a local frame (eqs. 40-47) placed at a reference point such as the camera
// (eq. 48); and each pose is expressed relative to the first (eqs. 49-50), which leaves a planar motion
// x, y, theta (eqs. 51-52). The result is a trajectory in the same frame convention as the tracker's output:
// relative to where the measurement started, X/Y on the floor, yaw counter-clockwise seen from above.
//
// Units: millimetres in the Optotrak's own coordinate system (any right-handed frame), seconds.
#pragma once

#include "optix/trajectory_io.hpp"
#include "optix/trajectory_metrics.hpp"

#include <Eigen/Core>

#include <array>
#include <cstddef>
#include <cstdint>
#include <optional>
#include <string>
#include <vector>

namespace optix {

/// One Optotrak sample: the three body markers, labelled 1..3 consistently over the whole recording.
struct OptotrakSample {
  std::int64_t frame = 0;                     ///< index written to the output trajectory
  double t_s = 0.0;                           ///< time of the sample, seconds
  std::array<Eigen::Vector3d, 3> markers_mm;  ///< P^1, P^2, P^3 in Optotrak coordinates, mm
};

/// A plane n . p = n . q with unit normal n pointing "up" (toward the side the markers are on).
struct FloorPlane {
  Eigen::Vector3d normal = Eigen::Vector3d::UnitZ();  ///< N_floor, unit length
  Eigen::Vector3d point_mm = Eigen::Vector3d::Zero(); ///< Q_floor: the centroid of the inlier points
  std::size_t inliers = 0;                            ///< points used in the final fit
  double rms_residual_mm = 0.0;                       ///< of the inliers' distances to the plane
  double max_residual_mm = 0.0;                       ///< of all points' distances to the plane

  /// Orthogonal projection of p onto the plane (thesis eq. 39: P (I - N^T N) + Q (N^T N)).
  Eigen::Vector3d Project(const Eigen::Vector3d& p_mm) const;
  /// Signed distance of p above the plane, mm.
  double Distance(const Eigen::Vector3d& p_mm) const;
};

/// Options of the floor-plane fit.
struct FloorFitOptions {
  /// Inlier distance to the plane, mm (the thesis used 0.1 mm in pcfitplane, matching the Optotrak's accuracy).
  /// > 0: a deterministic MSAC search over point triples, then least squares on the inliers. <= 0: plain least
  /// squares on every point.
  double inlier_tolerance_mm = 0.1;
  /// Least-squares refits on the inlier set after the MSAC search (>= 0).
  int max_rounds = 5;
};

/// Fits the floor plane to digitized points per FloorFitOptions; the normal's sign is arbitrary until
/// OrientTowards. Throws std::invalid_argument with fewer than 3 points, non-finite points, or when they are
/// (nearly) collinear.
FloorPlane FitFloorPlane(const std::vector<Eigen::Vector3d>& points_mm, const FloorFitOptions& options);

/// Flips the normal so that `above_mm` lies on its positive side.
void OrientTowards(FloorPlane* plane, const Eigen::Vector3d& above_mm);

/// Options of the pose reconstruction.
struct OptotrakOptions {
  /// Origin of the base frame at the first sample, in Optotrak coordinates (the thesis used the camera location
  /// digitized with the probe, eq. 48). Unset: marker 1.
  std::optional<Eigen::Vector3d> reference_point_mm;
  /// Direction of the base's X axis, degrees counter-clockwise (seen from above) from the marker frame's i axis
  /// (eq. 44: from marker 2 toward marker 1). Aligns the reference's axes with the tracker's.
  double heading_offset_deg = 0.0;
  /// Markers 1-2 or 1-3 closer than this after projection are an error, mm (> 0).
  double min_marker_separation_mm = 10.0;
  /// The angle at marker 1 between the directions to markers 2 and 3 must be at least this, degrees (> 0): a
  /// nearly collinear triangle gives no usable heading.
  double min_marker_angle_deg = 5.0;

  /// True when every field is in range; otherwise false with the reason in *error (if given).
  bool IsValid(std::string* error) const;
};

/// Converts marker samples to planar base poses relative to the first sample (T_0i, eqs. 39-52). `plane` must
/// have been oriented (OrientTowards) so its normal points toward the markers. Throws std::invalid_argument on
/// an empty input, a degenerate marker triangle (with the sample's frame) or invalid options.
std::vector<TrajectorySample> OptotrakToTrajectory(const std::vector<OptotrakSample>& samples,
                                                   const FloorPlane& plane, const OptotrakOptions& options);

/// Reads marker samples from CSV with header `frame,t_s,m1_x_mm,m1_y_mm,m1_z_mm,m2_x_mm,...,m3_z_mm` (any column
/// order, extra columns ignored). Rows with an empty or non-finite marker coordinate (an occluded marker) are
/// skipped and counted in *rows_skipped. Throws TrajectoryIoError ("FILE:LINE: problem").
std::vector<OptotrakSample> ReadOptotrakMarkersCsv(const std::string& path, std::size_t* rows_skipped = nullptr);

/// Reads digitized floor points from CSV with header `x_mm,y_mm,z_mm` (extra columns ignored). Throws
/// TrajectoryIoError.
std::vector<Eigen::Vector3d> ReadFloorPointsCsv(const std::string& path);

}  // namespace optix
