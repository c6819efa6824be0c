#pragma once
// Test helpers for code that works on its own threads: an inbox the threads push into
// and the test waits on, and polling for a condition.
#include <chrono>
#include <condition_variable>
#include <functional>
#include <mutex>
#include <thread>
#include <vector>

namespace stipple::test {

// Items (frames, pairs) pushed by a driver thread, waited for by the test.
template <class T>
class Inbox {
 public:
  void push(T&& v) {
    std::lock_guard lock(mutex_);
    items_.push_back(std::move(v));
    cv_.notify_all();
  }
  bool wait_for(size_t n, std::chrono::milliseconds timeout = std::chrono::seconds(3)) {
    std::unique_lock lock(mutex_);
    return cv_.wait_for(lock, timeout, [&] { return items_.size() >= n; });
  }
  std::vector<T> take() {
    std::lock_guard lock(mutex_);
    return items_;
  }
  size_t size() {
    std::lock_guard lock(mutex_);
    return items_.size();
  }
  // A sink for the driver (CameraDriver::FrameSink for frames).
  std::function<void(T&&)> sink() {
    return [this](T&& v) { push(std::move(v)); };
  }

 private:
  std::mutex mutex_;
  std::condition_variable cv_;
  std::vector<T> items_;
};

// Polls `pred` every 2 ms until it holds or `timeout` passes; the last answer counts.
template <class Pred>
bool eventually(Pred pred, std::chrono::milliseconds timeout = std::chrono::seconds(5)) {
  for (const auto end = std::chrono::steady_clock::now() + timeout; std::chrono::steady_clock::now() < end;) {
    if (pred()) return true;
    std::this_thread::sleep_for(std::chrono::milliseconds(2));
  }
  return pred();
}

}  // namespace stipple::test
