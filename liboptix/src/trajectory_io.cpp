// Trajectory and events files (see trajectory_io.hpp).
#include "optix/trajectory_io.hpp"

#include "optix/events.hpp"

#include "detail/text_fields.hpp"

#include <algorithm>
#include <cctype>
#include <cerrno>
#include <cmath>
#include <cstdio>
#include <cstdlib>
#include <cstring>
#include <fstream>
#include <sstream>

namespace optix {
namespace {

using detail::ParseDouble;
using detail::ParseInt64;
using detail::SplitCsv;
using detail::SplitWhitespace;
using detail::StripCarriageReturn;
using detail::Trim;

[[noreturn]] void Fail(const std::string& path, std::size_t line, const std::string& problem) {
  std::ostringstream msg;
  msg << path;
  if (line > 0) msg << ':' << line;
  msg << ": " << problem;
  throw TrajectoryIoError(msg.str());
}

std::ifstream OpenForRead(const std::string& path) {
  std::ifstream in(path);
  if (!in) Fail(path, 0, std::string("cannot open for reading: ") + std::strerror(errno));
  return in;
}

std::ofstream OpenForWrite(const std::string& path) {
  std::ofstream out(path, std::ios::trunc);
  if (!out) Fail(path, 0, std::string("cannot open for writing: ") + std::strerror(errno));
  return out;
}

void FinishWrite(std::ofstream& out, const std::string& path) {
  out.flush();
  if (!out) Fail(path, 0, "write failed");
}

}  // namespace

std::vector<TrajectorySample> ReadTrajectoryCsv(const std::string& path, std::size_t* rows_without_pose) {
  std::ifstream in = OpenForRead(path);
  std::string line;
  std::size_t line_no = 0;
  std::vector<std::string> header;
  while (std::getline(in, line)) {
    ++line_no;
    StripCarriageReturn(&line);
    if (Trim(line).empty() || Trim(line)[0] == '#') continue;
    header = SplitCsv(line);
    break;
  }
  if (header.empty()) Fail(path, 0, "empty file: expected a header line 'frame,t_s,x_mm,y_mm,yaw_deg'");

  const char* required[] = {"frame", "t_s", "x_mm", "y_mm", "yaw_deg"};
  std::size_t column[5];
  for (int c = 0; c < 5; ++c) {
    auto it = std::find(header.begin(), header.end(), required[c]);
    if (it == header.end()) {
      Fail(path, line_no,
           std::string("header lacks column '") + required[c] + "' (expected 'frame,t_s,x_mm,y_mm,yaw_deg,...')");
    }
    column[c] = static_cast<std::size_t>(it - header.begin());
  }
  const std::size_t needed = *std::max_element(column, column + 5) + 1;

  std::vector<TrajectorySample> samples;
  std::size_t skipped = 0;
  while (std::getline(in, line)) {
    ++line_no;
    StripCarriageReturn(&line);
    if (Trim(line).empty() || Trim(line)[0] == '#') continue;
    const std::vector<std::string> fields = SplitCsv(line);
    if (fields.size() < needed) {
      Fail(path, line_no, "expected at least " + std::to_string(needed) + " fields, found " +
                              std::to_string(fields.size()));
    }
    TrajectorySample sample;
    if (!ParseInt64(fields[column[0]], &sample.frame) || sample.frame < 0) {
      Fail(path, line_no, "frame '" + fields[column[0]] + "' is not a non-negative integer");
    }
    if (!ParseDouble(fields[column[1]], &sample.t_s) || !std::isfinite(sample.t_s)) {
      Fail(path, line_no, "t_s '" + fields[column[1]] + "' is not a number");
    }
    double pose[3] = {0.0, 0.0, 0.0};
    bool has_pose = true;
    for (int c = 0; c < 3; ++c) {
      const std::string& text = fields[column[2 + c]];
      if (text.empty()) {
        has_pose = false;
        continue;
      }
      if (!ParseDouble(text, &pose[c])) {
        Fail(path, line_no, std::string(required[2 + c]) + " '" + text + "' is not a number");
      }
      if (!std::isfinite(pose[c])) has_pose = false;
    }
    if (!has_pose) {
      ++skipped;
      continue;
    }
    sample.T_world_base = SE2::FromMmDeg(pose[0], pose[1], pose[2]);
    samples.push_back(sample);
  }
  if (in.bad()) Fail(path, line_no, "read error");
  if (rows_without_pose) *rows_without_pose = skipped;
  return samples;
}

void WriteTrajectoryCsv(const std::string& path, const std::vector<TrajectorySample>& trajectory) {
  std::ofstream out = OpenForWrite(path);
  out << "frame,t_s,x_mm,y_mm,yaw_deg\n";
  char buffer[160];
  for (const TrajectorySample& s : trajectory) {
    std::snprintf(buffer, sizeof(buffer), "%lld,%.6f,%.4f,%.4f,%.6f\n", static_cast<long long>(s.frame), s.t_s,
                  s.T_world_base.x_mm(), s.T_world_base.y_mm(), s.T_world_base.yaw_deg());
    out << buffer;
  }
  FinishWrite(out, path);
}

std::vector<TrajectorySample> ReadTrajectoryTum(const std::string& path) {
  std::ifstream in = OpenForRead(path);
  std::string line;
  std::size_t line_no = 0;
  std::vector<TrajectorySample> samples;
  while (std::getline(in, line)) {
    ++line_no;
    StripCarriageReturn(&line);
    const std::string trimmed = Trim(line);
    if (trimmed.empty() || trimmed[0] == '#') continue;
    const std::vector<std::string> fields = SplitWhitespace(trimmed);
    if (fields.size() != 8) {
      Fail(path, line_no, "expected 8 values 't tx ty tz qx qy qz qw', found " + std::to_string(fields.size()));
    }
    double v[8];
    for (int i = 0; i < 8; ++i) {
      if (!ParseDouble(fields[static_cast<std::size_t>(i)], &v[i]) || !std::isfinite(v[i])) {
        Fail(path, line_no, "value " + std::to_string(i + 1) + " '" + fields[static_cast<std::size_t>(i)] +
                                "' is not a finite number");
      }
    }
    const double qx = v[4], qy = v[5], qz = v[6], qw = v[7];
    const double norm = std::sqrt(qx * qx + qy * qy + qz * qz + qw * qw);
    if (std::abs(norm - 1.0) > 1e-3) Fail(path, line_no, "quaternion is not of unit length");
    const double yaw_rad = std::atan2(2.0 * (qw * qz + qx * qy), 1.0 - 2.0 * (qy * qy + qz * qz));
    TrajectorySample sample;
    sample.frame = static_cast<std::int64_t>(samples.size());
    sample.t_s = v[0];
    sample.T_world_base = SE2(v[1] * 1000.0, v[2] * 1000.0, yaw_rad);
    samples.push_back(sample);
  }
  if (in.bad()) Fail(path, line_no, "read error");
  return samples;
}

void WriteTrajectoryTum(const std::string& path, const std::vector<TrajectorySample>& trajectory) {
  std::ofstream out = OpenForWrite(path);
  char buffer[200];
  for (const TrajectorySample& s : trajectory) {
    const double half = 0.5 * s.T_world_base.yaw_rad();
    std::snprintf(buffer, sizeof(buffer), "%.6f %.7f %.7f 0 0 0 %.9f %.9f\n", s.t_s, s.T_world_base.x_mm() / 1000.0,
                  s.T_world_base.y_mm() / 1000.0, std::sin(half), std::cos(half));
    out << buffer;
  }
  FinishWrite(out, path);
}

TrajectoryFormat DetectTrajectoryFormat(const std::string& path) {
  std::ifstream in = OpenForRead(path);
  std::string line;
  std::size_t line_no = 0;
  while (std::getline(in, line)) {
    ++line_no;
    StripCarriageReturn(&line);
    const std::string trimmed = Trim(line);
    if (trimmed.empty() || trimmed[0] == '#') continue;
    const std::vector<std::string> csv = SplitCsv(trimmed);
    if (std::find(csv.begin(), csv.end(), "frame") != csv.end()) return TrajectoryFormat::kCsv;
    const std::vector<std::string> words = SplitWhitespace(trimmed);
    double ignored = 0.0;
    if (words.size() == 8 &&
        std::all_of(words.begin(), words.end(), [&](const std::string& w) { return ParseDouble(w, &ignored); })) {
      return TrajectoryFormat::kTum;
    }
    Fail(path, line_no,
         "neither a CSV header 'frame,t_s,x_mm,y_mm,yaw_deg,...' nor a TUM line 't tx ty tz qx qy qz qw'");
  }
  Fail(path, 0, "empty file: no header or data line");
}

std::vector<TrajectorySample> ReadTrajectory(const std::string& path, TrajectoryFormat* format,
                                             std::size_t* rows_without_pose) {
  const TrajectoryFormat detected = DetectTrajectoryFormat(path);
  if (format) *format = detected;
  if (detected == TrajectoryFormat::kTum) {
    if (rows_without_pose) *rows_without_pose = 0;
    return ReadTrajectoryTum(path);
  }
  return ReadTrajectoryCsv(path, rows_without_pose);
}

std::vector<TrajectoryEvent> ReadTrajectoryEvents(const std::string& path) {
  // One parser for the events format: optix-track's (events.hpp).
  std::vector<ScheduledCommand> scheduled;
  std::string error;
  if (!LoadEventsFile(path, &scheduled, &error)) throw TrajectoryIoError(error);
  std::vector<TrajectoryEvent> events;
  events.reserve(scheduled.size());
  for (const ScheduledCommand& item : scheduled) {
    TrajectoryEvent event;
    event.frame = item.frame;
    event.command = CommandName(item.command.type);
    event.name = item.command.name;
    events.push_back(event);
  }
  return events;
}

}  // namespace optix
