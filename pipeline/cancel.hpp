#pragma once
// Cooperative cancellation of long stages (sampling): the runner sets it, a stage
// polls it between passes and returns early with the cloud flagged `cancelled`.
#include <atomic>

namespace stipple::pipeline {

class CancelToken {
 public:
  void cancel() { flag_.store(true, std::memory_order_relaxed); }
  void reset() { flag_.store(false, std::memory_order_relaxed); }
  bool cancelled() const { return flag_.load(std::memory_order_relaxed); }

 private:
  std::atomic<bool> flag_{false};
};

}  // namespace stipple::pipeline
