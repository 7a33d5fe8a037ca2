// optix-track output: one line per processed frame as CSV, TUM RGB-D or JSON lines, written by a background
// thread so a slow or blocked consumer of stdout never stalls capture and tracking.
#pragma once

#include "optix/tracker.hpp"

#include <condition_variable>
#include <cstdint>
#include <cstdio>
#include <deque>
#include <mutex>
#include <string>
#include <thread>

namespace optix::track {

enum class OutputFormat { kCsv, kTum, kJsonl };

/// The CSV header (first columns exactly frame,t_s,x_mm,y_mm,yaw_deg,status,mode; the last one `reason`, why the
/// status is not ok, with commas replaced by ';'), TUM's comment line, or empty for JSON lines. Ends with a
/// newline when not empty.
std::string FormatHeader(OutputFormat format);

/// One line (with newline) for a result. t_s: seconds since the first frame.
std::string FormatResult(OutputFormat format, const TrackerResult& result, double t_s);

/// Writes lines to a FILE* on its own thread. Push() never blocks on I/O; lines wait in memory (at most
/// max_queued_lines, beyond which new lines are dropped and counted, so a consumer that never reads cannot
/// exhaust memory).
class AsyncLineWriter {
 public:
  /// file: an open stream (stdout or a file), not owned; close_file: fclose it in Finish().
  AsyncLineWriter(std::FILE* file, bool close_file, std::size_t max_queued_lines = 1000000);
  ~AsyncLineWriter();
  AsyncLineWriter(const AsyncLineWriter&) = delete;
  AsyncLineWriter& operator=(const AsyncLineWriter&) = delete;

  void Push(std::string line);
  /// Writes everything queued, flushes and stops the thread. Returns false with a reason when a write failed.
  bool Finish(std::string* error);
  std::int64_t lines_dropped() const;

 private:
  void Loop();

  std::FILE* file_;
  bool close_file_;
  std::size_t max_queued_;
  mutable std::mutex mutex_;
  std::condition_variable cv_;
  std::deque<std::string> queue_;
  bool finishing_ = false;
  bool write_failed_ = false;
  std::int64_t dropped_ = 0;
  std::thread thread_;
};

}  // namespace optix::track
