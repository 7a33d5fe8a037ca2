// Frame sources shipped with OPTIX (library optix_capture): video files, image sequences, V4L2 cameras and
// GenICam cameras through Aravis (USB3 Vision, GigE Vision), and a factory that picks one from a SOURCE string:
//
//   run.mp4, run.avi, ...        video file (OpenCV videoio)             offline: every frame, in order
//   frames/frame_%06d.png        image sequence, printf pattern          offline
//   frames/                      directory of images, sorted by name     offline
//   v4l2:N  or  /dev/videoN      V4L2 camera N (OpenCV CAP_V4L2)         live: latest-frame policy
//   aravis:  or  aravis:DEVICE   first / named GenICam camera (Aravis)   live: latest-frame policy
//
// Every source delivers 8-bit grey frames: colour is converted to grey, 16-bit data scaled to 8 bits; other
// formats are refused with a message. Nothing here prints; failures come back as messages.
#pragma once

#include "optix/frame_source.hpp"

#include <opencv2/core.hpp>

#include <cstdint>
#include <functional>
#include <memory>
#include <string>
#include <vector>

namespace optix {

enum class SourceKind { kVideoFile, kImagePattern, kImageDirectory, kV4l2, kAravis };

/// "video file", "image sequence", "image directory", "v4l2 camera", "aravis camera".
const char* SourceKindName(SourceKind kind);

/// A SOURCE string, classified.
struct SourceSpec {
  SourceKind kind = SourceKind::kVideoFile;
  /// Path, pattern or directory for files; device id for Aravis (empty: first camera).
  std::string location;
  /// V4L2 device number.
  int v4l2_index = -1;
};

/// Classifies a SOURCE string (see the file comment). Checks only the syntax and, for paths, that the file or
/// directory exists. Returns false with a one-line reason naming the source otherwise.
bool ParseSourceSpec(const std::string& source, SourceSpec* spec, std::string* error);

struct CaptureOptions {
  /// Files: frame rate used for timestamps (t = index / fps); 0 takes the video's own rate (30 when the file has
  /// none, and for image sequences). Cameras: requested frame rate, 0 leaves the camera's setting.
  double fps = 0.0;
  /// Cameras: exposure time, microseconds; 0 leaves the camera's setting (Aravis: auto exposure is switched off
  /// when a value is given).
  double exposure_us = 0.0;
  /// Cameras: analogue gain, dB; negative leaves the camera's setting.
  double gain_db = -1.0;
  /// Cameras: requested image size, px; 0 leaves the camera's setting.
  int width = 0;
  int height = 0;
  /// V4L2: driver buffer count; small (1-2) keeps latency low.
  int v4l2_buffer_count = 2;
  /// Aravis: stream buffers queued to the driver.
  int aravis_buffer_count = 4;
  /// Aravis: GenICam pixel format to request (Mono8, Mono12, Mono16, RGB8, BGR8, BayerRG8, BayerGR8, BayerGB8,
  /// BayerBG8; colour and Bayer data are converted to grey). Empty: Mono8, else Mono16, else Mono12. Open fails,
  /// naming the format, when the camera does not offer it; frames in any other format are refused.
  std::string aravis_pixel_format;
  /// Cameras: longest wait for one frame before Next() reports a timeout, ms.
  int timeout_ms = 2000;
  /// Wrap live sources in LatestFrameSource (capture thread + single-slot mailbox). Off: the caller reads the
  /// camera on its own thread and gets every frame the driver still holds.
  bool latest_frame = true;
  /// 16-bit input: the value mapped to 255 (e.g. 4095 for 12-bit data); 0 takes the high byte.
  double max_value_16bit = 0.0;
  /// Test hook for Aravis's in-process "Fake" camera (device ids Fake_*): when set, it fills each fake frame
  /// (a CV_8UC1 Mat over the camera's buffer; the int64 is the frame counter). Ignored for real cameras.
  std::function<void(cv::Mat& image, std::int64_t frame_id)> aravis_fake_fill;

