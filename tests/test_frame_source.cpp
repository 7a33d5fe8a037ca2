// Frame sources (frame_source.hpp, frame_mailbox.hpp, capture.hpp): grey conversion, image sequences,
// directories, video files, the latest-frame policy, and Aravis's in-process fake camera.
#include "optix/capture.hpp"
#include "optix/frame_mailbox.hpp"
#include "optix/frame_source.hpp"

#include <catch2/catch.hpp>
#include <opencv2/imgcodecs.hpp>
#include <opencv2/imgproc.hpp>
#include <opencv2/videoio.hpp>

#include <atomic>
#include <functional>
#include <chrono>
#include <condition_variable>
#include <cstdio>
#include <filesystem>
#include <fstream>
#include <iterator>
#include <memory>
#include <mutex>
#include <string>
#include <thread>

#include <unistd.h>

using namespace optix;
namespace fs = std::filesystem;

namespace {

struct TempDir {
  explicit TempDir(const std::string& name) : path(fs::temp_directory_path() / ("optix_" + name + "_" +
                                                                                std::to_string(::getpid()))) {
    fs::remove_all(path);
    fs::create_directories(path);
  }
  ~TempDir() { fs::remove_all(path); }
  std::string operator/(const std::string& file) const { return (path / file).string(); }
  fs::path path;
};

cv::Mat Pattern(int value, int width = 64, int height = 48) {
  cv::Mat image(height, width, CV_8UC1, cv::Scalar(value));
  cv::rectangle(image, cv::Rect(4, 4, 16, 12), cv::Scalar(255 - value), cv::FILLED);
  return image;
}

// A vendor-style live source under the test's control: frame i is produced when the test releases it.
class GatedSource : public FrameSource {
 public:
  bool Open(std::string*) override { return true; }
  FrameStatus Next(Frame* frame, std::string* error) override {
    std::unique_lock<std::mutex> lock(mutex_);
    cv_.wait(lock, [this] { return released_ > produced_ || stopped_; });
    if (stopped_) {
      if (error) *error = "gated source: stopped";
      return FrameStatus::kEndOfStream;
    }
    frame->grey = Pattern(static_cast<int>(produced_ % 200));
    frame->index = produced_;
    frame->t_ns = produced_ * 1000000;
    ++produced_;
    return FrameStatus::kOk;
  }
  bool is_live() const override { return true; }
  std::string description() const override { return "gated source"; }
  void Interrupt() override {
    std::lock_guard<std::mutex> lock(mutex_);
    stopped_ = true;
    cv_.notify_all();
  }
  void Release(int n) {
    std::lock_guard<std::mutex> lock(mutex_);
    released_ += n;
    cv_.notify_all();
  }

 private:
  std::mutex mutex_;
  std::condition_variable cv_;
  std::int64_t released_ = 0;
  std::int64_t produced_ = 0;
  bool stopped_ = false;
};

void WaitUntil(const std::function<bool()>& condition) {
  for (int i = 0; i < 5000 && !condition(); ++i) std::this_thread::sleep_for(std::chrono::milliseconds(1));
}

}  // namespace

