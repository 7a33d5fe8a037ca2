// optix-track: track the C-arm base from a floor camera or a recording; see --help and the README.
#include "track_app.hpp"

#include <CLI/CLI.hpp>

#include <cmath>
#include <cstdio>
#include <cstdlib>
#include <map>
#include <string>

int main(int argc, char** argv) {
  using optix::track::TrackAppOptions;
  TrackAppOptions options;
  CLI::App app{
      "optix-track: tracks the wheeled base of a mobile C-arm from one floor-facing camera. Writes one pose per\n"
      "frame (x, y in mm and yaw in degrees of the base, relative to where tracking started), the tracking\n"
      "status and mode, and the guidance to the active saved position.\n\n"
      "SOURCE: a video file; an image sequence as a printf pattern (frames/frame_%06d.png) or a directory of\n"
      "images (sorted by name); v4l2:N or /dev/videoN; aravis: (first GenICam camera) or aravis:DEVICE_ID.\n"
      "Files are processed frame by frame; cameras use a latest-frame policy (frames are dropped, never queued).\n\n"
      "Commands (--events FILE: 'FRAME COMMAND [NAME]' lines, applied before frame FRAME is tracked, except that\n"
      "a save stores frame FRAME's own pose and view: it, and the events after it on that frame, are applied once\n"
      "the frame is tracked, before its row is written; --commands -: 'COMMAND [NAME]' lines on stdin, applied\n"
      "with the next frame, saves the same way): save NAME, target NAME, untarget, delete NAME, reset, quit. '#' starts a comment.\n\n"
      "Camera loss: a camera that fails (disconnected) or stays silent for 3 --timeout-ms periods is reopened\n"
      "with backoff (--reconnect-*); meanwhile one warning line, and rows with status lost, the held pose and\n"
      "reason 'camera disconnected: ...' mark the outage; the saved positions stay. Frame numbers go on.\n\n"
      "Exit codes: 0 done (end of input, quit, SIGINT/SIGTERM); 1 internal error; 2 bad arguments;\n"
      "  3 unreadable input, events or points file; 4 bad calibration (or image size mismatch);\n"
      "  5 camera failure; 6 output, stats, points or render file not writable.",
      "optix-track"};
  app.set_version_flag("--version", std::string("optix-track ") + OPTIX_TRACK_VERSION);
  app.get_formatter()->column_width(30);
  // CLI11's range checks let NaN through (every comparison with NaN is false): refuse NaN and Inf first.
  const CLI::Validator finite(
      [](std::string& text) {
        char* end = nullptr;
        const double value = std::strtod(text.c_str(), &end);
        return end != text.c_str() && !std::isfinite(value) ? "value " + text + " is not a finite number"
                                                            : std::string();
      },
      "FINITE");

  app.add_option("--calib", options.calib_path, "Calibration file (OpenCV YAML with the floor keys)")->required();
  app.add_option("--input", options.input, "SOURCE: video, image pattern or directory, v4l2:N, aravis:[ID]")
      ->required();
  app.add_option("--output", options.output_path, "Output file (default: stdout)");
  std::map<std::string, optix::track::OutputFormat> formats{{"csv", optix::track::OutputFormat::kCsv},
                                                             {"tum", optix::track::OutputFormat::kTum},
                                                             {"jsonl", optix::track::OutputFormat::kJsonl}};
  app.add_option("--format", options.format,
                 "csv (header, columns frame,t_s,x_mm,y_mm,yaw_deg,status,mode,inliers,target,...), tum (TUM "
                 "RGB-D 't tx ty tz qx qy qz qw', metres, for evo) or jsonl (one JSON object per frame)")
      ->transform(CLI::CheckedTransformer(formats, CLI::ignore_case))
      ->default_str("csv");
  app.add_option("--events", options.events_path, "Offline commands: 'FRAME COMMAND [NAME]' lines");
  std::string commands;
  app.add_option("--commands", commands, "'-': read live commands ('COMMAND [NAME]' lines) from stdin")
      ->check(CLI::IsMember({"-"}));
  app.add_option("--points", options.points_path,
                 "Saved-positions file: reloaded at start, rewritten atomically after every change");
  app.add_option("--stats", options.stats_path,
                 "Write JSON statistics: frames in/processed/dropped/lost, tracking ms (median, p99), fps, "
                 "latency, peak memory");
  std::map<std::string, optix::TrackerMode> modes{{"optix", optix::TrackerMode::kOptix},
                                                 {"thesis", optix::TrackerMode::kThesis}};
  app.add_option("--mode", options.mode, "optix (default: rectified, keyframes, refinement) or thesis (baseline)")
      ->transform(CLI::CheckedTransformer(modes, CLI::ignore_case))
      ->default_str("optix");
  app.add_option("--fps", options.capture.fps,
                 "Files: frame rate for timestamps (default: the video's own, 30 for images). Cameras: requested "
                 "frame rate")
      ->check(CLI::Range(0.0, 10000.0))
      ->check(finite);
  app.add_flag("--display", options.display,
               "Live guidance window; keys: s save, 1-9 target, u untarget, r reset, q quit");
  app.add_option("--render", options.render_path,
                 "Write the guidance view beside the camera frame to a video (.avi, .mp4) or PNG pattern "
                 "(view_%06d.png)");
  app.add_flag("--quiet", options.quiet, "No progress bar or informational messages (warnings and errors stay)");

  auto* camera = app.add_option_group("Camera", "Live sources (v4l2, aravis)");
  camera->add_option("--exposure-us", options.capture.exposure_us, "Exposure time, us (0: camera setting)")
      ->check(CLI::NonNegativeNumber)
      ->check(finite);
  camera->add_option("--gain-db", options.capture.gain_db, "Gain, dB (negative: camera setting)")
      ->check(finite);
  camera->add_option("--width", options.capture.width, "Requested image width, px (0: camera setting)")
      ->check(CLI::NonNegativeNumber);
  camera->add_option("--height", options.capture.height, "Requested image height, px (0: camera setting)")
      ->check(CLI::NonNegativeNumber);
  camera->add_option("--buffers", options.capture.v4l2_buffer_count, "V4L2 driver buffers (small = low latency)")
      ->check(CLI::Range(1, 32));
  camera->add_option("--timeout-ms", options.capture.timeout_ms,
                     "Wait for one camera frame before a warning, ms (3 in a row: camera lost)")
      ->check(CLI::Range(1, 600000));
  camera->add_option("--pixel-format", options.capture.aravis_pixel_format,
                     "Aravis: pixel format to request (default Mono8, else Mono16/Mono12); colour and Bayer are "
                     "converted to grey")
      ->check(CLI::IsMember({"Mono8", "Mono12", "Mono16", "RGB8", "BGR8", "BayerRG8", "BayerGR8", "BayerGB8",
                             "BayerBG8"}));
  camera->add_option("--reconnect-attempts", options.reconnect_attempts,
                     "Reopen a lost camera up to N times, then exit 5 (0: exit 5 at once)")
      ->check(CLI::Range(0, 1000000));
  camera->add_option("--reconnect-delay-ms", options.reconnect_delay_ms,
                     "Wait before the first reconnect attempt, ms; doubled after each failure")
      ->check(CLI::Range(1, 600000));
  camera->add_option("--reconnect-max-delay-ms", options.reconnect_max_delay_ms,
                     "Longest wait between reconnect attempts, ms")
      ->check(CLI::Range(1, 600000));

  auto* run = app.add_option_group("Run", "Limits and testing aids");
  run->add_option("--duration", options.duration_s, "Stop after this many seconds (0: no limit)")
      ->check(CLI::NonNegativeNumber)
      ->check(finite);
  run->add_option("--max-frames", options.max_frames, "Stop after this many processed frames (0: no limit)")
      ->check(CLI::NonNegativeNumber);
  run->add_option("--slow-ms", options.slow_ms, "Spend this long extra per frame (simulates a slow tracker), ms")
      ->check(CLI::NonNegativeNumber)
      ->check(finite);

  try {
    app.parse(argc, argv);
  } catch (const CLI::CallForHelp& e) {
    return app.exit(e);
  } catch (const CLI::CallForAllHelp& e) {
    return app.exit(e);
  } catch (const CLI::CallForVersion& e) {
    return app.exit(e);
  } catch (const CLI::ParseError& e) {
    std::fprintf(stderr, "optix-track: error: %s (see --help)\n", e.what());
    return optix::track::kExitBadArguments;
  }
  options.commands_from_stdin = commands == "-";
  try {
    return optix::track::RunTrack(options);
  } catch (const std::exception& e) {
    std::fprintf(stderr, "optix-track: internal error: %s\n", e.what());
    return optix::track::kExitInternal;
  }
}
