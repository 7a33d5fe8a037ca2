// SOURCE string -> FrameSource (capture.hpp).
#include "optix/capture.hpp"

#include "optix/frame_mailbox.hpp"

#include <algorithm>
#include <cctype>
#include <filesystem>
#include <iterator>
#include <system_error>
#include <utility>

namespace optix {
namespace {

bool AllDigits(const std::string& s) {
  if (s.empty() || s.size() > 6) return false;
  for (char c : s) {
    if (!std::isdigit(static_cast<unsigned char>(c))) return false;
  }
  return true;
}

bool StartsWith(const std::string& s, const std::string& prefix) { return s.compare(0, prefix.size(), prefix) == 0; }

}  // namespace

const char* SourceKindName(SourceKind kind) {
  switch (kind) {
    case SourceKind::kVideoFile: return "video file";
    case SourceKind::kImagePattern: return "image sequence";
    case SourceKind::kImageDirectory: return "image directory";
    case SourceKind::kV4l2: return "v4l2 camera";
    case SourceKind::kAravis: return "aravis camera";
  }
  return "unknown";
}

bool CaptureOptions::IsValid(std::string* error) const {
  auto fail = [error](const std::string& message) {
    if (error) *error = message;
    return false;
  };
  if (!(fps >= 0.0) || fps > 10000.0) return fail("fps must be in [0, 10000], got " + std::to_string(fps));
  if (!(exposure_us >= 0.0)) return fail("exposure_us must be >= 0, got " + std::to_string(exposure_us));
  if (width < 0 || height < 0) return fail("width and height must be >= 0");
  if (v4l2_buffer_count < 1 || v4l2_buffer_count > 32) return fail("v4l2_buffer_count must be in [1, 32]");
  if (aravis_buffer_count < 1 || aravis_buffer_count > 64) return fail("aravis_buffer_count must be in [1, 64]");
  if (timeout_ms <= 0) return fail("timeout_ms must be > 0, got " + std::to_string(timeout_ms));
  if (!(max_value_16bit >= 0.0) || max_value_16bit > 65535.0) return fail("max_value_16bit must be in [0, 65535]");
  if (!aravis_pixel_format.empty()) {
    static const char* const kFormats[] = {"Mono8",    "Mono12",   "Mono16",   "RGB8",    "BGR8",
                                           "BayerRG8", "BayerGR8", "BayerGB8", "BayerBG8"};
    if (std::find(std::begin(kFormats), std::end(kFormats), aravis_pixel_format) == std::end(kFormats)) {
      return fail("pixel format '" + aravis_pixel_format +
                  "' is not supported (Mono8, Mono12, Mono16, RGB8, BGR8, BayerRG8, BayerGR8, BayerGB8, BayerBG8)");
    }
  }
  return true;
}

bool ParseSourceSpec(const std::string& source, SourceSpec* spec, std::string* error) {
  auto fail = [&](const std::string& reason) {
    if (error) *error = source + ": " + reason;
    return false;
  };
  if (source.empty()) {
    if (error) *error = "empty input source";
    return false;
  }
  SourceSpec parsed;
  if (StartsWith(source, "v4l2:")) {
    const std::string number = source.substr(5);
    if (!AllDigits(number)) return fail("expected v4l2:N with a device number N");
    parsed.kind = SourceKind::kV4l2;
    parsed.v4l2_index = std::stoi(number);
    parsed.location = "/dev/video" + number;
  } else if (StartsWith(source, "/dev/video") && AllDigits(source.substr(10))) {
    parsed.kind = SourceKind::kV4l2;
    parsed.v4l2_index = std::stoi(source.substr(10));
    parsed.location = source;
  } else if (StartsWith(source, "aravis:")) {
    parsed.kind = SourceKind::kAravis;
    parsed.location = source.substr(7);
  } else if (source.find('%') != std::string::npos) {
    parsed.kind = SourceKind::kImagePattern;
    parsed.location = source;
    const std::filesystem::path dir = std::filesystem::path(source).parent_path();
    std::error_code ec;
    if (!dir.empty() && !std::filesystem::is_directory(dir, ec)) {
      return fail("directory " + dir.string() + " of the image pattern does not exist");
    }
  } else {
    std::error_code ec;
    const auto status = std::filesystem::status(source, ec);
    if (!std::filesystem::exists(status)) return fail("no such file or directory");
    parsed.location = source;
    parsed.kind = std::filesystem::is_directory(status) ? SourceKind::kImageDirectory : SourceKind::kVideoFile;
  }
  *spec = parsed;
  return true;
}

std::unique_ptr<FrameSource> MakeFrameSource(const std::string& source, const CaptureOptions& options,
                                             std::string* error) {
  std::string reason;
  if (!options.IsValid(&reason)) {
    if (error) *error = "capture options: " + reason;
    return nullptr;
  }
  SourceSpec spec;
  if (!ParseSourceSpec(source, &spec, error)) return nullptr;
  std::unique_ptr<FrameSource> made;
  switch (spec.kind) {
    case SourceKind::kVideoFile: made = std::make_unique<VideoFileSource>(spec.location, options); break;
    case SourceKind::kImagePattern:
    case SourceKind::kImageDirectory: made = std::make_unique<ImageSequenceSource>(spec, options); break;
    case SourceKind::kV4l2: made = std::make_unique<V4l2Source>(spec.v4l2_index, options); break;
    case SourceKind::kAravis:
      if (!AravisSupported()) {
        if (error) *error = source + ": this build has no Aravis support (configure with -DOPTIX_WITH_ARAVIS=ON)";
        return nullptr;
      }
      made = std::make_unique<AravisSource>(spec.location, options);
      break;
  }
  if (made->is_live() && options.latest_frame) {
    LatestFrameSourceOptions live;
    live.next_timeout_ms = options.timeout_ms;
    made = std::make_unique<LatestFrameSource>(std::move(made), live);
  }
  return made;
}

std::unique_ptr<FrameSource> OpenFrameSource(const std::string& source, const CaptureOptions& options,
                                             std::string* error) {
  std::unique_ptr<FrameSource> made = MakeFrameSource(source, options, error);
  if (!made) return nullptr;
  if (!made->Open(error)) return nullptr;
  return made;
}

}  // namespace optix
