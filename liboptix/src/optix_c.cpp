// C API (optix_c.h) over optix::Tracker. Every entry point is noexcept in effect: Guard() runs the body inside
// a catch-all and turns whatever was thrown into an optix_error plus a message, so no exception crosses the
// C boundary.
#include "optix/optix_c.h"

#include "optix/calibration_file.hpp"
#include "optix/events.hpp"
#include "optix/points_file.hpp"
#include "optix/tracker.hpp"
#include "optix/version.hpp"

#include <opencv2/core.hpp>

#include <algorithm>
#include <cstddef>
#include <cstring>
#include <exception>
#include <map>
#include <memory>
#include <mutex>
#include <new>
#include <stdexcept>
#include <string>
#include <thread>
#include <utility>
#include <vector>

struct optix_tracker {
  std::unique_ptr<optix::Tracker> tracker;
  int width = 0;
  int height = 0;

  // Frames fed so far (Frame::index of the next one); touched only by the processing thread.
  std::int64_t next_index = 0;

  // Last error per calling thread, so a UI thread and the tracking thread never overwrite each other's message.
  mutable std::mutex error_mutex;
  mutable std::map<std::thread::id, std::string> last_error;

  // Outcomes of the last process / apply call, one line each.
  std::mutex messages_mutex;
  std::string command_messages;
};

namespace {

thread_local std::string g_last_error;

// Thrown inside the library's entry points to return a specific code with a message.
struct CError {
  optix_error code;
  std::string message;
};

void SetError(const optix_tracker* handle, const std::string& message) {
  g_last_error = message;
  if (handle == nullptr) return;
  try {
    std::lock_guard<std::mutex> lock(handle->error_mutex);
    handle->last_error[std::this_thread::get_id()] = message;
  } catch (...) {
    // Out of memory while recording the message: the thread-local copy above still holds it.
  }
}

// Runs body() (returning optix_error) and converts any exception to a code and a message on handle.
template <typename Body>
optix_error Guard(const optix_tracker* handle, const char* function, Body&& body) {
  try {
    const optix_error code = body();
    return code;
  } catch (const CError& e) {
    SetError(handle, std::string(function) + ": " + e.message);
    return e.code;
  } catch (const optix::CalibrationError& e) {
    SetError(handle, e.what());
    return OPTIX_ERROR_CALIBRATION;
  } catch (const optix::PointsFileError& e) {
    SetError(handle, e.what());
    return OPTIX_ERROR_FILE;
  } catch (const std::invalid_argument& e) {
    SetError(handle, std::string(function) + ": " + e.what());
    return OPTIX_ERROR_INVALID_ARGUMENT;
  } catch (const std::bad_alloc&) {
    SetError(handle, std::string(function) + ": out of memory");
    return OPTIX_ERROR_OUT_OF_MEMORY;
  } catch (const std::exception& e) {
    SetError(handle, std::string(function) + ": internal error: " + e.what());
    return OPTIX_ERROR_INTERNAL;
  } catch (...) {
    SetError(handle, std::string(function) + ": internal error: unknown exception");
    return OPTIX_ERROR_INTERNAL;
  }
}

void Require(bool condition, const std::string& message) {
  if (!condition) throw CError{OPTIX_ERROR_INVALID_ARGUMENT, message};
}

std::string CheckedName(const char* name) {
  Require(name != nullptr, "name is NULL");
  const std::string text(name);
  Require(!text.empty(), "name is empty");
  Require(text.size() < OPTIX_NAME_CAPACITY,
          "name '" + text + "' is longer than " + std::to_string(OPTIX_NAME_CAPACITY - 1) + " bytes");
  Require(text.find_first_of("\r\n") == std::string::npos, "name contains a line break");
  return text;
}

void CopyName(const std::string& name, char* out) {
  const std::size_t n = std::min<std::size_t>(name.size(), OPTIX_NAME_CAPACITY - 1);
  std::memcpy(out, name.data(), n);
  out[n] = '\0';
}

std::string DescribeCommand(const optix::Command& command) {
  std::string text = optix::CommandName(command.type);
  if (!command.name.empty()) text += " '" + command.name + "'";
  return text;
}

// Records the outcomes as command_messages; returns the number that failed and the first failure's message.
int RecordOutcomes(optix_tracker* handle, const std::vector<optix::CommandOutcome>& outcomes,
                   std::string* first_failure) {
  std::string lines;
  int failed = 0;
  for (const auto& outcome : outcomes) {
    const std::string line =
        std::string(outcome.ok ? "ok " : "failed ") + DescribeCommand(outcome.command) + ": " + outcome.message;
    if (!outcome.ok && failed++ == 0 && first_failure != nullptr) *first_failure = line;
    lines += line + "\n";
  }
  std::lock_guard<std::mutex> lock(handle->messages_mutex);
  handle->command_messages = std::move(lines);
  return failed;
}

void FillResult(const optix::TrackerResult& in, optix_result* out) {
  std::memset(out, 0, sizeof(*out));
  out->frame_index = in.frame_index;
  out->t_ns = in.t_ns;
  out->x_mm = in.T_world_base.x_mm();
  out->y_mm = in.T_world_base.y_mm();
  out->yaw_deg = in.T_world_base.yaw_deg();
  switch (in.status) {
    case optix::TrackStatus::kOk: out->status = OPTIX_STATUS_OK; break;
    case optix::TrackStatus::kDegraded: out->status = OPTIX_STATUS_DEGRADED; break;
    case optix::TrackStatus::kLost: out->status = OPTIX_STATUS_LOST; break;
  }
  out->mode = in.mode == optix::LocalizationMode::kAbsolute ? OPTIX_MODE_ABSOLUTE : OPTIX_MODE_RELATIVE;
  out->localized = in.localized ? 1 : 0;
  out->inliers = in.num_inliers;
  out->loop_inliers = in.loop_inliers;
  out->features = in.num_features;
  out->distance_mm = in.distance_mm;
  out->rotation_deg = optix::RadToDeg(in.rotation_rad);
  out->processing_ms = in.processing_ms;
  const optix::Guidance& g = in.guidance;
  out->has_target = g.has_target ? 1 : 0;
  if (g.has_target) {
    CopyName(g.target_name, out->target_name);
    out->target_dx_mm = g.base_delta_mm.x();
    out->target_dy_mm = g.base_delta_mm.y();
    out->target_dyaw_deg = g.yaw_delta_deg();
    out->target_distance_mm = g.base_distance_mm;
    out->isocentre_dx_mm = g.isocentre_delta_mm.x();
    out->isocentre_dy_mm = g.isocentre_delta_mm.y();
    out->on_target = g.on_target ? 1 : 0;
  }
  out->commands_applied = static_cast<int>(in.commands.size());
  for (const auto& outcome : in.commands) out->commands_failed += outcome.ok ? 0 : 1;
  out->quit_requested = in.quit_requested ? 1 : 0;
}

optix_error QueueCommand(optix_tracker* tracker, const char* function, optix::CommandType type,
                         const char* name) {
  return Guard(tracker, function, [&] {
    Require(tracker != nullptr, "tracker handle is NULL");
    optix::Command command;
    command.type = type;
    if (name != nullptr || type == optix::CommandType::kSave || type == optix::CommandType::kTarget ||
        type == optix::CommandType::kDelete) {
      command.name = CheckedName(name);
    }
    tracker->tracker->Submit(command);
    return OPTIX_OK;
  });
}

}  // namespace

