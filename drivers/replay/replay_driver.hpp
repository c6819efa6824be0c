#pragma once
// The replay driver: a recorded capture (or a Middlebury scene) delivered as two
// per-camera streams, which the rig synchronizer pairs like live cameras.
//
// Each frame carries its pair's recorded capture id (Frame::capture_id; looped
// passes add the recorded id range each time), which the rig pairs by and gives the
// pair, so a replay seeds the sampler exactly as the recording rig did.
//
// The two streams advance in lockstep — a side delivers frame k only after the other
// side delivered frame k-1 — so a slow consumer slows the replay down instead of
// making one stream run ahead; no frame is lost to the replay itself.
//
// A looped replay decodes each image once: decoded frames are kept (up to cache_mib)
// and later passes deliver copies of them, so that a replay loop measures the
// pipeline the way a live rig would drive it (cameras deliver decoded frames), not
// the PNG decoder. The copies are the same bytes: the replay stays bit-for-bit.
#include <filesystem>
#include <memory>
#include <vector>

#include "drivers/camera_driver.hpp"
#include "drivers/capture.hpp"

namespace stipple::drivers {

enum class ReplayPace {
  RealTime,          // frames at their recorded time stamps (scaled by rate)
  AsFastAsPossible,  // as fast as the consumer takes them
};

struct ReplayOptions {
  std::filesystem::path path;  // capture directory or Middlebury scene directory
  ReplayPace pace = ReplayPace::RealTime;
  bool loop = false;                // start again after the last pair
  double rate = 1.0;                // RealTime: playback speed factor
  int64_t period_ns = 100'000'000;  // RealTime: frame period when the capture has no time stamps
  uint64_t max_captures = 0;        // stop after this many pairs (0: no limit)
  uint64_t cache_mib = 256;         // loop: decoded frames kept for later passes (0: decode every time)
};

// The two cameras of one replayed capture: [left, right]. `capture` is the opened
// capture (open_capture), whose calibration the rig uses.
std::vector<std::unique_ptr<CameraDriver>> make_replay_cameras(const ReplayOptions& options, const Capture& capture);

}  // namespace stipple::drivers