TEST_CASE("ConvertToGrey8 accepts grey, colour and 16-bit and refuses the rest", "[frame_source]") {
  std::string error;
  cv::Mat grey;
  const cv::Mat eight = Pattern(100);
  REQUIRE(ConvertToGrey8(eight, &grey, &error));
  CHECK(grey.data == eight.data);  // no copy

  cv::Mat bgr(10, 10, CV_8UC3, cv::Scalar(0, 0, 255));
  REQUIRE(ConvertToGrey8(bgr, &grey, &error));
  CHECK(grey.type() == CV_8UC1);
  CHECK(grey.at<unsigned char>(0, 0) == 76);  // 0.299 * 255 (BT.601 luma of pure red)
  cv::Mat bgra(10, 10, CV_8UC4, cv::Scalar(255, 0, 0, 7));
  REQUIRE(ConvertToGrey8(bgra, &grey, &error));
  CHECK(grey.at<unsigned char>(0, 0) == 29);  // 0.114 * 255

  cv::Mat sixteen(4, 4, CV_16UC1, cv::Scalar(0x8040));
  REQUIRE(ConvertToGrey8(sixteen, &grey, &error));
  CHECK(grey.at<unsigned char>(0, 0) == 0x80);  // the high byte
  cv::Mat twelve(4, 4, CV_16UC1, cv::Scalar(4095));
  REQUIRE(ConvertToGrey8(twelve, &grey, &error, 4095.0));
  CHECK(grey.at<unsigned char>(0, 0) == 255);

  CHECK_FALSE(ConvertToGrey8(cv::Mat(4, 4, CV_32FC1, cv::Scalar(0.5)), &grey, &error));
  CHECK(error.find("depth") != std::string::npos);
  CHECK_FALSE(ConvertToGrey8(cv::Mat(4, 4, CV_8UC2), &grey, &error));
  CHECK(error.find("channel") != std::string::npos);
  CHECK_FALSE(ConvertToGrey8(cv::Mat(), &grey, &error));
}

TEST_CASE("source strings are classified", "[frame_source][capture]") {
  TempDir dir("spec");
  SourceSpec spec;
  std::string error;
  REQUIRE(ParseSourceSpec("v4l2:3", &spec, &error));
  CHECK(spec.kind == SourceKind::kV4l2);
  CHECK(spec.v4l2_index == 3);
  REQUIRE(ParseSourceSpec("/dev/video12", &spec, &error));
  CHECK(spec.kind == SourceKind::kV4l2);
  CHECK(spec.v4l2_index == 12);
  REQUIRE(ParseSourceSpec("aravis:", &spec, &error));
  CHECK(spec.kind == SourceKind::kAravis);
  CHECK(spec.location.empty());
  REQUIRE(ParseSourceSpec("aravis:Fake_1", &spec, &error));
  CHECK(spec.location == "Fake_1");
  REQUIRE(ParseSourceSpec(dir / "frame_%06d.png", &spec, &error));
  CHECK(spec.kind == SourceKind::kImagePattern);
  REQUIRE(ParseSourceSpec(dir.path.string(), &spec, &error));
  CHECK(spec.kind == SourceKind::kImageDirectory);

  CHECK_FALSE(ParseSourceSpec("v4l2:x", &spec, &error));
  CHECK(error.find("v4l2:N") != std::string::npos);
  CHECK_FALSE(ParseSourceSpec(dir / "missing.mp4", &spec, &error));
  CHECK(error == dir / "missing.mp4" + ": no such file or directory");
  CHECK_FALSE(ParseSourceSpec("/nonexistent_dir/frame_%04d.png", &spec, &error));
  CHECK_FALSE(ParseSourceSpec("", &spec, &error));
}

TEST_CASE("image sequence from a printf pattern: every frame in order", "[frame_source][capture]") {
  TempDir dir("pattern");
  for (int i = 1; i <= 5; ++i) {  // starts at 1: the source finds it
    char name[64];
    std::snprintf(name, sizeof(name), "frame_%06d.png", i);
    cv::Mat image = Pattern(i * 20);
    if (i == 2) cv::cvtColor(image, image, cv::COLOR_GRAY2BGR);  // colour file
    if (i == 3) image.convertTo(image, CV_16U, 256.0);             // 16-bit file
    REQUIRE(cv::imwrite(dir / name, image));
  }
  CaptureOptions options;
  options.fps = 10.0;
  std::string error;
  auto source = OpenFrameSource(dir / "frame_%06d.png", options, &error);
  REQUIRE(source);
  CHECK_FALSE(source->is_live());
  CHECK(source->frame_count() == 5);
  for (int i = 0; i < 5; ++i) {
    Frame frame;
    REQUIRE(source->Next(&frame, &error) == FrameStatus::kOk);
    CHECK(frame.index == i);
    CHECK(frame.t_ns == i * 100000000LL);
    REQUIRE(frame.grey.type() == CV_8UC1);
    CHECK(frame.grey.at<unsigned char>(40, 40) == (i + 1) * 20);
  }
  Frame frame;
  CHECK(source->Next(&frame, &error) == FrameStatus::kEndOfStream);

  CHECK_FALSE(OpenFrameSource(dir / "other_%06d.png", options, &error));
  CHECK(error.find("no image for index 0 or 1") != std::string::npos);
  CHECK_FALSE(OpenFrameSource(dir / "frame_%s.png", options, &error));
  CHECK(error.find("integer conversion") != std::string::npos);
}

