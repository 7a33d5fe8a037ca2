// optix-track as a function: options in, exit code out. main.cpp only parses flags into TrackAppOptions.
#pragma once

#include "output_writer.hpp"

#include "optix/capture.hpp"
#include "optix/frame_tracker.hpp"

#include <string>

namespace optix::track {

/// Exit codes of optix-track (also in --help and the README).
enum ExitCode : int {
  kExitOk = 0,             ///< finished: end of input, quit command, or SIGINT/SIGTERM
  kExitInternal = 1,       ///< unexpected internal error
  kExitBadArguments = 2,   ///< invalid or missing command-line arguments
  kExitInputError = 3,     ///< input file, image sequence, events file or points file missing or unreadable
  kExitBadCalibration = 4, ///< calibration file missing, invalid, or not matching the input's image size
  kExitCameraError = 5,    ///< camera could not be opened, or failed / stopped delivering frames
  kExitOutputError = 6,    ///< output, stats, points or render file could not be written
};

struct TrackAppOptions {
  std::string calib_path;
  std::string input;
  std::string output_path;  ///< empty or "-": stdout
  OutputFormat format = OutputFormat::kCsv;
  std::string events_path;
  bool commands_from_stdin = false;
  std::string points_path;
  std::string stats_path;
  TrackerMode mode = TrackerMode::kOptix;
  CaptureOptions capture;
  bool display = false;
  std::string render_path;  ///< video file, or PNG sequence when it holds a printf pattern
  bool quiet = false;
  /// Live sources: stop after this many seconds (0: until quit / signal / end).
  double duration_s = 0.0;
  /// Stop after this many processed frames (0: no limit).
  long long max_frames = 0;
  /// Testing aid: extra time spent per frame after tracking, ms (simulates a slow tracker).
  double slow_ms = 0.0;
  /// Live sources: a camera that fails (e.g. "camera disconnected") or is silent for kSilentTimeoutsForLoss
  /// timeouts in a row is reopened up to this many times (0: exit 5 at once). While it is away, outage rows
  /// (status lost, the held pose, reason "camera disconnected...") mark the gap in the output.
  int reconnect_attempts = 10;
  /// Wait before the first reconnect attempt, ms; doubled after every failed attempt, up to reconnect_max_delay_ms.
  int reconnect_delay_ms = 500;
  int reconnect_max_delay_ms = 5000;
};

/// Timeouts (--timeout-ms each) in a row after which a silent camera counts as lost.
constexpr int kSilentTimeoutsForLoss = 3;

/// Runs the tool; writes results to the output and one-line messages to stderr. Returns an ExitCode.
int RunTrack(const TrackAppOptions& options);

}  // namespace optix::track
