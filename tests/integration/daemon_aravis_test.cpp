// stippled on a live rig: driver "aravis" on two GigE Vision simulators serving the
// ArtL pair over loopback; a C++ subscriber must receive clouds of exactly N samples,
// and SIGTERM must end the daemon with exit 0 within 2 s.
#include <gtest/gtest.h>
#include <signal.h>

#include <chrono>
#include <thread>
#include <zmq.hpp>

#include "common/wire/samples_message.hpp"
#include "tests/support/test_support.hpp"

namespace stipple {
namespace {

using namespace std::chrono_literals;

bool wait_ready(test::Process& p) {
  for (const auto end = std::chrono::steady_clock::now() + 5s; std::chrono::steady_clock::now() < end;) {
    if (p.out().find("ready") != std::string::npos) return true;
    if (!p.running()) return false;
    std::this_thread::sleep_for(10ms);
  }
  return false;
}

TEST(DaemonAravis, PublishesExactlyNSamplesFromTwoSimulators) {
  std::string ip;
  test::run("ip", {"-4", "-o", "addr", "show", "dev", "lo"}, &ip);
  if (ip.find("127.0.0.2/") == std::string::npos &&
      test::run("ip", {"addr", "add", "127.0.0.2/8", "dev", "lo", "label", "lo:1"}) != 0)
    GTEST_SKIP() << "127.0.0.2 is not on lo and cannot be added (run as root)";
  constexpr uint64_t kBudget = 500;
  test::TempDir tmp;
  const auto artl = test::middlebury_dir("ArtL");
  test::Process left(STIPPLE_FAKE_GV_CAMERA,
                     {"--interface", "127.0.0.1", "--serial", "LEFT01", "--image", (artl / "im0.png").string()},
                     tmp.path());
  test::Process right(STIPPLE_FAKE_GV_CAMERA,
                      {"--interface", "127.0.0.2", "--serial", "RIGHT01", "--image", (artl / "im1.png").string()},
                      tmp.path());
  ASSERT_TRUE(wait_ready(left)) << left.err();
  ASSERT_TRUE(wait_ready(right)) << right.err();

  const std::string endpoint = "ipc://" + (tmp / "samples").string();
  test::write_text(tmp / "rig.json", R"({
  "rig": "loopback",
  "driver": "aravis",
  "calibration": ")" + (artl / "calib.txt").string() +
                                         R"(",
  "cameras": {"left": {"id": "Aravis-Fake-LEFT01"}, "right": {"serial": "RIGHT01"}},
  "aravis": {"acquisition": "software_trigger", "frame_rate": 5},
  "sampler": {"budget": 500},
  "publish": {"endpoint": ")" + endpoint +
                                         R"("}
})");
  zmq::context_t ctx(1);
  zmq::socket_t sub(ctx, zmq::socket_type::sub);
  sub.set(zmq::sockopt::subscribe, "stipple/samples/");
  sub.set(zmq::sockopt::rcvtimeo, 15000);
  sub.connect(endpoint);
  test::Process daemon(STIPPLE_STIPPLED, {"--config", (tmp / "rig.json").string()}, tmp.path());

  uint64_t last_capture = 0;
  for (int k = 0; k < 3; ++k) {
    std::vector<zmq::message_t> parts;
    zmq::message_t m;
    do {
      ASSERT_TRUE(sub.recv(m)) << "no cloud within 15 s; daemon log:\n" << daemon.err();
      parts.push_back(std::move(m));
    } while (sub.get(zmq::sockopt::rcvmore));
    ASSERT_EQ(parts.size(), 3u);
    const auto d =
        wire::decode_samples(parts[0].to_string_view(), parts[1].to_string_view(), parts[2].to_string_view());
    EXPECT_EQ(d.header.rig, "loopback");
    EXPECT_EQ(d.header.budget, kBudget);
    EXPECT_EQ(d.header.count, kBudget);
    ASSERT_EQ(d.samples.size(), kBudget);
    if (k) {
      EXPECT_GT(d.header.capture_id, last_capture);
    }
    last_capture = d.header.capture_id;
    for (const Sample& s : d.samples) ASSERT_TRUE(s.z > 1.0f && s.z < 4.0f) << s.z;  // ArtL lies 1.4-2.7 m away
  }
  const auto t0 = std::chrono::steady_clock::now();
  daemon.signal(SIGTERM);
  EXPECT_EQ(daemon.wait(3s), 0) << daemon.err();
  EXPECT_LT(std::chrono::steady_clock::now() - t0, 2s);
  EXPECT_NE(daemon.err().find("frame failures 0"), std::string::npos) << daemon.err();
}

}  // namespace
}  // namespace stipple
