// Calibration scenes of the floor simulator (calibration_scenes.hpp).
#include "optix/sim/calibration_scenes.hpp"

#include <Eigen/Geometry>
#include <opencv2/imgproc.hpp>

#include <cmath>
#include <random>
#include <sstream>
#include <stdexcept>

namespace optix {
namespace sim {
namespace {

// Undistorted rays at every pixel corner ((W + 1) x (H + 1) grid; pixel centres sit at integer coordinates, so
// corner (i, j) is pixel position (i - 0.5, j - 0.5)). Sub-pixel samples interpolate the grid bilinearly: the
// inverse lens map is smooth on the scale of one pixel, so the interpolation error is far below 0.001 px, while
// the exact inverse (an iterative solve) runs only once per corner instead of once per sample.
class RayGrid {
 public:
  explicit RayGrid(const FloorCamera& camera)
      : width_(camera.calibration().image_width + 1), height_(camera.calibration().image_height + 1) {
    x_.resize(static_cast<size_t>(width_) * height_);
    y_.resize(x_.size());
    valid_.resize(x_.size());
    const Eigen::Matrix3d K_inv = camera.calibration().camera_matrix.inverse();
    for (int j = 0; j < height_; ++j) {
      Eigen::Vector2d previous;
      bool have_previous = false;
      for (int i = 0; i < width_; ++i) {
        const Eigen::Vector2d pixel(i - 0.5, j - 0.5);
        const Eigen::Vector2d target = (K_inv * pixel.homogeneous()).head<2>();
        Eigen::Vector2d xy;
        bool ok = false;
        if (have_previous) {
          // Newton on the forward model from the neighbour's solution: the same unique inverse that
          // PixelToRay finds inside the valid region, at a fraction of the cost.
          xy = previous + (target - previous_target_);
          ok = NewtonInverse(camera, target, &xy);
        }
        if (!ok) {
          Eigen::Vector3d ray;
          ok = camera.PixelToRay(pixel, &ray);
          xy = ray.head<2>();
        }
        const size_t k = Index(i, j);
        valid_[k] = ok ? 1 : 0;
        x_[k] = ok ? xy.x() : 0.0;
        y_[k] = ok ? xy.y() : 0.0;
        have_previous = ok;
        previous = xy;
        previous_target_ = target;
      }
    }
  }
  size_t Index(int i, int j) const { return static_cast<size_t>(j) * width_ + i; }
  double x(size_t k) const { return x_[k]; }
  double y(size_t k) const { return y_[k]; }
  bool valid(size_t k) const { return valid_[k] != 0; }
  int width() const { return width_; }

 private:
  static bool NewtonInverse(const FloorCamera& camera, const Eigen::Vector2d& target, Eigen::Vector2d* xy) {
    constexpr double kH = 1e-7;
    for (int iteration = 0; iteration < 8; ++iteration) {
      const Eigen::Vector2d residual = camera.DistortNormalized(*xy) - target;
      if (residual.norm() < 1e-13) return camera.IsNormalizedValid(*xy);
      Eigen::Matrix2d J;
      for (int c = 0; c < 2; ++c) {
        Eigen::Vector2d step = Eigen::Vector2d::Zero();
        step[c] = kH;
        J.col(c) = (camera.DistortNormalized(*xy + step) - camera.DistortNormalized(*xy - step)) / (2.0 * kH);
      }
      if (!(std::abs(J.determinant()) > 1e-12)) return false;
      *xy -= J.inverse() * residual;
      if (!xy->allFinite()) return false;
    }
    return (camera.DistortNormalized(*xy) - target).norm() < 1e-11 && camera.IsNormalizedValid(*xy);
  }

