#pragma once
// The capture thread of a live driver (Aravis, V4L2, libcamera): one loop that runs
// until stop(), an interruptible sleep for its retries and back-offs, and the state
// the driver reports.
#include <atomic>
#include <condition_variable>
#include <functional>
#include <mutex>
#include <thread>

#include "drivers/camera_driver.hpp"

namespace stipple::drivers {

class CaptureThread {
 public:
  CaptureThread() = default;
  CaptureThread(const CaptureThread&) = delete;
  CaptureThread& operator=(const CaptureThread&) = delete;
  ~CaptureThread() { stop(); }

  bool running() const { return thread_.joinable(); }
  // Runs `loop` on the thread (nothing if it runs already): Opening until the loop
  // says otherwise, Stopped when it returns.
  void start(std::function<void()> loop) {
    if (thread_.joinable()) return;
    stopping_ = false;
    state = DriverState::Opening;
    thread_ = std::thread([this, loop = std::move(loop)] {
      loop();
      state = DriverState::Stopped;
    });
  }
  // Asks the loop to stop, wakes wait() and, through `wake`, whatever else the loop
  // may be waiting on, and joins it.
  void stop(const std::function<void()>& wake = {}) {
    if (!thread_.joinable()) return;
    {
      std::lock_guard lock(mutex_);
      stopping_ = true;
    }
    cv_.notify_all();
    if (wake) wake();
    thread_.join();
    state = DriverState::Stopped;
  }
  bool stopping() const { return stopping_; }
  // Sleeps `ns` or until stop(); false when stopping.
  bool wait(int64_t ns) {
    std::unique_lock lock(mutex_);
    cv_.wait_for(lock, std::chrono::nanoseconds(ns), [&] { return stopping_.load(); });
    return !stopping_;
  }

  std::atomic<DriverState> state{DriverState::Stopped};

 private:
  std::thread thread_;
  std::atomic<bool> stopping_{false};
  std::mutex mutex_;
  std::condition_variable cv_;
};

}  // namespace stipple::drivers
