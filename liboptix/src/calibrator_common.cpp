// Private helpers shared by the Calibrator's parts (detail/calibrator_common.hpp).
#include "detail/calibrator_common.hpp"

#include <opencv2/calib3d.hpp>
#include <opencv2/imgproc.hpp>

#include <cmath>
#include <sstream>
#include <stdexcept>

namespace optix {

const char* CalibrationStatusName(CalibrationStatus status) {
  switch (status) {
    case CalibrationStatus::kOk: return "ok";
    case CalibrationStatus::kInvalidInput: return "invalid input";
    case CalibrationStatus::kNoTargetFound: return "no target found";
    case CalibrationStatus::kTooFewViews: return "too few views";
    case CalibrationStatus::kFailed: return "failed";
  }
  return "unknown";
}

namespace detail {

cv::Mat ToGrey8(const cv::Mat& image) {
  if (image.empty() || image.depth() != CV_8U) return cv::Mat();
  if (image.channels() == 1) return image;
  cv::Mat grey;
  if (image.channels() == 3) {
    cv::cvtColor(image, grey, cv::COLOR_BGR2GRAY);
  } else if (image.channels() == 4) {
    cv::cvtColor(image, grey, cv::COLOR_BGRA2GRAY);
  }
  return grey;
}

bool CheckImages(const std::vector<CalibrationImage>& images, cv::Size* size, std::string* message) {
  for (size_t i = 0; i < images.size(); ++i) {
    const CalibrationImage& image = images[i];
    const std::string name = image.name.empty() ? "image " + std::to_string(i) : "'" + image.name + "'";
    if (image.image.empty()) {
      *message = name + ": empty image (unreadable or not an image)";
      return false;
    }
    if (ToGrey8(image.image).empty()) {
      *message = name + ": unsupported pixel format (need 8-bit grey, BGR or BGRA)";
      return false;
    }
    if (i == 0) {
      *size = image.image.size();
    } else if (image.image.size() != *size) {
      std::ostringstream out;
      out << name << " is " << image.image.cols << "x" << image.image.rows << " but '" << images[0].name << "' is "
          << size->width << "x" << size->height << ": all images must come from one camera at one resolution";
      *message = out.str();
      return false;
    }
  }
  return true;
}

bool CheckIntrinsics(const CameraCalibration& camera, std::string* message) {
  CameraCalibration copy = camera;
  copy.floor_distance_mm = 1.0;
  copy.floor_normal_cam = Eigen::Vector3d(0, 0, 1);
  std::string error;
  if (!copy.IsValid(&error)) {
    *message = "invalid intrinsics: " + error;
    return false;
  }
  return true;
}

FloorCamera LensCamera(const CameraCalibration& camera) {
  CameraCalibration copy = camera;
  copy.floor_distance_mm = 1.0;
  copy.floor_normal_cam = Eigen::Vector3d(0, 0, 1);
  return FloorCamera(copy);
}

bool EstimatePlanePose(const FloorCamera& lens, const std::vector<Eigen::Vector3d>& model_mm,
                       const std::vector<Eigen::Vector2d>& pixels, Eigen::Matrix3d* R_optical_model,
                       Eigen::Vector3d* t_optical_model_mm, double* rms_px) {
  if (model_mm.size() != pixels.size() || model_mm.size() < 4) return false;
  std::vector<cv::Point3d> object;
  std::vector<cv::Point2d> normalized;
  for (size_t i = 0; i < pixels.size(); ++i) {
    Eigen::Vector3d ray;
    if (!lens.PixelToRay(pixels[i], &ray)) return false;
    object.emplace_back(model_mm[i].x(), model_mm[i].y(), 0.0);
    normalized.emplace_back(ray.x(), ray.y());
  }
  // In normalized coordinates K = I and there is no distortion: the exact inverse lens model did that part.
  const cv::Matx33d identity = cv::Matx33d::eye();
  cv::Mat rvec, tvec;
  try {
    if (!cv::solvePnP(object, normalized, identity, cv::noArray(), rvec, tvec, false, cv::SOLVEPNP_IPPE)) return false;
    cv::solvePnPRefineLM(object, normalized, identity, cv::noArray(), rvec, tvec,
                         cv::TermCriteria(cv::TermCriteria::COUNT + cv::TermCriteria::EPS, 50, 1e-12));
  } catch (const cv::Exception&) {
    return false;
  }
  cv::Matx33d rotation;
  cv::Rodrigues(rvec, rotation);
  for (int r = 0; r < 3; ++r) {
    for (int c = 0; c < 3; ++c) (*R_optical_model)(r, c) = rotation(r, c);
    (*t_optical_model_mm)(r) = tvec.at<double>(r);
  }
  double sum_sq = 0.0;
  for (size_t i = 0; i < pixels.size(); ++i) {
    Eigen::Vector2d projected;
    if (!lens.ProjectOptical(*R_optical_model * model_mm[i] + *t_optical_model_mm, &projected)) return false;
    sum_sq += (projected - pixels[i]).squaredNorm();
  }
  *rms_px = std::sqrt(sum_sq / pixels.size());
  return R_optical_model->allFinite() && t_optical_model_mm->allFinite();
}

void FloorFromPlanePose(const Eigen::Matrix3d& R_optical_model, const Eigen::Vector3d& t_optical_model_mm,
                        double thickness_mm, double* floor_distance_mm, Eigen::Vector3d* floor_normal_cam) {
  Eigen::Vector3d n = R_optical_model.col(2).normalized();
  if (n.dot(t_optical_model_mm) < 0.0) n = -n;
  *floor_normal_cam = n;
  *floor_distance_mm = n.dot(t_optical_model_mm) + thickness_mm;
}

double TiltDeg(const Eigen::Vector3d& floor_normal_cam) {
  const double c = floor_normal_cam.normalized().z();
  return RadToDeg(std::acos(std::max(-1.0, std::min(1.0, c))));
}

void MeanStd(const std::vector<double>& values, double* mean, double* std_dev) {
  double sum = 0.0;
  for (double v : values) sum += v;
  *mean = values.empty() ? 0.0 : sum / values.size();
  double sq = 0.0;
  for (double v : values) sq += (v - *mean) * (v - *mean);
  *std_dev = values.size() > 1 ? std::sqrt(sq / (values.size() - 1)) : 0.0;
}

void AggregateFloor(const std::vector<double>& distances_mm, const std::vector<Eigen::Vector3d>& normals,
                    FloorGeometryResult* result) {
  MeanStd(distances_mm, &result->floor_distance_mm, &result->floor_distance_std_mm);
  result->floor_distance_uncertainty_mm =
      distances_mm.size() > 1 ? result->floor_distance_std_mm / std::sqrt(static_cast<double>(distances_mm.size()))
                              : 0.0;
  Eigen::Vector3d sum = Eigen::Vector3d::Zero();
  for (const Eigen::Vector3d& n : normals) sum += n;
  result->floor_normal_cam = sum.normalized();
  result->tilt_deg = TiltDeg(result->floor_normal_cam);
  // Spread of the normal: RMS angle of the per-image normals about their mean.
  double sq = 0.0;
  for (const Eigen::Vector3d& n : normals) {
    const double angle = std::acos(std::max(-1.0, std::min(1.0, n.normalized().dot(result->floor_normal_cam))));
    sq += angle * angle;
  }
  result->tilt_std_deg = normals.size() > 1 ? RadToDeg(std::sqrt(sq / (normals.size() - 1))) : 0.0;
  result->num_used_images = static_cast<int>(distances_mm.size());
}

bool CheckCalibratedImages(const std::vector<CalibrationImage>& images, const CameraCalibration& camera,
                           std::string* message) {
  if (!CheckIntrinsics(camera, message)) return false;
  if (images.empty()) {
    *message = "no images given";
    return false;
  }
  cv::Size size;
  if (!CheckImages(images, &size, message)) return false;
  if (size.width != camera.image_width || size.height != camera.image_height) {
    *message = "images are " + std::to_string(size.width) + "x" + std::to_string(size.height) +
               " but the calibration is for " + std::to_string(camera.image_width) + "x" +
               std::to_string(camera.image_height);
    return false;
  }
  return true;
}

}  // namespace detail
}  // namespace optix
