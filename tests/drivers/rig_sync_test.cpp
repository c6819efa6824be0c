#include "drivers/rig_sync.hpp"

#include <gtest/gtest.h>

#include <algorithm>
#include <cmath>
#include <iostream>
#include <map>
#include <random>
#include <set>
#include <vector>

namespace stipple::drivers {
namespace {

// Each frame carries its true capture index in the image's only pixel, so a test can
// tell a mismatched pair from a right one whatever the ids and time stamps say.
Frame frame(Side side, uint64_t truth, uint64_t id, int64_t t_ns) {
  Frame f;
  f.side = side;
  f.frame_id = id;
  f.timestamp_ns = t_ns;
  f.image = cv::Mat(1, 1, CV_32SC1, cv::Scalar(static_cast<int>(truth)));
  return f;
}
int truth(const Frame& f) {
  return f.image.at<int>(0, 0);
}

struct Recorder {
  std::vector<FramePair> pairs;
  RigSynchronizer::PairSink sink() {
    return [this](FramePair&& p) { pairs.push_back(std::move(p)); };
  }
  int mismatched() const {
    int n = 0;
    for (const auto& p : pairs) n += truth(p.left) != truth(p.right);
    return n;
  }
};

constexpr int64_t kPeriod = 33'333'333;  // 30 fps

TEST(RigSync, DroppedFrameOnOneSideByTimestamp) {
  Recorder rec;
  RigSynchronizer sync({PairBy::Timestamp, kPeriod / 2, 0, 8}, rec.sink());
  for (uint64_t k = 0; k < 10; ++k) {
    const int64_t t = static_cast<int64_t>(k) * kPeriod;
    sync.push(frame(Side::Left, k, k, t));
    if (k != 4) sync.push(frame(Side::Right, k, k, t + 200'000));
  }
  sync.flush();
  EXPECT_EQ(rec.pairs.size(), 9u);
  EXPECT_EQ(rec.mismatched(), 0);
  const auto c = sync.counters();
  EXPECT_EQ(c.pairs, 9u);
  EXPECT_EQ(c.unpaired_left, 1u);
  EXPECT_EQ(c.unpaired_right, 0u);
}

TEST(RigSync, JitterWithinToleranceAllPair) {
  Recorder rec;
  RigSynchronizer sync({PairBy::Timestamp, 2'000'000, 0, 8}, rec.sink());
  const int64_t jitter[] = {1'900'000, -1'500'000, 0, 700'000, -1'999'000, 1'000'000};
  for (uint64_t k = 0; k < 60; ++k) {
    const int64_t t = static_cast<int64_t>(k) * kPeriod;
    // Arrival order alternates, as two capture threads would.
    Frame l = frame(Side::Left, k, k, t), r = frame(Side::Right, k, k + 100, t + jitter[k % 6]);
    if (k % 2) {
      sync.push(std::move(r));
      sync.push(std::move(l));
    } else {
      sync.push(std::move(l));
      sync.push(std::move(r));
    }
  }
  EXPECT_EQ(rec.pairs.size(), 60u);
  EXPECT_EQ(rec.mismatched(), 0);
  for (size_t i = 0; i < rec.pairs.size(); ++i) EXPECT_EQ(rec.pairs[i].capture_id, i);
}

TEST(RigSync, OutOfToleranceFramesAreDroppedAndCounted) {
  Recorder rec;
  RigSynchronizer sync({PairBy::Timestamp, 1'000'000, 0, 8}, rec.sink());
  int expected_unpaired = 0;
  for (uint64_t k = 0; k < 20; ++k) {
    const int64_t t = static_cast<int64_t>(k) * kPeriod;
    const bool late = k % 5 == 2;  // this right frame is 3 ms off: no partner
    sync.push(frame(Side::Left, k, k, t));
    sync.push(frame(Side::Right, k, k, t + (late ? 3'000'000 : 100'000)));
    expected_unpaired += late;
  }
  sync.flush();
  EXPECT_EQ(rec.mismatched(), 0);
  const auto c = sync.counters();
  EXPECT_EQ(c.pairs, 20u - static_cast<unsigned>(expected_unpaired));
  EXPECT_EQ(c.unpaired_left, static_cast<unsigned>(expected_unpaired));
  EXPECT_EQ(c.unpaired_right, static_cast<unsigned>(expected_unpaired));
  // Every frame is accounted for: paired or counted.
  EXPECT_EQ(2 * c.pairs + c.unpaired_left + c.unpaired_right, 40u);
}

TEST(RigSync, FrameIdsWithOffsetAndADropOnEachSide) {
  Recorder rec;
  RigSynchronizer sync({PairBy::FrameId, 0, 500, 8}, rec.sink());
  for (uint64_t k = 0; k < 30; ++k) {
    // Time stamps are useless here (independent clocks); ids decide.
    if (k != 7) sync.push(frame(Side::Left, k, 10 + k, static_cast<int64_t>(k) * 999));
    if (k != 12 && k != 13) sync.push(frame(Side::Right, k, 510 + k, 123'456'789 + static_cast<int64_t>(k)));
  }
  sync.flush();
  EXPECT_EQ(rec.mismatched(), 0);
  const auto c = sync.counters();
  EXPECT_EQ(c.pairs, 27u);
  EXPECT_EQ(c.unpaired_left, 2u);   // partners of the right drops
  EXPECT_EQ(c.unpaired_right, 1u);  // partner of the left drop
}

TEST(RigSync, OneSideRunningAheadIsBounded) {
  Recorder rec;
  RigSynchronizer sync({PairBy::FrameId, 0, 0, 4}, rec.sink());
  for (uint64_t k = 0; k < 10; ++k) sync.push(frame(Side::Left, k, k, 0));
  EXPECT_EQ(sync.counters().unpaired_left, 6u);  // only max_pending are held
  for (uint64_t k = 6; k < 10; ++k) sync.push(frame(Side::Right, k, k, 0));
  EXPECT_EQ(rec.pairs.size(), 4u);
  EXPECT_EQ(rec.mismatched(), 0);
}

TEST(RigSync, PairCarriesLaterArrivalAndLeftTimestamp) {
  Recorder rec;
  RigSynchronizer sync({PairBy::FrameId, 0, 0, 4}, rec.sink());
  Frame l = frame(Side::Left, 0, 1, 1000), r = frame(Side::Right, 0, 1, 2000);
  l.host_arrival_ns = 50;
  r.host_arrival_ns = 40;
  sync.push(std::move(r));
  sync.push(std::move(l));
  ASSERT_EQ(rec.pairs.size(), 1u);
  EXPECT_EQ(rec.pairs[0].timestamp_ns, 1000);
  EXPECT_EQ(rec.pairs[0].host_arrival_ns, 50);
  EXPECT_EQ(rec.pairs[0].left.side, Side::Left);
  EXPECT_EQ(rec.pairs[0].right.side, Side::Right);
}

// --- a simulated rig: true exposure times, two camera clocks, ids, host arrivals ---

// One camera of a simulated rig. Capture k is exposed at true time k * period (ns);
// the camera stamps it in its own clock, clock_offset + (1 + drift) * true time +
// jitter, numbers it first_id + k (wrapped as the camera wraps), and it reaches the
// host `latency` (+ jitter) later.
struct SimCamera {
  uint64_t first_id = 1;
  IdWrap wrap = IdWrap::None;
  int64_t clock_offset_ns = 0;
  double drift = 0;                    // relative rate error of the camera clock
  int64_t stamp_jitter_ns = 0;         // uniform in [-j, j]
  int64_t latency_ns = 3'000'000;      // exposure to host arrival
  int64_t arrival_jitter_ns = 0;       // uniform in [-j, j]
  std::set<int> dropped;               // captures this camera never delivers
  std::set<int> late;                  // capture k arrives after capture k + 1
  std::set<int> repeated;              // delivered twice (as some drivers do after a drop)
  std::map<int, uint32_t> epoch_from;  // from capture k on, ids restart at first_id with this epoch
};

struct SimRig {
  int captures = 200;
  int64_t period_ns = kPeriod;
  SimCamera cam[2];
  uint32_t seed = 1;
};

uint64_t wrapped_id(IdWrap wrap, uint64_t id) {
  switch (wrap) {
    case IdWrap::None: return id;
    case IdWrap::GigE16: return (id - 1) % 65535 + 1;  // 1..65535, 0 skipped
    case IdWrap::U16: return id % 65536;
    case IdWrap::U32: return id % (uint64_t{1} << 32);
  }
  return id;
}

// Every frame the rig delivers, in host arrival order (as two capture threads would
// push them).
std::vector<Frame> simulate(const SimRig& rig) {
  std::mt19937_64 rng(rig.seed);
  auto jitter = [&](int64_t j) { return j == 0 ? 0 : std::uniform_int_distribution<int64_t>(-j, j)(rng); };
  std::vector<Frame> out;
  for (const Side side : {Side::Left, Side::Right}) {
    const SimCamera& c = rig.cam[static_cast<int>(side)];
    std::vector<Frame> mine;
    uint64_t id = c.first_id;
    uint32_t epoch = 0;
    for (int k = 0; k < rig.captures; ++k) {
      if (auto it = c.epoch_from.find(k); it != c.epoch_from.end()) {
        epoch = it->second;
        id = c.first_id;
      }
      const int64_t t_true = 1'000'000'000 + static_cast<int64_t>(k) * rig.period_ns;
      const int64_t stamp = c.clock_offset_ns +
                            static_cast<int64_t>(std::llround((1.0 + c.drift) * static_cast<double>(t_true))) +
                            jitter(c.stamp_jitter_ns);
      Frame f = frame(side, static_cast<uint64_t>(k), wrapped_id(c.wrap, id++), stamp);
      f.host_arrival_ns = t_true + c.latency_ns + jitter(c.arrival_jitter_ns);
      f.id_epoch = epoch;
      if (c.dropped.count(k)) continue;
      mine.push_back(f);
    }
    // Reordering: capture k arrives just after k + 1.
    for (size_t i = 0; i + 1 < mine.size(); ++i)
      if (c.late.count(truth(mine[i])) && truth(mine[i + 1]) == truth(mine[i]) + 1)
        std::swap(mine[i].host_arrival_ns, mine[i + 1].host_arrival_ns);
    for (const Frame& f : mine) {
      out.push_back(f);
      if (c.repeated.count(truth(f))) {
        Frame again = f;
        again.host_arrival_ns += 1'000'000;
        out.push_back(again);
      }
    }
  }
  std::stable_sort(out.begin(), out.end(),
                   [](const Frame& a, const Frame& b) { return a.host_arrival_ns < b.host_arrival_ns; });
  return out;
}

// Captures both cameras delivered: the pairs a perfect synchronizer forms.
size_t possible_pairs(const SimRig& rig) {
  size_t n = 0;
  for (int k = 0; k < rig.captures; ++k) n += !rig.cam[0].dropped.count(k) && !rig.cam[1].dropped.count(k);
  return n;
}

struct Outcome {
  SyncCounters c;
  size_t pushed = 0;
  size_t pairs = 0;
  int mismatched = 0;
};

Outcome run(const SyncOptions& options, const SimRig& rig, Recorder& rec) {
  RigSynchronizer sync(options, rec.sink());
  const auto frames = simulate(rig);
  for (Frame f : frames) sync.push(std::move(f));
  sync.flush();
  Outcome o{sync.counters(), frames.size(), rec.pairs.size(), rec.mismatched()};
  std::cout << "pairs " << o.c.pairs << " of " << possible_pairs(rig) << " possible, frames " << o.pushed
            << ", unpaired " << o.c.unpaired_left << "+" << o.c.unpaired_right << ", reordered " << o.c.reordered_left
            << "+" << o.c.reordered_right << ", duplicates " << o.c.duplicates << ", invalid ids " << o.c.invalid_ids
            << ", restarts " << o.c.restarts << ", offsets learned " << o.c.offsets_learned << ", right id offset "
            << o.c.right_id_offset << ", clock offset " << (o.c.clock_offset_valid ? o.c.clock_offset_ns : 0)
            << " ns, mismatched " << o.mismatched << "\n";
  return o;
}

// Zero mismatched pairs and every frame accounted for: paired or counted.
void expect_sound(const Outcome& o) {
  EXPECT_EQ(o.mismatched, 0);
  EXPECT_EQ(o.c.pairs, o.pairs);
  EXPECT_EQ(2 * o.c.pairs + o.c.unpaired_left + o.c.unpaired_right, o.pushed);
}

SyncOptions by_id_learned(IdWrap wrap) {
  SyncOptions o;
  o.by = PairBy::FrameId;
  o.learn_id_offset = true;
  o.id_wrap = wrap;
  return o;
}

SyncOptions by_time_estimated(int64_t period) {
  SyncOptions o;
  o.by = PairBy::Timestamp;
  o.tolerance_ns = period / 2;  // the config's default when it knows the frame rate
  o.estimate_clock_offset = true;
  o.frame_period_ns = period;
  return o;
}

TEST(RigSyncSim, GigEIdsWrapAt65535AndStartApart) {
  SimRig rig;
  rig.cam[0].first_id = 65500;  // wraps to 1 after 36 captures
  rig.cam[1].first_id = 17;
  rig.cam[0].wrap = rig.cam[1].wrap = IdWrap::GigE16;
  rig.cam[0].arrival_jitter_ns = rig.cam[1].arrival_jitter_ns = 4'000'000;
  rig.cam[1].clock_offset_ns = 987'654'321'000;  // the time stamps say nothing here
  Recorder rec;
  const Outcome o = run(by_id_learned(IdWrap::GigE16), rig, rec);
  expect_sound(o);
  EXPECT_EQ(o.c.pairs, possible_pairs(rig));
  EXPECT_EQ(o.c.offsets_learned, 1u);
  // right = left + offset modulo 65535: 17 - 65500 = -65483 = +52.
  EXPECT_EQ(o.c.right_id_offset, 52);
  EXPECT_TRUE(
      std::any_of(rec.pairs.begin(), rec.pairs.end(), [](const FramePair& p) { return p.left.frame_id == 65535; }));
  EXPECT_TRUE(std::any_of(rec.pairs.begin(), rec.pairs.end(), [](const FramePair& p) { return p.left.frame_id == 1; }));
  for (size_t i = 0; i < rec.pairs.size(); ++i) EXPECT_EQ(rec.pairs[i].capture_id, i);
}

TEST(RigSyncSim, ConfiguredOffsetAcrossTheWrapAndInvalidIdZero) {
  SimRig rig;
  rig.cam[0].first_id = 65530;
  rig.cam[1].first_id = 40;  // right = left + 45 (mod 65535)
  rig.cam[0].wrap = rig.cam[1].wrap = IdWrap::GigE16;
  rig.cam[1].dropped = {3, 50};
  SyncOptions opt;
  opt.by = PairBy::FrameId;
  opt.id_wrap = IdWrap::GigE16;
  opt.right_id_offset = 45 - 65535;  // the same offset, written the other way round
  Recorder rec;
  RigSynchronizer sync(opt, rec.sink());
  const auto frames = simulate(rig);
  // (Pushed in the loop, not inserted: GCC 12 -O3 warns falsely on vector::insert here.)
  for (size_t k = 0; k < frames.size(); ++k) {
    if (k == 20) sync.push(frame(Side::Left, 999, 0, 0));  // id 0: invalid on GigE
    Frame f = frames[k];
    sync.push(std::move(f));
  }
  sync.flush();
  const Outcome o{sync.counters(), frames.size() + 1, rec.pairs.size(), rec.mismatched()};
  expect_sound(o);
  EXPECT_EQ(o.c.pairs, possible_pairs(rig));
  EXPECT_EQ(o.c.invalid_ids, 1u);
  EXPECT_EQ(o.c.unpaired_left, 3u);  // the invalid frame and the partners of the two right drops
  EXPECT_EQ(o.c.offsets_learned, 0u);
}

TEST(RigSyncSim, CamerasStartingAtDifferentIdsWithTheFirstFrameLost) {
  SimRig rig;
  rig.cam[0].first_id = 1000;
  rig.cam[1].first_id = 1;
  rig.cam[0].dropped = {0};  // the left camera starts a frame late
  rig.cam[1].dropped = {1, 2};
  rig.cam[0].arrival_jitter_ns = rig.cam[1].arrival_jitter_ns = 5'000'000;
  Recorder rec;
  const Outcome o = run(by_id_learned(IdWrap::None), rig, rec);
  expect_sound(o);
  EXPECT_EQ(o.c.pairs, possible_pairs(rig));
  EXPECT_EQ(o.c.right_id_offset, -999);
  EXPECT_EQ(o.c.unpaired_right, 1u);  // capture 0, which had no left frame
  EXPECT_EQ(o.c.unpaired_left, 2u);
}

TEST(RigSyncSim, ClockOffsetOfSecondsWithDriftJitterAndDrops) {
  SimRig rig;
  rig.captures = 600;                           // 20 s at 30 fps
  rig.cam[1].clock_offset_ns = -7'300'000'000;  // the right camera's clock is 7.3 s behind
  rig.cam[1].drift = 400e-6;                    // and runs 400 ppm fast: +8 ms over the run
  rig.cam[0].stamp_jitter_ns = rig.cam[1].stamp_jitter_ns = 1'500'000;
  rig.cam[0].arrival_jitter_ns = rig.cam[1].arrival_jitter_ns = 4'000'000;
  rig.cam[1].latency_ns = 9'000'000;
  rig.cam[0].dropped = {5, 77, 78, 300};
  rig.cam[1].dropped = {0, 150, 420};
  Recorder rec;
  const Outcome o = run(by_time_estimated(rig.period_ns), rig, rec);
  expect_sound(o);
  EXPECT_EQ(o.c.pairs, possible_pairs(rig));
  EXPECT_EQ(o.c.unpaired_left, 3u);
  EXPECT_EQ(o.c.unpaired_right, 4u);
  // At the end of the run: offset + drift x true time.
  const double t_end = 1e9 + (rig.captures - 1) * static_cast<double>(rig.period_ns);
  const double true_offset = static_cast<double>(rig.cam[1].clock_offset_ns) + 400e-6 * t_end;
  ASSERT_TRUE(o.c.clock_offset_valid);
  EXPECT_NEAR(static_cast<double>(o.c.clock_offset_ns), true_offset, 1.5e6);
  // Without the estimate nothing pairs, and still nothing is mismatched.
  SyncOptions plain = by_time_estimated(rig.period_ns);
  plain.estimate_clock_offset = false;
  Recorder rec2;
  const Outcome none = run(plain, rig, rec2);
  expect_sound(none);
  EXPECT_EQ(none.c.pairs, 0u);
}

TEST(RigSyncSim, ReorderedFramesStillPairByIdAndByTime) {
  SimRig rig;
  rig.cam[0].first_id = 300;
  rig.cam[1].first_id = 5;
  rig.cam[0].late = {10, 40, 41 + 1, 90};
  rig.cam[1].late = {25, 60, 140};
  rig.cam[1].dropped = {61};  // a reordered frame's successor lost as well
  rig.cam[0].arrival_jitter_ns = rig.cam[1].arrival_jitter_ns = 2'000'000;
  {
    Recorder rec;
    const Outcome o = run(by_id_learned(IdWrap::U16), rig, rec);
    expect_sound(o);
    EXPECT_EQ(o.c.pairs, possible_pairs(rig));
    EXPECT_EQ(o.c.reordered_left, 4u);
    EXPECT_EQ(o.c.reordered_right, 2u);  // 60's successor was dropped: 60 arrives in order
  }
  {
    SimRig timed = rig;
    timed.cam[1].clock_offset_ns = 2'000'000'000;
    timed.cam[0].stamp_jitter_ns = timed.cam[1].stamp_jitter_ns = 1'000'000;
    Recorder rec;
    const Outcome o = run(by_time_estimated(rig.period_ns), timed, rec);
    expect_sound(o);
    EXPECT_EQ(o.c.pairs, possible_pairs(rig));
    EXPECT_EQ(o.c.reordered_left, 4u);
  }
}

TEST(RigSyncSim, RepeatedFramesAreDroppedAsDuplicates) {
  SimRig rig;
  rig.cam[0].repeated = {7, 8, 100};
  rig.cam[1].repeated = {50};
  rig.cam[1].first_id = 12;
  Recorder rec;
  const Outcome o = run(by_id_learned(IdWrap::None), rig, rec);
  expect_sound(o);
  EXPECT_EQ(o.c.pairs, possible_pairs(rig));
  EXPECT_EQ(o.c.duplicates, 4u);
  EXPECT_EQ(o.c.unpaired_left, 3u);
  EXPECT_EQ(o.c.unpaired_right, 1u);
}

TEST(RigSyncSim, AnnouncedRestartRelearnsTheIdOffset) {
  SimRig rig;
  rig.cam[0].first_id = 500;
  rig.cam[1].first_id = 9000;
  rig.cam[0].epoch_from = {{120, 1}};              // the left camera reconnects: ids from 500 again
  rig.cam[0].dropped = {115, 116, 117, 118, 119};  // the outage
  rig.cam[0].wrap = rig.cam[1].wrap = IdWrap::GigE16;
  rig.cam[0].arrival_jitter_ns = rig.cam[1].arrival_jitter_ns = 3'000'000;
  Recorder rec;
  const Outcome o = run(by_id_learned(IdWrap::GigE16), rig, rec);
  expect_sound(o);
  EXPECT_EQ(o.c.restarts, 1u);
  EXPECT_EQ(o.c.offsets_learned, 2u);
  EXPECT_EQ(o.c.pairs, possible_pairs(rig));
  EXPECT_EQ(o.c.right_id_offset, 9000 - 500 + 120);
}

TEST(RigSyncSim, UnannouncedRestartIsCaughtWithoutMismatches) {
  SimRig rig;
  rig.cam[1].first_id = 70;
  rig.cam[1].epoch_from = {{100, 0}};  // ids restart, but the driver says nothing
  rig.cam[0].arrival_jitter_ns = rig.cam[1].arrival_jitter_ns = 3'000'000;
  Recorder rec;
  const Outcome o = run(by_id_learned(IdWrap::None), rig, rec);
  expect_sound(o);
  EXPECT_EQ(o.c.restarts, 0u);
  EXPECT_EQ(o.c.offsets_learned, 2u);
  // The frames of the run that showed the jump are lost, counted; then pairs resume.
  EXPECT_GT(o.c.pairs, possible_pairs(rig) - 40);
  EXPECT_EQ(truth(rec.pairs.back().left), rig.captures - 1);
}

TEST(RigSyncSim, RecordedCaptureIdsDecideAndNameThePair) {
  Recorder rec;
  RigSynchronizer sync({PairBy::CaptureId, 0, 0, 8}, rec.sink());
  // Recorded ids with gaps: the pairs keep them (the sampler's seed follows them).
  const uint64_t recorded[] = {17, 18, 20, 21, 40};
  for (size_t k = 0; k < 5; ++k) {
    Frame l = frame(Side::Left, k, 1, 0), r = frame(Side::Right, k, 1, 0);  // ids and stamps useless
    l.capture_id = r.capture_id = recorded[k];
    if (k == 3) {
      sync.push(std::move(r));
      continue;  // the left frame of capture 21 was unreadable
    }
    sync.push(std::move(l));
    sync.push(std::move(r));
  }
  sync.flush();
  ASSERT_EQ(rec.pairs.size(), 4u);
  EXPECT_EQ(rec.mismatched(), 0);
  EXPECT_EQ(rec.pairs[0].capture_id, 17u);
  EXPECT_EQ(rec.pairs[2].capture_id, 20u);
  EXPECT_EQ(rec.pairs[3].capture_id, 40u);
  EXPECT_EQ(sync.counters().unpaired_right, 1u);
  // By frame id too, two frames of different recorded captures never pair.
  Recorder rec2;
  RigSynchronizer by_id({PairBy::FrameId, 0, 0, 8}, rec2.sink());
  Frame l = frame(Side::Left, 0, 5, 0), r = frame(Side::Right, 1, 5, 0);
  l.capture_id = 3;
  r.capture_id = 4;
  by_id.push(std::move(l));
  by_id.push(std::move(r));
  by_id.flush();
  EXPECT_TRUE(rec2.pairs.empty());
  EXPECT_EQ(by_id.counters().unpaired_left + by_id.counters().unpaired_right, 2u);
}

TEST(RigSyncSim, EverythingAtOnceOverManySeeds) {
  // Jitter, drops, reordering, repeats, an offset of seconds with drift, wrapping
  // ids starting apart: by id and by time, never a mismatch, every frame counted.
  for (uint32_t seed = 1; seed <= 20; ++seed) {
    std::mt19937 rng(seed);
    SimRig rig;
    rig.seed = seed;
    rig.captures = 400;
    rig.cam[0].first_id = 65535 - rng() % 200;
    rig.cam[1].first_id = 1 + rng() % 60000;
    rig.cam[0].wrap = rig.cam[1].wrap = IdWrap::GigE16;
    rig.cam[1].clock_offset_ns = std::uniform_int_distribution<int64_t>(-10'000'000'000, 10'000'000'000)(rng);
    rig.cam[1].drift = (static_cast<double>(rng() % 1000) - 500.0) * 1e-6;
    rig.cam[0].stamp_jitter_ns = rig.cam[1].stamp_jitter_ns = 2'000'000;
    rig.cam[0].arrival_jitter_ns = rig.cam[1].arrival_jitter_ns = 5'000'000;
    for (auto& c : rig.cam)
      for (int i = 0; i < 8; ++i) {
        const int k = static_cast<int>(rng() % 400);
        switch (i % 3) {
          case 0: c.dropped.insert(k); break;
          case 1: c.late.insert(k); break;
          case 2: c.repeated.insert(k); break;
        }
      }
    Recorder by_id_rec, by_time_rec;
    const Outcome a = run(by_id_learned(IdWrap::GigE16), rig, by_id_rec);
    const Outcome b = run(by_time_estimated(rig.period_ns), rig, by_time_rec);
    SCOPED_TRACE("seed " + std::to_string(seed));
    expect_sound(a);
    expect_sound(b);
    EXPECT_GE(a.c.pairs + 2, possible_pairs(rig));
    EXPECT_GE(b.c.pairs + 2, possible_pairs(rig));
  }
}

}  // namespace
}  // namespace stipple::drivers
