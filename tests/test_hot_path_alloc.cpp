// The tracking hot path does not allocate: after a warm-up, steady-state frames of the optix FrameTracker
// (Rectify into a reused buffer + TrackRectified, direct frames) perform no heap allocation (issue 8).
//
// Counting. This executable replaces the global operator new / delete and, on glibc without a sanitizer, the C
// allocation functions (malloc, calloc, realloc, posix_memalign, aligned_alloc, memalign), which glibc supports for
// replacement; they count while counting is on and forward to glibc. So cv::Mat buffers (cv::fastMalloc ->
// posix_memalign) are seen as well as C++ containers.
//
// Scope, exactly:
//   - TrackRectified on a direct frame (TrackTiming::path == kDirect): 0 allocations. Track (optix mode: rectified
//     straight into half resolution) on a direct frame: only the remap scratch below.
//   - Rectify (cv::remap into the reused buffer): OpenCV's remap allocates its block scratch buffers inside every
//     call (imgwarp.cpp RemapInvoker: _bxy, _bma and, for the float maps the tracker uses, the converted map
//     blocks); measured with OpenCV 4.6: 6 allocations per frame, the same on every frame. The test checks that
//     exact, constant bound (<= 6 and no growth); it is OpenCV's, not ours.
//   - Frames that run features (keyframe switch, recovery, the periodic check, feature_check_interval) allocate
//     (ORB, matching, RANSAC, a new template) and are not counted: this test disables the periodic check and keeps
//     the motion within one keyframe, and asserts that every counted frame was direct.
// OpenCV's own thread pool is off (cv::setNumThreads(1)): with it, every cv::parallel_for_ allocates a job.
#include "optix/frame_tracker.hpp"
#include "optix/sim/floor_texture.hpp"
#include "optix/sim/renderer.hpp"

#include "sim_test_cameras.hpp"

#include <catch2/catch.hpp>

#include <opencv2/core.hpp>

#include <algorithm>
#include <atomic>
#include <cerrno>
#include <cmath>
#include <cstdlib>
#include <new>
#include <vector>

namespace {

std::atomic<bool> g_counting{false};
std::atomic<long> g_allocations{0};

inline void CountOne() {
  if (g_counting.load(std::memory_order_relaxed)) g_allocations.fetch_add(1, std::memory_order_relaxed);
}

// Allocations made by fn.
template <class Fn>
long CountAllocations(Fn&& fn) {
  g_allocations = 0;
  g_counting = true;
  fn();
  g_counting = false;
  return g_allocations.load();
}

constexpr int kWarmup = 8, kCounted = 18;

// The steady-state sequence of the direct-frame cases: terrazzo under the 0.7 deg tilted test camera, 1.5 mm and
// 0.1 deg a frame (45 mm/s at 30 fps), so kWarmup + kCounted frames stay well inside one keyframe (~80 mm).
// supersampling 1 keeps the test fast; what is counted does not depend on it.
std::vector<cv::Mat> RenderSteadyFrames(const optix::CameraCalibration& calib) {
  optix::sim::TextureOptions texture_options;
  texture_options.kind = optix::sim::TextureKind::kTerrazzo;
  texture_options.seed = 4;
  const auto texture = optix::sim::MakeFloorTexture(texture_options);
  optix::sim::RenderOptions render;
  render.max_time_samples = 1;
  render.supersampling = 1;
  const optix::SE2 step(0.4, 1.5, optix::DegToRad(0.1));
  std::vector<cv::Mat> frames;
  optix::SE2 T_world_cam(100.0, -50.0, 0.4);
  for (int k = 0; k < kWarmup + kCounted; ++k) {
    frames.push_back(optix::sim::RenderFrame(*texture, calib, T_world_cam, T_world_cam, render, 10 + k));
    T_world_cam = T_world_cam * step;
  }
  return frames;
}

// Counts the allocations of the counted frames' two stages (prepare: rectification or PrepareHalf; track: the
// tracker call) and checks that every counted frame is an ok direct frame.
struct StageAllocations {
  long prepare_max = 0, prepare_min = 1 << 30, track_total = 0;
};
template <class Prepare, class Track>
StageAllocations CountSteadyStages(Prepare&& prepare, Track&& track) {
  StageAllocations counts;
  int direct = 0;
  for (int k = kWarmup; k < kWarmup + kCounted; ++k) {
    const long prepared = CountAllocations([&] { prepare(k); });
    counts.prepare_max = std::max(counts.prepare_max, prepared);
    counts.prepare_min = std::min(counts.prepare_min, prepared);
    optix::TrackPath path = optix::TrackPath::kNone;
    optix::TrackStatus status = optix::TrackStatus::kLost;
    counts.track_total += CountAllocations([&] {
      const optix::TrackResult r = track(k);
      path = r.timing.path;
      status = r.status;
    });
    INFO("frame " << k << ": " << optix::TrackPathName(path) << " " << optix::TrackStatusName(status));
    CHECK(status == optix::TrackStatus::kOk);
    if (path == optix::TrackPath::kDirect) ++direct;
  }
  CHECK(direct == kCounted);
  return counts;
}

}  // namespace