TEST_CASE("image directory: images sorted by name, other files ignored", "[frame_source][capture]") {
  TempDir dir("directory");
  REQUIRE(cv::imwrite(dir / "c.png", Pattern(30)));
  REQUIRE(cv::imwrite(dir / "a.png", Pattern(10)));
  REQUIRE(cv::imwrite(dir / "b.bmp", Pattern(20)));
  std::ofstream(dir / "notes.txt") << "not an image\n";
  std::string error;
  auto source = OpenFrameSource(dir.path.string(), CaptureOptions(), &error);
  REQUIRE(source);
  CHECK(source->frame_count() == 3);
  for (int expected : {10, 20, 30}) {
    Frame frame;
    REQUIRE(source->Next(&frame, &error) == FrameStatus::kOk);
    CHECK(frame.grey.at<unsigned char>(40, 40) == expected);
  }
  Frame frame;
  CHECK(source->Next(&frame, &error) == FrameStatus::kEndOfStream);

  TempDir empty("empty");
  CHECK_FALSE(OpenFrameSource(empty.path.string(), CaptureOptions(), &error));
  CHECK(error.find("holds no images") != std::string::npos);

  // An unreadable image mid-sequence is an error naming the file.
  std::ofstream(dir / "d.png") << "garbage";
  source = OpenFrameSource(dir.path.string(), CaptureOptions(), &error);
  REQUIRE(source);
  for (int i = 0; i < 3; ++i) REQUIRE(source->Next(&frame, &error) == FrameStatus::kOk);
  CHECK(source->Next(&frame, &error) == FrameStatus::kError);
  CHECK(error == dir / "d.png" + ": cannot read image");
}

TEST_CASE("video file written by cv::VideoWriter is read back frame by frame", "[frame_source][capture]") {
  TempDir dir("video");
  const std::string path = dir / "run.avi";
  {
    cv::VideoWriter writer(path, cv::VideoWriter::fourcc('M', 'J', 'P', 'G'), 25.0, cv::Size(64, 48), true);
    REQUIRE(writer.isOpened());
    for (int i = 0; i < 8; ++i) {
      cv::Mat bgr;
      cv::cvtColor(Pattern(20 + i * 25), bgr, cv::COLOR_GRAY2BGR);
      writer.write(bgr);
    }
  }
  std::string error;
  auto source = OpenFrameSource(path, CaptureOptions(), &error);
  REQUIRE(source);
  CHECK(source->nominal_fps() == Approx(25.0));
  int count = 0;
  Frame frame;
  while (source->Next(&frame, &error) == FrameStatus::kOk) {
    CHECK(frame.index == count);
    CHECK(frame.t_ns == count * 40000000LL);
    REQUIRE(frame.grey.type() == CV_8UC1);
    CHECK(frame.grey.size() == cv::Size(64, 48));
    CHECK(std::abs(frame.grey.at<unsigned char>(40, 40) - (20 + count * 25)) <= 4);  // MJPEG is lossy
    ++count;
  }
  CHECK(count == 8);

  std::ofstream(dir / "bad.mp4") << "not a video";
  CHECK_FALSE(OpenFrameSource(dir / "bad.mp4", CaptureOptions(), &error));
  CHECK(error.find("cannot open as a video") != std::string::npos);
}

