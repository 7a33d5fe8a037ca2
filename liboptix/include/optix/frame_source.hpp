// FrameSource: where frames come from. The tools' file, image-sequence, V4L2 and Aravis sources implement it
// (optix/capture.hpp, library optix_capture); vendors implement it for their own capture hardware and hand the
// frames to optix::Tracker (tracker.hpp).
//
// A source is either offline (a file: every frame is delivered, in order, as fast as the consumer takes them) or
// live (a camera: frames arrive on the camera's clock; LatestFrameSource in frame_mailbox.hpp adds a capture
// thread and a latest-frame policy so the tracker always takes the newest frame, thesis section 2.2.4.5).
// Expected failures (end of stream, camera timeout, unreadable file) are results with a message, not exceptions.
#pragma once

#include "optix/types.hpp"

#include <opencv2/core.hpp>

#include <cstdint>
#include <string>

namespace optix {

/// One camera image as the tracker consumes it.
struct Frame {
  /// 8-bit grey image (CV_8UC1), the calibrated image size. Owns or shares its pixels (cv::Mat semantics); a
  /// source never writes into a Mat it has already handed out.
  cv::Mat grey;
  /// Capture time, ns. Files: index / fps (or the file's own timestamps). Live sources: the camera or host
  /// monotonic clock; only differences are meaningful.
  TimestampNs t_ns = 0;
  /// 0-based index of the frame in the source's stream, counting frames the latest-frame policy dropped.
  std::int64_t index = -1;
  /// Host steady-clock time (ns, std::chrono::steady_clock) when the frame reached the host; 0 when unknown.
  /// Used for the latency from frame arrival to pose.
  TimestampNs arrival_ns = 0;
};

/// Outcome of FrameSource::Next.
enum class FrameStatus {
  kOk,           ///< *frame holds a new frame
  kEndOfStream,  ///< no more frames (end of file, or the source was interrupted / closed)
  kTimeout,      ///< a live source delivered nothing within its timeout; calling Next again may succeed
  kError,        ///< the source failed (unreadable file, camera gone); the message says why
};

/// Human-readable name of a FrameStatus ("ok", "end_of_stream", "timeout", "error").
const char* ToString(FrameStatus status);

/// Abstract frame source. Not thread-safe unless an implementation says otherwise, except Interrupt(), which
/// may be called from any thread to end a blocking Next().
class FrameSource {
 public:
  virtual ~FrameSource() = default;

  /// Opens the source (file, device). Returns false and a one-line reason in *error (naming the file or
  /// device) when it cannot. Must be called once before Next().
  virtual bool Open(std::string* error) = 0;
  /// Blocks until the next frame is available and writes it to *frame. On anything but kOk, *error (when not
  /// null) receives a one-line message and *frame is left unchanged.
  virtual FrameStatus Next(Frame* frame, std::string* error) = 0;
  /// True for cameras (frames arrive on their own clock and may be dropped); false for files.
  virtual bool is_live() const = 0;
  /// Short description for messages, e.g. "video file run.mp4" or "aravis camera Fake_1".
  virtual std::string description() const = 0;

  /// Total number of frames when known in advance (files), otherwise -1. For progress reports only.
  virtual std::int64_t frame_count() const { return -1; }
  /// Nominal frame rate in frames per second, 0 when unknown.
  virtual double nominal_fps() const { return 0.0; }
  /// Makes a blocked or future Next() return kEndOfStream soon. Thread-safe. Default: no effect.
  virtual void Interrupt() {}
  /// Frames the source received but never delivered (latest-frame policy); 0 for offline sources.
  virtual std::int64_t frames_dropped() const { return 0; }
};

/// Converts any 8- or 16-bit, 1-, 3- or 4-channel image (grey, BGR, BGRA) to 8-bit grey. 16-bit input is
/// scaled by 1/256 (the high byte), unless max_value_16bit > 0, in which case by 255 / max_value_16bit (e.g.
/// 4095 for 12-bit data in 16-bit words). Returns false with a reason for other depths or channel counts.
/// Never copies when the input is already CV_8UC1 (the result shares its pixels).
bool ConvertToGrey8(const cv::Mat& image, cv::Mat* grey, std::string* error, double max_value_16bit = 0.0);

/// Nanoseconds of std::chrono::steady_clock, the clock of Frame::arrival_ns.
TimestampNs SteadyNowNs();

}  // namespace optix
