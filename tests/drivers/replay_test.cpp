#include <gtest/gtest.h>

#include <fstream>
#include <thread>

#include <opencv2/core.hpp>

#include "common/types/clock.hpp"
#include "drivers/calibration.hpp"
#include "drivers/rig.hpp"
#include "tests/support/test_support.hpp"
#include "tests/support/waiting.hpp"

namespace stipple::drivers {
namespace {
namespace fs = std::filesystem;

// A capture of `n` small pairs whose pixels encode the pair index.
fs::path make_capture(const test::TempDir& tmp, int n, int64_t right_id_offset = 3) {
  const auto calib = load_middlebury_calibration(test::middlebury_dir("ArtL") / "calib.txt");
  CaptureManifest header;
  header.rig = "unit";
  header.cameras[0] = {"L", "Mono8", 8};
  header.cameras[1] = {"R", "Mono8", 8};
  CaptureWriter w(tmp / "cap", header, calib);
  for (int i = 0; i < n; ++i) {
    FramePair p;
    p.capture_id = static_cast<uint64_t>(i);
    p.left.image = cv::Mat(calib.image_size, CV_8UC1, cv::Scalar(i));
    p.right.image = cv::Mat(calib.image_size, CV_8UC1, cv::Scalar(i));
    p.left.frame_id = 100 + static_cast<uint64_t>(i);
    p.right.frame_id = 100 + static_cast<uint64_t>(i + right_id_offset);
    p.left.timestamp_ns = 1'000'000'000 + i * 20'000'000;
    p.right.timestamp_ns = p.left.timestamp_ns + 1000;
    w.append(p);
  }
  return tmp / "cap";
}

TEST(Replay, DeliversEveryPairInOrderThroughTheSynchronizer) {
  test::TempDir tmp;
  RigOptions o;
  o.replay.path = make_capture(tmp, 5);
  o.replay.pace = ReplayPace::AsFastAsPossible;
  Rig rig(o);
  test::Inbox<FramePair> got;
  rig.start(got.sink());
  ASSERT_TRUE(got.wait_for(5, std::chrono::seconds(20)));
  for (int i = 0; i < 50 && !rig.finished(); ++i) std::this_thread::sleep_for(std::chrono::milliseconds(10));
  EXPECT_TRUE(rig.finished());
  rig.stop();
  const std::vector<FramePair> pairs = got.take();
  ASSERT_EQ(pairs.size(), 5u);
  for (size_t i = 0; i < 5; ++i) {
    EXPECT_EQ(pairs[i].capture_id, i);
    EXPECT_EQ(pairs[i].left.image.at<uint8_t>(0, 0), i);
    EXPECT_EQ(pairs[i].right.image.at<uint8_t>(0, 0), i);
    EXPECT_EQ(pairs[i].right.frame_id, pairs[i].left.frame_id + 3);
    EXPECT_EQ(pairs[i].timestamp_ns, 1'000'000'000 + static_cast<int64_t>(i) * 20'000'000);  // recorded
  }
  const RigStatus s = rig.status();
  EXPECT_EQ(s.sync.unpaired_left + s.sync.unpaired_right, 0u);
  EXPECT_EQ(s.cameras[0].counters.delivered, 5u);
  EXPECT_EQ(s.cameras[0].state, DriverState::Finished);
}

TEST(Replay, LoopContinuesIdsAndTimestamps) {
  test::TempDir tmp;
  RigOptions o;
  o.replay.path = make_capture(tmp, 3);
  o.replay.pace = ReplayPace::AsFastAsPossible;
  o.replay.loop = true;
  o.replay.max_captures = 7;
  Rig rig(o);
  test::Inbox<FramePair> got;
  rig.start(got.sink());
  ASSERT_TRUE(got.wait_for(7, std::chrono::seconds(20)));
  rig.stop();
  const std::vector<FramePair> pairs = got.take();
  ASSERT_EQ(pairs.size(), 7u);
  for (size_t i = 1; i < 7; ++i) {
    EXPECT_GT(pairs[i].left.frame_id, pairs[i - 1].left.frame_id);
    EXPECT_GT(pairs[i].timestamp_ns, pairs[i - 1].timestamp_ns);
    EXPECT_EQ(pairs[i].left.image.at<uint8_t>(0, 0), i % 3);
  }
}

TEST(Replay, RealTimeFollowsRecordedTimestamps) {
  test::TempDir tmp;
  RigOptions o;
  o.replay.path = make_capture(tmp, 6);  // 20 ms apart: 100 ms from first to last
  o.replay.pace = ReplayPace::RealTime;
  Rig rig(o);
  test::Inbox<FramePair> got;
  const int64_t t0 = now_ns();
  rig.start(got.sink());
  ASSERT_TRUE(got.wait_for(6, std::chrono::seconds(20)));
  rig.stop();
  const std::vector<FramePair> pairs = got.take();
  // Never early: pair i comes at least i * 20 ms after the start. Lateness is not
  // asserted beyond "not as fast as possible" (a loaded machine delays any pair).
  for (size_t i = 0; i < pairs.size(); ++i)
    EXPECT_GE(pairs[i].host_arrival_ns - t0, static_cast<int64_t>(i) * 20'000'000) << "pair " << i;
  const double span_ms = static_cast<double>(pairs.back().host_arrival_ns - pairs.front().host_arrival_ns) / 1e6;
  EXPECT_GT(span_ms, 50.0);
  EXPECT_LT(span_ms, 1000.0);
}

TEST(Replay, CorruptImageSkipsThatCaptureAndGoesOn) {
  test::TempDir tmp;
  const fs::path cap = make_capture(tmp, 4);
  std::ofstream(cap / "left" / "000002.png", std::ios::trunc) << "not a png";
  RigOptions o;
  o.replay.path = cap;
  o.replay.pace = ReplayPace::AsFastAsPossible;
  Rig rig(o);
  test::Inbox<FramePair> got;
  rig.start(got.sink());
  ASSERT_TRUE(got.wait_for(3, std::chrono::seconds(20)));
  for (int i = 0; i < 100 && !rig.finished(); ++i) std::this_thread::sleep_for(std::chrono::milliseconds(10));
  rig.stop();
  const std::vector<FramePair> pairs = got.take();
  ASSERT_EQ(pairs.size(), 3u);
  EXPECT_EQ(pairs[2].left.image.at<uint8_t>(0, 0), 3);
  const RigStatus s = rig.status();
  EXPECT_EQ(s.cameras[0].counters.failures, 1u);
  EXPECT_EQ(s.sync.unpaired_right, 1u);  // its partner, dropped and counted
}

TEST(Replay, StopIsPromptInRealTime) {
  test::TempDir tmp;
  RigOptions o;
  o.replay.path = make_capture(tmp, 1);  // one pair: the period option applies
  o.replay.loop = true;
  o.replay.period_ns = 10'000'000'000;
  Rig rig(o);
  test::Inbox<FramePair> got;
  rig.start(got.sink());
  std::this_thread::sleep_for(std::chrono::milliseconds(50));
  const auto t0 = std::chrono::steady_clock::now();
  rig.stop();
  EXPECT_LT(std::chrono::steady_clock::now() - t0, std::chrono::milliseconds(500));
}

TEST(Replay, DeliversTheRecordedCaptureIds) {
  // A recording whose rig skipped capture ids (pairs it could not write) and whose
  // right camera's numbering jumped midway: the replay pairs and names every pair
  // as recorded, so the sampler seed mix(seed, capture_id) is the live one.
  test::TempDir tmp;
  const auto calib = load_middlebury_calibration(test::middlebury_dir("ArtL") / "calib.txt");
  CaptureManifest header;
  header.rig = "gaps";
  header.cameras[0] = {"L", "Mono8", 8};
  header.cameras[1] = {"R", "Mono8", 8};
  CaptureWriter w(tmp / "cap", header, calib);
  const uint64_t recorded[] = {17, 18, 20, 21};
  for (int i = 0; i < 4; ++i) {
    FramePair p;
    p.capture_id = recorded[i];
    p.left.image = cv::Mat(calib.image_size, CV_8UC1, cv::Scalar(i));
    p.right.image = cv::Mat(calib.image_size, CV_8UC1, cv::Scalar(i));
    p.left.frame_id = 100 + static_cast<uint64_t>(i);
    p.right.frame_id = (i < 2 ? 5 : 9000) + static_cast<uint64_t>(i);
    p.left.timestamp_ns = 1'000'000'000 + i * 20'000'000;
    p.right.timestamp_ns = p.left.timestamp_ns + 1000;
    w.append(p);
  }
  RigOptions o;
  o.replay.path = tmp / "cap";
  o.replay.pace = ReplayPace::AsFastAsPossible;
  o.replay.loop = true;
  o.replay.max_captures = 8;
  Rig rig(o);
  test::Inbox<FramePair> got;
  rig.start(got.sink());
  ASSERT_TRUE(got.wait_for(8, std::chrono::seconds(20)));
  rig.stop();
  const std::vector<FramePair> pairs = got.take();
  ASSERT_EQ(pairs.size(), 8u);
  // The second pass continues above the recorded range (17..21: 5 ids).
  const uint64_t expected[] = {17, 18, 20, 21, 22, 23, 25, 26};
  for (size_t i = 0; i < 8; ++i) {
    EXPECT_EQ(pairs[i].capture_id, expected[i]) << "pair " << i;
    EXPECT_EQ(pairs[i].left.image.at<uint8_t>(0, 0), i % 4);
    EXPECT_EQ(pairs[i].right.image.at<uint8_t>(0, 0), i % 4);
  }
  EXPECT_EQ(rig.status().sync.unpaired_left + rig.status().sync.unpaired_right, 0u);
}

// A looped replay decodes each image once: with the capture's images gone after the
// first pass, later passes still deliver them, the same bytes. Without the cache
// (cache_mib 0) they fail, counted.
TEST(Replay, LoopedPassesDeliverTheFirstPassDecodedImages) {
  for (const uint64_t cache_mib : {256u, 0u}) {
    test::TempDir tmp;
    RigOptions o;
    o.replay.path = make_capture(tmp, 2);
    o.replay.pace = ReplayPace::AsFastAsPossible;
    o.replay.loop = true;
    o.replay.max_captures = 6;
    o.replay.cache_mib = cache_mib;
    Rig rig(o);
    test::Inbox<FramePair> got;
    auto sink = got.sink();
    // Lockstep: while the first pass's last pair is being delivered, neither side has
    // read a frame of the second pass yet.
    rig.start([&](FramePair&& p) {
      if (p.capture_id == 1)
        for (const char* side : {"left", "right"}) fs::remove_all(o.replay.path / side);
      sink(std::move(p));
    });
    got.wait_for(6, std::chrono::seconds(cache_mib ? 20 : 2));
    rig.stop();
    const std::vector<FramePair> pairs = got.take();
    if (cache_mib == 0) {
      EXPECT_EQ(pairs.size(), 2u);
      EXPECT_EQ(rig.status().cameras[0].counters.failures, 4u);
      continue;
    }
    ASSERT_EQ(pairs.size(), 6u);
    for (size_t i = 0; i < 6; ++i) {
      EXPECT_EQ(pairs[i].capture_id, i) << "pair " << i;
      EXPECT_EQ(cv::countNonZero(pairs[i].left.image != static_cast<int>(i % 2)), 0) << "pair " << i;
      EXPECT_EQ(cv::countNonZero(pairs[i].right.image != static_cast<int>(i % 2)), 0) << "pair " << i;
    }
    EXPECT_EQ(rig.status().cameras[0].counters.failures, 0u);
  }
}

}  // namespace
}  // namespace stipple::drivers
