#include "drivers/rig_sync.hpp"

#include <cstdlib>

namespace stipple::drivers {

RigSynchronizer::RigSynchronizer(SyncOptions options, PairSink sink) : options_(options), sink_(std::move(sink)) {}

bool RigSynchronizer::matches(const Frame& a, const Frame& b) const {
  const Frame& l = a.side == Side::Left ? a : b;
  const Frame& r = a.side == Side::Left ? b : a;
  if (options_.by == PairBy::FrameId)
    return static_cast<int64_t>(l.frame_id) + options_.right_id_offset == static_cast<int64_t>(r.frame_id);
  return std::llabs(l.timestamp_ns - r.timestamp_ns) <= options_.tolerance_ns;
}

bool RigSynchronizer::stale(const Frame& waiting, const Frame& incoming) const {
  // Frames of one camera arrive in order, so a waiting frame older than the incoming
  // partner-side frame will only meet newer frames from now on.
  const Frame& l = waiting.side == Side::Left ? waiting : incoming;
  const Frame& r = waiting.side == Side::Left ? incoming : waiting;
  if (options_.by == PairBy::FrameId) {
    const int64_t key_l = static_cast<int64_t>(l.frame_id) + options_.right_id_offset;
    const int64_t key_r = static_cast<int64_t>(r.frame_id);
    return waiting.side == Side::Left ? key_l < key_r : key_r < key_l;
  }
  return waiting.timestamp_ns < incoming.timestamp_ns - options_.tolerance_ns;
}

void RigSynchronizer::drop(Side side, size_t n) {
  auto& q = pending_[static_cast<int>(side)];
  for (size_t i = 0; i < n && !q.empty(); ++i) {
    q.pop_front();
    ++(side == Side::Left ? unpaired_left_ : unpaired_right_);
  }
}

void RigSynchronizer::push(Frame&& frame) {
  std::lock_guard lock(mutex_);
  const Side other = frame.side == Side::Left ? Side::Right : Side::Left;
  auto& partners = pending_[static_cast<int>(other)];
  while (!partners.empty() && stale(partners.front(), frame) && !matches(partners.front(), frame)) drop(other, 1);
  // The best partner: the first match (FrameId), or the closest in time (Timestamp).
  auto best = partners.end();
  for (auto it = partners.begin(); it != partners.end(); ++it) {
    if (!matches(*it, frame)) continue;
    if (best == partners.end() ||
        std::llabs(it->timestamp_ns - frame.timestamp_ns) < std::llabs(best->timestamp_ns - frame.timestamp_ns))
      best = it;
    if (options_.by == PairBy::FrameId) break;
  }
  if (best == partners.end()) {
    auto& mine = pending_[static_cast<int>(frame.side)];
    mine.push_back(std::move(frame));
    if (mine.size() > options_.max_pending) drop(mine.back().side, mine.size() - options_.max_pending);
    return;
  }
  // Frames of the other side older than the partner can no longer pair.
  drop(other, static_cast<size_t>(best - partners.begin()));
  Frame partner = std::move(partners.front());
  partners.pop_front();
  const bool incoming_is_left = frame.side == Side::Left;
  FramePair pair;
  pair.left = std::move(incoming_is_left ? frame : partner);
  pair.right = std::move(incoming_is_left ? partner : frame);
  pair.capture_id = pairs_++;
  pair.timestamp_ns = pair.left.timestamp_ns;
  pair.clock = pair.left.clock;
  pair.host_arrival_ns = std::max(pair.left.host_arrival_ns, pair.right.host_arrival_ns);
  sink_(std::move(pair));
}

void RigSynchronizer::flush() {
  std::lock_guard lock(mutex_);
  drop(Side::Left, pending_[0].size());
  drop(Side::Right, pending_[1].size());
}

SyncCounters RigSynchronizer::counters() const {
  return {pairs_.load(), unpaired_left_.load(), unpaired_right_.load()};
}

}  // namespace stipple::drivers
