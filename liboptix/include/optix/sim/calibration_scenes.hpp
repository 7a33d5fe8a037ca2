// Calibration scenes of the floor simulator: images of calibration targets with their exact truth.
//
// Every scene is a flat pattern (a checkerboard held in 3-D, the crash-dummy-symbol scale target or a
// checkerboard lying on the floor, a straight edge on the floor) rendered through FloorCamera: each pixel is the
// mean of supersample x supersample rays through the true lens model (K, distortion) intersected with the
// pattern's plane, then optics blur and sensor noise are added. The truth (corner pixels, poses, floor distance,
// floor normal, mm per pixel) is computed through the same model, so a calibrator's error can be measured.
//
// Frames follow types.hpp: optical frame x = image u, y = image v, z = optical axis. A pattern plane is given
// as R_optical_plane, t_optical_plane_mm: p_optical = R * (x_mm, y_mm, 0) + t.
#pragma once

#include "optix/camera.hpp"
#include "optix/types.hpp"

#include <Eigen/Core>
#include <opencv2/core.hpp>

#include <array>
#include <cstdint>
#include <string>
#include <vector>

namespace optix {
namespace sim {

/// How an image is formed from the ideal pattern.
struct SceneRenderOptions {
  /// Rays per pixel along each axis (pixel-footprint integration); 1 = point sampling.
  int supersample = 4;
  /// Gaussian optics blur applied after integration, px (0 = none).
  double blur_sigma_px = 0.5;
  /// Standard deviation of additive Gaussian sensor noise, grey levels (0 = none).
  double noise_sigma = 1.0;
  /// Grey levels of the pattern's black and white (0..255).
  double black_level = 25.0;
  double white_level = 225.0;
  /// Grey level of whatever is not the pattern (background, floor around a target).
  double background_level = 110.0;
  /// Grey level of pixels outside the invertible lens region.
  double invalid_level = 0.0;
  /// Seed of the noise generator.
  std::uint64_t seed = 1;

  bool IsValid(std::string* error) const;
};

/// A printed checkerboard. Corner (i, j), i < cols, j < rows, lies at (i * square_mm, j * square_mm) on the board
/// plane: the order (row by row) of cv::findChessboardCorners and of the object points given to calibrateCamera.
struct CheckerboardSpec {
  int cols = 9;            ///< inner corners along a row
  int rows = 6;            ///< inner corners along a column
  double square_mm = 20.0; ///< side of one square
  double margin_mm = -1.0; ///< white border around the squares; negative = one square

  bool IsValid(std::string* error) const;
  /// The inner corners in board coordinates (z = 0), mm, detection order.
  std::vector<Eigen::Vector3d> ObjectPoints() const;
};

/// One rendered checkerboard view and its truth.
struct CheckerboardView {
  cv::Mat image;                      ///< CV_8UC1, calibration image size
  Eigen::Matrix3d R_optical_board;    ///< board axes in the optical frame
  Eigen::Vector3d t_optical_board_mm; ///< board origin (first inner corner) in the optical frame
  std::vector<Eigen::Vector2d> corners_px; ///< true distorted pixel of every inner corner, detection order
};

/// Renders a checkerboard at a given pose. The pose need not keep the board in view.
/// Precondition: camera.IsValid(), board.IsValid(), render.IsValid() (throws std::invalid_argument otherwise).
CheckerboardView RenderCheckerboardView(const CameraCalibration& camera, const CheckerboardSpec& board,
                                        const Eigen::Matrix3d& R_optical_board,
                                        const Eigen::Vector3d& t_optical_board_mm, const SceneRenderOptions& render);

/// A set of views of a hand-held checkerboard at random poses, like a technician's calibration set.
struct CheckerboardSetOptions {
  CheckerboardSpec board;
  int num_views = 12;
  /// Board distance along the optical axis, mm. 0 = from the width fractions below.
  double min_distance_mm = 0.0;
  double max_distance_mm = 0.0;
  /// When the distances are 0: the board (with its margin, untilted) spans this fraction of the image width at
  /// the farthest and the nearest distance. Close views (0.8-1.0) pin the principal point about twice as well as
  /// distant ones (0.45-0.75): see docs/calibration.md.
  double min_width_fraction = 0.45;
  double max_width_fraction = 0.75;
  /// Largest tilt of the board out of the image plane, degrees (the views draw 15 deg .. this).
  double max_tilt_deg = 40.0;
  /// Largest rotation of the board within its plane, degrees.
  double max_roll_deg = 30.0;
  /// Every corner stays this many pixels inside the image and inside the invertible lens region.
  double border_px = 12.0;
  /// Seed of the pose generator (the render seed is offset per view).
  std::uint64_t seed = 7;
  SceneRenderOptions render;

