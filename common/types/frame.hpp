#pragma once
// Frames and frame pairs as drivers deliver them.
//
// Ownership: a Frame owns its pixels (cv::Mat reference counting). A driver copies
// (or converts) each camera buffer into a Frame on its capture thread and gives the
// camera buffer back to its stream on that same thread before delivering the Frame,
// so no SDK buffer ever outlives the driver's capture loop.
#include <cstdint>
#include <opencv2/core/mat.hpp>
#include <optional>

#include "common/types/clock.hpp"

namespace stipple {

enum class Side : int { Left = 0, Right = 1 };

struct Frame {
  cv::Mat image;             // CV_8UC1 or CV_16UC1, unrectified, camera pixels
  int bit_depth = 8;         // significant bits (8, 10, 12, 16) for CV_16UC1 images
  uint64_t frame_id = 0;     // the camera's frame/trigger id (GigE: 16 bit, wraps, 0 invalid)
  int64_t timestamp_ns = 0;  // exposure time stamp in `clock`
  Clock clock = Clock::HostMonotonic;
  int64_t host_arrival_ns = 0;  // CLOCK_MONOTONIC when the frame reached the host
  Side side = Side::Left;
  // Incremented by the driver when its frame ids restart (camera reset, reconnect
  // with fresh numbering): the rig synchronizer then learns the id offset again.
  uint32_t id_epoch = 0;
  // Replay only: the recorded pair's capture id. The synchronizer gives the pair
  // this id (instead of its own counter), so a replay seeds the sampler as live did.
  std::optional<uint64_t> capture_id;
};

// One synchronized capture: the input of the pipeline.
struct FramePair {
  Frame left;
  Frame right;
  uint64_t capture_id = 0;   // rig-level counter of pairs, from 0 (replay: as recorded)
  int64_t timestamp_ns = 0;  // capture time stamp (the left frame's) in `clock`
  Clock clock = Clock::HostMonotonic;
  int64_t host_arrival_ns = 0;  // arrival of the later frame: latency is measured from here
};

}  // namespace stipple
