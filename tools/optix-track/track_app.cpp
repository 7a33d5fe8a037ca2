#include "track_app.hpp"

#include "guidance_view.hpp"
#include "output_writer.hpp"

#include "optix/calibration_file.hpp"
#include "optix/events.hpp"
#include "optix/frame_mailbox.hpp"
#include "optix/tracker.hpp"

#include <nlohmann/json.hpp>
#include <opencv2/highgui.hpp>
#include <opencv2/imgcodecs.hpp>
#include <opencv2/imgproc.hpp>
#include <opencv2/videoio.hpp>

#include <pthread.h>
#include <signal.h>
#include <sys/resource.h>
#include <unistd.h>

#include <algorithm>
#include <csignal>
#include <atomic>
#include <chrono>
#include <cstdio>
#include <filesystem>
#include <fstream>
#include <iostream>
#include <memory>
#include <mutex>
#include <thread>
#include <vector>

namespace optix::track {
namespace {

void Error(const std::string& message) { std::fprintf(stderr, "optix-track: error: %s\n", message.c_str()); }
void Warn(const std::string& message) { std::fprintf(stderr, "optix-track: warning: %s\n", message.c_str()); }
void Info(bool quiet, const std::string& message) {
  if (!quiet) std::fprintf(stderr, "optix-track: %s\n", message.c_str());
}

// SIGINT / SIGTERM: blocked in every thread and received by one waiting thread, which asks the main loop to
// stop and interrupts a blocking camera read.
class SignalWatcher {
 public:
  SignalWatcher() {
    // A shell starts background jobs with SIGINT ignored, and an ignored signal never reaches sigwait: take the
    // default disposition back (it never fires while blocked).
    std::signal(SIGINT, SIG_DFL);
    std::signal(SIGTERM, SIG_DFL);
    sigemptyset(&set_);
    sigaddset(&set_, SIGINT);
    sigaddset(&set_, SIGTERM);
    pthread_sigmask(SIG_BLOCK, &set_, &old_set_);
    thread_ = std::thread([this] {
      int signal_number = 0;
      while (sigwait(&set_, &signal_number) == 0) {
        if (finished_.load()) return;
        stop_.store(true);
        std::lock_guard<std::mutex> lock(mutex_);
        if (source_) source_->Interrupt();
      }
    });
  }
  ~SignalWatcher() {
    finished_.store(true);
    pthread_kill(thread_.native_handle(), SIGTERM);
    thread_.join();
    // Signals that arrived after the stop are discarded by the pending sigwait above; restore the old mask.
    pthread_sigmask(SIG_SETMASK, &old_set_, nullptr);
  }
  void set_source(FrameSource* source) {
    std::lock_guard<std::mutex> lock(mutex_);
    source_ = source;
  }
  bool stop_requested() const { return stop_.load(); }

