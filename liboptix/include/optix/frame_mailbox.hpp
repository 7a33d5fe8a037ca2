// Latest-frame hand-over between a capture thread and the tracker (thesis section 2.2.4.5: the camera process
// sends a new image only when the tracker has taken the previous one, so images never pile up and the pose never
// lags behind the camera). A single slot, not a growing queue: a new frame replaces an unread one, and the
// replaced frame is counted as dropped.
#pragma once

#include "optix/frame_source.hpp"

#include <atomic>
#include <chrono>
#include <condition_variable>
#include <cstdint>
#include <memory>
#include <mutex>
#include <string>
#include <thread>

namespace optix {

/// Single-slot mailbox for frames. Thread-safe: one or more producers, one consumer.
class FrameMailbox {
 public:
  /// Puts a frame into the slot. An unread frame already there is discarded (counted in dropped()).
  /// Returns false (and discards the frame) once Close() was called.
  bool Put(Frame frame);
  /// Waits up to timeout for a frame. kOk: *frame holds the newest frame and the slot is empty again.
  /// kTimeout: nothing arrived in time. Otherwise the mailbox is closed and empty: returns the status given to
  /// Close() (kEndOfStream or kError) and its message in *message (when not null).
  FrameStatus Take(Frame* frame, std::chrono::nanoseconds timeout, std::string* message);
  /// Closes the mailbox: Take() returns the frame still in the slot, then final_status. Idempotent (the first
  /// status and message win).
  void Close(FrameStatus final_status, const std::string& message);

  std::int64_t frames_put() const;
  std::int64_t frames_dropped() const;

 private:
  mutable std::mutex mutex_;
  std::condition_variable cv_;
  Frame slot_;
  bool full_ = false;
  bool closed_ = false;
  FrameStatus final_status_ = FrameStatus::kEndOfStream;
  std::string final_message_;
  std::int64_t put_ = 0;
  std::int64_t dropped_ = 0;
};

struct LatestFrameSourceOptions {
  /// How long Next() waits for a frame before it returns FrameStatus::kTimeout, ms (> 0).
  int next_timeout_ms = 2000;

  bool IsValid(std::string* error) const;
};

/// Wraps a blocking live source (camera) with a capture thread that keeps reading frames as fast as the camera
/// delivers them and a FrameMailbox, so Next() always returns the newest frame. Frames the tracker was too slow
/// to take are dropped (frames_dropped()). Frame::index and t_ns are those of the inner source. Next() and
/// Interrupt() may be called from different threads.
class LatestFrameSource : public FrameSource {
 public:
  /// Precondition: inner is not null and not yet opened.
  LatestFrameSource(std::unique_ptr<FrameSource> inner, const LatestFrameSourceOptions& options);
  ~LatestFrameSource() override;
  LatestFrameSource(const LatestFrameSource&) = delete;
  LatestFrameSource& operator=(const LatestFrameSource&) = delete;

  /// Opens the inner source on the calling thread, then starts the capture thread.
  bool Open(std::string* error) override;
  FrameStatus Next(Frame* frame, std::string* error) override;
  bool is_live() const override { return true; }
  std::string description() const override;
  double nominal_fps() const override;
  /// Stops the capture thread (interrupting the inner source) and ends Next().
  void Interrupt() override;
  std::int64_t frames_dropped() const override { return mailbox_.frames_dropped(); }
  /// Frames the capture thread received from the inner source.
  std::int64_t frames_received() const { return mailbox_.frames_put(); }

 private:
  void CaptureLoop();

  std::unique_ptr<FrameSource> inner_;
  LatestFrameSourceOptions options_;
  FrameMailbox mailbox_;
  std::atomic<bool> stop_{false};
  std::mutex join_mutex_;  // Interrupt() may race with the destructor
  std::thread thread_;
};

}  // namespace optix
