// Trajectory files: the OPTIX CSV layout, TUM RGB-D trajectories, and events files.
//
// CSV: a header line is required; it must name the columns frame, t_s, x_mm, y_mm and yaw_deg (optix-track and
// optix-sim write them first, in that order; any order is accepted on read, extra columns such as status or mode
// are ignored). One row per frame: frame index (integer), time (s), base position (mm), yaw (degrees, CCW).
//
// TUM: `t tx ty tz qx qy qz qw` per line, metres and a unit quaternion, '#' comments allowed. Only the planar
// part is kept on read (x, y and the yaw of the quaternion); frame indices are the 0-based line order.
//
// Events: `FRAME COMMAND [NAME]` per line (optix-track's offline events), '#' comments and blank lines allowed.
//
// Every reader throws TrajectoryIoError with the message "FILE:LINE: problem" (or "FILE: problem").
#pragma once

#include "optix/trajectory_metrics.hpp"

#include <cstddef>
#include <stdexcept>
#include <string>
#include <vector>

namespace optix {

/// An unreadable, unwritable or malformed trajectory or events file. what() names the file (and line).
class TrajectoryIoError : public std::runtime_error {
 public:
  using std::runtime_error::runtime_error;
};

/// File formats for trajectories.
enum class TrajectoryFormat { kCsv, kTum };

/// Reads an OPTIX CSV trajectory. Rows whose x_mm, y_mm or yaw_deg field is empty or not finite (frames where
/// the tracker had no pose) are skipped and counted in *rows_without_pose when given.
std::vector<TrajectorySample> ReadTrajectoryCsv(const std::string& path, std::size_t* rows_without_pose = nullptr);

/// Writes an OPTIX CSV trajectory (header `frame,t_s,x_mm,y_mm,yaw_deg`; 0.1 um and 1e-6 degree resolution).
void WriteTrajectoryCsv(const std::string& path, const std::vector<TrajectorySample>& trajectory);

/// Reads a TUM trajectory (metres -> millimetres, quaternion -> yaw about +Z).
std::vector<TrajectorySample> ReadTrajectoryTum(const std::string& path);

/// Writes a TUM trajectory: z = 0, rotation about +Z by the yaw, metres, single spaces.
void WriteTrajectoryTum(const std::string& path, const std::vector<TrajectorySample>& trajectory);

/// Guesses the format from the first non-comment line: a header naming `frame` means CSV, a line of 8 numbers
/// means TUM. Throws TrajectoryIoError when the file cannot be read or is neither.
TrajectoryFormat DetectTrajectoryFormat(const std::string& path);

/// Reads either format (DetectTrajectoryFormat), reporting which in *format when given.
std::vector<TrajectorySample> ReadTrajectory(const std::string& path, TrajectoryFormat* format = nullptr,
                                             std::size_t* rows_without_pose = nullptr);

/// Reads an events file. Known commands: save NAME, target NAME, untarget, delete NAME, reset, quit; a missing
/// or extra NAME, an unknown command or a bad frame number is an error.
std::vector<TrajectoryEvent> ReadTrajectoryEvents(const std::string& path);

}  // namespace optix
