// GenICam camera through the Aravis C API (capture.hpp). Aravis stays private to this file.
#include "optix/capture.hpp"

#include <opencv2/imgproc.hpp>

#include <atomic>
#include <cstdio>
#include <mutex>
#include <string>
#include <vector>

#ifdef OPTIX_WITH_ARAVIS
#include <arv.h>
#endif

namespace optix {

#ifdef OPTIX_WITH_ARAVIS

namespace {

std::string TakeError(GError** error) {
  std::string message = (error && *error && (*error)->message) ? (*error)->message : "unknown Aravis error";
  if (error) g_clear_error(error);
  return message;
}

std::once_flag g_fake_once;

const char* const kSupportedFormats = "Mono8, Mono12, Mono16, RGB8, BGR8, BayerRG8, BayerGR8, BayerGB8, BayerBG8";

// How a GenICam pixel format is read: the OpenCV type of the buffer and the cvtColor code to grey (-1: the
// buffer is grey already, ConvertToGrey8 scales 16-bit data). cv_type -1: not supported.
struct PixelLayout {
  int cv_type = -1;
  int to_grey = -1;
};

PixelLayout LayoutOf(ArvPixelFormat format) {
  // OpenCV names a Bayer pattern by the second row's first two pixels, GenICam by the first row's: GenICam
  // BayerRG8 is OpenCV's BayerBG.
  switch (format) {
    case ARV_PIXEL_FORMAT_MONO_8: return {CV_8UC1, -1};
    case ARV_PIXEL_FORMAT_MONO_12:
    case ARV_PIXEL_FORMAT_MONO_16: return {CV_16UC1, -1};
    case ARV_PIXEL_FORMAT_RGB_8_PACKED: return {CV_8UC3, cv::COLOR_RGB2GRAY};
    case ARV_PIXEL_FORMAT_BGR_8_PACKED: return {CV_8UC3, cv::COLOR_BGR2GRAY};
    case ARV_PIXEL_FORMAT_BAYER_RG_8: return {CV_8UC1, cv::COLOR_BayerBG2GRAY};
    case ARV_PIXEL_FORMAT_BAYER_GR_8: return {CV_8UC1, cv::COLOR_BayerGB2GRAY};
    case ARV_PIXEL_FORMAT_BAYER_GB_8: return {CV_8UC1, cv::COLOR_BayerGR2GRAY};
    case ARV_PIXEL_FORMAT_BAYER_BG_8: return {CV_8UC1, cv::COLOR_BayerRG2GRAY};
    default: return {};
  }
}

}  // namespace

bool AravisSupported() { return true; }

bool EnableAravisFakeInterface() {
  std::call_once(g_fake_once, [] { arv_enable_interface("Fake"); });
  return true;
}

struct AravisSource::Impl {
  std::string device_id;
  CaptureOptions options;
  ArvCamera* camera = nullptr;
  ArvStream* stream = nullptr;
  std::atomic<bool> interrupted{false};
  std::int64_t next_index = 0;
  double fps = 0.0;
  std::string pixel_format;  // GenICam name of the format set on the camera
  std::string opened_id;
  guint payload = 0;
  // Aravis 0.8 leaves a buffer's received size at 0 when a custom fake-camera fill pattern wrote it; the whole
  // allocated payload is valid then.
  bool custom_fake_fill = false;
  // Set by the device's "control-lost" signal (GigE Vision: the heartbeat found the camera gone), emitted on an
  // Aravis thread.
  std::atomic<bool> control_lost{false};
  gulong control_lost_handler = 0;

  static void OnControlLost(ArvDevice* /*device*/, gpointer data) {
    static_cast<Impl*>(data)->control_lost.store(true);
  }

