#include "optix/frame_source.hpp"

#include <opencv2/imgproc.hpp>

#include <chrono>

namespace optix {

const char* ToString(FrameStatus status) {
  switch (status) {
    case FrameStatus::kOk: return "ok";
    case FrameStatus::kEndOfStream: return "end_of_stream";
    case FrameStatus::kTimeout: return "timeout";
    case FrameStatus::kError: return "error";
  }
  return "unknown";
}

bool ConvertToGrey8(const cv::Mat& image, cv::Mat* grey, std::string* error, double max_value_16bit) {
  auto fail = [error](const std::string& message) {
    if (error) *error = message;
    return false;
  };
  if (image.empty()) return fail("empty image");
  const int depth = image.depth();
  const int channels = image.channels();
  if (depth != CV_8U && depth != CV_16U) {
    return fail("unsupported pixel depth (only 8-bit and 16-bit unsigned images are accepted)");
  }
  if (channels != 1 && channels != 3 && channels != 4) {
    return fail("unsupported channel count " + std::to_string(channels) + " (expected 1, 3 or 4)");
  }
  cv::Mat eight = image;
  if (depth == CV_16U) {
    const double scale = max_value_16bit > 0.0 ? 255.0 / max_value_16bit : 1.0 / 256.0;
    image.convertTo(eight, CV_MAKETYPE(CV_8U, channels), scale);  // saturates above max_value_16bit
  }
  if (channels == 1) {
    *grey = eight;
  } else if (channels == 3) {
    cv::cvtColor(eight, *grey, cv::COLOR_BGR2GRAY);
  } else {
    cv::cvtColor(eight, *grey, cv::COLOR_BGRA2GRAY);
  }
  return true;
}

TimestampNs SteadyNowNs() {
  return std::chrono::duration_cast<std::chrono::nanoseconds>(std::chrono::steady_clock::now().time_since_epoch())
      .count();
}

}  // namespace optix
