// FrameTracker::PrepareHalf + TrackHalf (the two-thread pipeline's stages, issue 8) give Track's results bit for
// bit, with PrepareHalf running on another thread while the tracker tracks an earlier frame.
#include "optix/frame_tracker.hpp"
#include "sim_test_cameras.hpp"
#include "sim_test_sequences.hpp"
#include "track_result_checks.hpp"

#include <catch2/catch.hpp>
#include <opencv2/core.hpp>

#include <condition_variable>
#include <mutex>
#include <thread>
#include <vector>

using namespace optix;

TEST_CASE("PrepareHalf on a second thread + TrackHalf equal Track bit for bit", "[frame_tracker][pipeline]") {
  const CameraCalibration calib = sim::testing::TrackerTestCamera(0.7);
  FrameTrackerOptions options;
  // 4 mm and 0.3 deg a frame: keyframe switches and feature frames happen inside the run.
  constexpr int kFrames = 40, kSlots = 3;
  const std::vector<cv::Mat> frames = sim::testing::RenderSteppedTerrazzo(calib, kFrames).frames;
  auto t_ns = [](int k) { return static_cast<TimestampNs>(k * 33333333LL); };
  FrameTracker reference(calib, options);
  std::vector<TrackResult> expected;
  for (int k = 0; k < kFrames; ++k) expected.push_back(reference.Track(frames[static_cast<std::size_t>(k)], t_ns(k)));

  FrameTracker tracker(calib, options);
  std::vector<FrameTracker::PreparedFrame> slots(kSlots);
  std::mutex mutex;
  std::condition_variable changed;
  int produced = 0, consumed = 0;
  std::thread producer([&] {
    for (int k = 0; k < kFrames; ++k) {
      {
        std::unique_lock<std::mutex> lock(mutex);
        changed.wait(lock, [&] { return produced - consumed < kSlots; });
      }
      tracker.PrepareHalf(frames[static_cast<std::size_t>(k)], &slots[static_cast<std::size_t>(k % kSlots)]);
      {
        std::lock_guard<std::mutex> lock(mutex);
        ++produced;
      }
      changed.notify_all();
    }
  });
  int keyframes = 0, feature_frames = 0;
  for (int k = 0; k < kFrames; ++k) {
    {
      std::unique_lock<std::mutex> lock(mutex);
      changed.wait(lock, [&] { return produced > k; });
    }
    const TrackResult r =
        tracker.TrackHalf(frames[static_cast<std::size_t>(k)], &slots[static_cast<std::size_t>(k % kSlots)], t_ns(k));
    {
      std::lock_guard<std::mutex> lock(mutex);
      ++consumed;
    }
    changed.notify_all();
    const TrackResult& e = expected[static_cast<std::size_t>(k)];
    INFO("frame " << k << ": " << TrackPathName(e.timing.path) << " " << TrackStatusName(e.status));
    testing::CheckSameFrameMotion(r, e);
    if (e.keyframe_changed) ++keyframes;
    if (e.timing.path != TrackPath::kDirect) ++feature_frames;
  }
  producer.join();
  CHECK(keyframes >= 2);       // the run crosses keyframe switches ...
  CHECK(feature_frames >= 3);  // ... and feature frames, not only direct ones
}

TEST_CASE("PrepareHalf and TrackHalf(PreparedFrame) reject thesis mode", "[frame_tracker][pipeline]") {
  const CameraCalibration calib = sim::testing::TrackerTestCamera(0.7);
  FrameTrackerOptions options;
  options.mode = TrackerMode::kThesis;
  FrameTracker tracker(calib, options);
  FrameTracker::PreparedFrame frame;
  const cv::Mat raw(calib.image_height, calib.image_width, CV_8UC1, cv::Scalar(100));
  CHECK_THROWS_AS(tracker.PrepareHalf(raw, &frame), std::logic_error);
  CHECK_THROWS_AS(tracker.TrackHalf(raw, &frame, 0), std::logic_error);
}
