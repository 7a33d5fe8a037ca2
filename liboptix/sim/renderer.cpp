// Renderer (renderer.hpp): supersampled, motion-blurred floor images through the exact FloorCamera model.
#include "optix/sim/renderer.hpp"

#include "optix/sim/random.hpp"

#include <opencv2/core/utility.hpp>
#include <opencv2/imgproc.hpp>

#include <algorithm>
#include <cmath>
#include <functional>
#include <limits>
#include <map>
#include <memory>
#include <mutex>
#include <stdexcept>
#include <tuple>
#include <vector>

namespace optix::sim {

bool RenderOptions::IsValid(std::string* error) const {
  auto fail = [&](const std::string& message) {
    if (error) *error = message;
    return false;
  };
  if (supersampling < 1 || supersampling > 16) return fail("supersampling must be in [1, 16]");
  if (max_time_samples < 1 || max_time_samples > 64) return fail("max_time_samples must be in [1, 64]");
  if (!(max_blur_step_px > 0.0)) return fail("max_blur_step_px must be positive");
  if (max_samples_per_pixel < 0) return fail("max_samples_per_pixel must be >= 0");
  if (!(optics_blur_sigma_px >= 0.0 && optics_blur_sigma_px <= 20.0))
    return fail("optics_blur_sigma_px must be in [0, 20]");
  if (!(vignetting >= 0.0 && vignetting < 1.0)) return fail("vignetting must be in [0, 1)");
  if (!(white_level_dn > 0.0 && white_level_dn <= 1000.0)) return fail("white_level_dn must be in (0, 1000]");
  if (!(gain >= 0.0 && gain <= 100.0)) return fail("gain must be in [0, 100]");
  if (!(full_well_electrons >= 0.0 && std::isfinite(full_well_electrons)))
    return fail("full_well_electrons must be >= 0");
  if (!(read_noise_electrons >= 0.0 && std::isfinite(read_noise_electrons)))
    return fail("read_noise_electrons must be >= 0");
  for (const HotSpot& h : hot_spots)
    if (!(std::isfinite(h.u_px) && std::isfinite(h.v_px) && h.sigma_px > 0.0 && std::isfinite(h.peak)))
      return fail("hot_spots need finite centres, sigma_px > 0 and a finite peak");
  if (occluder_alpha.empty() != occluder_reflectance.empty())
    return fail("occluder_alpha and occluder_reflectance must be given together");
  if (!occluder_alpha.empty() && (occluder_alpha.type() != CV_32FC1 || occluder_reflectance.type() != CV_32FC1 ||
                                  occluder_alpha.size() != occluder_reflectance.size()))
    return fail("occluder_alpha and occluder_reflectance must be CV_32FC1 of the same size");
  if (threads < 1 || threads > 256) return fail("threads must be in [1, 256]");
  return true;
}

namespace {

// Ideal normalized ray (x, y, 1) of every sub-pixel sample, NaN where the ray is outside the valid lens region.
// Sample (si, sj) of pixel (u, v) sits at (u - 1/2 + (si + 1/2) / ss, v - 1/2 + (sj + 1/2) / ss) and is stored at
// column u * ss + si of row v * ss + sj.
struct RayTable {
  int width = 0, height = 0, ss = 1;
  std::vector<float> x, y;
  std::vector<unsigned char> pixel_valid;  // all samples of the pixel valid
};

using LensKey = std::tuple<int, int, int, std::vector<double>>;

LensKey MakeLensKey(const CameraCalibration& calib, int ss) {
  std::vector<double> values;
  for (int r = 0; r < 3; ++r)
    for (int c = 0; c < 3; ++c) values.push_back(calib.camera_matrix(r, c));
  values.insert(values.end(), calib.distortion_coefficients.begin(), calib.distortion_coefficients.end());
  return LensKey(calib.image_width, calib.image_height, ss, values);
}

void RunRows(int rows, int threads, const std::function<void(int, int)>& body) {
  if (threads <= 1 || rows < 2) {
    body(0, rows);
    return;
  }
  cv::parallel_for_(
      cv::Range(0, rows), [&](const cv::Range& r) { body(r.start, r.end); }, threads);
}

// Solves DistortNormalized(xy) = target from a nearby start (continuation along a row) with a chord method: the
// Jacobian of the previous sample is reused while it converges, and refreshed when it does not. The model is
// FloorCamera's own, so the result is its exact inverse (residual < 1e-13 in normalized units, ~1e-10 px). Returns
// false when it does not converge, and the caller falls back to FloorCamera::PixelToRay.
struct ChordSolver {
  const FloorCamera& camera;
  Eigen::Matrix2d j_inv = Eigen::Matrix2d::Identity();
  double det = 0.0;
  bool have_jacobian = false;

