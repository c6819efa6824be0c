#include "drivers/rig_sync.hpp"

#include <algorithm>
#include <cstdlib>
#include <limits>

namespace stipple::drivers {
namespace {

constexpr size_t kPeriodSamples = 15;  // time steps kept per side for the period's median

int64_t median(std::vector<int64_t> v) {
  if (v.empty()) return 0;
  const auto mid = v.begin() + static_cast<std::ptrdiff_t>(v.size() / 2);
  std::nth_element(v.begin(), mid, v.end());
  return *mid;
}

int64_t arrival_ns(const Frame& f) {
  return f.host_arrival_ns != 0 ? f.host_arrival_ns : f.timestamp_ns;
}

int index(Side s) {
  return static_cast<int>(s);
}

Side other(Side s) {
  return s == Side::Left ? Side::Right : Side::Left;
}

}  // namespace

RigSynchronizer::RigSynchronizer(SyncOptions options, PairSink sink) : options_(options), sink_(std::move(sink)) {
  options_.max_pending = std::max<size_t>(options_.max_pending, 1);
  options_.offset_window = std::max<size_t>(options_.offset_window, 1);
  options_.learn_pairs = std::max<size_t>(options_.learn_pairs, 1);
  options_.reorder_window = std::max(options_.reorder_window, 0);
  id_offset_ = options_.right_id_offset;
  id_offset_known_ = !(options_.by == PairBy::FrameId && options_.learn_id_offset);
  right_id_offset_ = id_offset_;
}

int64_t RigSynchronizer::wrap() const {
  switch (options_.id_wrap) {
    case IdWrap::None: return 0;
    case IdWrap::GigE16: return 65535;
    case IdWrap::U16: return 65536;
    case IdWrap::U32: return int64_t{1} << 32;
  }
  return 0;
}

int64_t RigSynchronizer::id_diff(int64_t a, int64_t b) const {
  const int64_t w = options_.by == PairBy::FrameId ? wrap() : 0;
  if (w == 0) return a - b;
  int64_t d = ((a - b) % w + w) % w;  // [0, w)
  if (d >= (w + 1) / 2) d -= w;       // nearest: [-w/2, w/2)
  return d;
}

int64_t RigSynchronizer::key_of(const Entry& e) const {
  if (options_.by == PairBy::FrameId && e.frame.side == Side::Left) return e.key + id_offset_;
  return e.key;
}

int64_t RigSynchronizer::corrected_ns(const Entry& e) const {
  if (e.frame.side == Side::Right && options_.estimate_clock_offset) return e.frame.timestamp_ns - clock_offset_;
  return e.frame.timestamp_ns;
}

bool RigSynchronizer::matches(const Entry& a, const Entry& b) const {
  // Recorded pairs stay as recorded, whatever the ids or time stamps say.
  if (a.frame.capture_id && b.frame.capture_id && *a.frame.capture_id != *b.frame.capture_id) return false;
  switch (options_.by) {
    case PairBy::FrameId: return id_diff(key_of(a), key_of(b)) == 0;
    case PairBy::CaptureId: return a.key == b.key;
    case PairBy::Timestamp: return std::llabs(corrected_ns(a) - corrected_ns(b)) <= options_.tolerance_ns;
  }
  return false;
}

double RigSynchronizer::distance(const Entry& a, const Entry& b) const {
  if (options_.by != PairBy::Timestamp) return 0;
  return static_cast<double>(std::llabs(corrected_ns(a) - corrected_ns(b)));
}

bool RigSynchronizer::stale(const Entry& waiting, const Entry& incoming) const {
  // Frames of one camera arrive in order but for reordering by up to reorder_window
  // frames: a waiting frame further behind the incoming partner-side frame than that
  // can only meet newer frames from now on.
  if (options_.by == PairBy::Timestamp) {
    const int64_t slack = options_.tolerance_ns + options_.reorder_window * period_ns();
    return corrected_ns(incoming) - corrected_ns(waiting) > slack;
  }
  return id_diff(key_of(incoming), key_of(waiting)) > options_.reorder_window;
}

bool RigSynchronizer::learning() const {
  return (options_.by == PairBy::FrameId && !id_offset_known_) ||
         (options_.by == PairBy::Timestamp && options_.estimate_clock_offset && !clock_offset_known_);
}

int64_t RigSynchronizer::period_ns() const {
  if (options_.frame_period_ns > 0) return options_.frame_period_ns;
  std::vector<int64_t> all(sides_[0].deltas.begin(), sides_[0].deltas.end());
  all.insert(all.end(), sides_[1].deltas.begin(), sides_[1].deltas.end());
  return median(std::move(all));
}

bool RigSynchronizer::duplicate(SideState& s, int64_t key) const {
  return std::any_of(s.recent.begin(), s.recent.end(),
                     [&](int64_t k) { return options_.by == PairBy::Timestamp ? k == key : id_diff(key, k) == 0; });
}

void RigSynchronizer::note_frame(SideState& s, const Entry& e) {
  // The period from host arrival (the time stamp when there is none): host
  // nanoseconds whatever unit a camera clock ticks in.
  const int64_t t = arrival_ns(e.frame);
  if (!s.started) {
    s.started = true;
    s.newest_key = e.key;
    s.last_t = t;
  } else {
    const int64_t step = options_.by == PairBy::Timestamp ? 1 : id_diff(e.key, s.newest_key);
    const bool newer = options_.by == PairBy::Timestamp ? e.key > s.newest_key : step > 0;
    if (newer) {
      // The period from in-order steps; a drop shows as a double step, which the
      // median ignores (Timestamp) or the id step divides out (ids).
      if (t > s.last_t) {
        s.deltas.push_back((t - s.last_t) / step);
        if (s.deltas.size() > kPeriodSamples) s.deltas.pop_front();
      }
      s.newest_key = e.key;
      s.last_t = t;
    }
  }
  s.recent.push_back(e.key);
  while (s.recent.size() > 2 * options_.max_pending + 2) s.recent.pop_front();
}

void RigSynchronizer::drop_front(Side side, size_t n) {
  auto& q = pending_[index(side)];
  for (size_t i = 0; i < n && !q.empty(); ++i) {
    q.pop_front();
    drop_incoming(side);
  }
}

void RigSynchronizer::drop_incoming(Side side) {
  ++(side == Side::Left ? unpaired_left_ : unpaired_right_);
  ++unpaired_run_;
}

void RigSynchronizer::restart(Side side) {
  // Frames numbered before the restart cannot be compared with those after it.
  ++restarts_;
  if (options_.by == PairBy::CaptureId) return;  // recorded ids do not restart
  const bool estimated = options_.by == PairBy::Timestamp && options_.estimate_clock_offset;
  if (options_.by == PairBy::FrameId || estimated) drop_front(side, pending_[index(side)].size());
  sides_[index(side)] = SideState{};
  if (options_.by == PairBy::FrameId) id_offset_known_ = false;
  // A reconnected camera may have reset its clock as well.
  clock_offset_known_ = false;
  clock_window_.clear();
  clock_offset_valid_ = false;
}

void RigSynchronizer::emit(Entry&& l, Entry&& r) {
  FramePair pair;
  pair.left = std::move(l.frame);
  pair.right = std::move(r.frame);
  const std::optional<uint64_t> recorded = pair.left.capture_id ? pair.left.capture_id : pair.right.capture_id;
  if (recorded) {
    pair.capture_id = *recorded;
    next_capture_id_ = std::max(next_capture_id_, *recorded + 1);
  } else {
    pair.capture_id = next_capture_id_++;
  }
  pair.timestamp_ns = pair.left.timestamp_ns;
  pair.clock = pair.left.clock;
  pair.host_arrival_ns = std::max(pair.left.host_arrival_ns, pair.right.host_arrival_ns);

  clock_window_.push_back(pair.right.timestamp_ns - pair.left.timestamp_ns);
  while (clock_window_.size() > options_.offset_window) clock_window_.pop_front();
  const int64_t estimate = median({clock_window_.begin(), clock_window_.end()});
  if (options_.estimate_clock_offset) clock_offset_ = estimate;
  clock_offset_ns_ = estimate;
  clock_offset_valid_ = true;

  ++pairs_;
  unpaired_run_ = 0;
  sink_(std::move(pair));
}

void RigSynchronizer::place(Entry&& e) {
  const Side side = e.frame.side;
  auto& partners = pending_[index(other(side))];
  for (auto it = partners.begin(); it != partners.end();) {
    if (stale(*it, e) && !matches(*it, e)) {
      it = partners.erase(it);
      drop_incoming(other(side));
    } else {
      ++it;
    }
  }
  // The best partner: the first match (ids), or the closest in time (Timestamp).
  auto best = partners.end();
  for (auto it = partners.begin(); it != partners.end(); ++it) {
    if (!matches(*it, e)) continue;
    if (best == partners.end() || distance(*it, e) < distance(*best, e)) best = it;
    if (options_.by != PairBy::Timestamp) break;
  }
  if (best == partners.end()) {
    auto& mine = pending_[index(side)];
    mine.push_back(std::move(e));
    if (mine.size() > options_.max_pending) drop_front(side, mine.size() - options_.max_pending);
    return;
  }
  Entry partner = std::move(*best);
  partners.erase(best);
  if (side == Side::Left)
    emit(std::move(e), std::move(partner));
  else
    emit(std::move(partner), std::move(e));
}

void RigSynchronizer::try_learn() {
  const int64_t window = period_ns() / 2;
  if (window <= 0) return;  // no period yet: wait for a second frame
  auto& lefts = pending_[0];
  auto& rights = pending_[1];
  auto nearest = [](const Entry& x, const std::deque<Entry>& q) {
    auto best = q.end();
    int64_t best_d = std::numeric_limits<int64_t>::max();
    for (auto it = q.begin(); it != q.end(); ++it) {
      const int64_t d = std::llabs(arrival_ns(it->frame) - arrival_ns(x.frame));
      if (d < best_d) {
        best_d = d;
        best = it;
      }
    }
    return std::pair{best, best_d};
  };
  // Associations: left and right frames that are each other's nearest in arrival
  // time, within half a period.
  const bool ids = options_.by == PairBy::FrameId;
  std::vector<int64_t> candidates;
  for (const Entry& l : lefts) {
    const auto [r, d] = nearest(l, rights);
    if (r == rights.end() || d > window) continue;
    if (nearest(*r, lefts).first->seq != l.seq) continue;
    candidates.push_back(ids ? id_diff(r->key, l.key) : r->frame.timestamp_ns - l.frame.timestamp_ns);
  }
  size_t best_support = 0;
  int64_t best_value = 0;
  for (const int64_t c : candidates) {
    const size_t support = static_cast<size_t>(std::count_if(candidates.begin(), candidates.end(), [&](int64_t x) {
      return ids ? x == c : std::llabs(x - c) <= options_.tolerance_ns;
    }));
    if (support > best_support) {
      best_support = support;
      best_value = c;
    }
  }
  if (best_support < options_.learn_pairs || 4 * best_support < 3 * candidates.size()) return;
  if (ids) {
    id_offset_ = best_value;
    id_offset_known_ = true;
    right_id_offset_ = id_offset_;
  } else {
    clock_window_.clear();
    for (const int64_t c : candidates)
      if (std::llabs(c - best_value) <= options_.tolerance_ns) clock_window_.push_back(c);
    clock_offset_ = median({clock_window_.begin(), clock_window_.end()});
    clock_offset_known_ = true;
    clock_offset_ns_ = clock_offset_;
    clock_offset_valid_ = true;
  }
  ++offsets_learned_;
  // The held frames, in arrival order, now pair with the learned offset.
  std::vector<Entry> held;
  for (auto* q : {&lefts, &rights})
    for (auto& e : *q) held.push_back(std::move(e));
  lefts.clear();
  rights.clear();
  std::sort(held.begin(), held.end(), [](const Entry& a, const Entry& b) { return a.seq < b.seq; });
  for (auto& e : held) place(std::move(e));
}

void RigSynchronizer::push(Frame&& frame) {
  std::lock_guard lock(mutex_);
  const Side side = frame.side;
  SideState& st = sides_[index(side)];
  if (st.started && frame.id_epoch != st.epoch) restart(side);
  sides_[index(side)].epoch = frame.id_epoch;

  Entry e{std::move(frame), 0, seq_++};
  switch (options_.by) {
    case PairBy::FrameId: {
      const uint64_t id = e.frame.frame_id;
      if (options_.id_wrap == IdWrap::GigE16 && (id == 0 || id > 65535)) {
        ++invalid_ids_;
        return drop_incoming(side);
      }
      const int64_t w = wrap();
      e.key = options_.id_wrap == IdWrap::GigE16 ? static_cast<int64_t>(id) - 1
              : w > 0                            ? static_cast<int64_t>(id % static_cast<uint64_t>(w))
                                                 : static_cast<int64_t>(id);
      break;
    }
    case PairBy::CaptureId:
      if (!e.frame.capture_id) {
        ++invalid_ids_;
        return drop_incoming(side);
      }
      e.key = static_cast<int64_t>(*e.frame.capture_id);
      break;
    case PairBy::Timestamp: e.key = e.frame.timestamp_ns; break;
  }
  SideState& s = sides_[index(side)];
  if (duplicate(s, e.key)) {
    ++duplicates_;
    return drop_incoming(side);
  }
  const bool older = options_.by == PairBy::Timestamp ? e.key < s.newest_key : id_diff(e.key, s.newest_key) < 0;
  if (s.started && older) ++(side == Side::Left ? reordered_left_ : reordered_right_);
  note_frame(s, e);

  if (learning()) {
    auto& mine = pending_[index(side)];
    mine.push_back(std::move(e));
    if (mine.size() > options_.max_pending) drop_front(side, mine.size() - options_.max_pending);
    try_learn();
    return;
  }
  place(std::move(e));
  // A long run without a pair while offsets are learned: the numbering or the
  // clock jumped without a driver saying so. Learn again from what arrives next.
  const bool relearnable = (options_.by == PairBy::FrameId && options_.learn_id_offset) ||
                           (options_.by == PairBy::Timestamp && options_.estimate_clock_offset);
  if (relearnable && unpaired_run_ >= 4 * options_.max_pending) {
    unpaired_run_ = 0;
    if (options_.by == PairBy::FrameId)
      id_offset_known_ = false;
    else
      clock_offset_known_ = false;
    try_learn();
  }
}

void RigSynchronizer::flush() {
  std::lock_guard lock(mutex_);
  drop_front(Side::Left, pending_[0].size());
  drop_front(Side::Right, pending_[1].size());
}

SyncCounters RigSynchronizer::counters() const {
  SyncCounters c;
  c.pairs = pairs_.load();
  c.unpaired_left = unpaired_left_.load();
  c.unpaired_right = unpaired_right_.load();
  c.reordered_left = reordered_left_.load();
  c.reordered_right = reordered_right_.load();
  c.duplicates = duplicates_.load();
  c.invalid_ids = invalid_ids_.load();
  c.restarts = restarts_.load();
  c.offsets_learned = offsets_learned_.load();
  c.right_id_offset = right_id_offset_.load();
  c.clock_offset_valid = clock_offset_valid_.load();
  c.clock_offset_ns = clock_offset_ns_.load();
  return c;
}

}  // namespace stipple::drivers
