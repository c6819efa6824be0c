#pragma once
// The service manager's side channel (sd_notify(3), Type=notify): READY=1, STATUS=,
// WATCHDOG=1, RELOADING=1 + MONOTONIC_USEC, STOPPING=1. Without NOTIFY_SOCKET every
// call does nothing.
//
// Main thread only (stippled sends every notification from there).
#include <chrono>
#include <optional>
#include <string>

namespace stipple::daemon {

class Notifier {
 public:
  Notifier();
  bool enabled() const { return enabled_; }
  // WATCHDOG_USEC, when the manager expects pings (ping at half of it).
  std::optional<std::chrono::microseconds> watchdog_period() const { return watchdog_; }

  void ready(const std::string& status);
  void reloading(const std::string& status);
  void stopping(const std::string& status);
  void status(const std::string& status);
  void watchdog();

 private:
  void send(const std::string& message);
  bool enabled_ = false;
  std::optional<std::chrono::microseconds> watchdog_;
};

}  // namespace stipple::daemon