  int width_, height_;
  Eigen::Vector2d previous_target_ = Eigen::Vector2d::Zero();
  std::vector<double> x_, y_;
  std::vector<unsigned char> valid_;
};

// Integrates pattern(x_mm, y_mm) -> grey level over each pixel's footprint on the plane
// p_optical = R * (x, y, 0) + t. Rays that miss the plane (parallel or behind) see the background.
template <typename Pattern>
cv::Mat RenderPlane(const FloorCamera& camera, const RayGrid& grid, const Eigen::Matrix3d& R_optical_plane,
                    const Eigen::Vector3d& t_optical_plane_mm, const Pattern& pattern,
                    const SceneRenderOptions& render) {
  const int width = camera.calibration().image_width;
  const int height = camera.calibration().image_height;
  const Eigen::Vector3d r1 = R_optical_plane.col(0), r2 = R_optical_plane.col(1);
  const Eigen::Vector3d n = r1.cross(r2).normalized();
  const double n_t = n.dot(t_optical_plane_mm), r1_t = r1.dot(t_optical_plane_mm),
               r2_t = r2.dot(t_optical_plane_mm);
  const int ss = render.supersample;
  const double inv_samples = 1.0 / (ss * ss);

  cv::Mat value(height, width, CV_32FC1);
  for (int v = 0; v < height; ++v) {
    float* row = value.ptr<float>(v);
    for (int u = 0; u < width; ++u) {
      const size_t k00 = grid.Index(u, v), k10 = k00 + 1, k01 = k00 + grid.width(), k11 = k01 + 1;
      if (!(grid.valid(k00) && grid.valid(k10) && grid.valid(k01) && grid.valid(k11))) {
        row[u] = static_cast<float>(render.invalid_level);
        continue;
      }
      double sum = 0.0;
      for (int b = 0; b < ss; ++b) {
        const double fy = (b + 0.5) / ss;
        const double xl = grid.x(k00) + fy * (grid.x(k01) - grid.x(k00));
        const double xr = grid.x(k10) + fy * (grid.x(k11) - grid.x(k10));
        const double yl = grid.y(k00) + fy * (grid.y(k01) - grid.y(k00));
        const double yr = grid.y(k10) + fy * (grid.y(k11) - grid.y(k10));
        for (int a = 0; a < ss; ++a) {
          const double fx = (a + 0.5) / ss;
          const Eigen::Vector3d ray(xl + fx * (xr - xl), yl + fx * (yr - yl), 1.0);
          const double denominator = n.dot(ray);
          const double s = std::abs(denominator) > 1e-12 ? n_t / denominator : -1.0;
          if (!(s > 0.0)) {
            sum += render.background_level;
            continue;
          }
          sum += pattern(s * r1.dot(ray) - r1_t, s * r2.dot(ray) - r2_t);
        }
      }
      row[u] = static_cast<float>(sum * inv_samples);
    }
  }
  if (render.blur_sigma_px > 0.0) cv::GaussianBlur(value, value, cv::Size(0, 0), render.blur_sigma_px);
  if (render.noise_sigma > 0.0) {
    cv::Mat noise(value.size(), CV_32FC1);
    cv::RNG rng(render.seed);
    rng.fill(noise, cv::RNG::NORMAL, 0.0, render.noise_sigma);
    value += noise;
  }
  cv::Mat image;
  value.convertTo(image, CV_8UC1);  // rounds and saturates
  return image;
}

FloorCamera MakeCamera(const CameraCalibration& camera, const SceneRenderOptions& render) {
  std::string error;
  if (!render.IsValid(&error)) throw std::invalid_argument("invalid render options: " + error);
  CameraCalibration copy = camera;
  if (!(copy.floor_distance_mm > 0.0)) copy.floor_distance_mm = 1.0;  // lens-only scenes need no floor
  return FloorCamera(copy);
}

// Checkerboard pattern in board coordinates; corner (0, 0) at the origin, the square left of and above it black.
struct CheckerPattern {
  CheckerboardSpec board;
  SceneRenderOptions render;
  double operator()(double x, double y) const {
    const double s = board.square_mm;
    const double m = board.margin_mm < 0.0 ? s : board.margin_mm;
    if (x < -s - m || y < -s - m || x > board.cols * s + m || y > board.rows * s + m) return render.background_level;
    if (x < -s || y < -s || x > board.cols * s || y > board.rows * s) return render.white_level;
    const long i = static_cast<long>(std::floor(x / s)) + 1, j = static_cast<long>(std::floor(y / s)) + 1;
    return ((i + j) % 2 == 0) ? render.black_level : render.white_level;
  }
};

// Plane pose of a pattern lying on the floor with T_cam_pattern in the cam floor frame.
void FloorPlanePose(const FloorCamera& camera, const SE2& T_cam_pattern, Eigen::Matrix3d* R, Eigen::Vector3d* t) {
  const Eigen::Matrix3d& R_of = camera.R_optical_floor();
  Eigen::Matrix3d R_floor_pattern = Eigen::Matrix3d::Identity();
  R_floor_pattern.topLeftCorner<2, 2>() = T_cam_pattern.rotation();
  *R = R_of * R_floor_pattern;
  *t = camera.FloorToOptical(T_cam_pattern.translation_mm());
}

}  // namespace

bool SceneRenderOptions::IsValid(std::string* error) const {
  auto fail = [&](const std::string& message) {
    if (error) *error = message;
    return false;
  };
  if (supersample < 1 || supersample > 16) return fail("supersample must be in 1..16");
  if (!(blur_sigma_px >= 0.0) || blur_sigma_px > 20.0) return fail("blur_sigma_px must be in [0, 20]");
  if (!(noise_sigma >= 0.0)) return fail("noise_sigma must be >= 0");
  for (double level : {black_level, white_level, background_level, invalid_level}) {
    if (!(level >= 0.0 && level <= 255.0)) return fail("grey levels must be in [0, 255]");
  }
  return true;
}

bool CheckerboardSpec::IsValid(std::string* error) const {
  auto fail = [&](const std::string& message) {
    if (error) *error = message;
    return false;
  };
  if (cols < 2 || rows < 2) return fail("a checkerboard needs at least 2x2 inner corners");
  if (!(square_mm > 0.0)) return fail("square_mm must be > 0");
  return true;
}

std::vector<Eigen::Vector3d> CheckerboardSpec::ObjectPoints() const {
  std::vector<Eigen::Vector3d> points;
  points.reserve(static_cast<size_t>(cols) * rows);
  for (int j = 0; j < rows; ++j) {
    for (int i = 0; i < cols; ++i) points.emplace_back(i * square_mm, j * square_mm, 0.0);
  }
  return points;
}

bool CheckerboardSetOptions::IsValid(std::string* error) const {
  auto fail = [&](const std::string& message) {
    if (error) *error = message;
    return false;
  };
  if (!board.IsValid(error)) return false;
  if (!render.IsValid(error)) return false;
  if (num_views < 1) return fail("num_views must be >= 1");
  if (min_distance_mm < 0.0 || max_distance_mm < min_distance_mm) return fail("need 0 <= min_distance_mm <= max_distance_mm");
  if (!(min_width_fraction > 0.0) || !(max_width_fraction >= min_width_fraction) || max_width_fraction > 2.0)
    return fail("need 0 < min_width_fraction <= max_width_fraction <= 2");
  if (!(max_tilt_deg >= 0.0 && max_tilt_deg < 80.0)) return fail("max_tilt_deg must be in [0, 80)");
  if (!(max_roll_deg >= 0.0)) return fail("max_roll_deg must be >= 0");
  if (!(border_px >= 0.0)) return fail("border_px must be >= 0");
  return true;
}

bool ScaleTargetSpec::IsValid(std::string* error) const {
  auto fail = [&](const std::string& message) {
    if (error) *error = message;
    return false;
  };
  if (!(side_mm > 0.0)) return fail("side_mm must be > 0");
  if (!(symbol_radius_mm > 0.0) || symbol_radius_mm * 2.0 >= side_mm) return fail("symbol_radius_mm must be in (0, side/2)");
  if (!(ring_width_mm >= 0.0) || ring_width_mm >= symbol_radius_mm) return fail("ring_width_mm must be in [0, radius)");
  if (!(sheet_margin_mm >= 0.0)) return fail("sheet_margin_mm must be >= 0");
  return true;
}

FloorSceneTruth FloorTruth(const CameraCalibration& camera) {
  FloorSceneTruth truth;
  truth.floor_distance_mm = camera.floor_distance_mm;
  truth.floor_normal_cam = camera.floor_normal_cam.normalized();
  truth.tilt_deg = RadToDeg(std::acos(std::min(1.0, std::max(-1.0, truth.floor_normal_cam.z()))));
  truth.mm_per_px = camera.floor_distance_mm / std::sqrt(camera.camera_matrix(0, 0) * camera.camera_matrix(1, 1));
  return truth;
}

namespace {

CheckerboardView RenderView(const FloorCamera& floor_camera, const RayGrid& grid, const CheckerboardSpec& board,
                            const Eigen::Matrix3d& R_optical_board, const Eigen::Vector3d& t_optical_board_mm,
                            const SceneRenderOptions& render) {
  CheckerboardView view;
  view.R_optical_board = R_optical_board;
  view.t_optical_board_mm = t_optical_board_mm;
  view.image = RenderPlane(floor_camera, grid, R_optical_board, t_optical_board_mm, CheckerPattern{board, render}, render);
  for (const Eigen::Vector3d& p : board.ObjectPoints()) {
    Eigen::Vector2d pixel(std::nan(""), std::nan(""));
    floor_camera.ProjectOptical(R_optical_board * p + t_optical_board_mm, &pixel);
    view.corners_px.push_back(pixel);
  }
  return view;
}

}  // namespace

CheckerboardView RenderCheckerboardView(const CameraCalibration& camera, const CheckerboardSpec& board,
                                        const Eigen::Matrix3d& R_optical_board,
                                        const Eigen::Vector3d& t_optical_board_mm, const SceneRenderOptions& render) {
  std::string error;
  if (!board.IsValid(&error)) throw std::invalid_argument("invalid checkerboard: " + error);
  const FloorCamera floor_camera = MakeCamera(camera, render);
  return RenderView(floor_camera, RayGrid(floor_camera), board, R_optical_board, t_optical_board_mm, render);
}

std::vector<CheckerboardView> RenderCheckerboardSet(const CameraCalibration& camera,
                                                    const CheckerboardSetOptions& options) {
  std::string error;
  if (!options.IsValid(&error)) throw std::invalid_argument("invalid checkerboard set options: " + error);
  const FloorCamera floor_camera = MakeCamera(camera, options.render);
  const CheckerboardSpec& board = options.board;
  const double width = camera.image_width, height = camera.image_height;
  const double margin = board.margin_mm < 0.0 ? board.square_mm : board.margin_mm;
  const double board_width_mm = (board.cols + 1) * board.square_mm + 2.0 * margin;
  double min_d = options.min_distance_mm, max_d = options.max_distance_mm;
  if (max_d <= 0.0) {
    min_d = camera.camera_matrix(0, 0) * board_width_mm / (options.max_width_fraction * width);
    max_d = camera.camera_matrix(0, 0) * board_width_mm / (options.min_width_fraction * width);
  }
  const Eigen::Vector3d centre_board((board.cols - 1) * board.square_mm / 2.0,
                                     (board.rows - 1) * board.square_mm / 2.0, 0.0);
  const std::vector<Eigen::Vector3d> object_points = board.ObjectPoints();
  const RayGrid grid(floor_camera);

  std::mt19937_64 rng(options.seed);
  std::uniform_real_distribution<double> unit(0.0, 1.0);
  std::vector<CheckerboardView> views;
  for (int view_index = 0; view_index < options.num_views; ++view_index) {
    // Sweep a 3x3 grid of board-centre positions (centre first) so the corners reach every part of the image.
    static const double kCells[9][2] = {{0.5, 0.5}, {0.25, 0.25}, {0.75, 0.25}, {0.75, 0.75}, {0.25, 0.75},
                                        {0.5, 0.25}, {0.75, 0.5},  {0.5, 0.75},  {0.25, 0.5}};
    const double* cell = kCells[view_index % 9];
    bool placed = false;
    for (int attempt = 0; attempt < 400 && !placed; ++attempt) {
      // Later attempts shrink the jitter toward the cell and move the board away: both make it fit more easily.
      const double relax = attempt / 400.0;
      const double gx = cell[0] + (unit(rng) - 0.5) * 0.2 * (1.0 - relax);
      const double gy = cell[1] + (unit(rng) - 0.5) * 0.2 * (1.0 - relax);
      const double distance = min_d + (max_d - min_d) * (unit(rng) * (1.0 - relax) + relax);
      const double tilt = DegToRad(std::min(15.0, options.max_tilt_deg) +
                                   unit(rng) * std::max(0.0, options.max_tilt_deg - 15.0));
      const double axis_angle = unit(rng) * 2.0 * kPi;
      const double roll = DegToRad((2.0 * unit(rng) - 1.0) * options.max_roll_deg);
      const Eigen::Matrix3d R =
          (Eigen::AngleAxisd(tilt, Eigen::Vector3d(std::cos(axis_angle), std::sin(axis_angle), 0.0)) *
           Eigen::AngleAxisd(roll, Eigen::Vector3d::UnitZ()))
              .toRotationMatrix();
      Eigen::Vector3d ray;
      if (!floor_camera.PixelToRay(Eigen::Vector2d(gx * (width - 1), gy * (height - 1)), &ray)) continue;
      const Eigen::Vector3d t = ray * distance - R * centre_board;
      bool ok = true;
      for (const Eigen::Vector3d& p : object_points) {
        const Eigen::Vector3d q = R * p + t;
        Eigen::Vector2d pixel;
        if (q.z() <= 0.0 || q.head<2>().norm() / q.z() > 0.97 * floor_camera.max_valid_radius() ||
            !floor_camera.ProjectOptical(q, &pixel) || pixel.x() < options.border_px ||
            pixel.y() < options.border_px || pixel.x() > width - 1 - options.border_px ||
            pixel.y() > height - 1 - options.border_px) {
          ok = false;
          break;
        }
      }
      if (!ok) continue;
      SceneRenderOptions render = options.render;
      render.seed = options.render.seed + 7919u * static_cast<std::uint64_t>(view_index);
      views.push_back(RenderView(floor_camera, grid, board, R, t, render));
      placed = true;
    }
    if (!placed) {
      std::ostringstream message;
      message << "cannot place checkerboard view " << view_index << " inside the image (board too large for a "
              << camera.image_width << "x" << camera.image_height << " image at " << min_d << ".." << max_d << " mm)";
      throw std::runtime_error(message.str());
    }
  }
  return views;
}

ScaleTargetImage RenderScaleTarget(const CameraCalibration& camera, const ScaleTargetSpec& target,
                                   const SE2& T_cam_target, const SceneRenderOptions& render) {
  std::string error;
  if (!target.IsValid(&error)) throw std::invalid_argument("invalid scale target: " + error);
  if (!camera.IsValid(&error)) throw std::invalid_argument("invalid camera calibration: " + error);
  const FloorCamera floor_camera = MakeCamera(camera, render);
  const double half = target.side_mm / 2.0, radius = target.symbol_radius_mm;
  const double sheet_half = half + radius + target.sheet_margin_mm;
  auto pattern = [&](double x, double y) {
    if (std::abs(x) > sheet_half || std::abs(y) > sheet_half) return render.background_level;
    const double dx = x - (x < 0.0 ? -half : half), dy = y - (y < 0.0 ? -half : half);
    const double r2 = dx * dx + dy * dy;
    if (r2 > radius * radius) return render.white_level;
    const double inner = radius - target.ring_width_mm;
    if (r2 >= inner * inner) return render.black_level;
    return dx * dy > 0.0 ? render.black_level : render.white_level;
  };
  Eigen::Matrix3d R;
  Eigen::Vector3d t;
  FloorPlanePose(floor_camera, T_cam_target, &R, &t);
  ScaleTargetImage out;
  out.image = RenderPlane(floor_camera, RayGrid(floor_camera), R, t, pattern, render);
  out.truth = FloorTruth(camera);
  const double corners[4][2] = {{-half, -half}, {half, -half}, {half, half}, {-half, half}};
  for (int i = 0; i < 4; ++i) {
    out.centres_px[i] = Eigen::Vector2d(std::nan(""), std::nan(""));
    floor_camera.FloorToPixel(T_cam_target * Eigen::Vector2d(corners[i][0], corners[i][1]), &out.centres_px[i]);
  }
  return out;
}

FloorCheckerboardImage RenderFloorCheckerboard(const CameraCalibration& camera, const CheckerboardSpec& board,
                                               const SE2& T_cam_board, const SceneRenderOptions& render) {
  std::string error;
  if (!board.IsValid(&error)) throw std::invalid_argument("invalid checkerboard: " + error);
  if (!camera.IsValid(&error)) throw std::invalid_argument("invalid camera calibration: " + error);
  const FloorCamera floor_camera = MakeCamera(camera, render);
  // Board origin (first inner corner) such that the board's centre lands at T_cam_board's translation.
  const Eigen::Vector2d centre_board((board.cols - 1) * board.square_mm / 2.0, (board.rows - 1) * board.square_mm / 2.0);
  const SE2 T_cam_origin = T_cam_board * SE2(-centre_board, 0.0);
  Eigen::Matrix3d R;
  Eigen::Vector3d t;
  FloorPlanePose(floor_camera, T_cam_origin, &R, &t);
  FloorCheckerboardImage out;
  out.image = RenderPlane(floor_camera, RayGrid(floor_camera), R, t, CheckerPattern{board, render}, render);
  out.truth = FloorTruth(camera);
  for (const Eigen::Vector3d& p : board.ObjectPoints()) {
    Eigen::Vector2d pixel(std::nan(""), std::nan(""));
    floor_camera.FloorToPixel(T_cam_origin * Eigen::Vector2d(p.x(), p.y()), &pixel);
    out.corners_px.push_back(pixel);
  }
  return out;
}

StraightEdgeImage RenderStraightEdge(const CameraCalibration& camera, double angle_rad, double offset_mm,
                                     const SceneRenderOptions& render) {
  std::string error;
  if (!camera.IsValid(&error)) throw std::invalid_argument("invalid camera calibration: " + error);
  const FloorCamera floor_camera = MakeCamera(camera, render);
  const Eigen::Vector2d normal(std::cos(angle_rad), std::sin(angle_rad));
  auto pattern = [&](double x, double y) {
    return normal.x() * x + normal.y() * y < offset_mm ? render.black_level : render.white_level;
  };
  Eigen::Matrix3d R;
  Eigen::Vector3d t;
  FloorPlanePose(floor_camera, SE2(), &R, &t);
  StraightEdgeImage out;
  out.image = RenderPlane(floor_camera, RayGrid(floor_camera), R, t, pattern, render);
  out.truth = FloorTruth(camera);
  out.angle_rad = angle_rad;
  out.offset_mm = offset_mm;
  const double step_mm = out.truth.mm_per_px;
  const double reach_mm = 2.0 * (camera.image_width + camera.image_height) * step_mm;
  const Eigen::Vector2d direction(-normal.y(), normal.x());
  for (double s = -reach_mm; s <= reach_mm; s += step_mm) {
    Eigen::Vector2d pixel;
    if (floor_camera.FloorToPixel(offset_mm * normal + s * direction, &pixel)) out.edge_px.push_back(pixel);
  }
  return out;
}

}  // namespace sim
}  // namespace optix