namespace {

// What fn writes to stderr (file descriptor 2), e.g. a codec's own log lines.
std::string StderrOf(const std::function<void()>& fn, const std::string& capture_path) {
  std::fflush(stderr);
  const int saved = ::dup(2);
  REQUIRE(saved >= 0);
  FILE* capture = std::fopen(capture_path.c_str(), "w");
  REQUIRE(capture != nullptr);
  ::dup2(::fileno(capture), 2);
  fn();
  std::fflush(stderr);
  ::dup2(saved, 2);
  ::close(saved);
  std::fclose(capture);
  std::ifstream in(capture_path);
  return std::string(std::istreambuf_iterator<char>(in), std::istreambuf_iterator<char>());
}

void WriteVideo(const std::string& path, int fourcc, int frames) {
  cv::VideoWriter writer(path, cv::CAP_FFMPEG, fourcc, 25.0, cv::Size(64, 48), true);
  REQUIRE(writer.isOpened());
  for (int i = 0; i < frames; ++i) {
    cv::Mat bgr;
    cv::cvtColor(Pattern(20 + i * 5), bgr, cv::COLOR_GRAY2BGR);
    writer.write(bgr);
  }
}

void CutFile(const std::string& from, const std::string& to, double fraction) {
  std::ifstream in(from, std::ios::binary);
  const std::string bytes((std::istreambuf_iterator<char>(in)), std::istreambuf_iterator<char>());
  REQUIRE(bytes.size() > 1000);
  std::ofstream(to, std::ios::binary) << bytes.substr(0, static_cast<std::size_t>(bytes.size() * fraction));
}

}  // namespace

TEST_CASE("truncated and corrupt videos give one error of ours and nothing from the codecs",
          "[frame_source][capture]") {
  TempDir dir("video_damage");
  std::string error;
  Frame frame;
  // An MP4 keeps its index (moov) at the end: cut in half, it cannot be opened; FFmpeg's reason is in the error.
  WriteVideo(dir / "run.mp4", cv::VideoWriter::fourcc('m', 'p', '4', 'v'), 30);
  CutFile(dir / "run.mp4", dir / "cut.mp4", 0.5);
  std::unique_ptr<FrameSource> source;
  std::string printed = StderrOf([&] { source = OpenFrameSource(dir / "cut.mp4", CaptureOptions(), &error); },
                                 dir / "stderr1.txt");
  CHECK_FALSE(source);
  CHECK(error ==
        dir / "cut.mp4" + ": cannot open as a video (corrupt or truncated file: FFmpeg: moov atom not found)");
  CHECK(printed.empty());
  // Not a video at all: no GStreamer or image-sequence backend attempt is logged.
  std::ofstream(dir / "text.avi") << "this is not a video";
  printed = StderrOf([&] { source = OpenFrameSource(dir / "text.avi", CaptureOptions(), &error); },
                     dir / "stderr2.txt");
  CHECK_FALSE(source);
  CHECK(error == dir / "text.avi" + ": cannot open as a video (unknown format or corrupt file)");
  CHECK(printed.empty());
  // An AVI cut in its frame data opens (its header declares 30 frames): the frames before the cut come, then an
  // error that says so, not a quiet end of stream.
  WriteVideo(dir / "run.avi", cv::VideoWriter::fourcc('M', 'J', 'P', 'G'), 30);
  CutFile(dir / "run.avi", dir / "cut.avi", 0.5);
  int delivered = 0;
  FrameStatus last = FrameStatus::kOk;
  printed = StderrOf(
      [&] {
        source = OpenFrameSource(dir / "cut.avi", CaptureOptions(), &error);
        if (!source) return;
        while ((last = source->Next(&frame, &error)) == FrameStatus::kOk) ++delivered;
      },
      dir / "stderr3.txt");
  REQUIRE(source);
  CHECK(source->frame_count() == 30);
  CHECK(delivered >= 5);
  CHECK(delivered < 29);
  CHECK(last == FrameStatus::kError);
  CHECK(error.rfind(dir / "cut.avi" + ": video ends after " + std::to_string(delivered) +
                        " of the 30 frames its header declares (truncated or damaged file",
                    0) == 0);
  CHECK(printed.empty());
  // The whole file ends normally.
  source = OpenFrameSource(dir / "run.avi", CaptureOptions(), &error);
  REQUIRE(source);
  delivered = 0;
  while ((last = source->Next(&frame, &error)) == FrameStatus::kOk) ++delivered;
  CHECK(delivered == 30);
  CHECK(last == FrameStatus::kEndOfStream);
}

