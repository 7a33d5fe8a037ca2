#include "output_writer.hpp"

#include <cerrno>
#include <cmath>
#include <cstring>
#include <nlohmann/json.hpp>

namespace optix::track {
namespace {

std::string Fixed(double value, int decimals) {
  char text[64];
  std::snprintf(text, sizeof(text), "%.*f", decimals, value);
  return text;
}

// Free text as one CSV field: no quoting needed, so commas, quotes and line breaks are replaced.
std::string CsvText(std::string text) {
  for (char& c : text) {
    if (c == ',') c = ';';
    if (c == '"') c = '\'';
    if (c == '\n' || c == '\r') c = ' ';
  }
  return text;
}

}  // namespace

std::string FormatHeader(OutputFormat format) {
  switch (format) {
    case OutputFormat::kCsv:
      return "frame,t_s,x_mm,y_mm,yaw_deg,status,mode,inliers,target,target_dx_mm,target_dy_mm,"
             "target_distance_mm,target_yaw_deg,on_target,isocentre_distance_mm,reason\n";
    case OutputFormat::kTum: return "# timestamp tx ty tz qx qy qz qw\n";
    case OutputFormat::kJsonl: return std::string();
  }
  return std::string();
}

std::string FormatResult(OutputFormat format, const TrackerResult& result, double t_s) {
  const SE2& pose = result.T_world_base;
  const Guidance& g = result.guidance;
  switch (format) {
    case OutputFormat::kCsv: {
      std::string line = std::to_string(result.frame_index) + "," + Fixed(t_s, 6) + "," + Fixed(pose.x_mm(), 3) +
                         "," + Fixed(pose.y_mm(), 3) + "," + Fixed(pose.yaw_deg(), 4) + "," +
                         TrackStatusName(result.status) + "," + LocalizationModeName(result.mode) + "," +
                         std::to_string(result.num_inliers) + ",";
      if (g.has_target) {
        line += g.target_name + "," + Fixed(g.base_delta_mm.x(), 3) + "," + Fixed(g.base_delta_mm.y(), 3) + "," +
                Fixed(g.base_distance_mm, 3) + "," + Fixed(g.yaw_delta_deg(), 4) + "," + (g.on_target ? "1" : "0") +
                "," + Fixed(g.isocentre_distance_mm, 3);
      } else {
        line += ",,,,,,";
      }
      return line + "," + CsvText(result.reason) + "\n";
    }
    case OutputFormat::kTum: {
      // TUM RGB-D: metres, unit quaternion of the yaw about +Z.
      const double half = 0.5 * pose.yaw_rad();
      return Fixed(t_s, 6) + " " + Fixed(pose.x_mm() / 1000.0, 6) + " " + Fixed(pose.y_mm() / 1000.0, 6) + " 0 0 0 " +
             Fixed(std::sin(half), 9) + " " + Fixed(std::cos(half), 9) + "\n";
    }
    case OutputFormat::kJsonl: {
      nlohmann::json j;
      j["frame"] = result.frame_index;
      j["t_s"] = t_s;
      j["x_mm"] = pose.x_mm();
      j["y_mm"] = pose.y_mm();
      j["yaw_deg"] = pose.yaw_deg();
      j["status"] = TrackStatusName(result.status);
      j["mode"] = LocalizationModeName(result.mode);
      j["inliers"] = result.num_inliers;
      if (!result.reason.empty()) j["reason"] = result.reason;
      if (g.has_target) {
        j["target"] = g.target_name;
        j["target_dx_mm"] = g.base_delta_mm.x();
        j["target_dy_mm"] = g.base_delta_mm.y();
        j["target_distance_mm"] = g.base_distance_mm;
        j["target_yaw_deg"] = g.yaw_delta_deg();
        j["on_target"] = g.on_target;
        j["isocentre_distance_mm"] = g.isocentre_distance_mm;
      } else {
        j["target"] = nullptr;
      }
      return j.dump() + "\n";
    }
  }
  return std::string();
}

AsyncLineWriter::AsyncLineWriter(std::FILE* file, bool close_file, std::size_t max_queued_lines)
    : file_(file), close_file_(close_file), max_queued_(max_queued_lines), thread_([this] { Loop(); }) {}

AsyncLineWriter::~AsyncLineWriter() { Finish(nullptr); }

void AsyncLineWriter::Push(std::string line) {
  {
    std::lock_guard<std::mutex> lock(mutex_);
    if (finishing_) return;
    if (queue_.size() >= max_queued_) {
      ++dropped_;
      return;
    }
    queue_.push_back(std::move(line));
  }
  cv_.notify_one();
}

void AsyncLineWriter::Loop() {
  std::unique_lock<std::mutex> lock(mutex_);
  while (true) {
    cv_.wait(lock, [this] { return !queue_.empty() || finishing_; });
    if (queue_.empty() && finishing_) break;
    std::deque<std::string> batch;
    batch.swap(queue_);
    lock.unlock();
    bool failed = false;
    for (const std::string& line : batch) {
      if (std::fwrite(line.data(), 1, line.size(), file_) != line.size()) failed = true;
    }
    // Flush each batch: a reader of a pipe sees poses as they come.
    if (std::fflush(file_) != 0) failed = true;
    lock.lock();
    if (failed) write_failed_ = true;
  }
}

bool AsyncLineWriter::Finish(std::string* error) {
  {
    std::lock_guard<std::mutex> lock(mutex_);
    finishing_ = true;
  }
  cv_.notify_one();
  if (thread_.joinable()) thread_.join();
  if (close_file_ && file_) {
    if (std::fclose(file_) != 0) write_failed_ = true;
    file_ = nullptr;
  }
  if (write_failed_) {
    if (error) *error = std::string("write failed: ") + std::strerror(errno);
    return false;
  }
  return true;
}

std::int64_t AsyncLineWriter::lines_dropped() const {
  std::lock_guard<std::mutex> lock(mutex_);
  return dropped_;
}

}  // namespace optix::track