#if defined(__SANITIZE_ADDRESS__) || defined(__SANITIZE_THREAD__) || defined(__SANITIZE_MEMORY__)
#define OPTIX_TEST_SANITIZER 1
#elif defined(__has_feature)
#if __has_feature(address_sanitizer) || __has_feature(thread_sanitizer) || __has_feature(memory_sanitizer)
#define OPTIX_TEST_SANITIZER 1
#endif
#endif

#if defined(__GLIBC__) && !defined(OPTIX_TEST_SANITIZER)
#define OPTIX_COUNT_MALLOC 1
extern "C" {
void* __libc_malloc(std::size_t size);
void* __libc_calloc(std::size_t count, std::size_t size);
void* __libc_realloc(void* p, std::size_t size);
void* __libc_memalign(std::size_t alignment, std::size_t size);
void __libc_free(void* p);

void* malloc(std::size_t size) noexcept {
  CountOne();
  return __libc_malloc(size);
}
void* calloc(std::size_t count, std::size_t size) noexcept {
  CountOne();
  return __libc_calloc(count, size);
}
void* realloc(void* p, std::size_t size) noexcept {
  CountOne();
  return __libc_realloc(p, size);
}
void free(void* p) noexcept { __libc_free(p); }
int posix_memalign(void** out, std::size_t alignment, std::size_t size) noexcept {
  CountOne();
  void* p = __libc_memalign(alignment, size);
  if (p == nullptr) return ENOMEM;
  *out = p;
  return 0;
}
void* aligned_alloc(std::size_t alignment, std::size_t size) noexcept {
  CountOne();
  return __libc_memalign(alignment, size);
}
void* memalign(std::size_t alignment, std::size_t size) noexcept {
  CountOne();
  return __libc_memalign(alignment, size);
}
}
#endif

// Global operator new / delete (counted also where the C functions are not replaced).
void* operator new(std::size_t size) {
  CountOne();
  void* p = std::malloc(size ? size : 1);
  if (p == nullptr) throw std::bad_alloc();
  return p;
}
void* operator new[](std::size_t size) {
  CountOne();
  void* p = std::malloc(size ? size : 1);
  if (p == nullptr) throw std::bad_alloc();
  return p;
}
// The nothrow forms too, so every form of new pairs with the deletes below (ASan: alloc-dealloc-mismatch).
void* operator new(std::size_t size, const std::nothrow_t&) noexcept {
  CountOne();
  return std::malloc(size ? size : 1);
}
void* operator new[](std::size_t size, const std::nothrow_t&) noexcept {
  CountOne();
  return std::malloc(size ? size : 1);
}
void operator delete(void* p) noexcept { std::free(p); }
void operator delete[](void* p) noexcept { std::free(p); }
void operator delete(void* p, const std::nothrow_t&) noexcept { std::free(p); }
void operator delete[](void* p, const std::nothrow_t&) noexcept { std::free(p); }
void operator delete(void* p, std::size_t) noexcept { std::free(p); }
void operator delete[](void* p, std::size_t) noexcept { std::free(p); }

using namespace optix;

TEST_CASE("The allocation counter sees C++ and OpenCV allocations", "[hot_path][alloc]") {
  // The counter can fail the test below: a container and a cv::Mat made inside the counted span are seen.
  CHECK(CountAllocations([] {
          std::vector<int> v(100, 1);
          REQUIRE(v.size() == 100);
        }) >= 1);
#ifdef OPTIX_COUNT_MALLOC
  CHECK(CountAllocations([] {
          cv::Mat m(64, 64, CV_8UC1, cv::Scalar(3));
          REQUIRE(m.at<unsigned char>(1, 1) == 3);
        }) >= 1);
  // A frame rectified into a fresh image (instead of a reused buffer) allocates.
  FrameTracker tracker(sim::testing::TrackerTestCamera(0.7), FrameTrackerOptions{});
  const cv::Mat raw(482, 644, CV_8UC1, cv::Scalar(100));
  cv::Mat reused;
  tracker.Rectify(raw, &reused);
  const long reused_count = CountAllocations([&] { tracker.Rectify(raw, &reused); });
  const long fresh_count = CountAllocations([&] {
    cv::Mat fresh;
    tracker.Rectify(raw, &fresh);
  });
  CHECK(fresh_count > reused_count);
#endif
}

