#pragma once
// Signals as events: SIGINT, SIGTERM and SIGHUP are blocked in every thread (construct
// this before starting any) and collected by wait() on the main thread.
#include <chrono>
#include <optional>

namespace stipple::daemon {

class SignalWatcher {
 public:
  SignalWatcher();
  // The next pending signal, or nullopt after `timeout`.
  std::optional<int> wait(std::chrono::milliseconds timeout);
};

}  // namespace stipple::daemon