  void Refresh(const Eigen::Vector2d& x) {
    constexpr double kH = 1e-7;
    Eigen::Matrix2d j;
    j.col(0) = (camera.DistortNormalized(x + Eigen::Vector2d(kH, 0.0)) -
                camera.DistortNormalized(x - Eigen::Vector2d(kH, 0.0))) / (2.0 * kH);
    j.col(1) = (camera.DistortNormalized(x + Eigen::Vector2d(0.0, kH)) -
                camera.DistortNormalized(x - Eigen::Vector2d(0.0, kH))) / (2.0 * kH);
    det = j.determinant();
    have_jacobian = det > 1e-9;
    if (have_jacobian) j_inv = j.inverse();
  }

  bool Solve(const Eigen::Vector2d& target, const Eigen::Vector2d& start, Eigen::Vector2d* xy) {
    Eigen::Vector2d x = start;
    if (!have_jacobian) Refresh(x);
    if (!have_jacobian) return false;
    double previous_norm = std::numeric_limits<double>::infinity();
    for (int iteration = 0; iteration < 12; ++iteration) {
      const Eigen::Vector2d residual = camera.DistortNormalized(x) - target;
      const double norm = residual.norm();
      if (norm < 1e-13) {
        *xy = x;
        return true;
      }
      if (!(norm < 0.1 * previous_norm) && iteration > 0) {  // slow or diverging: refresh the Jacobian here
        Refresh(x);
        if (!have_jacobian) return false;
      }
      previous_norm = norm;
      x -= j_inv * residual;
      if (!x.allFinite()) return false;
    }
    return false;
  }
};

std::shared_ptr<const RayTable> BuildRayTable(const CameraCalibration& calib, int ss, int threads) {
  const FloorCamera camera(calib);
  auto table = std::make_shared<RayTable>();
  table->width = calib.image_width;
  table->height = calib.image_height;
  table->ss = ss;
  const int cols = calib.image_width * ss, rows = calib.image_height * ss;
  table->x.assign(static_cast<std::size_t>(cols) * rows, std::numeric_limits<float>::quiet_NaN());
  table->y = table->x;
  const Eigen::Matrix3d& k = calib.camera_matrix;
  const double fx = k(0, 0), fy = k(1, 1), skew = k(0, 1), cx = k(0, 2), cy = k(1, 2);
  RunRows(rows, threads, [&](int row_begin, int row_end) {
    for (int row = row_begin; row < row_end; ++row) {
      const double v = (row / ss) - 0.5 + ((row % ss) + 0.5) / ss;
      const double yn = (v - cy) / fy;
      float* out_x = &table->x[static_cast<std::size_t>(row) * cols];
      float* out_y = &table->y[static_cast<std::size_t>(row) * cols];
      auto sample_u = [&](int col) { return (col / ss) - 0.5 + ((col % ss) + 0.5) / ss; };
      // The valid region of a lens is the disc-like set of distorted points inside the image of the monotonic
      // radius, so each row's valid samples form one interval around the principal point's column: walk outward
      // from there with continuation and stop at the first invalid sample. A row whose middle sample is invalid is
      // checked sample by sample.
      const int middle = std::clamp(static_cast<int>(std::lround((cx + 0.5) * ss - 0.5)), 0, cols - 1);
      auto solve_direct = [&](int col, Eigen::Vector2d* xy) {
        Eigen::Vector3d ray;
        if (!camera.PixelToRay(Eigen::Vector2d(sample_u(col), v), &ray)) return false;
        *xy = ray.head<2>();
        return true;
      };
      Eigen::Vector2d start_xy;
      if (!solve_direct(middle, &start_xy)) {
        for (int col = 0; col < cols; ++col) {
          Eigen::Vector2d xy;
          if (solve_direct(col, &xy)) {
            out_x[col] = static_cast<float>(xy.x());
            out_y[col] = static_cast<float>(xy.y());
          }
        }
        continue;
      }
      out_x[middle] = static_cast<float>(start_xy.x());
      out_y[middle] = static_cast<float>(start_xy.y());
      for (int direction : {+1, -1}) {
        ChordSolver solver{camera};
        solver.Refresh(start_xy);
        Eigen::Vector2d previous = start_xy, before_previous = start_xy;
        bool have_two = false;
        for (int col = middle + direction; col >= 0 && col < cols; col += direction) {
          const Eigen::Vector2d distorted((sample_u(col) - cx - skew * yn) / fx, yn);
          // Linear extrapolation from the last two samples; the chord iteration corrects the rest.
          const Eigen::Vector2d guess = have_two ? Eigen::Vector2d(2.0 * previous - before_previous) : previous;
          Eigen::Vector2d xy;
          bool ok = false;
          if (solver.Solve(distorted, guess, &xy)) {
            // FloorCamera::IsNormalizedValid's criterion: inside the monotonic radius, positive Jacobian; asked of
            // FloorCamera itself near the border.
            ok = xy.norm() < camera.max_valid_radius() && solver.det > 0.0;
            if (ok && xy.norm() > 0.97 * camera.max_valid_radius()) ok = camera.IsNormalizedValid(xy);
          } else {
            ok = solve_direct(col, &xy);
          }
          if (!ok) break;
          before_previous = previous;
          previous = xy;
          have_two = true;
          out_x[col] = static_cast<float>(xy.x());
          out_y[col] = static_cast<float>(xy.y());
        }
      }
    }
  });
  table->pixel_valid.assign(static_cast<std::size_t>(calib.image_width) * calib.image_height, 1);
  for (int row = 0; row < rows; ++row)
    for (int col = 0; col < cols; ++col)
      if (std::isnan(table->x[static_cast<std::size_t>(row) * cols + col]))
        table->pixel_valid[static_cast<std::size_t>(row / ss) * calib.image_width + col / ss] = 0;
  return table;
}

// A small process-wide cache: rendering a sequence reuses one lens's rays for every frame.
std::shared_ptr<const RayTable> GetRayTable(const CameraCalibration& calib, int ss, int threads) {
  static std::mutex mutex;
  static std::map<LensKey, std::shared_ptr<const RayTable>> cache;
  static std::vector<LensKey> order;
  const LensKey key = MakeLensKey(calib, ss);
  {
    std::lock_guard<std::mutex> lock(mutex);
    auto it = cache.find(key);
    if (it != cache.end()) return it->second;
  }
  auto table = BuildRayTable(calib, ss, threads);
  std::lock_guard<std::mutex> lock(mutex);
  auto it = cache.find(key);
  if (it != cache.end()) return it->second;
  cache.emplace(key, table);
  order.push_back(key);
  constexpr std::size_t kMaxLenses = 3;
  while (order.size() > kMaxLenses) {
    cache.erase(order.front());
    order.erase(order.begin());
  }
  return table;
}

// The plane and pose terms of PixelToFloor followed by T_world_cam, folded into two 3-vectors per time sample:
//   s = d / (n . r),  world = t + s * (a . r)   for r = (x, y, 1).
struct SampleTransform {
  Eigen::Vector3d a_x, a_y, n;
  double d = 0.0, t_x = 0.0, t_y = 0.0;
};

SampleTransform MakeTransform(const FloorCamera& camera, const SE2& T_world_cam) {
  const Eigen::Matrix3d& r_of = camera.R_optical_floor();
  const Eigen::Matrix2d rw = T_world_cam.rotation();
  SampleTransform t;
  t.a_x = rw(0, 0) * r_of.col(0) + rw(0, 1) * r_of.col(1);
  t.a_y = rw(1, 0) * r_of.col(0) + rw(1, 1) * r_of.col(1);
  t.n = camera.calibration().floor_normal_cam;
  t.d = camera.calibration().floor_distance_mm;
  t.t_x = T_world_cam.x_mm();
  t.t_y = T_world_cam.y_mm();
  return t;
}

// Mean reflectance per pixel over its samples and time samples. Invalid samples count as black; *all_valid (when
// given) marks pixels all of whose samples saw the floor.
void IntegrateReflectance(const FloorTexture& texture, const RayTable& rays,
                          const std::vector<SampleTransform>& transforms, int threads, int stride,
                          cv::Mat* reflectance) {
  const int width = rays.width, height = rays.height, ss = rays.ss;
  const int cols = width * ss;
  const int nt = static_cast<int>(transforms.size());
  reflectance->create(height, width, CV_32F);
  RunRows(height, threads, [&](int row_begin, int row_end) {
    const std::size_t per_row = static_cast<std::size_t>(cols) * ss * nt;
    std::vector<double> xs(per_row), ys(per_row);
    std::vector<float> values(per_row);
    std::vector<unsigned char> valid(per_row);
    for (int v = row_begin; v < row_end; ++v) {
      // Samples grouped per pixel: flag index ((u * ss + sj) * ss + si) * nt + k. Only samples that see the floor
      // are looked up, compacted in that same order.
      std::size_t count = 0;
      for (int u = 0; u < width; ++u) {
        for (int sj = 0; sj < ss; ++sj) {
          const std::size_t table_row = static_cast<std::size_t>(v * ss + sj) * cols;
          for (int si = 0; si < ss; ++si) {
            const float rx = rays.x[table_row + u * ss + si], ry = rays.y[table_row + u * ss + si];
            const std::size_t base = ((static_cast<std::size_t>(u) * ss + sj) * ss + si) * nt;
            const int s_index = sj * ss + si;
            for (int k = 0; k < nt; ++k) {
              // Interleaving (stride > 1): spatial sample s is evaluated at times k with (s + k) % stride == 0.
              if ((s_index + k) % stride != 0) {
                valid[base + k] = 2;  // skipped
                continue;
              }
              const SampleTransform& t = transforms[static_cast<std::size_t>(k)];
              const double denominator = t.n.x() * rx + t.n.y() * ry + t.n.z();
              if (!(denominator > 1e-9)) {  // NaN rays fail here too
                valid[base + k] = 0;
                continue;
              }
              const double s = t.d / denominator;
              valid[base + k] = 1;
              xs[count] = t.t_x + s * (t.a_x.x() * rx + t.a_x.y() * ry + t.a_x.z());
              ys[count] = t.t_y + s * (t.a_y.x() * rx + t.a_y.y() * ry + t.a_y.z());
              ++count;
            }
          }
        }
      }
      texture.Sample(xs.data(), ys.data(), static_cast<int>(count), values.data());
      float* out = reflectance->ptr<float>(v);
      const int per_pixel = ss * ss * nt;
      std::size_t next = 0;
      for (int u = 0; u < width; ++u) {
        float sum = 0.0f;
        int used = 0;
        const std::size_t base = static_cast<std::size_t>(u) * per_pixel;
        for (int s = 0; s < per_pixel; ++s) {
          const unsigned char flag = valid[base + s];
          if (flag == 2) continue;
          ++used;
          if (flag == 1) sum += values[next++];
        }
        out[u] = used > 0 ? sum / static_cast<float>(used) : 0.0f;
      }
    }
  });
}

int TimeSamples(const CameraCalibration& calib, const SE2& start, const SE2& end, const RenderOptions& options) {
  if (options.max_time_samples <= 1) return 1;
  const SE2 relative = start.inverse() * end;
  const double fx = calib.camera_matrix(0, 0), fy = calib.camera_matrix(1, 1);
  const double mm_per_px = calib.floor_distance_mm / std::sqrt(fx * fy);
  // Farthest visible floor point from the foot point, generously: the image half-diagonal at the centre's scale
  // (wide lenses see farther, hence the factor 2).
  const double half_diagonal_mm =
      2.0 * 0.5 * std::hypot(calib.image_width, calib.image_height) * mm_per_px;
  const double motion_px =
      (relative.translation_mm().norm() + std::abs(relative.yaw_rad()) * half_diagonal_mm) / mm_per_px;
  const int n = static_cast<int>(std::ceil(motion_px / options.max_blur_step_px));
  return std::clamp(n, 1, options.max_time_samples);
}

}  // namespace

cv::Mat RenderReflectance(const FloorTexture& texture, const CameraCalibration& calib, const SE2& T_world_cam,
                          int supersampling, int threads) {
  if (supersampling < 1 || supersampling > 16) throw std::invalid_argument("supersampling must be in [1, 16]");
  const FloorCamera camera(calib);
  const auto rays = GetRayTable(calib, supersampling, threads);
  cv::Mat reflectance;
  IntegrateReflectance(texture, *rays, {MakeTransform(camera, T_world_cam)}, threads, 1, &reflectance);
  for (int v = 0; v < reflectance.rows; ++v)
    for (int u = 0; u < reflectance.cols; ++u)
      if (!rays->pixel_valid[static_cast<std::size_t>(v) * reflectance.cols + u])
        reflectance.at<float>(v, u) = std::numeric_limits<float>::quiet_NaN();
  return reflectance;
}

cv::Mat RenderValidMask(const CameraCalibration& calib, int supersampling) {
  if (supersampling < 1 || supersampling > 16) throw std::invalid_argument("supersampling must be in [1, 16]");
  const FloorCamera camera(calib);  // validates
  const auto rays = GetRayTable(calib, supersampling, 1);
  cv::Mat mask(calib.image_height, calib.image_width, CV_8U);
  for (int v = 0; v < mask.rows; ++v)
    for (int u = 0; u < mask.cols; ++u)
      mask.at<unsigned char>(v, u) = rays->pixel_valid[static_cast<std::size_t>(v) * mask.cols + u] ? 255 : 0;
  return mask;
}

cv::Mat RenderFrame(const FloorTexture& texture, const CameraCalibration& calib_at_this_frame,
                    const SE2& T_world_cam_start, const SE2& T_world_cam_end, const RenderOptions& options,
                    std::uint64_t noise_seed) {
  std::string error;
  if (!options.IsValid(&error)) throw std::invalid_argument("render options: " + error);
  const FloorCamera camera(calib_at_this_frame);
  const CameraCalibration& calib = camera.calibration();
  const int width = calib.image_width, height = calib.image_height;
  if (!options.occluder_alpha.empty() && options.occluder_alpha.size() != cv::Size(width, height))
    throw std::invalid_argument("render options: occluder size differs from the image size");

  const auto rays = GetRayTable(calib, options.supersampling, options.threads);
  const int nt = TimeSamples(calib, T_world_cam_start, T_world_cam_end, options);
  std::vector<SampleTransform> transforms;
  for (int k = 0; k < nt; ++k) {
    const double fraction = (k + 0.5) / nt;  // box shutter, stratified in time
    transforms.push_back(MakeTransform(camera, SE2::Interpolate(T_world_cam_start, T_world_cam_end, fraction)));
  }
  const int spatial = options.supersampling * options.supersampling;
  int stride = 1;
  if (options.max_samples_per_pixel > 0 && spatial * nt > options.max_samples_per_pixel)
    stride = std::min(nt, (spatial * nt + options.max_samples_per_pixel - 1) / options.max_samples_per_pixel);
  cv::Mat signal;
  IntegrateReflectance(texture, *rays, transforms, options.threads, stride, &signal);

  if (!options.occluder_alpha.empty()) {
    cv::Mat one_minus;
    cv::subtract(cv::Scalar(1.0), options.occluder_alpha, one_minus);
    signal = signal.mul(one_minus) + options.occluder_alpha.mul(options.occluder_reflectance);
  }
  if (options.optics_blur_sigma_px > 0.0)
    cv::GaussianBlur(signal, signal, cv::Size(0, 0), options.optics_blur_sigma_px, options.optics_blur_sigma_px,
                     cv::BORDER_REPLICATE);

  // Illumination, hot spots, sensor. Rows are independent and seeded by their index, so threads do not change
  // the bytes.
  const double cx = calib.camera_matrix(0, 2), cy = calib.camera_matrix(1, 2);
  const double corner_r2 = std::max({cx * cx + cy * cy, (width - cx) * (width - cx) + cy * cy,
                                     cx * cx + (height - cy) * (height - cy),
                                     (width - cx) * (width - cx) + (height - cy) * (height - cy)});
  const double scale_dn = options.white_level_dn * options.gain;
  const double electrons_per_dn = options.full_well_electrons / 255.0;
  cv::Mat image(height, width, CV_8U);
  RunRows(height, options.threads, [&](int row_begin, int row_end) {
    for (int v = row_begin; v < row_end; ++v) {
      Rng rng(HashCombine(noise_seed, v, 0x5E45));
      const float* in = signal.ptr<float>(v);
      unsigned char* out = image.ptr<unsigned char>(v);
      for (int u = 0; u < width; ++u) {
        const double du = u - cx, dv = v - cy;
        const double rho2 = (du * du + dv * dv) / corner_r2;
        const double illumination = 1.0 - options.vignetting * (0.6 * rho2 + 0.4 * rho2 * rho2);
        double dn = in[u] * illumination * scale_dn;
        for (const HotSpot& h : options.hot_spots) {
          const double hu = u - h.u_px, hv = v - h.v_px;
          const double r2 = (hu * hu + hv * hv) / (h.sigma_px * h.sigma_px);
          if (r2 < 40.0) dn += h.peak * scale_dn * std::exp(-0.5 * r2);
        }
        if (electrons_per_dn > 0.0) {
          const double electrons = std::max(0.0, dn * electrons_per_dn);
          const double sigma = std::sqrt(electrons + options.read_noise_electrons * options.read_noise_electrons);
          dn = (electrons + sigma * rng.Normal()) / electrons_per_dn;
        }
        out[u] = static_cast<unsigned char>(std::clamp(std::lround(dn), 0L, 255L));
      }
    }
  });
  return image;
}

}  // namespace optix::sim
