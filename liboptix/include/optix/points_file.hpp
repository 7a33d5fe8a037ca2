// Points file: the persistent state of the LoopCloser (saved positions, the keyframe map and its pose graph),
// so a crash or a restart in the middle of a procedure loses nothing.
//
// Format (JSON, UTF-8), version 1:
//   { "format": "optix-points", "version": 1, "checksum": "<FNV-1a 64 of body.dump(), hex>",
//     "calibration": "<CalibrationFingerprint>", "body": { "saved_positions": [...], "keyframes": [...],
//     "edges": [...], "active_target": "NAME" | "", "next_segment": N } }
// Poses are written as x_mm, y_mm, yaw_deg. Feature blobs are base64: "points" little-endian float32 x, y pairs
// (mm, cam frame); "descriptors" raw N x 32 bytes. Written with WriteFileAtomically (temp + fsync + rename).
// Reading rejects, with a one-line PointsFileError naming the file: unreadable, not JSON, wrong format tag,
// a newer version, a checksum mismatch (corruption), a fingerprint of another calibration, and any missing or
// inconsistent field.
#pragma once

#include "optix/camera.hpp"
#include "optix/keyframe_map.hpp"
#include "optix/pose_graph.hpp"
#include "optix/types.hpp"

#include <Eigen/Core>
#include <opencv2/core.hpp>

#include <stdexcept>
#include <string>
#include <vector>

namespace optix {

/// Version written by this build; files with a larger version are refused.
constexpr int kPointsFileVersion = 1;

/// A position the user saved: the base pose and the floor appearance under the camera at that moment
/// (thesis section 2.2.4.3: "the global translation and orientation ... along with the set of reference keypoints
/// and descriptors").
struct SavedPosition {
  std::string name;
  /// Base pose when saved, world frame (corrected by pose-graph optimization through keyframe_id).
  SE2 T_world_base;
  /// The keyframe created with it; its pose-graph node carries the saved pose. -1: none (not in the map).
  int keyframe_id = -1;
  TimestampNs t_ns = 0;
  /// All features of the saved view (not thinned like map keyframes): floor points in that view's cam frame, mm,
  /// and CV_8U N x 32 ORB descriptors.
  std::vector<Eigen::Vector2f> points_cam_mm;
  cv::Mat descriptors;
};

struct PointsFileContents {
  /// CalibrationFingerprint of the calibration the file was recorded with.
  std::string calibration_fingerprint;
  std::vector<SavedPosition> saved_positions;
  std::vector<Keyframe> keyframes;
  std::vector<PoseGraphEdge> edges;
  /// Name of the active target, empty when none.
  std::string active_target;
  /// Next free tracking-segment number (a restarted tracker continues from here).
  int next_segment = 0;
};

/// Thrown by ReadPointsFile / WritePointsFile; what() is one line naming the file and the problem.
class PointsFileError : public std::runtime_error {
 public:
  using std::runtime_error::runtime_error;
};

/// Identifies the camera geometry the appearance and the poses depend on: image size, intrinsics,
/// distortion, floor distance and normal, mounting T_base_cam (printed at 1e-6 relative precision and hashed).
/// The isocentre lever arm is excluded: it changes only the guidance, not the stored data.
std::string CalibrationFingerprint(const CameraCalibration& calibration);

/// Serializes contents (as above). Exposed for tests and tools.
std::string SerializePointsFile(const PointsFileContents& contents);
/// Parses text; source names the file in error messages. expected_calibration_fingerprint empty: no check.
PointsFileContents ParsePointsFile(const std::string& text, const std::string& source,
                                   const std::string& expected_calibration_fingerprint);

/// Writes atomically. Throws PointsFileError (the path and the system error) when it cannot be written.
void WritePointsFile(const std::string& path, const PointsFileContents& contents);
/// Reads and validates. Throws PointsFileError.
PointsFileContents ReadPointsFile(const std::string& path, const std::string& expected_calibration_fingerprint);

}  // namespace optix