TEST_CASE("FrameMailbox keeps only the newest frame", "[frame_source][mailbox]") {
  FrameMailbox mailbox;
  for (int i = 0; i < 3; ++i) {
    Frame frame;
    frame.index = i;
    REQUIRE(mailbox.Put(frame));
  }
  CHECK(mailbox.frames_put() == 3);
  CHECK(mailbox.frames_dropped() == 2);
  Frame taken;
  REQUIRE(mailbox.Take(&taken, std::chrono::milliseconds(10), nullptr) == FrameStatus::kOk);
  CHECK(taken.index == 2);
  CHECK(mailbox.Take(&taken, std::chrono::milliseconds(1), nullptr) == FrameStatus::kTimeout);
  Frame last;
  last.index = 7;
  mailbox.Put(last);
  mailbox.Close(FrameStatus::kError, "camera gone");
  CHECK_FALSE(mailbox.Put(last));
  REQUIRE(mailbox.Take(&taken, std::chrono::milliseconds(1), nullptr) == FrameStatus::kOk);  // drained first
  CHECK(taken.index == 7);
  std::string message;
  CHECK(mailbox.Take(&taken, std::chrono::milliseconds(1), &message) == FrameStatus::kError);
  CHECK(message == "camera gone");
}

TEST_CASE("LatestFrameSource hands a slow consumer the newest frame, never a backlog", "[frame_source][mailbox]") {
  auto gated = std::make_unique<GatedSource>();
  GatedSource* camera = gated.get();
  LatestFrameSourceOptions options;
  options.next_timeout_ms = 5000;
  LatestFrameSource source(std::move(gated), options);
  std::string error;
  REQUIRE(source.Open(&error));
  CHECK(source.is_live());

  // The camera delivers 10 frames while the "tracker" is busy: it then gets frame 9, not frame 0.
  camera->Release(10);
  WaitUntil([&] { return source.frames_received() == 10; });
  Frame frame;
  REQUIRE(source.Next(&frame, &error) == FrameStatus::kOk);
  CHECK(frame.index == 9);
  CHECK(frame.arrival_ns > 0);
  CHECK(source.frames_dropped() == 9);
  camera->Release(3);
  WaitUntil([&] { return source.frames_received() == 13; });
  REQUIRE(source.Next(&frame, &error) == FrameStatus::kOk);
  CHECK(frame.index == 12);
  CHECK(source.frames_dropped() == 11);
  // One frame at a time: nothing is dropped.
  camera->Release(1);
  REQUIRE(source.Next(&frame, &error) == FrameStatus::kOk);
  CHECK(frame.index == 13);
  CHECK(source.frames_dropped() == 11);

  // Interrupt from another thread ends a blocked Next.
  std::thread stopper([&] {
    std::this_thread::sleep_for(std::chrono::milliseconds(20));
    source.Interrupt();
  });
  CHECK(source.Next(&frame, &error) == FrameStatus::kEndOfStream);
  stopper.join();
}

