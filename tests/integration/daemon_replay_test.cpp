// stippled on replay, end to end with real processes and sockets: a C++ subscriber
// and the Python example each receive clouds of exactly N records whose z agrees
// with the scene's ground-truth depth.
#include <gtest/gtest.h>
#include <signal.h>

#include <algorithm>
#include <cmath>
#include <nlohmann/json.hpp>
#include <thread>
#include <zmq.hpp>

#include "common/wire/samples_message.hpp"
#include "tests/pipeline/middlebury.hpp"
#include "tests/support/test_support.hpp"

namespace stipple {
namespace {

const std::string kStippled = STIPPLE_STIPPLED;
const std::string kStipple = STIPPLE_STIPPLE;
constexpr uint64_t kBudget = 1500;

class DaemonReplay : public ::testing::Test {
 protected:
  void SetUp() override {
    endpoint_ = "ipc://" + (tmp_ / "samples").string();
    daemon_ = std::make_unique<test::Process>(
        kStippled,
        std::vector<std::string>{"--replay", test::bundled_capture().string(), "--loop", "--budget",
                                 std::to_string(kBudget), "--publish", endpoint_, "--control", "off"},
        tmp_.path());
  }
  void TearDown() override {
    if (daemon_ && daemon_->running()) {
      daemon_->signal(SIGTERM);
      EXPECT_EQ(daemon_->wait(std::chrono::seconds(5)), 0) << daemon_->err();
    }
  }
  // A subscriber to the daemon's clouds, waiting at most 20 s per receive.
  zmq::socket_t subscribe() {
    zmq::socket_t sub(ctx_, zmq::socket_type::sub);
    sub.set(zmq::sockopt::subscribe, "stipple/samples/");
    sub.set(zmq::sockopt::rcvtimeo, 20000);
    sub.set(zmq::sockopt::linger, 0);
    sub.connect(endpoint_);
    return sub;
  }
  test::TempDir tmp_;
  std::string endpoint_;
  std::unique_ptr<test::Process> daemon_;
  zmq::context_t ctx_{1};
};

TEST_F(DaemonReplay, CppSubscriberGetsExactlyNWithTrueDepth) {
  const test::Scene scene = test::load_scene("Adirondack");
  zmq::socket_t sub = subscribe();
  uint64_t last_seq = 0;
  for (int k = 0; k < 3; ++k) {
    std::vector<zmq::message_t> parts;
    zmq::message_t m;
    do {
      ASSERT_TRUE(sub.recv(m)) << "no cloud within 20 s; daemon log:\n" << daemon_->err();
      parts.push_back(std::move(m));
    } while (sub.get(zmq::sockopt::rcvmore));
    ASSERT_EQ(parts.size(), 3u);
    const auto d =
        wire::decode_samples(parts[0].to_string_view(), parts[1].to_string_view(), parts[2].to_string_view());
    EXPECT_EQ(d.header.rig, "adirondack");
    EXPECT_EQ(d.header.count, kBudget);
    ASSERT_EQ(d.samples.size(), kBudget);
    EXPECT_EQ(d.header.budget, kBudget);
    EXPECT_EQ(d.header.mode, "fast");  // the default sampler
    if (k) {
      EXPECT_GT(d.header.seq, last_seq);
    }
    last_seq = d.header.seq;
    std::vector<double> rel;
    for (const Sample& s : d.samples) {
      const double z = test::gt_depth(scene, static_cast<int>(s.u), static_cast<int>(s.v));
      if (std::isfinite(z)) rel.push_back(std::abs(s.z - z) / z);
    }
    ASSERT_GT(rel.size(), kBudget * 8 / 10);
    std::sort(rel.begin(), rel.end());
    EXPECT_LT(rel[rel.size() / 2], 0.015);
    EXPECT_LT(rel[rel.size() * 9 / 10], 0.05);
  }
}

TEST_F(DaemonReplay, PythonExampleReadsClouds) {
  std::string out, err;
  const int code = test::run(
      "/usr/bin/python3", {STIPPLE_SOURCE_DIR "/tools/stipple_client.py", endpoint_, "--count", "3", "--timeout", "20"},
      &out, &err, std::chrono::seconds(40));
  ASSERT_EQ(code, 0) << err << "\ndaemon:\n" << daemon_->err();
  int lines = 0;
  for (size_t p = out.find("count 1500 (budget 1500)"); p != std::string::npos;
       p = out.find("count 1500 (budget 1500)", p + 1))
    ++lines;
  EXPECT_EQ(lines, 3) << out;
  EXPECT_NE(out.find("adirondack seq"), std::string::npos) << out;
  EXPECT_NE(out.find(" z 1."), std::string::npos) << out;  // the scene lies 1.4-2.9 m away
}

TEST_F(DaemonReplay, StippleSubWritesPlyFiles) {
  std::string out, err;
  ASSERT_EQ(test::run(kStipple, {"sub", endpoint_, "-o", (tmp_ / "out").string(), "--count", "3", "--timeout", "20"},
                      &out, &err, std::chrono::seconds(40)),
            0)
      << err;
  int files = 0;
  for (const auto& e : std::filesystem::directory_iterator(tmp_ / "out" / "adirondack"))
    files += e.path().extension() == ".ply";
  EXPECT_EQ(files, 3);
  EXPECT_NE(out.find("1500/1500 samples"), std::string::npos) << out;
}

TEST_F(DaemonReplay, StippleSubTimeoutCountsFromTheLastCloud) {
  // --timeout is the time without a cloud, not since the start: a sub that runs longer
  // than it while clouds flow exits only that long after they stop.
  using Clock = std::chrono::steady_clock;
  test::Process sub(kStipple, {"sub", endpoint_, "--timeout", "6"}, tmp_.path());
  zmq::socket_t own = subscribe();
  const auto start = Clock::now();
  auto last_cloud = start;
  int clouds = 0;
  while (Clock::now() - start < std::chrono::seconds(9)) {
    zmq::message_t m;
    ASSERT_TRUE(own.recv(m)) << "no cloud within 20 s; daemon log:\n" << daemon_->err();
    if (!m.more()) {
      ++clouds;
      last_cloud = Clock::now();
    }
  }
  ASSERT_GE(clouds, 2);
  daemon_->signal(SIGTERM);
  ASSERT_EQ(daemon_->wait(std::chrono::seconds(5)), 0) << daemon_->err();
  EXPECT_EQ(sub.wait(std::chrono::seconds(30)), 1) << sub.err();
  EXPECT_GE(Clock::now() - last_cloud, std::chrono::seconds(5)) << sub.err();
  const std::string err = sub.err();
  EXPECT_NE(err.find("no cloud for 6 s; "), std::string::npos) << err;
  const auto at = err.find(" received, exiting");
  ASSERT_NE(at, std::string::npos) << err;
  const auto from = err.rfind(' ', at - 1) + 1;
  EXPECT_GE(std::stoi(err.substr(from, at - from)), 1) << err;
}

TEST_F(DaemonReplay, SigintAndSigtermExitZeroPromptly) {
  // Signal once a cloud is out, so that the handlers are surely installed (a fixed
  // sleep raced the slower start-up of a sanitized build).
  zmq::socket_t sub = subscribe();
  zmq::message_t first;
  ASSERT_TRUE(sub.recv(first)) << "no cloud within 20 s; daemon log:\n" << daemon_->err();
  ASSERT_TRUE(daemon_->running()) << daemon_->err();
  const auto t0 = std::chrono::steady_clock::now();
  daemon_->signal(SIGINT);
  EXPECT_EQ(daemon_->wait(std::chrono::seconds(5)), 0) << daemon_->err();
  EXPECT_LT(std::chrono::steady_clock::now() - t0, std::chrono::seconds(2));
  EXPECT_NE(daemon_->err().find("published"), std::string::npos);
}

TEST(DaemonReplayFast, ExitSummaryCountsOnlyTheCapturesAbandonedAtStop) {
  // A fast replay hands the runner pairs as fast as it takes them; pairs that come
  // once the daemon is stopping are not captures it dropped (the summary once said
  // "dropped 3233" after a clean SIGTERM). Dropped at stop: the waiting ones (queue
  // depth 2) and at most one submit blocked on a full queue.
  test::TempDir tmp;
  const std::string endpoint = "ipc://" + (tmp / "s").string();
  test::Process d(kStippled,
                  {"--replay", test::bundled_capture().string(), "--loop", "--pace", "fast", "--budget", "1500",
                   "--publish", endpoint, "--control", "off"},
                  tmp.path());
  zmq::context_t ctx{1};
  zmq::socket_t sub(ctx, zmq::socket_type::sub);
  sub.set(zmq::sockopt::subscribe, "stipple/samples/");
  sub.set(zmq::sockopt::rcvtimeo, 20000);
  sub.set(zmq::sockopt::linger, 0);
  sub.connect(endpoint);
  zmq::message_t m;
  ASSERT_TRUE(sub.recv(m)) << "no cloud within 20 s; daemon log:\n" << d.err();
  std::this_thread::sleep_for(std::chrono::seconds(1));  // a few more pairs through
  d.signal(SIGTERM);
  ASSERT_EQ(d.wait(std::chrono::seconds(5)), 0) << d.err();
  const std::string log = d.err();
  const auto at = log.find("published ");
  ASSERT_NE(at, std::string::npos) << log;
  const auto dropped = log.find(", dropped ", at);
  ASSERT_NE(dropped, std::string::npos) << log;
  EXPECT_LE(std::stoi(log.substr(dropped + 10)), 3) << log.substr(at);
  // Pairs: those delivered until the stop, so published plus those in flight
  // (queued, in the surface workers, the sampler and the sink: fewer than 12).
  const auto pairs = log.find("; pairs ", at);
  ASSERT_NE(pairs, std::string::npos) << log;
  EXPECT_LE(std::stoi(log.substr(pairs + 8)), std::stoi(log.substr(at + 10)) + 12) << log.substr(at);
}

TEST(DaemonReplayFinite, ExitsZeroWhenTheReplayEnds) {
  test::TempDir tmp;
  std::string out, err;
  EXPECT_EQ(test::run(kStippled,
                      {"--replay", test::middlebury_dir("ArtL").string(), "--pace", "fast", "--publish",
                       "ipc://" + (tmp / "s").string(), "--control", "off"},
                      &out, &err, std::chrono::seconds(30)),
            0)
      << err;
  EXPECT_NE(err.find("replay finished"), std::string::npos) << err;
  EXPECT_NE(err.find("published 1 clouds"), std::string::npos) << err;
}

}  // namespace
}  // namespace stipple