extern "C" {

const char* optix_version_string(void) { return optix::version(); }

void optix_version(int* major, int* minor, int* patch) {
  if (major != nullptr) *major = optix::version_major();
  if (minor != nullptr) *minor = optix::version_minor();
  if (patch != nullptr) *patch = optix::version_patch();
}

int optix_c_api_version(void) { return OPTIX_C_API_VERSION; }

const char* optix_last_error(void) { return g_last_error.c_str(); }

const char* optix_error_name(int error) {
  switch (error) {
    case OPTIX_OK: return "ok";
    case OPTIX_ERROR_INVALID_ARGUMENT: return "invalid_argument";
    case OPTIX_ERROR_CALIBRATION: return "calibration";
    case OPTIX_ERROR_FILE: return "file";
    case OPTIX_ERROR_COMMAND: return "command";
    case OPTIX_ERROR_OUT_OF_MEMORY: return "out_of_memory";
    case OPTIX_ERROR_INTERNAL: return "internal";
    default: return "unknown";
  }
}

const char* optix_status_name(int status) {
  switch (status) {
    case OPTIX_STATUS_OK: return "ok";
    case OPTIX_STATUS_DEGRADED: return "degraded";
    case OPTIX_STATUS_LOST: return "lost";
    default: return "unknown";
  }
}

const char* optix_mode_name(int mode) {
  switch (mode) {
    case OPTIX_MODE_RELATIVE: return "relative";
    case OPTIX_MODE_ABSOLUTE: return "absolute";
    default: return "unknown";
  }
}

void optix_options_init(optix_options* options) {
  if (options == nullptr) return;
  const optix::TrackerOptions defaults;
  std::memset(options, 0, sizeof(*options));
  options->struct_size = sizeof(optix_options);
  options->algorithm = OPTIX_ALGORITHM_OPTIX;
  options->position_tolerance_mm = defaults.loop_closer.guidance.position_tolerance_mm;
  options->yaw_tolerance_deg = defaults.loop_closer.guidance.yaw_tolerance_deg;
  options->activation_radius_mm = defaults.loop_closer.activation_radius_mm;
  options->points_path = nullptr;
}

optix_error optix_tracker_create(const char* calibration_path, const optix_options* options, optix_tracker** out) {
  return Guard(nullptr, "optix_tracker_create", [&] {
    Require(out != nullptr, "out is NULL");
    *out = nullptr;
    Require(calibration_path != nullptr, "calibration_path is NULL");
    optix_options c_options;
    optix_options_init(&c_options);
    if (options != nullptr) {
      // Only the fields the caller's struct has (older callers pass a smaller struct_size).
      Require(options->struct_size >= offsetof(optix_options, points_path) + sizeof(options->points_path),
              "options->struct_size is " + std::to_string(options->struct_size) +
                  ": call optix_options_init() before setting fields");
      std::memcpy(&c_options, options, std::min<std::size_t>(options->struct_size, sizeof(c_options)));
    }
    Require(c_options.algorithm == OPTIX_ALGORITHM_OPTIX || c_options.algorithm == OPTIX_ALGORITHM_THESIS,
            "options->algorithm is " + std::to_string(c_options.algorithm) + ", expected 0 (optix) or 1 (thesis)");

    optix::TrackerOptions tracker_options;
    tracker_options.frame_tracker.mode =
        c_options.algorithm == OPTIX_ALGORITHM_THESIS ? optix::TrackerMode::kThesis : optix::TrackerMode::kOptix;
    tracker_options.loop_closer.guidance.position_tolerance_mm = c_options.position_tolerance_mm;
    tracker_options.loop_closer.guidance.yaw_tolerance_deg = c_options.yaw_tolerance_deg;
    tracker_options.loop_closer.activation_radius_mm = c_options.activation_radius_mm;
    if (c_options.points_path != nullptr) tracker_options.points_path = c_options.points_path;
    std::string error;
    if (!tracker_options.IsValid(&error)) throw CError{OPTIX_ERROR_INVALID_ARGUMENT, "options: " + error};

    const optix::CameraCalibration calibration = optix::LoadCalibrationFile(calibration_path);
    auto handle = std::make_unique<optix_tracker>();
    handle->tracker = std::make_unique<optix::Tracker>(calibration, tracker_options);
    handle->width = calibration.image_width;
    handle->height = calibration.image_height;
    *out = handle.release();
    return OPTIX_OK;
  });
}

void optix_tracker_destroy(optix_tracker* tracker) {
  try {
    delete tracker;
  } catch (...) {
    // A destructor that throws would terminate; nothing to report to.
  }
}

optix_error optix_tracker_image_size(const optix_tracker* tracker, int* width, int* height) {
  return Guard(tracker, "optix_tracker_image_size", [&] {
    Require(tracker != nullptr, "tracker handle is NULL");
    if (width != nullptr) *width = tracker->width;
    if (height != nullptr) *height = tracker->height;
    return OPTIX_OK;
  });
}

optix_error optix_tracker_process(optix_tracker* tracker, const uint8_t* pixels, int width, int height,
                                  int stride_bytes, int64_t t_ns, optix_result* result) {
  return Guard(tracker, "optix_tracker_process", [&] {
    Require(tracker != nullptr, "tracker handle is NULL");
    Require(pixels != nullptr, "pixels is NULL");
    Require(result != nullptr, "result is NULL");
    Require(width == tracker->width && height == tracker->height,
            "frame is " + std::to_string(width) + " x " + std::to_string(height) + " px, the calibration expects " +
                std::to_string(tracker->width) + " x " + std::to_string(tracker->height) + " px");
    Require(stride_bytes >= width,
            "stride_bytes " + std::to_string(stride_bytes) + " is smaller than the width " + std::to_string(width));
    // Wrap, then copy: the caller may reuse its buffer as soon as we return, and the tracker may keep views.
    const cv::Mat view(height, width, CV_8UC1, const_cast<uint8_t*>(pixels), static_cast<std::size_t>(stride_bytes));
    optix::Frame frame;
    frame.grey = view.clone();
    frame.t_ns = t_ns;
    frame.index = tracker->next_index;
    frame.arrival_ns = optix::SteadyNowNs();
    const optix::TrackerResult tracked = tracker->tracker->Process(frame);
    ++tracker->next_index;
    RecordOutcomes(tracker, tracked.commands, nullptr);
    FillResult(tracked, result);
    return OPTIX_OK;
  });
}

optix_error optix_tracker_latest_result(const optix_tracker* tracker, optix_result* result) {
  return Guard(tracker, "optix_tracker_latest_result", [&] {
    Require(tracker != nullptr, "tracker handle is NULL");
    Require(result != nullptr, "result is NULL");
    FillResult(tracker->tracker->latest_result(), result);
    return OPTIX_OK;
  });
}

optix_error optix_tracker_save(optix_tracker* tracker, const char* name) {
  return QueueCommand(tracker, "optix_tracker_save", optix::CommandType::kSave, name);
}

optix_error optix_tracker_target(optix_tracker* tracker, const char* name) {
  return QueueCommand(tracker, "optix_tracker_target", optix::CommandType::kTarget, name);
}

optix_error optix_tracker_untarget(optix_tracker* tracker) {
  return QueueCommand(tracker, "optix_tracker_untarget", optix::CommandType::kUntarget, nullptr);
}

optix_error optix_tracker_delete(optix_tracker* tracker, const char* name) {
  return QueueCommand(tracker, "optix_tracker_delete", optix::CommandType::kDelete, name);
}

optix_error optix_tracker_reset(optix_tracker* tracker) {
  return QueueCommand(tracker, "optix_tracker_reset", optix::CommandType::kReset, nullptr);
}

optix_error optix_tracker_submit_quit(optix_tracker* tracker) {
  return QueueCommand(tracker, "optix_tracker_submit_quit", optix::CommandType::kQuit, nullptr);
}

optix_error optix_tracker_apply_commands(optix_tracker* tracker, int* failed) {
  return Guard(tracker, "optix_tracker_apply_commands", [&] {
    if (failed != nullptr) *failed = 0;
    Require(tracker != nullptr, "tracker handle is NULL");
    std::string first_failure;
    const int num_failed = RecordOutcomes(tracker, tracker->tracker->ApplyPendingCommands(), &first_failure);
    if (failed != nullptr) *failed = num_failed;
    if (num_failed > 0) throw CError{OPTIX_ERROR_COMMAND, first_failure};
    return OPTIX_OK;
  });
}

const char* optix_tracker_command_messages(optix_tracker* tracker) {
  if (tracker == nullptr) return "";
  std::lock_guard<std::mutex> lock(tracker->messages_mutex);
  return tracker->command_messages.c_str();
}

int optix_tracker_saved_count(const optix_tracker* tracker) {
  int count = -1;
  Guard(tracker, "optix_tracker_saved_count", [&] {
    Require(tracker != nullptr, "tracker handle is NULL");
    count = static_cast<int>(tracker->tracker->saved_positions().size());
    return OPTIX_OK;
  });
  return count;
}

optix_error optix_tracker_saved_position(const optix_tracker* tracker, int index, char* name, double* x_mm,
                                         double* y_mm, double* yaw_deg) {
  return Guard(tracker, "optix_tracker_saved_position", [&] {
    Require(tracker != nullptr, "tracker handle is NULL");
    const auto saved = tracker->tracker->saved_positions();
    Require(index >= 0 && static_cast<std::size_t>(index) < saved.size(),
            "index " + std::to_string(index) + " is outside 0.." + std::to_string(saved.size()) + " (exclusive)");
    const auto& position = saved[static_cast<std::size_t>(index)];
    if (name != nullptr) CopyName(position.name, name);
    if (x_mm != nullptr) *x_mm = position.T_world_base.x_mm();
    if (y_mm != nullptr) *y_mm = position.T_world_base.y_mm();
    if (yaw_deg != nullptr) *yaw_deg = position.T_world_base.yaw_deg();
    return OPTIX_OK;
  });
}

optix_error optix_tracker_load_points(optix_tracker* tracker, const char* path) {
  return Guard(tracker, "optix_tracker_load_points", [&] {
    Require(tracker != nullptr, "tracker handle is NULL");
    Require(path != nullptr, "path is NULL");
    std::string error;
    if (!tracker->tracker->LoadPoints(path, &error)) throw CError{OPTIX_ERROR_FILE, error};
    return OPTIX_OK;
  });
}

optix_error optix_tracker_save_points(optix_tracker* tracker, const char* path) {
  return Guard(tracker, "optix_tracker_save_points", [&] {
    Require(tracker != nullptr, "tracker handle is NULL");
    Require(path != nullptr, "path is NULL");
    std::string error;
    if (!tracker->tracker->SavePoints(path, &error)) throw CError{OPTIX_ERROR_FILE, error};
    return OPTIX_OK;
  });
}

const char* optix_tracker_last_error(const optix_tracker* tracker) {
  if (tracker == nullptr) return "";
  try {
    std::lock_guard<std::mutex> lock(tracker->error_mutex);
    const auto it = tracker->last_error.find(std::this_thread::get_id());
    return it == tracker->last_error.end() ? "" : it->second.c_str();
  } catch (...) {
    return "";
  }
}

}  // extern "C"
