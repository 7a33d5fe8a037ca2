// Offline sources: video files and image sequences (capture.hpp).
#include "optix/capture.hpp"
#include "optix/image_file.hpp"

#include <opencv2/imgcodecs.hpp>
#include <opencv2/videoio.hpp>

#include <dlfcn.h>

#include <algorithm>
#include <cctype>
#include <cmath>
#include <cstdarg>
#include <cstdio>
#include <cstring>
#include <filesystem>
#include <mutex>
#include <system_error>

namespace optix {
namespace {

constexpr double kDefaultFps = 30.0;

TimestampNs IndexToNs(std::int64_t index, double fps) {
  return static_cast<TimestampNs>(std::llround(static_cast<double>(index) * 1e9 / fps));
}

std::string FormatPattern(const std::string& pattern, long index) {
  const int size = std::snprintf(nullptr, 0, pattern.c_str(), index);
  if (size < 0) return std::string();
  std::string out(static_cast<std::size_t>(size) + 1, '\0');
  std::snprintf(out.data(), out.size(), pattern.c_str(), index);
  out.resize(static_cast<std::size_t>(size));
  return out;
}

// A printf pattern with exactly one integer conversion (%d, %06d, %5i, %u) and no other conversions.
bool IsIntegerPattern(const std::string& pattern) {
  int conversions = 0;
  for (std::size_t i = 0; i < pattern.size(); ++i) {
    if (pattern[i] != '%') continue;
    if (i + 1 < pattern.size() && pattern[i + 1] == '%') {
      ++i;
      continue;
    }
    std::size_t j = i + 1;
    while (j < pattern.size() && std::isdigit(static_cast<unsigned char>(pattern[j]))) ++j;
    if (j < pattern.size() && pattern[j] == 'l') ++j;
    if (j >= pattern.size() || (pattern[j] != 'd' && pattern[j] != 'i' && pattern[j] != 'u')) return false;
    ++conversions;
    i = j;
  }
  return conversions == 1;
}

// Normalises "%06d" to "%06ld" so the long argument matches.
std::string ToLongPattern(const std::string& pattern) {
  std::string out;
  for (std::size_t i = 0; i < pattern.size(); ++i) {
    out += pattern[i];
    if (pattern[i] != '%') continue;
    if (i + 1 < pattern.size() && pattern[i + 1] == '%') {
      out += pattern[++i];
      continue;
    }
    std::size_t j = i + 1;
    while (j < pattern.size() && std::isdigit(static_cast<unsigned char>(pattern[j]))) out += pattern[j++];
    if (j < pattern.size() && pattern[j] == 'l') ++j;
    out += 'l';
    out += pattern[j];
    i = j;
  }
  return out;
}

bool IsImageExtension(std::string ext) {
  for (char& c : ext) c = static_cast<char>(std::tolower(static_cast<unsigned char>(c)));
  static const char* kExtensions[] = {".png", ".jpg", ".jpeg", ".tif", ".tiff", ".bmp", ".pgm", ".ppm"};
  return std::any_of(std::begin(kExtensions), std::end(kExtensions), [&ext](const char* e) { return ext == e; });
}

bool FileExists(const std::string& path) {
  std::error_code ec;
  return std::filesystem::is_regular_file(path, ec);
}

// FFmpeg's own log lines (e.g. "moov atom not found" for a truncated MP4, decoder complaints about damaged
// packets) would reach stderr before, or instead of, our one-line error. The FFmpeg that OpenCV's videoio links
// against is already loaded in the process: its log callback is replaced, once and process-wide, by one that
// prints nothing and keeps the calling thread's last error-level message for our error text. It is looked up
// with dlsym, so OPTIX needs no FFmpeg headers or link dependency; without FFmpeg in the process nothing changes.
// (OPENCV_FFMPEG_DEBUG / OPENCV_FFMPEG_LOGLEVEL, set by a user debugging, make OpenCV install its own again.)
constexpr int kAvLogError = 16;  // AV_LOG_ERROR: this level and the more severe ones (smaller) are kept
thread_local std::string t_last_ffmpeg_error;

void OptixFfmpegLogCallback(void*, int level, const char* format, va_list args) {
  if (level > kAvLogError || format == nullptr) return;
  char line[256];
  std::vsnprintf(line, sizeof line, format, args);
  std::string text(line);
  while (!text.empty() && std::isspace(static_cast<unsigned char>(text.back()))) text.pop_back();
  if (!text.empty()) t_last_ffmpeg_error = text;
}

void RouteFfmpegLog() {
  static std::once_flag once;
  std::call_once(once, [] {
    using LogCallback = void (*)(void*, int, const char*, va_list);
    using SetLogCallback = void (*)(LogCallback);
    void* symbol = dlsym(RTLD_DEFAULT, "av_log_set_callback");
    if (symbol == nullptr) return;
    SetLogCallback set_callback = nullptr;
    std::memcpy(&set_callback, &symbol, sizeof set_callback);
    set_callback(&OptixFfmpegLogCallback);
  });
}

}  // namespace

// ---- VideoFileSource ----

struct VideoFileSource::Impl {
  cv::VideoCapture capture;
  cv::Mat decoded;
};

VideoFileSource::VideoFileSource(std::string path, const CaptureOptions& options)
    : impl_(std::make_unique<Impl>()), path_(std::move(path)), options_(options) {}

VideoFileSource::~VideoFileSource() = default;

bool VideoFileSource::Open(std::string* error) {
  if (!FileExists(path_)) {
    if (error) *error = path_ + ": no such file";
    return false;
  }
  // FFmpeg only: the other backends OpenCV would try for a file (GStreamer, the image-sequence reader) read no
  // format FFmpeg cannot, and log their failed attempts on stderr.
  RouteFfmpegLog();
  t_last_ffmpeg_error.clear();
  if (!impl_->capture.open(path_, cv::CAP_FFMPEG)) {
    if (error) {
      *error = path_ + ": cannot open as a video (" +
               (t_last_ffmpeg_error.empty() ? std::string("unknown format or corrupt file")
                                            : "corrupt or truncated file: FFmpeg: " + t_last_ffmpeg_error) +
               ")";
    }
    return false;
  }
  const double file_fps = impl_->capture.get(cv::CAP_PROP_FPS);
  fps_ = options_.fps > 0.0 ? options_.fps : (file_fps > 0.0 && file_fps < 10000.0 ? file_fps : kDefaultFps);
  const double count = impl_->capture.get(cv::CAP_PROP_FRAME_COUNT);
  frame_count_ = count > 0.0 ? static_cast<std::int64_t>(count) : -1;
  next_index_ = 0;
  return true;
}

FrameStatus VideoFileSource::Next(Frame* frame, std::string* error) {
  if (!impl_->capture.isOpened()) {
    if (error) *error = path_ + ": not open";
    return FrameStatus::kError;
  }
  t_last_ffmpeg_error.clear();
  if (!impl_->capture.read(impl_->decoded) || impl_->decoded.empty()) {
    // More than one frame short of the count in the container's header (a count estimated from the duration may
    // be off by one): the file was cut or its data is damaged; the frames before it were delivered.
    if (frame_count_ > 0 && next_index_ + 1 < frame_count_) {
      if (error) {
        *error = path_ + ": video ends after " + std::to_string(next_index_) + " of the " +
                 std::to_string(frame_count_) + " frames its header declares (truncated or damaged file" +
                 (t_last_ffmpeg_error.empty() ? std::string() : "; FFmpeg: " + t_last_ffmpeg_error) + ")";
      }
      return FrameStatus::kError;
    }
    if (error) *error = path_ + ": end of video after " + std::to_string(next_index_) + " frames";
    return FrameStatus::kEndOfStream;
  }
  std::string reason;
  cv::Mat grey;
  if (!ConvertToGrey8(impl_->decoded, &grey, &reason, options_.max_value_16bit)) {
    if (error) *error = path_ + ": frame " + std::to_string(next_index_) + ": " + reason;
    return FrameStatus::kError;
  }
  // The decoder reuses its buffer: hand out pixels nobody else writes to.
  frame->grey = grey.data == impl_->decoded.data ? grey.clone() : grey;
  frame->index = next_index_;
  frame->t_ns = IndexToNs(next_index_, fps_);
  frame->arrival_ns = SteadyNowNs();
  ++next_index_;
  return FrameStatus::kOk;
}

// ---- ImageSequenceSource ----

ImageSequenceSource::ImageSequenceSource(const SourceSpec& spec, const CaptureOptions& options)
    : spec_(spec), options_(options) {}

std::string ImageSequenceSource::description() const {
  return std::string(SourceKindName(spec_.kind)) + " " + spec_.location;
}

bool ImageSequenceSource::Open(std::string* error) {
  files_.clear();
  next_ = 0;
  fps_ = options_.fps > 0.0 ? options_.fps : kDefaultFps;
  if (spec_.kind == SourceKind::kImagePattern) {
    if (!IsIntegerPattern(spec_.location)) {
      if (error) *error = spec_.location + ": image pattern needs exactly one integer conversion such as %06d";
      return false;
    }
    const std::string pattern = ToLongPattern(spec_.location);
    long first = -1;
    for (long start : {0L, 1L}) {
      if (FileExists(FormatPattern(pattern, start))) {
        first = start;
        break;
      }
    }
    if (first < 0) {
      if (error) *error = spec_.location + ": no image for index 0 or 1 (" + FormatPattern(pattern, 0) + ")";
      return false;
    }
    for (long i = first;; ++i) {
      std::string path = FormatPattern(pattern, i);
      if (!FileExists(path)) break;
      files_.push_back(std::move(path));
    }
  } else {
    std::error_code ec;
    std::filesystem::directory_iterator it(spec_.location, ec);
    if (ec) {
      if (error) *error = spec_.location + ": cannot list directory: " + ec.message();
      return false;
    }
    for (const auto& entry : it) {
      if (entry.is_regular_file(ec) && IsImageExtension(entry.path().extension().string())) {
        files_.push_back(entry.path().string());
      }
    }
    std::sort(files_.begin(), files_.end());
    if (files_.empty()) {
      if (error) *error = spec_.location + ": directory holds no images (.png .jpg .jpeg .tif .tiff .bmp .pgm .ppm)";
      return false;
    }
  }
  return true;
}

FrameStatus ImageSequenceSource::Next(Frame* frame, std::string* error) {
  if (next_ >= files_.size()) {
    if (error) *error = description() + ": end of sequence after " + std::to_string(files_.size()) + " images";
    return FrameStatus::kEndOfStream;
  }
  const std::string& path = files_[next_];
  // ReadImageFile, not cv::imread: a truncated PNG gives one message, without libpng's own stderr line.
  const cv::Mat image = ReadImageFile(path, cv::IMREAD_UNCHANGED, error);
  if (image.empty()) return FrameStatus::kError;
  std::string reason;
  if (!ConvertToGrey8(image, &frame->grey, &reason, options_.max_value_16bit)) {
    if (error) *error = path + ": " + reason;
    return FrameStatus::kError;
  }
  frame->index = static_cast<std::int64_t>(next_);
  frame->t_ns = IndexToNs(frame->index, fps_);
  frame->arrival_ns = SteadyNowNs();
  ++next_;
  return FrameStatus::kOk;
}

}  // namespace optix
