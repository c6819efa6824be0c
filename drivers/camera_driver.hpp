#pragma once
// The per-camera driver interface. One driver object per camera; each runs its own
// capture thread and pushes frames (push delivery).
//
// Threads: start() and stop() are called from one controlling thread. The sink runs
// on the driver's capture thread; it must return quickly (the rig synchronizer only
// queues or pairs). After stop() returns no sink call is running or will run.
// Buffers: see common/types/frame.hpp — frames own their pixels; SDK buffers go back
// to their stream on the capture thread before the frame is pushed.
#include <cstdint>
#include <functional>
#include <string>

#include "common/types/frame.hpp"

namespace stipple::drivers {

enum class DriverState { Stopped, Opening, Streaming, Stalled, Reconnecting, Finished, Failed };

constexpr const char* to_string(DriverState s) {
  switch (s) {
    case DriverState::Stopped: return "stopped";
    case DriverState::Opening: return "opening";
    case DriverState::Streaming: return "streaming";
    case DriverState::Stalled: return "stalled";
    case DriverState::Reconnecting: return "reconnecting";
    case DriverState::Finished: return "finished";
    case DriverState::Failed: return "failed";
  }
  return "unknown";
}

// Counters every driver keeps (zero where a driver has no such notion).
struct DriverCounters {
  uint64_t delivered = 0;        // frames pushed to the sink
  uint64_t failures = 0;         // frames lost to errors (incomplete, corrupt, undecodable)
  uint64_t underruns = 0;        // no buffer was free when a frame arrived
  uint64_t missing_packets = 0;  // GigE: packets never received
  uint64_t resent_packets = 0;   // GigE: packets received after a resend request
  uint64_t timeouts = 0;         // waits for a frame that timed out
  uint64_t sequence_gaps = 0;    // frames the camera numbered but never delivered
  uint64_t reconnects = 0;       // successful re-opens after the camera went away
};

class CameraDriver {
 public:
  using FrameSink = std::function<void(Frame&&)>;
  virtual ~CameraDriver() = default;

  // Human-readable identity: driver kind and camera id/serial ("replay:left").
  virtual std::string describe() const = 0;
  virtual void start(FrameSink sink) = 0;
  virtual void stop() = 0;
  virtual DriverState state() const = 0;
  virtual DriverCounters counters() const = 0;
};

}  // namespace stipple::drivers
