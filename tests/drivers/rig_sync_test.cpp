#include "drivers/rig_sync.hpp"

#include <gtest/gtest.h>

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

}  // namespace
}  // namespace stipple::drivers