TEST_CASE("Steady-state direct frames of the optix tracker allocate nothing", "[hot_path][alloc]") {
  cv::setNumThreads(1);
  const CameraCalibration calib = sim::testing::TrackerTestCamera(0.7);
  FrameTrackerOptions options;
  options.feature_check_interval = 0;  // no periodic feature frame inside the counted span (see the file comment)
  FrameTracker tracker(calib, options);
  const std::vector<cv::Mat> frames = RenderSteadyFrames(calib);
  cv::Mat rectified;
  auto t_ns = [](int k) { return static_cast<TimestampNs>(k * 33333333LL); };
  for (int k = 0; k < kWarmup; ++k) {
    tracker.Rectify(frames[static_cast<std::size_t>(k)], &rectified);
    REQUIRE(tracker.TrackRectified(rectified, t_ns(k)).status != TrackStatus::kLost);
  }
  const StageAllocations counts = CountSteadyStages(
      [&](int k) { tracker.Rectify(frames[static_cast<std::size_t>(k)], &rectified); },
      [&](int k) { return tracker.TrackRectified(rectified, t_ns(k)); });
  CHECK(counts.track_total == 0);
  CHECK(counts.prepare_max <= 6);
  CHECK(counts.prepare_max == counts.prepare_min);
  cv::setNumThreads(-1);
}

TEST_CASE("Steady-state direct frames through Track (half-resolution rectification) allocate only in cv::remap",
          "[hot_path][alloc]") {
  // FrameTracker::Track in optix mode: Rectifier::RectifyHalf (smoothing + cv::remap into a reused buffer), the
  // aligner prepared from it, the direct alignment and its warp check on level 1. Everything but OpenCV's remap
  // scratch (see the file comment: at most 6 per call, constant) is allocation-free.
  cv::setNumThreads(1);
  const CameraCalibration calib = sim::testing::TrackerTestCamera(0.7);
  FrameTrackerOptions options;
  options.feature_check_interval = 0;
  FrameTracker tracker(calib, options);
  const std::vector<cv::Mat> frames = RenderSteadyFrames(calib);
  auto t_ns = [](int k) { return static_cast<TimestampNs>(k * 33333333LL); };
  for (int k = 0; k < kWarmup; ++k)
    REQUIRE(tracker.Track(frames[static_cast<std::size_t>(k)], t_ns(k)).status != TrackStatus::kLost);
  long max_allocations = 0, min_allocations = 1 << 30;
  int direct = 0;
  for (int k = kWarmup; k < kWarmup + kCounted; ++k) {
    TrackPath path = TrackPath::kNone;
    TrackStatus status = TrackStatus::kLost;
    const long count = CountAllocations([&] {
      const TrackResult r = tracker.Track(frames[static_cast<std::size_t>(k)], t_ns(k));
      path = r.timing.path;
      status = r.status;
    });
    max_allocations = std::max(max_allocations, count);
    min_allocations = std::min(min_allocations, count);
    INFO("frame " << k << ": " << TrackPathName(path) << " " << TrackStatusName(status) << ", " << count
                  << " allocations");
    CHECK(status == TrackStatus::kOk);
    if (path == TrackPath::kDirect) ++direct;
  }
  CHECK(direct == kCounted);
  CHECK(max_allocations <= 6);
  CHECK(max_allocations == min_allocations);
  cv::setNumThreads(-1);
}

TEST_CASE("Steady-state direct frames through PrepareHalf + TrackHalf: the track stage allocates nothing",
          "[hot_path][alloc]") {
  // The two-thread pipeline's stages (FrameTracker::PrepareHalf on the rectify thread, TrackHalf on the track
  // thread), here on one thread so the counter sees each stage alone: the track stage takes the prepared pyramid
  // over (buffers swapped) and allocates nothing; the prepare stage only in cv::remap (constant).
  cv::setNumThreads(1);
  const CameraCalibration calib = sim::testing::TrackerTestCamera(0.7);
  FrameTrackerOptions options;
  options.feature_check_interval = 0;
  FrameTracker tracker(calib, options);
  constexpr int kSlots = 3;
  const std::vector<cv::Mat> frames = RenderSteadyFrames(calib);
  std::vector<FrameTracker::PreparedFrame> slots(kSlots);
  auto t_ns = [](int k) { return static_cast<TimestampNs>(k * 33333333LL); };
  for (int k = 0; k < kWarmup; ++k) {
    FrameTracker::PreparedFrame* slot = &slots[static_cast<std::size_t>(k % kSlots)];
    tracker.PrepareHalf(frames[static_cast<std::size_t>(k)], slot);
    REQUIRE(tracker.TrackHalf(frames[static_cast<std::size_t>(k)], slot, t_ns(k)).status != TrackStatus::kLost);
  }
  auto slot = [&](int k) { return &slots[static_cast<std::size_t>(k % kSlots)]; };
  const StageAllocations counts = CountSteadyStages(
      [&](int k) { tracker.PrepareHalf(frames[static_cast<std::size_t>(k)], slot(k)); },
      [&](int k) { return tracker.TrackHalf(frames[static_cast<std::size_t>(k)], slot(k), t_ns(k)); });
  CHECK(counts.track_total == 0);
  CHECK(counts.prepare_max <= 6);
  CHECK(counts.prepare_max == counts.prepare_min);
  cv::setNumThreads(-1);
}
