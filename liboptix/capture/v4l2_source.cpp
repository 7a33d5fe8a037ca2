// V4L2 camera through OpenCV's CAP_V4L2 backend (capture.hpp).
#include "optix/capture.hpp"

#include <opencv2/videoio.hpp>

#include <atomic>

namespace optix {

struct V4l2Source::Impl {
  cv::VideoCapture capture;
  cv::Mat decoded;
  std::atomic<bool> interrupted{false};
};

V4l2Source::V4l2Source(int device_index, const CaptureOptions& options)
    : impl_(std::make_unique<Impl>()), device_index_(device_index), options_(options) {}

V4l2Source::~V4l2Source() = default;

bool V4l2Source::Open(std::string* error) {
  const std::string device = "/dev/video" + std::to_string(device_index_);
  // Size, rate and buffer count are requested before the stream starts (the first read).
  const std::vector<int> params = {cv::CAP_PROP_OPEN_TIMEOUT_MSEC, options_.timeout_ms,
                                   cv::CAP_PROP_READ_TIMEOUT_MSEC, options_.timeout_ms};
  if (!impl_->capture.open(device_index_, cv::CAP_V4L2, params) && !impl_->capture.open(device_index_, cv::CAP_V4L2)) {
    if (error) *error = device + ": cannot open V4L2 camera (missing device, busy, or no permission)";
    return false;
  }
  impl_->capture.set(cv::CAP_PROP_BUFFERSIZE, options_.v4l2_buffer_count);
  if (options_.width > 0) impl_->capture.set(cv::CAP_PROP_FRAME_WIDTH, options_.width);
  if (options_.height > 0) impl_->capture.set(cv::CAP_PROP_FRAME_HEIGHT, options_.height);
  if (options_.fps > 0.0) impl_->capture.set(cv::CAP_PROP_FPS, options_.fps);
  if (options_.exposure_us > 0.0) {
    impl_->capture.set(cv::CAP_PROP_AUTO_EXPOSURE, 1);                     // V4L2 manual mode
    impl_->capture.set(cv::CAP_PROP_EXPOSURE, options_.exposure_us / 100.0);  // V4L2 unit: 100 us
  }
  if (options_.gain_db >= 0.0) impl_->capture.set(cv::CAP_PROP_GAIN, options_.gain_db);
  fps_ = impl_->capture.get(cv::CAP_PROP_FPS);
  next_index_ = 0;
  return true;
}

FrameStatus V4l2Source::Next(Frame* frame, std::string* error) {
  const std::string device = "/dev/video" + std::to_string(device_index_);
  if (impl_->interrupted.load()) {
    if (error) *error = device + ": stopped";
    return FrameStatus::kEndOfStream;
  }
  if (!impl_->capture.isOpened()) {
    if (error) *error = device + ": not open";
    return FrameStatus::kError;
  }
  if (!impl_->capture.read(impl_->decoded) || impl_->decoded.empty()) {
    if (impl_->interrupted.load()) {
      if (error) *error = device + ": stopped";
      return FrameStatus::kEndOfStream;
    }
    if (error) *error = device + ": camera delivered no frame (disconnected or timed out)";
    return FrameStatus::kError;
  }
  const TimestampNs now = SteadyNowNs();
  std::string reason;
  cv::Mat grey;
  if (!ConvertToGrey8(impl_->decoded, &grey, &reason, options_.max_value_16bit)) {
    if (error) *error = device + ": " + reason;
    return FrameStatus::kError;
  }
  frame->grey = grey.data == impl_->decoded.data ? grey.clone() : grey;
  frame->index = next_index_++;
  frame->t_ns = now;
  frame->arrival_ns = now;
  return FrameStatus::kOk;
}

void V4l2Source::Interrupt() { impl_->interrupted.store(true); }

}  // namespace optix