TEST_CASE("Aravis fake camera: Mono8 frames, settings, fill pattern, latest-frame policy", "[frame_source][aravis]") {
  if (!AravisSupported()) {
    WARN("built without Aravis");
    return;
  }
  REQUIRE(EnableAravisFakeInterface());
  CaptureOptions options;
  options.fps = 50.0;
  options.exposure_us = 2000.0;
  options.gain_db = 1.0;
  options.timeout_ms = 3000;
  std::atomic<int> filled{0};
  options.aravis_fake_fill = [&filled](cv::Mat& image, std::int64_t frame_id) {
    image.setTo(cv::Scalar(static_cast<int>(frame_id % 200) + 10));
    image(cv::Rect(0, 0, 8, 8)).setTo(cv::Scalar(255));
    ++filled;
  };
  std::string error;
  auto source = OpenFrameSource("aravis:Fake_1", options, &error);
  REQUIRE(source);
  INFO(error);
  CHECK(source->is_live());
  CHECK(source->description().find("Fake_1") != std::string::npos);
  CHECK(source->nominal_fps() == Approx(50.0).margin(1.0));

  Frame previous;
  const FrameStatus first = source->Next(&previous, &error);
  INFO(error);
  REQUIRE(first == FrameStatus::kOk);
  REQUIRE(previous.grey.type() == CV_8UC1);
  CHECK(previous.grey.cols > 0);
  CHECK(previous.grey.at<unsigned char>(0, 0) == 255);  // our fill pattern, not Aravis's default
  const int value = previous.grey.at<unsigned char>(previous.grey.rows / 2, previous.grey.cols / 2);
  CHECK(value >= 10);
  CHECK(value < 210);
  // A slow tracker (250 ms per frame at 50 fps) sees fresh frames and the camera's backlog is dropped.
  for (int i = 0; i < 3; ++i) {
    std::this_thread::sleep_for(std::chrono::milliseconds(250));
    Frame frame;
    REQUIRE(source->Next(&frame, &error) == FrameStatus::kOk);
    CHECK(frame.index > previous.index + 1);
    CHECK(frame.t_ns > previous.t_ns);
    previous = frame;
  }
  CHECK(source->frames_dropped() > 0);
  CHECK(filled.load() > 4);
  source->Interrupt();
  Frame frame;
  CHECK(source->Next(&frame, &error) != FrameStatus::kOk);
}

TEST_CASE("Aravis: an unknown camera is a clear error", "[frame_source][aravis][errors]") {
  if (!AravisSupported()) return;
  EnableAravisFakeInterface();
  CaptureOptions options;
  std::string error;
  CHECK_FALSE(OpenFrameSource("aravis:NoSuchCamera_42", options, &error));
  CHECK(error.find("aravis camera NoSuchCamera_42") != std::string::npos);
}

TEST_CASE("Aravis fake camera: Mono16, RGB8 and Bayer frames arrive as 8-bit grey, other formats are refused",
          "[frame_source][aravis][errors]") {
  if (!AravisSupported()) {
    WARN("built without Aravis");
    return;
  }
  EnableAravisFakeInterface();
  for (const char* format : {"Mono16", "RGB8", "BayerRG8", "BayerGB8"}) {
    INFO(format);
    CaptureOptions options;
    options.aravis_pixel_format = format;
    options.timeout_ms = 3000;
    std::string error;
    auto source = OpenFrameSource("aravis:Fake_1", options, &error);
    INFO(error);
    REQUIRE(source);
    Frame frame;
    REQUIRE(source->Next(&frame, &error) == FrameStatus::kOk);
    CHECK(frame.grey.type() == CV_8UC1);
    CHECK(frame.grey.cols == 512);
    CHECK(frame.grey.rows == 512);
    cv::Scalar mean, stddev;
    cv::meanStdDev(frame.grey, mean, stddev);
    CHECK(stddev[0] > 1.0);  // Aravis's ramp pattern, not a blank or garbage-free constant image
    source->Interrupt();
  }
  CaptureOptions options;
  options.aravis_pixel_format = "YUV422Packed";
  std::string error;
  CHECK_FALSE(OpenFrameSource("aravis:Fake_1", options, &error));
  CHECK(error.find("pixel format 'YUV422Packed' is not supported") != std::string::npos);
  options.aravis_pixel_format = "Mono12";  // supported by OPTIX, not offered by the fake camera
  CHECK_FALSE(OpenFrameSource("aravis:Fake_1", options, &error));
  CHECK(error.find("aravis camera Fake_1: camera does not offer pixel format Mono12") != std::string::npos);
}
