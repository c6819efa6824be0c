#pragma once
// The capture thread of a live driver (Aravis, V4L2, libcamera): one loop that runs
// until stop(), an interruptible sleep for its retries and back-offs, the state the
// driver reports, and the reconnect loop all three run on it.
#include <spdlog/spdlog.h>
#include <atomic>
#include <condition_variable>
#include <functional>
#include <mutex>
#include <string>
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

// What a driver plugs into run_with_reconnects.
struct ReconnectSteps {
  std::function<bool()> connected;        // a connection is held
  std::function<void()> open;             // makes one, or throws why it cannot
  std::function<void()> start;            // starts streaming on it, or throws
  std::function<std::string()> pump;      // streams; why it stopped ("": stop() was called)
  std::function<void()> drop;             // tears the connection down
  std::function<void()> count_reconnect;  // the driver's counter of successful re-opens
};

// Open, start, stream until a stall, drop, back off, again — until stop(). Back-off
// doubles from initial_ms to max_ms while the camera stays away and restarts at
// initial_ms once it streams; the first failure of an outage is a warning, the
// retries only debug output. The state follows: Opening, Streaming, Stalled,
// Reconnecting.
inline void run_with_reconnects(CaptureThread& capture, const std::string& name, int64_t initial_ms, int64_t max_ms,
                                const ReconnectSteps& steps) {
  constexpr int64_t kMs = 1'000'000;
  int64_t backoff_ms = initial_ms;
  bool lost_before = false;
  int64_t lost_at = 0;
  int failed_opens = 0;
  const auto now_ns = [] {
    return std::chrono::duration_cast<std::chrono::nanoseconds>(std::chrono::steady_clock::now().time_since_epoch())
        .count();
  };
  const auto back_off = [&] {
    const bool go_on = capture.wait(backoff_ms * kMs);
    backoff_ms = std::min<int64_t>(backoff_ms * 2, max_ms);
    return go_on;
  };
  while (!capture.stopping()) {
    if (!steps.connected()) {
      capture.state = lost_before ? DriverState::Reconnecting : DriverState::Opening;
      try {
        steps.open();
      } catch (const std::exception& e) {
        if (failed_opens++ == 0)
          spdlog::warn("{}: {}; retrying (backoff {} ms doubling to {} ms)", name, e.what(), backoff_ms, max_ms);
        else
          spdlog::debug("{}: retry {}: {}", name, failed_opens, e.what());
        if (!back_off()) break;
        continue;
      }
    }
    try {
      steps.start();
    } catch (const std::exception& e) {
      spdlog::warn("{}: cannot start streaming: {}", name, e.what());
      steps.drop();
      if (!lost_before) lost_at = now_ns();
      lost_before = true;
      if (!back_off()) break;
      continue;
    }
    if (lost_before) {
      steps.count_reconnect();
      spdlog::info("{}: streaming again {} ms after the stall ({} attempts)", name, (now_ns() - lost_at) / kMs,
                   failed_opens + 1);
    }
    lost_before = false;
    backoff_ms = initial_ms;
    failed_opens = 0;
    capture.state = DriverState::Streaming;
    const std::string why = steps.pump();
    if (why.empty()) break;  // stopped
    capture.state = DriverState::Stalled;
    spdlog::warn("{}: stalled ({}); reconnecting", name, why);
    steps.drop();
    lost_before = true;
    lost_at = now_ns();
    // A first pause gives a restarting or re-plugged camera a moment to settle.
    if (!back_off()) break;
  }
}

}  // namespace stipple::drivers
