#pragma once
// The rig synchronizer: pairs the frames of the left and right camera into captures.
//
// Three ways to pair (SyncOptions::by):
// - FrameId: trigger/frame ids, right id = left id + offset. The offset is configured,
//   or learned from the first frames (below). Ids may wrap (IdWrap: GigE Vision 1.x
//   block ids run 1..65535 and skip 0); every id comparison is a difference modulo the
//   wrap, which is unambiguous while the frames compared are less than half a wrap
//   apart (pending frames are a few periods apart).
// - Timestamp: |t_left - (t_right - clock offset)| <= tolerance, the closest partner
//   wins. With independent camera clocks the offset t_right - t_left is estimated:
//   learned from the first frames, then the median of the last `offset_window`
//   pairs (a robust moving estimate: it follows drift with a lag of about
//   drift x offset_window / 2 periods and ignores single late frames).
// - CaptureId: the recorded capture id each frame carries (replay).
// Whatever the mode, two frames that both carry a recorded capture id pair only when
// the ids are equal, and the pair takes that id (Frame::capture_id).
//
// Learning an offset (FrameId with learn_id_offset, Timestamp with
// estimate_clock_offset): frames are held while the two cameras' host arrival times
// (host_arrival_ns; the time stamps when a frame has none) associate them — each
// left frame with the right frame arriving closest to it, within half a frame
// period. When `learn_pairs` associations agree on one offset (and at least 3/4 of
// all do), it is taken and the held frames are paired with it. This assumes the two
// cameras' trigger-to-host latencies differ by less than half a period; a rig where
// they do not needs a configured offset. The id offset is learned again when a
// driver says its numbering restarted (Frame::id_epoch changed) — then the
// restarted side's held frames are dropped — or when 4 x max_pending frames in a row
// went unpaired (a restart nobody announced). The clock offset is learned again on a
// restart too (a reconnected camera may have reset its clock).
//
// Never mismatched, every frame accounted for: a frame is paired, or dropped and
// counted in unpaired_left/right — when it can no longer pair (the other side is
// more than `reorder_window` frames past it), when more than `max_pending` frames
// of its side wait, when it is a duplicate (same id or time stamp as a recent frame
// of its side, as some drivers re-deliver after a drop), when its id is invalid (0
// under IdWrap::GigE16), or at flush(). A frame arriving after its successor
// (reordering, counted in reordered_*) still pairs while it is within
// `reorder_window`; its pair is then delivered after the successor's, so capture
// ids follow delivery order.
//
// Thread-safe: push() may be called from both cameras' capture threads. The pair
// sink runs under the synchronizer's lock, on the thread whose frame completed the
// pair; it must return quickly (the runner queues the pair).
#include <atomic>
#include <cstdint>
#include <deque>
#include <functional>
#include <mutex>
#include <vector>

#include "common/types/frame.hpp"

namespace stipple::drivers {

enum class PairBy { FrameId, Timestamp, CaptureId };

// How frame ids wrap: None (64-bit counters, as the Aravis driver delivers them after
// unwrapping), GigE16 (1..65535, 0 invalid), U16 (0..65535), U32 (0..2^32-1).
enum class IdWrap { None, GigE16, U16, U32 };

struct SyncOptions {
  PairBy by = PairBy::Timestamp;
  int64_t tolerance_ns = 5'000'000;  // Timestamp: |t_left - (t_right - clock offset)| allowed
  int64_t right_id_offset = 0;       // FrameId: right id = left id + offset (initial value when learned)
  size_t max_pending = 8;            // frames held per side while waiting for a partner
  bool learn_id_offset = false;      // FrameId: learn right_id_offset from the first frames
  IdWrap id_wrap = IdWrap::None;
  bool estimate_clock_offset = false;  // Timestamp: independent clocks, estimate t_right - t_left
  int64_t frame_period_ns = 0;         // nominal frame period; 0: measured from the frames
  size_t offset_window = 16;           // pairs in the moving median of t_right - t_left
  size_t learn_pairs = 3;              // agreeing associations needed to learn an offset
  int reorder_window = 1;              // frames a frame may arrive late (after its successor)
};

struct SyncCounters {
  uint64_t pairs = 0;
  uint64_t unpaired_left = 0;    // left frames dropped without a partner
  uint64_t unpaired_right = 0;   // right frames dropped without a partner
  uint64_t reordered_left = 0;   // left frames that arrived after a later left frame
  uint64_t reordered_right = 0;  // right frames that arrived after a later right frame
  uint64_t duplicates = 0;       // re-delivered frames (also counted unpaired)
  uint64_t invalid_ids = 0;      // frames with an invalid id (also counted unpaired)
  uint64_t restarts = 0;         // id numbering restarts announced by a driver (id_epoch)
  uint64_t offsets_learned = 0;  // times an id or clock offset was learned
  int64_t right_id_offset = 0;   // FrameId: the offset in use (configured or learned)
  bool clock_offset_valid = false;
  int64_t clock_offset_ns = 0;  // median t_right - t_left over recent pairs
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
  struct Entry {
    Frame frame;
    int64_t key = 0;   // FrameId: id minus the wrap's first id; CaptureId: the capture id
    uint64_t seq = 0;  // push order
  };
  struct SideState {
    bool started = false;
    uint32_t epoch = 0;
    int64_t newest_key = 0;      // newest id / capture id / time stamp seen
    std::deque<int64_t> recent;  // keys of recent frames, for duplicates
    std::deque<int64_t> deltas;  // recent arrival steps per key step, for the period
    int64_t last_t = 0;          // arrival of the newest frame
  };

  int64_t wrap() const;                         // number of distinct ids before they repeat (0: no wrap)
  int64_t id_diff(int64_t a, int64_t b) const;  // a - b, modulo the wrap
  int64_t key_of(const Entry& e) const;         // FrameId/CaptureId: position in left-key space
  int64_t corrected_ns(const Entry& e) const;   // Timestamp: right side minus the clock offset
  bool matches(const Entry& a, const Entry& b) const;
  double distance(const Entry& a, const Entry& b) const;
  bool stale(const Entry& waiting, const Entry& incoming) const;
  bool learning() const;
  int64_t period_ns() const;
  bool duplicate(SideState& s, int64_t key) const;
  void note_frame(SideState& s, const Entry& e);
  void place(Entry&& e);  // pairs `e` or makes it wait
  void try_learn();
  void emit(Entry&& left, Entry&& right);
  void drop_front(Side side, size_t n);
  void drop_incoming(Side side);
  void restart(Side side);

  SyncOptions options_;
  PairSink sink_;
  mutable std::mutex mutex_;
  std::deque<Entry> pending_[2];
  SideState sides_[2];
  uint64_t seq_ = 0;
  uint64_t next_capture_id_ = 0;
  bool id_offset_known_ = true;
  int64_t id_offset_ = 0;
  bool clock_offset_known_ = false;
  int64_t clock_offset_ = 0;
  std::deque<int64_t> clock_window_;  // t_right - t_left of recent pairs
  uint64_t unpaired_run_ = 0;         // frames dropped in a row without a pair in between

  std::atomic<uint64_t> pairs_{0}, unpaired_left_{0}, unpaired_right_{0}, reordered_left_{0}, reordered_right_{0},
      duplicates_{0}, invalid_ids_{0}, restarts_{0}, offsets_learned_{0};
  std::atomic<int64_t> right_id_offset_{0}, clock_offset_ns_{0};
  std::atomic<bool> clock_offset_valid_{false};
};

}  // namespace stipple::drivers