  static void FillPattern(ArvBuffer* buffer, void* data, guint32 /*exposure_us*/, guint32 /*gain*/,
                          ArvPixelFormat pixel_format) {
    auto* self = static_cast<Impl*>(data);
    if (pixel_format != ARV_PIXEL_FORMAT_MONO_8 || !self->options.aravis_fake_fill) return;
    size_t size = 0;
    // The fake camera hands its own buffer to the pattern callback to be written.
    auto* pixels = static_cast<unsigned char*>(const_cast<void*>(arv_buffer_get_data(buffer, &size)));
    if (size == 0) size = self->payload;  // not yet received: the allocated payload
    const int width = arv_buffer_get_image_width(buffer);
    const int height = arv_buffer_get_image_height(buffer);
    if (!pixels || width <= 0 || height <= 0 || size < static_cast<size_t>(width) * static_cast<size_t>(height)) {
      return;
    }
    cv::Mat image(height, width, CV_8UC1, pixels);
    self->options.aravis_fake_fill(image, static_cast<std::int64_t>(arv_buffer_get_frame_id(buffer)));
  }

  void Release() {
    if (camera && control_lost_handler != 0) {
      g_signal_handler_disconnect(arv_camera_get_device(camera), control_lost_handler);
      control_lost_handler = 0;
    }
    if (camera && stream && !control_lost.load()) {  // a lost camera cannot be told to stop
      GError* error = nullptr;
      arv_camera_stop_acquisition(camera, &error);
      g_clear_error(&error);
    }
    if (stream) g_object_unref(stream);
    if (camera) g_object_unref(camera);
    stream = nullptr;
    camera = nullptr;
  }
};

AravisSource::AravisSource(std::string device_id, const CaptureOptions& options) : impl_(std::make_unique<Impl>()) {
  impl_->device_id = std::move(device_id);
  impl_->options = options;
}

AravisSource::~AravisSource() { impl_->Release(); }

std::string AravisSource::description() const {
  // The requested id names the camera as the user wrote it; the first-found camera is named by its device id.
  const std::string& id = impl_->device_id.empty() ? impl_->opened_id : impl_->device_id;
  return "aravis camera " + (id.empty() ? std::string("(first found)") : id);
}

double AravisSource::nominal_fps() const { return impl_->fps; }

bool AravisSource::Open(std::string* error) {
  Impl& impl = *impl_;
  auto fail = [&](const std::string& what, GError** gerror) {
    if (error) *error = description() + ": " + what + (gerror ? ": " + TakeError(gerror) : std::string());
    impl.Release();
    return false;
  };
  if (impl.camera) return fail("already open", nullptr);
  if (impl.device_id.rfind("Fake_", 0) == 0) EnableAravisFakeInterface();
  GError* gerror = nullptr;
  impl.camera = arv_camera_new(impl.device_id.empty() ? nullptr : impl.device_id.c_str(), &gerror);
  if (!impl.camera) {
    if (gerror) return fail("cannot open camera", &gerror);
    return fail("no camera found", nullptr);
  }
  const char* id = arv_camera_get_device_id(impl.camera, &gerror);
  g_clear_error(&gerror);
  if (id) impl.opened_id = id;
  impl.control_lost.store(false);
  impl.control_lost_handler = g_signal_connect(arv_camera_get_device(impl.camera), "control-lost",
                                               G_CALLBACK(&Impl::OnControlLost), &impl);

  // Pixel format: the requested one, or Mono8 preferred and 12/16-bit mono accepted (scaled down).
  impl.pixel_format.clear();
  const std::vector<std::string> candidates =
      impl.options.aravis_pixel_format.empty() ? std::vector<std::string>{"Mono8", "Mono16", "Mono12"}
                                               : std::vector<std::string>{impl.options.aravis_pixel_format};
  std::string format_error;
  for (const std::string& format : candidates) {
    arv_camera_set_pixel_format_from_string(impl.camera, format.c_str(), &gerror);
    if (!gerror) {
      impl.pixel_format = format;
      break;
    }
    format_error = TakeError(&gerror);
  }
  if (impl.pixel_format.empty()) {
    if (!impl.options.aravis_pixel_format.empty()) {
      return fail("camera does not offer pixel format " + impl.options.aravis_pixel_format + " (" + format_error + ")",
                  nullptr);
    }
    return fail("camera offers none of Mono8, Mono12, Mono16 (choose one it has with a pixel format option)",
                nullptr);
  }

  const CaptureOptions& opt = impl.options;
  if (opt.width > 0 || opt.height > 0) {
    gint x = 0, y = 0, w = 0, h = 0;
    arv_camera_get_region(impl.camera, &x, &y, &w, &h, &gerror);
    if (gerror) return fail("cannot read the image region", &gerror);
    arv_camera_set_region(impl.camera, 0, 0, opt.width > 0 ? opt.width : w, opt.height > 0 ? opt.height : h,
                          &gerror);
    if (gerror) return fail("cannot set the image size", &gerror);
  }
  if (opt.exposure_us > 0.0) {
    if (arv_camera_is_exposure_auto_available(impl.camera, nullptr)) {
      arv_camera_set_exposure_time_auto(impl.camera, ARV_AUTO_OFF, &gerror);
      g_clear_error(&gerror);
    }
    arv_camera_set_exposure_time(impl.camera, opt.exposure_us, &gerror);
    if (gerror) return fail("cannot set exposure " + std::to_string(opt.exposure_us) + " us", &gerror);
  }
  if (opt.gain_db >= 0.0) {
    if (arv_camera_is_gain_auto_available(impl.camera, nullptr)) {
      arv_camera_set_gain_auto(impl.camera, ARV_AUTO_OFF, &gerror);
      g_clear_error(&gerror);
    }
    arv_camera_set_gain(impl.camera, opt.gain_db, &gerror);
    if (gerror) return fail("cannot set gain " + std::to_string(opt.gain_db) + " dB", &gerror);
  }
  if (opt.fps > 0.0) {
    arv_camera_set_frame_rate(impl.camera, opt.fps, &gerror);
    if (gerror) return fail("cannot set frame rate " + std::to_string(opt.fps) + " fps", &gerror);
  }
  impl.fps = arv_camera_get_frame_rate(impl.camera, &gerror);
  g_clear_error(&gerror);
  arv_camera_set_acquisition_mode(impl.camera, ARV_ACQUISITION_MODE_CONTINUOUS, &gerror);
  if (gerror) return fail("cannot select continuous acquisition", &gerror);

  if (impl.options.aravis_fake_fill) {
    ArvDevice* device = arv_camera_get_device(impl.camera);
    if (ARV_IS_FAKE_DEVICE(device)) {
      arv_fake_camera_set_fill_pattern(arv_fake_device_get_fake_camera(ARV_FAKE_DEVICE(device)), &Impl::FillPattern,
                                       &impl);
      impl.custom_fake_fill = true;
    }
  }

  const guint payload = arv_camera_get_payload(impl.camera, &gerror);
  if (gerror) return fail("cannot read the payload size", &gerror);
  impl.payload = payload;
  impl.stream = arv_camera_create_stream(impl.camera, nullptr, nullptr, &gerror);
  if (!impl.stream) return fail("cannot create the stream", &gerror);
  for (int i = 0; i < opt.aravis_buffer_count; ++i) arv_stream_push_buffer(impl.stream, arv_buffer_new(payload, nullptr));
  arv_camera_start_acquisition(impl.camera, &gerror);
  if (gerror) return fail("cannot start acquisition", &gerror);
  impl.next_index = 0;
  impl.interrupted.store(false);
  return true;
}

FrameStatus AravisSource::Next(Frame* frame, std::string* error) {
  Impl& impl = *impl_;
  if (!impl.stream) {
    if (error) *error = description() + ": not open";
    return FrameStatus::kError;
  }
  // Poll in short slices so Interrupt() ends a wait quickly.
  constexpr guint64 kSliceUs = 50000;
  guint64 waited_us = 0;
  const guint64 timeout_us = static_cast<guint64>(impl.options.timeout_ms) * 1000;
  while (true) {
    if (impl.interrupted.load()) {
      if (error) *error = description() + ": stopped";
      return FrameStatus::kEndOfStream;
    }
    if (impl.control_lost.load()) {
      if (error) *error = description() + ": camera disconnected (control lost)";
      return FrameStatus::kError;
    }
    ArvBuffer* buffer = arv_stream_timeout_pop_buffer(impl.stream, kSliceUs);
    if (!buffer) {
      waited_us += kSliceUs;
      if (waited_us >= timeout_us) {
        if (error) *error = description() + ": no frame within " + std::to_string(impl.options.timeout_ms) + " ms";
        return FrameStatus::kTimeout;
      }
      continue;
    }
    const TimestampNs arrival = SteadyNowNs();
    FrameStatus status = FrameStatus::kOk;
    std::string reason;
    if (arv_buffer_get_status(buffer) != ARV_BUFFER_STATUS_SUCCESS) {
      arv_stream_push_buffer(impl.stream, buffer);  // incomplete frame: skip it, wait for the next
      continue;
    }
    const int width = arv_buffer_get_image_width(buffer);
    const int height = arv_buffer_get_image_height(buffer);
    const ArvPixelFormat format = arv_buffer_get_image_pixel_format(buffer);
    size_t size = 0;
    const void* data = arv_buffer_get_image_data(buffer, &size);
    if (impl.custom_fake_fill && size == 0) size = impl.payload;
    const PixelLayout layout = LayoutOf(format);
    if (layout.cv_type < 0) {
      status = FrameStatus::kError;
      char hex[16];
      std::snprintf(hex, sizeof(hex), "0x%08x", static_cast<unsigned>(format));
      reason = std::string("unsupported pixel format ") + hex + " (" + impl.pixel_format + "; supported: " +
               kSupportedFormats + ")";
    } else if (!data || width <= 0 || height <= 0 ||
               size < static_cast<size_t>(width) * static_cast<size_t>(height) * CV_ELEM_SIZE(layout.cv_type)) {
      status = FrameStatus::kError;
      reason = "buffer smaller than its image";
    } else {
      const cv::Mat view(height, width, layout.cv_type, const_cast<void*>(data));
      const double max16 = impl.options.max_value_16bit > 0.0 ? impl.options.max_value_16bit
                           : format == ARV_PIXEL_FORMAT_MONO_12 ? 4095.0
                                                                : 0.0;
      cv::Mat grey;
      bool converted = true;
      if (layout.to_grey >= 0) {
        cv::cvtColor(view, grey, layout.to_grey);  // colour / Bayer: a new Mat, never the driver's buffer
      } else {
        converted = ConvertToGrey8(view, &grey, &reason, max16);
      }
      if (!converted) {
        status = FrameStatus::kError;
      } else {
        frame->grey = grey.data == view.data ? grey.clone() : grey;  // the buffer goes back to the driver
        frame->index = impl.next_index++;
        const guint64 camera_ns = arv_buffer_get_timestamp(buffer);
        frame->t_ns = camera_ns != 0 ? static_cast<TimestampNs>(camera_ns) : arrival;
        frame->arrival_ns = arrival;
      }
    }
    arv_stream_push_buffer(impl.stream, buffer);
    if (status != FrameStatus::kOk && error) *error = description() + ": " + reason;
    return status;
  }
}

void AravisSource::Interrupt() { impl_->interrupted.store(true); }

#else  // !OPTIX_WITH_ARAVIS

bool AravisSupported() { return false; }
bool EnableAravisFakeInterface() { return false; }

struct AravisSource::Impl {
  std::string device_id;
};

AravisSource::AravisSource(std::string device_id, const CaptureOptions& /*options*/)
    : impl_(std::make_unique<Impl>()) {
  impl_->device_id = std::move(device_id);
}
AravisSource::~AravisSource() = default;
std::string AravisSource::description() const { return "aravis camera " + impl_->device_id; }
double AravisSource::nominal_fps() const { return 0.0; }
bool AravisSource::Open(std::string* error) {
  if (error) *error = description() + ": this build has no Aravis support (configure with -DOPTIX_WITH_ARAVIS=ON)";
  return false;
}
FrameStatus AravisSource::Next(Frame* /*frame*/, std::string* error) {
  if (error) *error = description() + ": this build has no Aravis support";
  return FrameStatus::kError;
}
void AravisSource::Interrupt() {}

#endif

}  // namespace optix
