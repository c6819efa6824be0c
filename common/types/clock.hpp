#pragma once
// Timestamps are integer nanoseconds in a named clock (DESIGN.md, Conventions).
#include <cstdint>
#include <ctime>
#include <optional>
#include <string_view>

namespace stipple {

enum class Clock {
  Camera,         // the camera's own counter (free-running, offset from the host)
  Ptp,            // IEEE 1588 time shared by PTP-capable cameras
  HostMonotonic,  // CLOCK_MONOTONIC of this host
  HostRealtime,   // CLOCK_REALTIME of this host
};

constexpr std::string_view to_string(Clock c) {
  switch (c) {
    case Clock::Camera: return "camera";
    case Clock::Ptp: return "ptp";
    case Clock::HostMonotonic: return "host_monotonic";
    case Clock::HostRealtime: return "host_realtime";
  }
  return "host_monotonic";
}

constexpr std::optional<Clock> clock_from_string(std::string_view s) {
  for (Clock c : {Clock::Camera, Clock::Ptp, Clock::HostMonotonic, Clock::HostRealtime})
    if (to_string(c) == s) return c;
  return std::nullopt;
}

inline int64_t now_ns(clockid_t id = CLOCK_MONOTONIC) {
  timespec ts{};
  clock_gettime(id, &ts);
  return static_cast<int64_t>(ts.tv_sec) * 1'000'000'000 + ts.tv_nsec;
}

}  // namespace stipple
