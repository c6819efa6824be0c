#pragma once
// The rig synchronizer: pairs the frames of the left and right camera into captures.
// Pairs by frame (trigger) id — left id + right_id_offset == right id — or by time
// stamp within a tolerance. A frame that can no longer be paired is dropped and
// counted; a pair is never formed from frames of different captures.
//
// Thread-safe: push() may be called from both cameras' capture threads. The pair
// sink runs under the synchronizer's lock, in capture order, on the thread whose
// frame completed the pair; it must return quickly (the runner queues the pair).
#include <atomic>
#include <cstdint>
#include <deque>
#include <functional>
#include <mutex>

#include "common/types/frame.hpp"

namespace stipple::drivers {

enum class PairBy { FrameId, Timestamp };

struct SyncOptions {
  PairBy by = PairBy::Timestamp;
  int64_t tolerance_ns = 5'000'000;  // Timestamp: |t_left - t_right| allowed
  int64_t right_id_offset = 0;       // FrameId: right id = left id + offset
  size_t max_pending = 8;            // frames held per side while waiting for a partner
};

struct SyncCounters {
  uint64_t pairs = 0;
  uint64_t unpaired_left = 0;   // left frames dropped without a partner
  uint64_t unpaired_right = 0;  // right frames dropped without a partner
};

class RigSynchronizer {
 public:
  using PairSink = std::function<void(FramePair&&)>;
  RigSynchronizer(SyncOptions options, PairSink sink);

  void push(Frame&& frame);
  // Drops every pending frame (counted as unpaired): call when the stream ends.
  void flush();
  // Lock-free: safe to call from the pair sink.
  SyncCounters counters() const;

 private:
  bool matches(const Frame& a, const Frame& b) const;
  // True when `waiting` (a frame of the other side) can never pair with anything
  // newer than `incoming`.
  bool stale(const Frame& waiting, const Frame& incoming) const;
  void drop(Side side, size_t n);

  SyncOptions options_;
  PairSink sink_;
  mutable std::mutex mutex_;
  std::deque<Frame> pending_[2];
  std::atomic<uint64_t> pairs_{0}, unpaired_left_{0}, unpaired_right_{0};
};

}  // namespace stipple::drivers
