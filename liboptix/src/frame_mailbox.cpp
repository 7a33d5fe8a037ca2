#include "optix/frame_mailbox.hpp"

#include <stdexcept>
#include <utility>

namespace optix {

bool FrameMailbox::Put(Frame frame) {
  {
    std::lock_guard<std::mutex> lock(mutex_);
    if (closed_) return false;
    if (full_) ++dropped_;
    slot_ = std::move(frame);
    full_ = true;
    ++put_;
  }
  cv_.notify_one();
  return true;
}

FrameStatus FrameMailbox::Take(Frame* frame, std::chrono::nanoseconds timeout, std::string* message) {
  std::unique_lock<std::mutex> lock(mutex_);
  if (!cv_.wait_for(lock, timeout, [this] { return full_ || closed_; })) return FrameStatus::kTimeout;
  if (full_) {
    *frame = std::move(slot_);
    slot_ = Frame();
    full_ = false;
    return FrameStatus::kOk;
  }
  if (message) *message = final_message_;
  return final_status_;
}

void FrameMailbox::Close(FrameStatus final_status, const std::string& message) {
  {
    std::lock_guard<std::mutex> lock(mutex_);
    if (closed_) return;
    closed_ = true;
    final_status_ = final_status == FrameStatus::kOk ? FrameStatus::kEndOfStream : final_status;
    final_message_ = message;
  }
  cv_.notify_all();
}

std::int64_t FrameMailbox::frames_put() const {
  std::lock_guard<std::mutex> lock(mutex_);
  return put_;
}

std::int64_t FrameMailbox::frames_dropped() const {
  std::lock_guard<std::mutex> lock(mutex_);
  return dropped_;
}

bool LatestFrameSourceOptions::IsValid(std::string* error) const {
  if (next_timeout_ms <= 0) {
    if (error) *error = "next_timeout_ms must be > 0, got " + std::to_string(next_timeout_ms);
    return false;
  }
  return true;
}

LatestFrameSource::LatestFrameSource(std::unique_ptr<FrameSource> inner, const LatestFrameSourceOptions& options)
    : inner_(std::move(inner)), options_(options) {
  if (!inner_) throw std::invalid_argument("LatestFrameSource: inner source is null");
  std::string error;
  if (!options_.IsValid(&error)) throw std::invalid_argument("LatestFrameSource: " + error);
}

LatestFrameSource::~LatestFrameSource() { Interrupt(); }

bool LatestFrameSource::Open(std::string* error) {
  if (thread_.joinable()) {
    if (error) *error = description() + ": already open";
    return false;
  }
  if (!inner_->Open(error)) return false;
  thread_ = std::thread([this] { CaptureLoop(); });
  return true;
}

void LatestFrameSource::CaptureLoop() {
  std::string message;
  while (!stop_.load()) {
    Frame frame;
    const FrameStatus status = inner_->Next(&frame, &message);
    if (status == FrameStatus::kOk) {
      if (frame.arrival_ns == 0) frame.arrival_ns = SteadyNowNs();
      mailbox_.Put(std::move(frame));
    } else if (status == FrameStatus::kTimeout) {
      continue;  // the consumer sees its own timeout; the camera may come back
    } else {
      mailbox_.Close(status, message);
      return;
    }
  }
  mailbox_.Close(FrameStatus::kEndOfStream, description() + ": stopped");
}

FrameStatus LatestFrameSource::Next(Frame* frame, std::string* error) {
  if (!thread_.joinable()) {
    if (error) *error = description() + ": not open";
    return FrameStatus::kError;
  }
  std::string message;
  const FrameStatus status = mailbox_.Take(frame, std::chrono::milliseconds(options_.next_timeout_ms), &message);
  if (status == FrameStatus::kTimeout) {
    message = description() + ": no frame within " + std::to_string(options_.next_timeout_ms) + " ms";
  }
  if (status != FrameStatus::kOk && error) *error = message;
  return status;
}

std::string LatestFrameSource::description() const { return inner_->description(); }

double LatestFrameSource::nominal_fps() const { return inner_->nominal_fps(); }

void LatestFrameSource::Interrupt() {
  stop_.store(true);
  inner_->Interrupt();
  std::lock_guard<std::mutex> lock(join_mutex_);
  if (thread_.joinable() && thread_.get_id() != std::this_thread::get_id()) thread_.join();
  mailbox_.Close(FrameStatus::kEndOfStream, description() + ": stopped");
}

}  // namespace optix
