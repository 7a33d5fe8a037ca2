// custom_source: plugging a vendor's own capture into OPTIX. A vendor camera SDK typically delivers frames
// through a callback on the SDK's own thread (pointer, size, stride, timestamp). VendorCameraSource adapts such
// an SDK to optix::FrameSource: the callback copies each frame into a FrameMailbox (single slot, newest frame
// wins, thesis section 2.2.4.5), and Next() takes from it, so the tracker always works on the newest frame and
// the SDK thread never waits for the tracker.
//
//   custom_source <calibration.yaml> <frames-dir>
//
// FakeVendorSdk stands in for the real SDK: it "captures" by playing the images of frames-dir at 30 fps on its
// own thread. Replace it with your SDK's start / stop / callback calls. Prints the final pose and how many frames
// were tracked and dropped. Exit codes: 0 success, 1 usage error, 2 unusable calibration, 3 capture failed.
#include <optix/calibration_file.hpp>
#include <optix/frame_mailbox.hpp>
#include <optix/frame_source.hpp>
#include <optix/tracker.hpp>

#include <opencv2/imgcodecs.hpp>

#include <algorithm>
#include <atomic>
#include <chrono>
#include <cstdint>
#include <cstdio>
#include <cstring>
#include <exception>
#include <filesystem>
#include <functional>
#include <string>
#include <thread>
#include <vector>

namespace {

// ---- Stand-in for a vendor SDK (not OPTIX code) ----
class FakeVendorSdk {
 public:
  using Callback = std::function<void(const std::uint8_t* pixels, int width, int height, int stride_bytes,
                                      std::int64_t timestamp_ns)>;
  using EndCallback = std::function<void(const std::string& why)>;

  explicit FakeVendorSdk(std::string directory) : directory_(std::move(directory)) {}
  ~FakeVendorSdk() { Stop(); }

  bool Start(Callback on_frame, EndCallback on_end, std::string* error) {
    std::vector<std::string> files;
    std::error_code ec;
    for (const auto& entry : std::filesystem::directory_iterator(directory_, ec)) {
      if (entry.is_regular_file()) files.push_back(entry.path().string());
    }
    if (ec || files.empty()) {
      *error = directory_ + ": no images to play";
      return false;
    }
    std::sort(files.begin(), files.end());
    running_ = true;
    thread_ = std::thread([this, files, on_frame, on_end] {
      const auto start = std::chrono::steady_clock::now();
      for (std::size_t i = 0; i < files.size() && running_; ++i) {
        std::this_thread::sleep_until(start + std::chrono::microseconds(33333 * static_cast<std::int64_t>(i)));
        const cv::Mat image = cv::imread(files[i], cv::IMREAD_GRAYSCALE);
        if (image.empty()) {
          on_end(files[i] + ": cannot read");
          return;
        }
        on_frame(image.data, image.cols, image.rows, static_cast<int>(image.step), 33333333LL * static_cast<std::int64_t>(i));
      }
      on_end("");
    });
    return true;
  }
  void Stop() {
    running_ = false;
    if (thread_.joinable()) thread_.join();
  }

 private:
  std::string directory_;
  std::atomic<bool> running_{false};
  std::thread thread_;
};

// ---- The adapter a vendor writes: SDK callbacks -> optix::FrameSource ----
class VendorCameraSource : public optix::FrameSource {
 public:
  explicit VendorCameraSource(std::string directory) : directory_(directory), sdk_(std::move(directory)) {}
  ~VendorCameraSource() override { sdk_.Stop(); }

  bool Open(std::string* error) override {
    return sdk_.Start(
        [this](const std::uint8_t* pixels, int width, int height, int stride_bytes, std::int64_t timestamp_ns) {
          // Runs on the SDK thread. Copy: the SDK reuses its buffer after the callback returns.
          optix::Frame frame;
          frame.grey = cv::Mat(height, width, CV_8UC1, const_cast<std::uint8_t*>(pixels),
                               static_cast<std::size_t>(stride_bytes)).clone();
          frame.t_ns = timestamp_ns;
          frame.index = next_index_++;
          frame.arrival_ns = optix::SteadyNowNs();
          mailbox_.Put(std::move(frame));  // replaces an unread older frame (counted as dropped)
        },
        [this](const std::string& why) {
          mailbox_.Close(why.empty() ? optix::FrameStatus::kEndOfStream : optix::FrameStatus::kError, why);
        },
        error);
  }
  optix::FrameStatus Next(optix::Frame* frame, std::string* error) override {
    return mailbox_.Take(frame, std::chrono::seconds(2), error);
  }
  bool is_live() const override { return true; }
  std::string description() const override { return "vendor camera (playing " + directory_ + ")"; }
  double nominal_fps() const override { return 30.0; }
  void Interrupt() override { mailbox_.Close(optix::FrameStatus::kEndOfStream, "interrupted"); }
  std::int64_t frames_dropped() const override { return mailbox_.frames_dropped(); }

 private:
  std::string directory_;
  FakeVendorSdk sdk_;
  optix::FrameMailbox mailbox_;
  std::int64_t next_index_ = 0;  // SDK thread only
};

}  // namespace

int main(int argc, char** argv) {
  if (argc != 3) {
    const bool help = argc == 2 && (std::strcmp(argv[1], "--help") == 0 || std::strcmp(argv[1], "-h") == 0);
    std::fprintf(help ? stdout : stderr,
                 "usage: %s <calibration.yaml> <frames-dir>\n"
                 "Tracks frames delivered by a (simulated) vendor SDK through a custom optix::FrameSource.\n"
                 "Exit codes: 0 success, 1 usage error, 2 unusable calibration, 3 capture failed.\n",
                 argv[0]);
    return help ? 0 : 1;
  }
  optix::CameraCalibration calibration;
  try {
    calibration = optix::LoadCalibrationFile(argv[1]);
  } catch (const std::exception& e) {
    std::fprintf(stderr, "%s\n", e.what());
    return 2;
  }
  VendorCameraSource source(argv[2]);
  std::string error;
  if (!source.Open(&error)) {
    std::fprintf(stderr, "%s\n", error.c_str());
    return 3;
  }
  optix::Tracker tracker(calibration, optix::TrackerOptions());
  optix::Frame frame;
  int tracked = 0;
  while (true) {
    const optix::FrameStatus status = source.Next(&frame, &error);
    if (status == optix::FrameStatus::kEndOfStream) break;
    if (status == optix::FrameStatus::kTimeout) continue;
    if (status == optix::FrameStatus::kError) {
      std::fprintf(stderr, "%s: %s\n", source.description().c_str(), error.c_str());
      return 3;
    }
    if (frame.grey.cols != calibration.image_width || frame.grey.rows != calibration.image_height) {
      std::fprintf(stderr, "%s: frame is %d x %d px, the calibration expects %d x %d px\n",
                   source.description().c_str(), frame.grey.cols, frame.grey.rows, calibration.image_width,
                   calibration.image_height);
      return 3;
    }
    tracker.Process(frame);
    ++tracked;
  }
  const optix::TrackerResult last = tracker.latest_result();
  std::printf("%s: %d frames tracked, %lld dropped (latest-frame policy); last frame %lld at x %.2f mm, "
              "y %.2f mm, yaw %.3f deg, %.1f mm travelled\n",
              source.description().c_str(), tracked, static_cast<long long>(source.frames_dropped()),
              static_cast<long long>(last.frame_index), last.T_world_base.x_mm(), last.T_world_base.y_mm(),
              last.T_world_base.yaw_deg(), last.distance_mm);
  return 0;
}