  bool IsValid(std::string* error) const;
};

/// Renders options.num_views views; the board centres sweep a 3x3 grid over the image so the corners cover it.
/// Throws std::runtime_error when no pose satisfying the constraints is found (board too large for the image).
std::vector<CheckerboardView> RenderCheckerboardSet(const CameraCalibration& camera,
                                                    const CheckerboardSetOptions& options);

/// The thesis's scale target (section 2.2.3.2, Figure 21): four crash-dummy symbols (a disc split into four
/// quadrants, alternately black and white, with a black outline ring) at the corners of a square, printed on a
/// white sheet lying on the floor.
struct ScaleTargetSpec {
  double side_mm = 60.0;           ///< distance between adjacent symbol centres
  double symbol_radius_mm = 7.0;   ///< radius of each symbol's disc (to the outside of the ring)
  double ring_width_mm = 0.8;      ///< outline ring width
  double sheet_margin_mm = 6.0;    ///< white paper beyond the symbols

  bool IsValid(std::string* error) const;
};

/// A rendered floor scene with its truth.
struct FloorSceneTruth {
  double floor_distance_mm = 0.0;
  Eigen::Vector3d floor_normal_cam = Eigen::Vector3d(0, 0, 1);
  /// Tilt of the camera: angle between the optical axis and the floor normal, degrees.
  double tilt_deg = 0.0;
  /// The thesis scale lambda = floor_distance_mm / sqrt(fx * fy), mm per (undistorted) pixel at the centre.
  double mm_per_px = 0.0;
};

struct ScaleTargetImage {
  cv::Mat image;
  FloorSceneTruth truth;
  /// True distorted pixels of the four symbol centres, counter-clockwise on the floor starting at (-s/2, -s/2)
  /// in the target frame.
  std::array<Eigen::Vector2d, 4> centres_px;
};

/// Renders the scale target lying on the floor of `camera` (its floor_distance_mm and floor_normal_cam are the
/// truth), the target's centre and orientation given by T_cam_target in the cam floor frame (mm).
ScaleTargetImage RenderScaleTarget(const CameraCalibration& camera, const ScaleTargetSpec& target,
                                   const SE2& T_cam_target, const SceneRenderOptions& render);

struct FloorCheckerboardImage {
  cv::Mat image;
  FloorSceneTruth truth;
  std::vector<Eigen::Vector2d> corners_px;  ///< true distorted pixels of the inner corners, detection order
};

/// Renders a checkerboard lying on the floor; T_cam_board places the board's centre (not its first corner) in the
/// cam floor frame.
FloorCheckerboardImage RenderFloorCheckerboard(const CameraCalibration& camera, const CheckerboardSpec& board,
                                               const SE2& T_cam_board, const SceneRenderOptions& render);

/// A straight edge on the floor (white on one side, black on the other), for the line-straightness check
/// (thesis section 2.3.3). The edge is the floor line { p : p . (cos a, sin a) = offset_mm } in the cam frame.
struct StraightEdgeImage {
  cv::Mat image;
  FloorSceneTruth truth;
  double angle_rad = 0.0;
  double offset_mm = 0.0;
  /// True distorted pixels sampled along the visible part of the edge (about one per pixel of length).
  std::vector<Eigen::Vector2d> edge_px;
};

StraightEdgeImage RenderStraightEdge(const CameraCalibration& camera, double angle_rad, double offset_mm,
                                     const SceneRenderOptions& render);

/// Truth of a floor scene for a camera: distance, normal, tilt and lambda.
FloorSceneTruth FloorTruth(const CameraCalibration& camera);

}  // namespace sim
}  // namespace optix
