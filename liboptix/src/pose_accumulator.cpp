// PoseAccumulator and the thesis's literal accumulation equations (thesis eq. 22-30).
#include "optix/pose_accumulator.hpp"

#include <cmath>
#include <stdexcept>

namespace optix {

bool PoseAccumulatorOptions::IsValid(std::string* error) const {
  if (!T_base_cam.IsFinite()) {
    if (error != nullptr) *error = "T_base_cam is not finite";
    return false;
  }
  return true;
}

PoseAccumulator::PoseAccumulator(const PoseAccumulatorOptions& options) : options_(options) {
  std::string error;
  if (!options_.IsValid(&error)) throw std::invalid_argument("PoseAccumulatorOptions: " + error);
  T_base_cam_inv_ = options_.T_base_cam.inverse();
}

void PoseAccumulator::Reset() {
  T_world_base_ = SE2();
  distance_mm_ = 0.0;
  rotation_rad_ = 0.0;
  num_motions_ = 0;
}

void PoseAccumulator::SetPose(const SE2& T_world_base) {
  if (!T_world_base.IsFinite()) throw std::invalid_argument("PoseAccumulator::SetPose: pose is not finite");
  T_world_base_ = T_world_base;
}

void PoseAccumulator::AddCameraMotion(const SE2& T_camprev_camcur) {
  if (!T_camprev_camcur.IsFinite()) {
    throw std::invalid_argument("PoseAccumulator::AddCameraMotion: motion is not finite");
  }
  // T_baseprev_basecur = T_base_cam * T_camprev_camcur * T_cam_base: the same rigid motion seen from the base.
  AddBaseMotion(options_.T_base_cam * T_camprev_camcur * T_base_cam_inv_);
}

void PoseAccumulator::AddBaseMotion(const SE2& T_baseprev_basecur) {
  if (!T_baseprev_basecur.IsFinite()) {
    throw std::invalid_argument("PoseAccumulator::AddBaseMotion: motion is not finite");
  }
  // Thesis eq. 24-30 as one composition: the increment is expressed in the previous base frame.
  T_world_base_ = T_world_base_ * T_baseprev_basecur;
  distance_mm_ += T_baseprev_basecur.translation_mm().norm();
  rotation_rad_ += std::abs(T_baseprev_basecur.yaw_rad());
  ++num_motions_;
}

ThesisPose ThesisAccumulate(const std::vector<ThesisIncrement>& increments, double lambda_mm_per_unit) {
  ThesisPose pose;
  for (const ThesisIncrement& inc : increments) {
    const double theta = pose.theta_rad;
    // eq. 27, 28: rotate the scaled local displacement into world axes.
    const double dx = lambda_mm_per_unit * (inc.tx * std::cos(theta) - inc.ty * std::sin(theta));
    const double dy = lambda_mm_per_unit * (inc.tx * std::sin(theta) + inc.ty * std::cos(theta));
    pose.x_mm += dx;  // eq. 29
    pose.y_mm += dy;  // eq. 30
    pose.theta_rad += inc.dyaw_rad;  // eq. 24
  }
  return pose;
}

}  // namespace optix
