// The runners: capture order, drop-oldest with exact counts, Block mode losing
// nothing, cancellation, prompt stop, no sink call after stop, bounded queues, live
// sampler changes, and the streaming runner reproducing the serial one bit for bit.
#include <gtest/gtest.h>

#include <algorithm>
#include <chrono>
#include <condition_variable>
#include <cstring>
#include <filesystem>
#include <fstream>
#include <map>
#include <mutex>
#include <opencv2/core/utility.hpp>
#include <set>
#include <string>
#include <thread>

#include "drivers/capture.hpp"
#include "pipeline/opencv_threads.hpp"
#include "pipeline/runner.hpp"
#include "pipeline/streaming_runner.hpp"
#include "tests/support/test_support.hpp"
#include "tests/support/waiting.hpp"

namespace stipple::pipeline {
namespace {

using namespace std::chrono_literals;
using test::eventually;
using SteadyClock = std::chrono::steady_clock;

class Gate {
 public:
  void open() {
    std::lock_guard lock(m_);
    open_ = true;
    cv_.notify_all();
  }
  void wait() {
    std::unique_lock lock(m_);
    cv_.wait(lock, [&] { return open_; });
  }

 private:
  std::mutex m_;
  std::condition_variable cv_;
  bool open_ = false;
};

FramePair pair_with_id(uint64_t id) {
  FramePair p;
  p.capture_id = id;
  p.host_arrival_ns = now_ns();
  return p;
}

// What the sink saw, thread-safe.
struct Seen {
  std::mutex m;
  std::vector<uint64_t> ids;
  std::vector<uint64_t> budgets;
  void add(const CaptureInfo& info, const SampleCloud& c) {
    std::lock_guard lock(m);
    ids.push_back(info.capture_id);
    budgets.push_back(c.budget);
  }
  std::vector<uint64_t> get_ids() {
    std::lock_guard lock(m);
    return ids;
  }
  size_t size() {
    std::lock_guard lock(m);
    return ids.size();
  }
};

// Fake stages: surface() runs `on_surface(id)`, sample() a cloud whose budget is the
// settings' and whose seed is the capture id.
RunnerStages fake_stages(std::function<void(uint64_t)> on_surface = {},
                         std::function<void(uint64_t, const CancelToken*)> on_sample = {}) {
  RunnerStages s;
  s.surface = [on_surface](const FramePair& p, StageTimes* t) {
    if (on_surface) on_surface(p.capture_id);
    if (t) (*t)["match"] = 1.0;
    Surface out;
    out.focal_px = static_cast<double>(p.capture_id);  // carries the id to sample()
    return out;
  };
  s.sample = [on_sample](const Surface&, uint64_t id, const SamplerOptions& o, const CancelToken* cancel) {
    if (on_sample) on_sample(id, cancel);
    SampleCloud c;
    c.budget = o.budget;
    c.seed = id;
    c.flags.cancelled = cancel && cancel->cancelled();
    return c;
  };
  return s;
}

size_t max_depth(const RunnerStats& s, const std::string& name) {
  for (const auto& q : s.queues)
    if (q.name == name) return q.max_depth;
  ADD_FAILURE() << "no queue " << name;
  return 0;
}

TEST(PercentileWindow, NearestRankOverTheLastValues) {
  PercentileWindow w(100);
  EXPECT_EQ(w.summary().count, 0u);
  for (int i = 1; i <= 100; ++i) w.add(i);
  auto s = w.summary();
  EXPECT_EQ(s.count, 100u);
  EXPECT_DOUBLE_EQ(s.p50, 50);
  EXPECT_DOUBLE_EQ(s.p99, 99);
  EXPECT_DOUBLE_EQ(s.max, 100);
  for (int i = 0; i < 100; ++i) w.add(1000);  // the window forgets the old values
  s = w.summary();
  EXPECT_DOUBLE_EQ(s.p50, 1000);
  EXPECT_EQ(s.count, 100u);
}

TEST(StreamingRunner, DeliversInCaptureOrderWithSeveralWorkers) {
  Seen seen;
  StreamingRunnerOptions o;
  o.surface_workers = 3;
  o.backpressure = Backpressure::Block;
  o.queue_depth = 4;
  // Even captures take longer, so workers finish out of order.
  StreamingRunner r(
      fake_stages([](uint64_t id) { std::this_thread::sleep_for(id % 2 ? 0ms : 15ms); }),
      [&](const CaptureInfo& i, SampleCloud&& c) { seen.add(i, c); }, o);
  for (uint64_t k = 0; k < 30; ++k) r.submit(pair_with_id(k));
  ASSERT_TRUE(eventually([&] { return r.idle(); }));
  r.stop();
  std::vector<uint64_t> want(30);
  for (uint64_t k = 0; k < 30; ++k) want[k] = k;
  EXPECT_EQ(seen.get_ids(), want);
  EXPECT_EQ(r.counters().processed, 30u);
  EXPECT_EQ(r.counters().dropped, 0u);
}

// Operators tell the stages apart in top -H / ps -L by the threads' names, the same
// as in the status message's thread list.
TEST(StreamingRunner, ThreadsCarryTheirStageNames) {
  StreamingRunnerOptions o;
  o.surface_workers = 2;
  StreamingRunner r(
      fake_stages([](uint64_t) {}), [](const CaptureInfo&, SampleCloud&&) {}, o);
  const auto names = [] {
    std::multiset<std::string> n;
    for (const auto& t : std::filesystem::directory_iterator("/proc/self/task")) {
      std::ifstream in(t.path() / "comm");
      std::string name;
      std::getline(in, name);
      n.insert(name);
    }
    return n;
  };
  const std::vector<std::string> want{"surface0", "surface1", "sampler", "sink"};
  // The threads name themselves as they start.
  const auto all_named = [&] {
    const auto n = names();
    return std::all_of(want.begin(), want.end(), [&](const std::string& w) { return n.count(w) == 1; });
  };
  EXPECT_TRUE(eventually(all_named));
  const auto n = names();
  for (const auto& w : want) EXPECT_EQ(n.count(w), 1u) << w;
  std::vector<std::string> threads;
  for (const auto& t : r.stats().threads) threads.push_back(t.name);
  EXPECT_EQ(threads, want);
  r.stop();
}

TEST(StreamingRunner, DropsTheOldestWaitingCaptureWithExactCounts) {
  Seen seen;
  Gate gate;
  std::atomic<bool> in_surface{false};
  StreamingRunnerOptions o;
  o.surface_workers = 1;
  o.queue_depth = 2;
  StreamingRunner r(
      fake_stages([&](uint64_t id) {
        if (id == 0) {
          in_surface = true;
          gate.wait();
        }
      }),
      [&](const CaptureInfo& i, SampleCloud&& c) { seen.add(i, c); }, o);
  r.submit(pair_with_id(0));
  ASSERT_TRUE(eventually([&] { return in_surface.load(); }));
  for (uint64_t k = 1; k < 10; ++k) r.submit(pair_with_id(k));
  // The queue holds 2: captures 1..7 were pushed out by newer ones.
  EXPECT_EQ(r.counters().dropped, 7u);
  EXPECT_EQ(r.counters().submitted, 10u);
  gate.open();
  ASSERT_TRUE(eventually([&] { return r.idle(); }));
  r.stop();
  EXPECT_EQ(seen.get_ids(), (std::vector<uint64_t>{0, 8, 9}));
  EXPECT_EQ(r.counters().processed, 3u);
  EXPECT_EQ(max_depth(r.stats(), "input"), 2u);
}

TEST(StreamingRunner, BlockModeLosesNothing) {
  Seen seen;
  StreamingRunnerOptions o;
  o.surface_workers = 1;
  o.queue_depth = 1;
  o.backpressure = Backpressure::Block;
  StreamingRunner r(
      fake_stages([](uint64_t) { std::this_thread::sleep_for(2ms); }),
      [&](const CaptureInfo& i, SampleCloud&& c) {
        std::this_thread::sleep_for(3ms);  // the slowest stage
        seen.add(i, c);
      },
      o);
  std::thread producer([&] {
    for (uint64_t k = 0; k < 50; ++k) r.submit(pair_with_id(k));
  });
  producer.join();
  ASSERT_TRUE(eventually([&] { return r.idle(); }));
  r.stop();
  EXPECT_EQ(seen.size(), 50u);
  EXPECT_EQ(r.counters().dropped, 0u);
  const RunnerStats s = r.stats();
  for (const auto& q : s.queues) EXPECT_LE(q.max_depth, q.bound) << q.name;
  EXPECT_EQ(max_depth(s, "input"), 1u);
}

TEST(StreamingRunner, StopCancelsTheSamplingInFlight) {
  Seen seen;
  std::atomic<bool> sampling{false};
  StreamingRunner r(fake_stages({},
                                [&](uint64_t, const CancelToken* cancel) {
                                  sampling = true;
                                  while (!cancel->cancelled()) std::this_thread::sleep_for(1ms);
                                }),
                    [&](const CaptureInfo& i, SampleCloud&& c) { seen.add(i, c); });
  r.submit(pair_with_id(0));
  ASSERT_TRUE(eventually([&] { return sampling.load(); }));
  const auto t0 = SteadyClock::now();
  r.stop();
  EXPECT_LT(SteadyClock::now() - t0, 500ms);
  EXPECT_EQ(seen.size(), 0u);
  EXPECT_EQ(r.counters().cancelled, 1u);
  EXPECT_EQ(r.counters().processed, 0u);
}

TEST(StreamingRunner, StopJoinsPromptlyAndNoSinkCallFollows) {
  std::atomic<bool> stopped{false}, stopping{false};
  std::atomic<int> calls_after_stop{0}, calls{0}, surfaces_after_stop{0};
  StreamingRunnerOptions o;
  o.queue_depth = 4;
  StreamingRunner r(
      fake_stages([&](uint64_t) {
        surfaces_after_stop += stopping.load();
        std::this_thread::sleep_for(50ms);
      }),
      [&](const CaptureInfo&, SampleCloud&&) {
        ++calls;
        if (stopped) ++calls_after_stop;
      },
      o);
  for (uint64_t k = 0; k < 8; ++k) r.submit(pair_with_id(k));
  std::this_thread::sleep_for(120ms);
  const auto t0 = SteadyClock::now();
  stopping = true;
  r.stop();
  stopped = true;
  // At most one surface (50 ms) is in flight per worker: stop waits for it and starts
  // none of the 4 queued (at most one per worker may start between the flag and stop()).
  EXPECT_LE(surfaces_after_stop.load(), 2);
  EXPECT_LT(SteadyClock::now() - t0, 1s);
  const int before = calls;
  for (uint64_t k = 8; k < 12; ++k) r.submit(pair_with_id(k));
  std::this_thread::sleep_for(200ms);
  EXPECT_EQ(calls.load(), before);
  EXPECT_EQ(calls_after_stop.load(), 0);
  const RunnerCounters c = r.counters();
  EXPECT_EQ(c.submitted, 12u);
  // Every capture is accounted for.
  EXPECT_EQ(c.processed + c.dropped + c.cancelled + c.failed, c.submitted);
  r.stop();  // again: harmless
}

TEST(StreamingRunner, QueuesStayWithinTheirBoundsUnderBacklog) {
  std::atomic<uint64_t> sunk{0};
  StreamingRunnerOptions o;
  o.queue_depth = 3;
  o.surface_queue_depth = 2;
  o.cloud_queue_depth = 2;
  StreamingRunner r(fake_stages(), [&](const CaptureInfo&, SampleCloud&&) {
    std::this_thread::sleep_for(2ms);
    ++sunk;
  });
  for (uint64_t k = 0; k < 2000; ++k) r.submit(pair_with_id(k));
  ASSERT_TRUE(eventually([&] { return r.idle(); }));
  const RunnerStats s = r.stats();
  r.stop();
  for (const auto& q : s.queues) {
    EXPECT_LE(q.max_depth, q.bound) << q.name;
    EXPECT_GE(q.max_depth, 1u) << q.name;
  }
  EXPECT_GT(s.counters.dropped, 1000u);  // the sink is far slower than submit
  EXPECT_EQ(s.counters.processed + s.counters.dropped, 2000u);
  EXPECT_EQ(sunk.load(), s.counters.processed);
  EXPECT_GT(s.latency_ms.count, 0u);
  EXPECT_TRUE(s.stages_ms.contains("match"));
  EXPECT_TRUE(s.stages_ms.contains("sample"));
  EXPECT_TRUE(s.stages_ms.contains("sink"));
  EXPECT_GE(s.threads.size(), 3u);  // surface workers (one per core, at most 2), sampler, sink
}

TEST(StreamingRunner, ASamplerChangeRestartsTheSamplingInFlight) {
  Seen seen;
  std::atomic<int> samplings{0};
  RunnerStages stages = fake_stages({}, [&](uint64_t, const CancelToken* cancel) {
    if (samplings++ == 0)
      while (!cancel->cancelled()) std::this_thread::sleep_for(1ms);  // cancelled by set_sampler
  });
  stages.sampler.budget = 100;
  StreamingRunnerOptions o;
  o.backpressure = Backpressure::Block;
  StreamingRunner r(
      stages, [&](const CaptureInfo& i, SampleCloud&& c) { seen.add(i, c); }, o);
  r.submit(pair_with_id(0));
  ASSERT_TRUE(eventually([&] { return samplings.load() == 1; }));
  SamplerOptions s = r.sampler();
  s.budget = 7;
  r.set_sampler(s);
  EXPECT_EQ(r.sampler().budget, 7u);
  for (uint64_t k = 1; k < 5; ++k) r.submit(pair_with_id(k));
  ASSERT_TRUE(eventually([&] { return r.idle() && seen.size() == 5; }));
  r.stop();
  EXPECT_EQ(seen.budgets, (std::vector<uint64_t>{7, 7, 7, 7, 7}));
  EXPECT_EQ(r.counters().resampled, 1u);
}

TEST(StreamingRunner, AFailedCaptureIsCountedAndTheStreamGoesOn) {
  Seen seen;
  StreamingRunnerOptions o;
  o.backpressure = Backpressure::Block;
  StreamingRunner r(
      fake_stages([](uint64_t id) {
        if (id == 2) throw std::runtime_error("corrupt frame");
      }),
      [&](const CaptureInfo& i, SampleCloud&& c) { seen.add(i, c); }, o);
  for (uint64_t k = 0; k < 5; ++k) r.submit(pair_with_id(k));
  ASSERT_TRUE(eventually([&] { return r.idle(); }));
  r.stop();
  EXPECT_EQ(seen.get_ids(), (std::vector<uint64_t>{0, 1, 3, 4}));
  EXPECT_EQ(r.counters().failed, 1u);
}

// The threads that took part in an OpenCV parallel loop of `chunks` 1 ms chunks.
std::set<std::thread::id> loop_threads(int chunks = 32) {
  std::mutex m;
  std::set<std::thread::id> ids;
  cv::parallel_for_(
      cv::Range(0, chunks),
      [&](const cv::Range& r) {
        for (int i = r.start; i < r.end; ++i) {
          std::this_thread::sleep_for(1ms);
          std::lock_guard lock(m);
          ids.insert(std::this_thread::get_id());
        }
      },
      chunks);
  std::lock_guard lock(m);  // ordered after the pool's writes for the race detector
  return ids;
}

// Whether the pool takes part in one of a few loops (its threads may be slow to wake
// on a loaded machine).
bool pool_takes_part() {
  for (int i = 0; i < 20; ++i)
    if (loop_threads().size() > 1) return true;
  return false;
}

TEST(SerialOpenCv, KeepsOpenCvLoopsOnTheCallingThread) {
  install_per_thread_opencv_backend();
  if (cv::getNumThreads() < 2) GTEST_SKIP() << "OpenCV runs one thread here: nothing to tell apart";
  EXPECT_TRUE(pool_takes_part());
  const std::set<std::thread::id> me{std::this_thread::get_id()};
  {
    const SerialOpenCv serial;
    for (int i = 0; i < 5; ++i) EXPECT_EQ(loop_threads(), me);
    const SerialOpenCv inner(false);  // an inner scope does not undo an outer one
    EXPECT_EQ(loop_threads(), me);
  }
  EXPECT_TRUE(pool_takes_part()) << "the scope's end gives the pool back";
}

// A worker with other captures in flight beside it keeps OpenCV's loops on its own
// thread (the cores are busy anyway); a capture alone may use the pool (latency).
TEST(StreamingRunner, AWorkerKeepsOpenCvToItselfWhileOtherCapturesAreInFlight) {
  if (cv::getNumThreads() < 2) GTEST_SKIP() << "OpenCV runs one thread here: nothing to tell apart";
  std::mutex m;
  std::map<uint64_t, size_t> threads_of;  // capture -> threads its loop ran on
  Gate first;
  std::atomic<bool> first_in{false};
  StreamingRunnerOptions o;
  o.surface_workers = 2;
  o.backpressure = Backpressure::Block;
  StreamingRunner r(
      fake_stages([&](uint64_t id) {
        if (id == 0) {
          first_in = true;
          first.wait();  // busy while capture 1 runs
        }
        const size_t n = loop_threads().size();
        std::lock_guard lock(m);
        threads_of[id] = n;
      }),
      [](const CaptureInfo&, SampleCloud&&) {}, o);
  const auto threads = [&](uint64_t id) {
    std::lock_guard lock(m);
    return threads_of.contains(id) ? threads_of[id] : 0;
  };
  r.submit(pair_with_id(0));
  ASSERT_TRUE(eventually([&] { return first_in.load(); }));
  r.submit(pair_with_id(1));
  ASSERT_TRUE(eventually([&] { return threads(1) > 0; }));
  EXPECT_EQ(threads(1), 1u) << "capture 1 ran beside capture 0";
  first.open();
  ASSERT_TRUE(eventually([&] { return r.idle(); }));
  bool pooled = threads(0) > 1;  // taken alone
  for (uint64_t k = 2; k < 22 && !pooled; ++k) {
    r.submit(pair_with_id(k));
    ASSERT_TRUE(eventually([&] { return r.idle(); }));
    pooled = threads(k) > 1;
  }
  EXPECT_TRUE(pooled) << "a capture alone uses OpenCV's pool";
  r.stop();
}

// Each worker samples the surface it built (its data still in that core's caches).
TEST(StreamingRunner, EachWorkerSamplesTheSurfaceItBuilt) {
  std::mutex m;
  std::map<uint64_t, std::thread::id> built_by, sampled_by;
  StreamingRunnerOptions o;
  o.surface_workers = 2;
  o.backpressure = Backpressure::Block;
  StreamingRunner r(
      fake_stages(
          [&](uint64_t id) {
            std::lock_guard lock(m);
            built_by[id] = std::this_thread::get_id();
          },
          [&](uint64_t id, const CancelToken*) {
            std::lock_guard lock(m);
            sampled_by[id] = std::this_thread::get_id();
          }),
      [](const CaptureInfo&, SampleCloud&&) {}, o);
  for (uint64_t k = 0; k < 20; ++k) r.submit(pair_with_id(k));
  ASSERT_TRUE(eventually([&] { return r.idle(); }));
  r.stop();
  std::lock_guard lock(m);
  ASSERT_EQ(built_by.size(), 20u);
  EXPECT_EQ(sampled_by, built_by);
  EXPECT_EQ(r.counters().processed, 20u);
  EXPECT_EQ(r.counters().resampled, 0u);
}

TEST(StreamingRunner, ReproducesTheSerialRunnerBitForBit) {
  const drivers::Capture cap = drivers::open_capture(test::middlebury_dir("ArtL"));
  PipelineOptions po;
  po.sampler.budget = 800;
  auto pipeline = std::make_shared<const Pipeline>(cap.calibration, po);
  std::vector<std::vector<Sample>> serial, streaming;
  {
    SerialRunner r(pipeline, [&](const CaptureInfo&, SampleCloud&& c) { serial.push_back(std::move(c.samples)); });
    for (uint64_t k = 0; k < 3; ++k) {
      FramePair p = drivers::read_pair(cap, 0);
      p.capture_id = k;
      r.submit(std::move(p));
    }
    const RunnerStats s = r.stats();
    EXPECT_EQ(s.counters.processed, 3u);
    EXPECT_GT(s.stages_ms.at("match").p50, 0.0);
  }
  StreamingRunnerOptions o;
  o.backpressure = Backpressure::Block;
  StreamingRunner r(
      pipeline, [&](const CaptureInfo&, SampleCloud&& c) { streaming.push_back(std::move(c.samples)); }, o);
  for (uint64_t k = 0; k < 3; ++k) {
    FramePair p = drivers::read_pair(cap, 0);
    p.capture_id = k;
    p.host_arrival_ns = now_ns();
    r.submit(std::move(p));
  }
  ASSERT_TRUE(eventually([&] { return r.idle(); }, 60s));
  const RunnerStats s = r.stats();
  r.stop();
  ASSERT_EQ(streaming.size(), 3u);
  for (size_t k = 0; k < 3; ++k) {
    ASSERT_EQ(streaming[k].size(), 800u);
    ASSERT_EQ(serial[k].size(), streaming[k].size());
    EXPECT_EQ(std::memcmp(serial[k].data(), streaming[k].data(), serial[k].size() * sizeof(Sample)), 0) << k;
  }
  EXPECT_NE(std::memcmp(serial[0].data(), serial[1].data(), serial[0].size() * sizeof(Sample)), 0)
      << "capture k samples with mix(seed, k)";
  EXPECT_EQ(s.latency_ms.count, 3u);
  EXPECT_GT(s.latency_ms.p50, s.stages_ms.at("match").p50);
}

}  // namespace
}  // namespace stipple::pipeline
