#include "daemon/notify.hpp"

#include <spdlog/spdlog.h>
#include <systemd/sd-daemon.h>

#include <cstdlib>

#include "common/types/clock.hpp"

namespace stipple::daemon {
namespace {

// STATUS= is one line.
std::string one_line(std::string s) {
  for (char& c : s)
    if (c == '\n') c = ' ';
  return s;
}

}  // namespace

Notifier::Notifier() {
  const char* socket = std::getenv("NOTIFY_SOCKET");
  enabled_ = socket && *socket;
  uint64_t usec = 0;
  if (sd_watchdog_enabled(0, &usec) > 0 && usec > 0) watchdog_ = std::chrono::microseconds(usec);
}

void Notifier::send(const std::string& message) {
  if (!enabled_) return;
  const int r = sd_notify(0, message.c_str());
  if (r < 0) spdlog::debug("sd_notify failed: {}", r);
}

void Notifier::ready(const std::string& status) {
  send("READY=1\nSTATUS=" + one_line(status));
}

void Notifier::reloading(const std::string& status) {
  // systemd >= 253 wants MONOTONIC_USEC with RELOADING=1 (Type=notify-reload); 252 ignores it.
  send("RELOADING=1\nMONOTONIC_USEC=" + std::to_string(now_ns(CLOCK_MONOTONIC) / 1000) +
       "\nSTATUS=" + one_line(status));
}

void Notifier::stopping(const std::string& status) {
  send("STOPPING=1\nSTATUS=" + one_line(status));
}

void Notifier::status(const std::string& status) {
  send("STATUS=" + one_line(status));
}

void Notifier::watchdog() {
  send("WATCHDOG=1");
}

}  // namespace stipple::daemon