 private:
  sigset_t set_;
  sigset_t old_set_;
  std::atomic<bool> stop_{false};
  std::atomic<bool> finished_{false};
  std::mutex mutex_;
  FrameSource* source_ = nullptr;
  std::thread thread_;
};

// Live commands from stdin, read by a detached thread (a blocking read cannot be interrupted portably), handed
// over through this shared inbox so the thread never touches the tracker.
struct CommandInbox {
  std::mutex mutex;
  std::vector<Command> commands;
  std::vector<std::string> errors;
};

void ReadCommands(std::shared_ptr<CommandInbox> inbox) {
  std::string line;
  int line_number = 0;
  while (std::getline(std::cin, line)) {
    ++line_number;
    Command command;
    std::string error;
    const int parsed = ParseCommandLine(line, &command, &error);
    std::lock_guard<std::mutex> lock(inbox->mutex);
    if (parsed > 0) {
      inbox->commands.push_back(command);
    } else if (parsed < 0) {
      inbox->errors.push_back("commands:" + std::to_string(line_number) + ": " + error);
    }
  }
}

double Percentile(std::vector<double> values, double fraction) {
  if (values.empty()) return 0.0;
  std::sort(values.begin(), values.end());
  const std::size_t index =
      std::min(values.size() - 1, static_cast<std::size_t>(fraction * static_cast<double>(values.size() - 1) + 0.5));
  return values[index];
}

std::string FormatPattern(const std::string& pattern, long long index) {
  char text[4096];
  std::snprintf(text, sizeof(text), pattern.c_str(), index);
  return text;
}

// Writes the --render video or PNG sequence.
class RenderWriter {
 public:
  explicit RenderWriter(std::string path, double fps) : path_(std::move(path)), fps_(fps > 0.0 ? fps : 30.0) {}
  bool Write(const cv::Mat& image, std::string* error) {
    if (path_.find('%') != std::string::npos) {
      std::string pattern = path_;
      const std::size_t at = pattern.find('%');
      const std::size_t conv = pattern.find_first_of("diu", at);
      if (conv != std::string::npos && pattern[conv - 1] != 'l') pattern.insert(conv, "ll");
      const std::string file = FormatPattern(pattern, count_);
      if (!cv::imwrite(file, image)) {
        *error = file + ": cannot write render image";
        return false;
      }
    } else {
      if (!writer_.isOpened()) {
        const std::string ext = std::filesystem::path(path_).extension().string();
        const int fourcc = ext == ".mp4" || ext == ".m4v" ? cv::VideoWriter::fourcc('m', 'p', '4', 'v')
                                                          : cv::VideoWriter::fourcc('M', 'J', 'P', 'G');
        if (!writer_.open(path_, cv::CAP_FFMPEG, fourcc, fps_, image.size(), true)) {
          *error = path_ + ": cannot open render video for writing (use .avi, .mp4 or a PNG pattern like view_%06d.png)";
          return false;
        }
        size_ = image.size();
      }
      if (image.size() != size_) {
        cv::Mat resized;
        cv::resize(image, resized, size_);
        writer_.write(resized);
      } else {
        writer_.write(image);
      }
    }
    ++count_;
    return true;
  }

 private:
  std::string path_;
  double fps_;
  cv::VideoWriter writer_;
  cv::Size size_;
  long long count_ = 0;
};

class Progress {
 public:
  Progress(bool enabled, std::int64_t total) : enabled_(enabled), total_(total) {}
  void Update(std::int64_t done, double elapsed_s) {
    if (!enabled_ || elapsed_s - last_s_ < 0.25) return;
    last_s_ = elapsed_s;
    const double rate = elapsed_s > 0.0 ? static_cast<double>(done) / elapsed_s : 0.0;
    if (total_ > 0) {
      const int width = 30;
      const int filled = static_cast<int>(width * std::min<double>(1.0, static_cast<double>(done) / total_));
      const double eta = rate > 0.0 ? static_cast<double>(total_ - done) / rate : 0.0;
      std::fprintf(stderr, "\r[%s%s] %lld/%lld  %.1f fps  ETA %.0f s ", std::string(filled, '=').c_str(),
                   std::string(width - filled, ' ').c_str(), static_cast<long long>(done),
                   static_cast<long long>(total_), rate, eta);
    } else {
      std::fprintf(stderr, "\r%lld frames  %.1f fps ", static_cast<long long>(done), rate);
    }
    shown_ = true;
  }
  void Finish() {
    if (shown_) std::fprintf(stderr, "\n");
    shown_ = false;
  }