  bool IsValid(std::string* error) const;
};

/// Creates the source for a SOURCE string without opening it. Returns null with a reason naming the source when
/// the string is invalid, the path does not exist, or the kind is not built in (Aravis without OPTIX_WITH_ARAVIS).
std::unique_ptr<FrameSource> MakeFrameSource(const std::string& source, const CaptureOptions& options,
                                             std::string* error);

/// MakeFrameSource + Open. Returns null with the reason when either fails.
std::unique_ptr<FrameSource> OpenFrameSource(const std::string& source, const CaptureOptions& options,
                                             std::string* error);

/// Video file through OpenCV videoio, FFmpeg backend only (no GStreamer or image-sequence fallback). Offline.
/// Opening one routes FFmpeg's log output (process-wide, once) away from stderr: an FFmpeg error seen while
/// opening is named in Open's error instead ("cannot open as a video (corrupt or truncated file: FFmpeg: ...)").
/// A video that ends more than one frame before the count its header declares (cut or damaged) gives kError
/// ("video ends after N of the M frames its header declares") after the frames before the damage.
class VideoFileSource : public FrameSource {
 public:
  VideoFileSource(std::string path, const CaptureOptions& options);
  ~VideoFileSource() override;
  bool Open(std::string* error) override;
  FrameStatus Next(Frame* frame, std::string* error) override;
  bool is_live() const override { return false; }
  std::string description() const override { return "video file " + path_; }
  std::int64_t frame_count() const override { return frame_count_; }
  double nominal_fps() const override { return fps_; }

 private:
  struct Impl;
  std::unique_ptr<Impl> impl_;
  std::string path_;
  CaptureOptions options_;
  std::int64_t frame_count_ = -1;
  std::int64_t next_index_ = 0;
  double fps_ = 0.0;
};

/// Image files read one by one: from a printf pattern (frame_%06d.png; the first index is 0 or 1, whichever
/// exists, and the sequence ends at the first missing number) or a directory (all .png .jpg .jpeg .tif .tiff
/// .bmp .pgm .ppm files, sorted by name). Offline.
class ImageSequenceSource : public FrameSource {
 public:
  /// From a pattern or directory (kind kImagePattern or kImageDirectory).
  ImageSequenceSource(const SourceSpec& spec, const CaptureOptions& options);
  bool Open(std::string* error) override;
  FrameStatus Next(Frame* frame, std::string* error) override;
  bool is_live() const override { return false; }
  std::string description() const override;
  std::int64_t frame_count() const override { return static_cast<std::int64_t>(files_.size()); }
  double nominal_fps() const override { return fps_; }
  /// The files, in delivery order (after Open).
  const std::vector<std::string>& files() const { return files_; }

 private:
  SourceSpec spec_;
  CaptureOptions options_;
  std::vector<std::string> files_;
  std::size_t next_ = 0;
  double fps_ = 30.0;
};

/// V4L2 camera through OpenCV's CAP_V4L2 backend with a small driver buffer count. Live, blocking: wrap in
/// LatestFrameSource (OpenFrameSource does) for the latest-frame policy. t_ns is the host steady clock at arrival.
class V4l2Source : public FrameSource {
 public:
  V4l2Source(int device_index, const CaptureOptions& options);
  ~V4l2Source() override;
  bool Open(std::string* error) override;
  FrameStatus Next(Frame* frame, std::string* error) override;
  bool is_live() const override { return true; }
  std::string description() const override { return "v4l2 camera /dev/video" + std::to_string(device_index_); }
  double nominal_fps() const override { return fps_; }
  void Interrupt() override;

 private:
  struct Impl;
  std::unique_ptr<Impl> impl_;
  int device_index_;
  CaptureOptions options_;
  std::int64_t next_index_ = 0;
  double fps_ = 0.0;
};

/// True when optix_capture was built with the Aravis source.
bool AravisSupported();

/// Enables Aravis's in-process fake camera interface (devices "Fake_1", ...), for tests and demos. Returns false
/// when Aravis is not built in.
bool EnableAravisFakeInterface();

/// GenICam camera through the Aravis C API (USB3 Vision or GigE Vision). Sets Mono8 (falls back to Mono16 /
/// Mono12 scaled to 8 bits when the camera lacks it) or CaptureOptions::aravis_pixel_format, and exposure, gain,
/// frame rate and size when requested. t_ns is the camera's timestamp when it has one, otherwise host arrival.
/// Live, blocking: wrap in LatestFrameSource (OpenFrameSource does). Not available without OPTIX_WITH_ARAVIS
/// (Open fails with a message).
///
/// Disconnects: when the device reports it lost control of the camera (GigE Vision heartbeat, a few seconds after
/// the camera went silent), Next() returns kError "camera disconnected (control lost)". The source cannot be
/// reopened; a caller that wants to reconnect destroys it and opens a new one (optix-track does, with backoff).
class AravisSource : public FrameSource {
 public:
  /// device_id empty: the first camera found.
  AravisSource(std::string device_id, const CaptureOptions& options);
  ~AravisSource() override;
  AravisSource(const AravisSource&) = delete;
  AravisSource& operator=(const AravisSource&) = delete;
  bool Open(std::string* error) override;
  FrameStatus Next(Frame* frame, std::string* error) override;
  bool is_live() const override { return true; }
  std::string description() const override;
  double nominal_fps() const override;
  void Interrupt() override;

 private:
  struct Impl;
  std::unique_ptr<Impl> impl_;
};

}  // namespace optix
