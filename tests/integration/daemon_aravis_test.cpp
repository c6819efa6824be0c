// stippled on a live rig: driver "aravis" on two GigE Vision simulators serving the
// ArtL pair over loopback; a C++ subscriber must receive clouds of exactly N samples
// whose depth agrees with the scene's ground truth, byte for byte the payloads that
// replaying the scene itself gives for the same capture ids, and SIGTERM must end the
// daemon with exit 0 within 2 s.
#include <gtest/gtest.h>
#include <signal.h>

#include <algorithm>
#include <chrono>
#include <cmath>
#include <functional>
#include <map>
#include <thread>
#include <zmq.hpp>

#include "common/wire/samples_message.hpp"
#include "tests/pipeline/middlebury.hpp"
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

// Clouds from `sub` until `n` arrived: capture id -> payload, checking each has N samples.
std::map<uint64_t, std::string> receive(zmq::socket_t& sub, int n, uint64_t budget, const test::Process& daemon,
                                        const std::function<void(const wire::DecodedSamples&)>& check = {}) {
  std::map<uint64_t, std::string> payloads;
  for (int k = 0; k < n; ++k) {
    std::vector<zmq::message_t> parts;
    zmq::message_t m;
    do {
      if (!sub.recv(m)) {
        ADD_FAILURE() << "no cloud within the timeout; daemon log:\n" << daemon.err();
        return payloads;
      }
      parts.push_back(std::move(m));
    } while (sub.get(zmq::sockopt::rcvmore));
    if (parts.size() != 3u) {
      ADD_FAILURE() << parts.size() << " frames";
      return payloads;
    }
    const auto d =
        wire::decode_samples(parts[0].to_string_view(), parts[1].to_string_view(), parts[2].to_string_view());
    EXPECT_EQ(d.header.budget, budget);
    EXPECT_EQ(d.header.count, budget);
    EXPECT_EQ(d.samples.size(), budget);
    if (check) check(d);
    payloads[d.header.capture_id] = parts[2].to_string();
  }
  return payloads;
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
  "aravis": {"acquisition": "software_trigger", "frame_rate": 2.5},
  "control": {"endpoint": "off"},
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

  const test::Scene scene = test::load_scene("ArtL");
  uint64_t last_capture = 0;
  int clouds = 0;
  const auto live = receive(sub, 3, kBudget, daemon, [&](const wire::DecodedSamples& d) {
    EXPECT_EQ(d.header.rig, "loopback");
    if (clouds++) {
      EXPECT_GT(d.header.capture_id, last_capture);
    }
    last_capture = d.header.capture_id;
    // Depth against Middlebury's ground truth, as for the replayed scene.
    std::vector<double> rel;
    for (const Sample& smp : d.samples) {
      const double z = test::gt_depth(scene, static_cast<int>(smp.u), static_cast<int>(smp.v));
      if (std::isfinite(z)) rel.push_back(std::abs(smp.z - z) / z);
    }
    ASSERT_GT(rel.size(), kBudget * 7 / 10);
    std::sort(rel.begin(), rel.end());
    EXPECT_LT(rel[rel.size() / 2], 0.015);
  });
  const auto t0 = std::chrono::steady_clock::now();
  daemon.signal(SIGTERM);
  EXPECT_EQ(daemon.wait(3s), 0) << daemon.err();
  EXPECT_LT(std::chrono::steady_clock::now() - t0, 2s);
  // The summary with the counters comes after the stop; a capture abandoned at the
  // 1.5 s deadline (a very loaded machine) exits without it.
  if (daemon.err().find("abandoned") == std::string::npos) {
    EXPECT_NE(daemon.err().find("frame failures 0"), std::string::npos) << daemon.err();
  }

  // The same scene replayed from its directory: the same payload for the same capture id
  // (the sampler is seeded by capture id; the images are the same gray pixels).
  const std::string replay_endpoint = "ipc://" + (tmp / "replay").string();
  zmq::socket_t rsub(ctx, zmq::socket_type::sub);
  rsub.set(zmq::sockopt::subscribe, "stipple/samples/");
  rsub.set(zmq::sockopt::rcvtimeo, 15000);
  rsub.connect(replay_endpoint);
  // Real time (a subscriber that joins late misses nothing) and blocking: every capture
  // id is published, so the live ids (the live daemon may drop some) all come again.
  test::write_text(tmp / "replay.json", R"({
  "rig": "loopback",
  "driver": "replay",
  "replay": {"path": ")" + artl.string() + R"(", "pace": "real_time", "loop": true},
  "runner": {"backpressure": "block"},
  "sampler": {"budget": 500},
  "control": {"endpoint": "off"},
  "publish": {"endpoint": ")" + replay_endpoint +
                                            R"("}
})");
  test::Process replay(STIPPLE_STIPPLED, {"--config", (tmp / "replay.json").string()}, tmp.path());
  const auto replayed = receive(rsub, static_cast<int>(last_capture) + 2, kBudget, replay);
  int compared = 0;
  for (const auto& [id, payload] : live)
    if (replayed.count(id)) {
      ++compared;
      EXPECT_TRUE(payload == replayed.at(id)) << "capture " << id << ": live and replayed payloads differ";
    }
  EXPECT_GE(compared, 2) << "capture ids live vs replayed did not overlap";
  replay.signal(SIGTERM);
  EXPECT_EQ(replay.wait(5s), 0) << replay.err();
}

}  // namespace
}  // namespace stipple