 private:
  bool enabled_;
  std::int64_t total_;
  double last_s_ = -1.0;
  bool shown_ = false;
};

bool IsLiveKind(SourceKind kind) { return kind == SourceKind::kV4l2 || kind == SourceKind::kAravis; }

std::string NextFreeName(const std::vector<SavedPositionInfo>& saved) {
  for (int n = static_cast<int>(saved.size()) + 1;; ++n) {
    const std::string name = "P" + std::to_string(n);
    if (std::none_of(saved.begin(), saved.end(), [&name](const SavedPositionInfo& s) { return s.name == name; })) {
      return name;
    }
  }
}

void ReportOutcomes(const std::vector<CommandOutcome>& outcomes, std::int64_t frame, bool quiet) {
  for (const CommandOutcome& outcome : outcomes) {
    const std::string where = frame >= 0 ? "frame " + std::to_string(frame) + ": " : std::string("end: ");
    if (outcome.ok) {
      Info(quiet, where + outcome.message);
    } else {
      Warn(where + std::string(CommandName(outcome.command.type)) + " failed: " + outcome.message);
    }
  }
}

}  // namespace

int RunTrack(const TrackAppOptions& options) {
  SignalWatcher signals;

  // ---- Calibration ----
  CameraCalibration calibration;
  try {
    calibration = LoadCalibrationFile(options.calib_path);
  } catch (const std::exception& e) {
    Error(e.what());
    return kExitBadCalibration;
  }

  // ---- Events ----
  EventSchedule schedule;
  if (!options.events_path.empty()) {
    std::vector<ScheduledCommand> events;
    std::string error;
    if (!LoadEventsFile(options.events_path, &events, &error)) {
      Error(error);
      return kExitInputError;
    }
    schedule = EventSchedule(std::move(events));
  }

  // ---- Input kind ----
  SourceSpec spec;
  std::string error;
  if (!ParseSourceSpec(options.input, &spec, &error)) {
    Error(error);
    return kExitInputError;
  }
  const bool live = IsLiveKind(spec.kind);

  // ---- Tracker and saved positions ----
  TrackerOptions tracker_options;
  tracker_options.frame_tracker.mode = options.mode;
  // A recording gives the same poses on every run: a pose-graph solve is applied at a fixed frame after the
  // closure (waiting for it there), never at whichever frame finds it finished.
  if (!live) tracker_options.loop_closer.graph_apply_max_wait_frames = 0;
  tracker_options.points_path = options.points_path;  // every change of the saved positions is written there
  std::unique_ptr<Tracker> tracker;
  try {
    tracker = std::make_unique<Tracker>(calibration, tracker_options);
  } catch (const std::invalid_argument& e) {
    Error(options.calib_path + ": " + e.what());
    return kExitBadCalibration;
  }
  if (!options.points_path.empty()) {
    std::error_code ec;
    if (std::filesystem::exists(options.points_path, ec)) {
      if (!tracker->LoadPoints(options.points_path, &error)) {
        Error(error);
        return kExitInputError;
      }
      Info(options.quiet, "loaded " + std::to_string(tracker->saved_positions().size()) + " saved positions from " +
                              options.points_path);
    }
    if (!tracker->SavePoints(options.points_path, &error)) {  // proves it is writable before tracking starts
      Error(error);
      return kExitOutputError;
    }
  }

  // ---- Input ----
  std::unique_ptr<FrameSource> source = OpenFrameSource(options.input, options.capture, &error);
  if (!source) {
    Error(error);
    return live ? kExitCameraError : kExitInputError;
  }
  signals.set_source(source.get());

  // ---- Output ----
  std::FILE* out_file = stdout;
  const bool to_stdout = options.output_path.empty() || options.output_path == "-";
  if (!to_stdout) {
    out_file = std::fopen(options.output_path.c_str(), "w");
    if (!out_file) {
      Error(options.output_path + ": cannot open output file for writing");
      signals.set_source(nullptr);
      return kExitOutputError;
    }
  }
  AsyncLineWriter writer(out_file, !to_stdout);
  const std::string header = FormatHeader(options.format);
  if (!header.empty()) writer.Push(header);

  std::shared_ptr<CommandInbox> inbox;
  if (options.commands_from_stdin) {
    inbox = std::make_shared<CommandInbox>();
    std::thread(ReadCommands, inbox).detach();
  }

  std::unique_ptr<RenderWriter> render;
  if (!options.render_path.empty()) render = std::make_unique<RenderWriter>(options.render_path, source->nominal_fps());
  GuidanceViewOptions view_options;
  view_options.position_tolerance_mm = tracker_options.loop_closer.guidance.position_tolerance_mm;
  view_options.yaw_tolerance_deg = tracker_options.loop_closer.guidance.yaw_tolerance_deg;
  const char* kWindow = "optix-track";
  if (options.display) cv::namedWindow(kWindow, cv::WINDOW_AUTOSIZE);

  Info(options.quiet, "tracking " + source->description() + " (" + TrackerModeName(options.mode) + " mode)");
  Progress progress(!options.quiet && !live && isatty(STDERR_FILENO), source->frame_count());

  // ---- Main loop ----
  std::vector<double> processing_ms, latency_ms;
  std::int64_t frames_in = 0, processed = 0, lost = 0, degraded = 0;
  TimestampNs first_t_ns = 0;
  int consecutive_timeouts = 0;
  int exit_code = kExitOk;
  bool quit = false;
  const auto start = std::chrono::steady_clock::now();
  auto elapsed_s = [&start] {
    return std::chrono::duration<double>(std::chrono::steady_clock::now() - start).count();
  };
  std::vector<Command> due;
  const std::string source_description = source->description();

  // Camera outages (live sources): the frame index and timestamps of a reopened camera start again; offsets keep
  // `frame` strictly increasing and t_s continuous across the gap (host clock during the outage).
  std::int64_t index_offset = 0;
  TimestampNs t_offset_ns = 0;
  bool realign = false;
  std::int64_t last_row_index = -1;
  TimestampNs last_t_ns = 0, last_arrival_ns = 0;
  std::int64_t received_before = 0, dropped_before = 0;  // frames of sources closed by a reconnect
  int outages = 0, reconnects = 0;
  int attempts_since_frame = 0;  // reconnect attempts since the last frame: a camera that opens and never
                                 // delivers uses up the budget as well
  double outage_s = 0.0;

  // Submits the live commands that arrived. With after_tracking set (the frame loop), a save and every command
  // after it go there instead, to be applied once the frame is tracked (as --events saves are): a save stores
  // the pose and view of that frame, so one typed before the first frame was tracked still succeeds.
  auto apply_live_commands = [&](std::vector<Command>* after_tracking = nullptr) {
    if (!inbox) return;
    std::lock_guard<std::mutex> lock(inbox->mutex);
    bool saw_save = false;
    for (const Command& command : inbox->commands) {
      saw_save = saw_save || (after_tracking != nullptr && command.type == CommandType::kSave);
      if (saw_save) {
        after_tracking->push_back(command);
      } else {
        tracker->Submit(command);
      }
    }
    inbox->commands.clear();
    for (const std::string& message : inbox->errors) Warn(message);
    inbox->errors.clear();
  };
  // One output row for a moment without a frame: the held pose, status lost, the reason; never on target.
  auto write_outage_row = [&](const std::string& reason) {
    TrackerResult held = tracker->latest_result();
    held.frame_index = ++last_row_index;
    held.status = TrackStatus::kLost;
    held.reason = reason;
    held.mode = LocalizationMode::kRelative;
    held.num_inliers = 0;
    held.loop_inliers = 0;
    held.commands.clear();
    held.guidance = tracker->current_guidance();
    held.guidance.on_target = false;
    const TimestampNs now = SteadyNowNs();
    const double t_s =
        processed == 0 ? 0.0 : static_cast<double>(last_t_ns + (now - last_arrival_ns) - first_t_ns) * 1e-9;
    writer.Push(FormatResult(options.format, held, t_s));
  };
  // Waits up to delay_ms, applying live commands; false when a signal or a quit command ends the run.
  auto wait_or_stop = [&](int delay_ms) {
    const auto until = std::chrono::steady_clock::now() + std::chrono::milliseconds(delay_ms);
    while (std::chrono::steady_clock::now() < until) {
      if (signals.stop_requested()) return false;
      apply_live_commands();
      if (tracker->pending_commands() > 0) {
        const std::vector<CommandOutcome> outcomes = tracker->ApplyPendingCommands();
        ReportOutcomes(outcomes, last_row_index, options.quiet);
        for (const CommandOutcome& outcome : outcomes) {
          if (outcome.command.type == CommandType::kQuit) return false;
        }
      }
      std::this_thread::sleep_for(std::chrono::milliseconds(20));
    }
    return !signals.stop_requested();
  };
  // The camera failed or went silent: hold the pose, mark the outage, reopen it with backoff. Returns true when
  // a new source is running, false when the run ends (exit_code says how).
  auto reconnect = [&](const std::string& why) {
    if (options.reconnect_attempts <= 0) {
      Error(why + " (reconnecting is off: --reconnect-attempts 0)");
      exit_code = kExitCameraError;
      return false;
    }
    ++outages;
    const auto outage_start = std::chrono::steady_clock::now();
    Warn(why + "; holding the last pose, reconnecting (up to " + std::to_string(options.reconnect_attempts) +
         " attempts)");
    write_outage_row("camera disconnected: " + why);
    signals.set_source(nullptr);
    if (auto* latest = dynamic_cast<LatestFrameSource*>(source.get())) received_before += latest->frames_received();
    dropped_before += source->frames_dropped();
    source->Interrupt();
    source.reset();
    std::string last_error = "the reopened camera delivered no frame";
    while (attempts_since_frame < options.reconnect_attempts) {
      const int attempt = ++attempts_since_frame;
      int delay_ms = options.reconnect_delay_ms;
      for (int k = 1; k < attempt && delay_ms < options.reconnect_max_delay_ms; ++k) delay_ms *= 2;
      if (!wait_or_stop(std::min(delay_ms, std::max(options.reconnect_delay_ms, options.reconnect_max_delay_ms)))) {
        outage_s += std::chrono::duration<double>(std::chrono::steady_clock::now() - outage_start).count();
        return false;  // signal or quit: a clean stop
      }
      source = OpenFrameSource(options.input, options.capture, &last_error);
      if (source) {
        signals.set_source(source.get());
        if (signals.stop_requested()) source->Interrupt();
        const double away_s =
            std::chrono::duration<double>(std::chrono::steady_clock::now() - outage_start).count();
        outage_s += away_s;
        ++reconnects;
        char text[64];
        std::snprintf(text, sizeof(text), "%.1f", away_s);
        Warn(source->description() + ": reconnected after " + text + " s (attempt " + std::to_string(attempt) +
             "); tracking goes on from the held pose");
        realign = true;
        consecutive_timeouts = 0;
        return true;
      }
      Info(options.quiet, "reconnect attempt " + std::to_string(attempt) + "/" +
                              std::to_string(options.reconnect_attempts) + " failed: " + last_error);
      write_outage_row("camera disconnected: reconnect attempt " + std::to_string(attempt) + " failed");
    }
    outage_s += std::chrono::duration<double>(std::chrono::steady_clock::now() - outage_start).count();
    Error(why + "; gave up after " + std::to_string(options.reconnect_attempts) +
          " reconnect attempts (last: " + last_error + ")");
    exit_code = kExitCameraError;
    return false;
  };

  while (!quit && !signals.stop_requested()) {
    if (options.duration_s > 0.0 && elapsed_s() >= options.duration_s) break;
    if (options.max_frames > 0 && processed >= options.max_frames) break;
    Frame frame;
    const FrameStatus status = source->Next(&frame, &error);
    if (status == FrameStatus::kEndOfStream) break;
    if (status == FrameStatus::kTimeout) {
      if (!live) continue;
      if (++consecutive_timeouts >= kSilentTimeoutsForLoss) {
        if (!reconnect(error + " (" + std::to_string(kSilentTimeoutsForLoss) + " times in a row)")) break;
        continue;
      }
      Warn(error + "; still waiting");
      continue;
    }
    if (status == FrameStatus::kError) {
      if (live) {
        if (!reconnect(error)) break;
        continue;
      }
      Error(error);
      exit_code = kExitInputError;
      break;
    }
    consecutive_timeouts = 0;
    attempts_since_frame = 0;
    ++frames_in;
    if (frame.grey.cols != calibration.image_width || frame.grey.rows != calibration.image_height) {
      Error(options.calib_path + ": calibration is for " + std::to_string(calibration.image_width) + "x" +
            std::to_string(calibration.image_height) + " images but " + source->description() + " delivers " +
            std::to_string(frame.grey.cols) + "x" + std::to_string(frame.grey.rows));
      exit_code = kExitBadCalibration;
      break;
    }
    if (realign) {  // first frame of a reopened camera
      index_offset = last_row_index + 1;
      const TimestampNs arrival = frame.arrival_ns > 0 ? frame.arrival_ns : SteadyNowNs();
      t_offset_ns = processed == 0 ? 0 : last_t_ns + (arrival - last_arrival_ns) - frame.t_ns;
      realign = false;
    }
    frame.index += index_offset;
    frame.t_ns += t_offset_ns;
    if (processed == 0) first_t_ns = frame.t_ns;

    // Commands of this frame (--events) and live ones (stdin) are applied before the frame is tracked, so a
    // target, reset or delete shows in this frame's row; a save stores the pose and view of this very frame, so
    // it (and every command after it on the same frame) is applied once the frame is tracked, before its row is
    // written. `0 save start` therefore saves frame 0.
    due.clear();
    std::vector<Command> after_tracking;
    apply_live_commands(&after_tracking);
    if (schedule.TakeDue(frame.index, &due) > 0) {
      bool saw_save = !after_tracking.empty();
      for (const Command& command : due) {
        saw_save = saw_save || command.type == CommandType::kSave;
        if (saw_save) {
          after_tracking.push_back(command);
        } else {
          tracker->Submit(command);
        }
      }
    }
    TrackerResult result = tracker->Process(frame);
    if (!after_tracking.empty()) {
      for (const Command& command : after_tracking) tracker->Submit(command);
      const std::vector<CommandOutcome> applied = tracker->ApplyPendingCommands();
      for (const CommandOutcome& outcome : applied) {
        if (outcome.command.type == CommandType::kQuit) result.quit_requested = true;
      }
      result.commands.insert(result.commands.end(), applied.begin(), applied.end());
      result.guidance = tracker->current_guidance();
    }
    const TimestampNs done_ns = SteadyNowNs();
    ReportOutcomes(result.commands, frame.index, options.quiet);
    ++processed;
    last_row_index = frame.index;
    last_t_ns = frame.t_ns;
    last_arrival_ns = frame.arrival_ns > 0 ? frame.arrival_ns : done_ns;
    if (result.status == TrackStatus::kLost) ++lost;
    if (result.status == TrackStatus::kDegraded) ++degraded;
    processing_ms.push_back(result.processing_ms);
    if (frame.arrival_ns > 0) latency_ms.push_back(static_cast<double>(done_ns - frame.arrival_ns) * 1e-6);
    writer.Push(FormatResult(options.format, result, static_cast<double>(frame.t_ns - first_t_ns) * 1e-9));
    if (result.quit_requested) quit = true;

    if (options.display || render) {
      const cv::Mat view = RenderGuidanceView(result, tracker->saved_positions(), view_options);
      if (render) {
        std::string render_error;
        if (!render->Write(ComposeSideBySide(frame.grey, view), &render_error)) {
          Error(render_error);
          exit_code = kExitOutputError;
          break;
        }
      }
      if (options.display) {
        cv::imshow(kWindow, ComposeSideBySide(frame.grey, view));
        const int key = cv::waitKey(1);
        if (key == 'q' || key == 27) {
          quit = true;
        } else if (key == 's') {
          tracker->Save(NextFreeName(tracker->saved_positions()));
        } else if (key >= '1' && key <= '9') {
          const auto saved = tracker->saved_positions();
          const std::size_t k = static_cast<std::size_t>(key - '1');
          if (k < saved.size()) tracker->Target(saved[k].name);
        } else if (key == 'u') {
          tracker->Untarget();
        } else if (key == 'r') {
          tracker->Reset();
        }
      }
    }
    if (options.slow_ms > 0.0) {
      std::this_thread::sleep_for(std::chrono::microseconds(static_cast<long long>(options.slow_ms * 1000.0)));
    }
    progress.Update(processed, elapsed_s());
  }
  progress.Finish();
  const double wall_s = elapsed_s();
  signals.set_source(nullptr);
  std::int64_t received = received_before + frames_in;
  std::int64_t dropped = dropped_before;
  if (source) {
    source->Interrupt();
    auto* latest = dynamic_cast<LatestFrameSource*>(source.get());
    received = latest ? received_before + latest->frames_received() : frames_in;
    dropped += source->frames_dropped();
  }
  if (options.display) cv::destroyWindow(kWindow);

  // Events scheduled after the last frame (and live commands not yet applied) still take effect.
  if (exit_code == kExitOk && !quit && !signals.stop_requested()) {
    due.clear();
    schedule.TakeDue(INT64_MAX, &due);
    for (const Command& command : due) tracker->Submit(command);
  }
  ReportOutcomes(tracker->ApplyPendingCommands(), -1, options.quiet);

  std::string write_error;
  if (!writer.Finish(&write_error)) {
    Error((to_stdout ? std::string("stdout") : options.output_path) + ": " + write_error);
    if (exit_code == kExitOk) exit_code = kExitOutputError;
  }

  if (!options.stats_path.empty()) {
    struct rusage usage {};
    getrusage(RUSAGE_SELF, &usage);
    nlohmann::json stats;
    stats["input"] = source_description;
    stats["mode"] = TrackerModeName(options.mode);
    stats["live"] = live;
    stats["frames_in"] = received;
    stats["frames_processed"] = processed;
    stats["frames_dropped"] = dropped;
    stats["frames_lost"] = lost;
    stats["frames_degraded"] = degraded;
    stats["tracking_ms_median"] = Percentile(processing_ms, 0.5);
    stats["tracking_ms_p99"] = Percentile(processing_ms, 0.99);
    stats["latency_ms_median"] = Percentile(latency_ms, 0.5);
    stats["latency_ms_p99"] = Percentile(latency_ms, 0.99);
    stats["end_to_end_fps"] = wall_s > 0.0 ? static_cast<double>(processed) / wall_s : 0.0;
    stats["wall_s"] = wall_s;
    stats["peak_memory_mb"] = static_cast<double>(usage.ru_maxrss) / 1024.0;
    stats["output_lines_dropped"] = writer.lines_dropped();
    stats["camera_outages"] = outages;
    stats["camera_reconnects"] = reconnects;
    stats["camera_outage_s"] = outage_s;
    std::ofstream file(options.stats_path);
    file << stats.dump(2) << "\n";
    file.close();
    if (!file) {
      Error(options.stats_path + ": cannot write stats file");
      if (exit_code == kExitOk) exit_code = kExitOutputError;
    }
  }
  Info(options.quiet, "processed " + std::to_string(processed) + " frames (" + std::to_string(lost) + " lost, " +
                          std::to_string(dropped) + " dropped) in " +
                          std::to_string(static_cast<int>(wall_s * 1000.0 + 0.5)) + " ms");
  return exit_code;
}

}  // namespace optix::track
