// Record the live Aravis rig, replay the recording, get the live payloads bit for bit.
//
// Two GigE Vision simulators (tests/support/fake_gv_camera: Aravis' ArvGvFakeCamera,
// the code behind arv-fake-gv-camera-0.8, with a fill pattern) on 127.0.0.1 and
// 127.0.0.2 serve the ArtL pair over real GVCP/GVSP. `stipple record` records N pairs
// of that rig; then
//   (a) the recorded images are the served images pixel for pixel, and the manifest
//       and calibration are what the rig had (ids, clock, pixel format, Q);
//   (b) `stippled` on the live rig and `stippled` replaying the recording publish the
//       same payload bytes for the same capture id: the recorder keeps the rig's
//       capture ids and the replay keeps the recorded ones, so the sampler's seed
//       mix(seed, capture_id) is the same.
#include <gtest/gtest.h>
#include <signal.h>

#include <chrono>
#include <functional>
#include <map>
#include <opencv2/core.hpp>
#include <opencv2/imgcodecs.hpp>
#include <opencv2/imgproc.hpp>
#include <thread>
#include <zmq.hpp>

#include "common/wire/samples_message.hpp"
#include "drivers/calibration.hpp"
#include "drivers/capture.hpp"
#include "tests/support/test_support.hpp"

namespace stipple {
namespace {

namespace fs = std::filesystem;
using namespace std::chrono_literals;
using test::same;
const std::string kFake = STIPPLE_FAKE_GV_CAMERA;
const std::string kStipple = STIPPLE_STIPPLE;
const std::string kStippled = STIPPLE_STIPPLED;
constexpr uint64_t kBudget = 500;
constexpr size_t kPairs = 4;

fs::path artl(const std::string& file) {
  return test::middlebury_dir("ArtL") / file;
}
// What the simulators serve: the PNG read as gray (fake_gv_camera --image).
cv::Mat served(const std::string& file) {
  cv::Mat gray;  // as fake_gv_camera --image converts it
  cv::cvtColor(cv::imread(artl(file).string(), cv::IMREAD_COLOR), gray, cv::COLOR_BGR2GRAY);
  return gray;
}
// Why the simulators cannot run here, or "" (the second needs 127.0.0.2 on lo).
std::string simulator_problem() {
  if (!fs::exists(kFake)) return "the GigE Vision simulator " + kFake + " was not built";
  if (!fs::exists("/usr/bin/arv-fake-gv-camera-0.8"))
    return "arv-fake-gv-camera-0.8 is absent: Aravis' tools are not installed (apt-get install aravis-tools; "
           "tools/install-deps installs them)";
  auto present = [] {
    std::string out;
    test::run("ip", {"-4", "-o", "addr", "show", "dev", "lo"}, &out);
    return out.find("127.0.0.2/") != std::string::npos;
  };
  if (present()) return "";
  std::string out, err;
  const int code = test::run("ip", {"addr", "add", "127.0.0.2/8", "dev", "lo", "label", "lo:1"}, &out, &err);
  if (present()) return "";
  return "127.0.0.2 is not on lo and `ip addr add` failed (exit " + std::to_string(code) + ": " + err +
         "); run the tests as root";
}

std::unique_ptr<test::Process> start_camera(const std::string& address, const std::string& serial,
                                            const std::string& image, const fs::path& logs) {
  auto p = std::make_unique<test::Process>(
      kFake, std::vector<std::string>{"--interface", address, "--serial", serial, "--image", artl(image).string()},
      logs);
  for (const auto end = std::chrono::steady_clock::now() + 10s; p->out().find("ready") == std::string::npos;) {
    if (!p->running() || std::chrono::steady_clock::now() > end) {
      ADD_FAILURE() << "fake camera " << serial << " on " << address << " did not start: " << p->err();
      return nullptr;
    }
    std::this_thread::sleep_for(10ms);
  }
  return p;
}

std::string rig_config(const std::string& endpoint) {
  return R"({
  "rig": "loopback",
  "driver": "aravis",
  "calibration": ")" +
         artl("calib.txt").string() + R"(",
  "cameras": {"left": {"serial": "LEFT01"}, "right": {"serial": "RIGHT01"}},
  "aravis": {"acquisition": "software_trigger", "frame_rate": 5},
  "control": {"endpoint": "off"},
  "sampler": {"budget": )" +
         std::to_string(kBudget) + R"(, "seed": 7},
  "publish": {"endpoint": ")" +
         endpoint +
         R"("}
})";
}

std::string replay_config(const fs::path& capture, const std::string& endpoint) {
  return R"({
  "rig": "loopback",
  "driver": "replay",
  "replay": {"path": ")" +
         capture.string() + R"(", "pace": "real_time", "loop": true},
  "runner": {"backpressure": "block"},
  "control": {"endpoint": "off"},
  "sampler": {"budget": )" +
         std::to_string(kBudget) + R"(, "seed": 7},
  "publish": {"endpoint": ")" +
         endpoint +
         R"("}
})";
}

// The payloads a daemon publishes, by capture id: up to `clouds` clouds, or until
// `enough` says so.
std::map<uint64_t, std::string> collect(const std::string& config_file, const std::string& endpoint, size_t clouds,
                                        const fs::path& logs, const std::function<bool(uint64_t)>& enough) {
  zmq::context_t ctx(1);
  zmq::socket_t sub(ctx, zmq::socket_type::sub);
  sub.set(zmq::sockopt::subscribe, "stipple/samples/");
  sub.set(zmq::sockopt::rcvtimeo, 30000);
  sub.set(zmq::sockopt::linger, 0);
  sub.connect(endpoint);
  test::Process daemon(kStippled, {"--config", config_file}, logs);
  std::map<uint64_t, std::string> out;
  for (size_t k = 0; k < clouds; ++k) {
    std::vector<zmq::message_t> parts;
    zmq::message_t m;
    do {
      if (!sub.recv(m)) {
        ADD_FAILURE() << "no cloud within 30 s from " << config_file << "; daemon log:\n" << daemon.err();
        return out;
      }
      parts.push_back(std::move(m));
    } while (sub.get(zmq::sockopt::rcvmore));
    if (parts.size() != 3) {
      ADD_FAILURE() << "a samples message of " << parts.size() << " parts";
      return out;
    }
    const auto d =
        wire::decode_samples(parts[0].to_string_view(), parts[1].to_string_view(), parts[2].to_string_view());
    EXPECT_EQ(d.header.rig, "loopback");
    EXPECT_EQ(d.header.count, kBudget);
    out[d.header.capture_id] = parts[2].to_string();
    if (enough(d.header.capture_id)) break;
  }
  daemon.signal(SIGTERM);
  EXPECT_EQ(daemon.wait(10s), 0) << daemon.err();
  return out;
}

TEST(RecordReplayAravis, RecordingHoldsTheServedPixelsAndReplaysTheLivePayloads) {
  if (const std::string why = simulator_problem(); !why.empty()) GTEST_SKIP() << why;
  test::TempDir tmp;
  const auto left = start_camera("127.0.0.1", "LEFT01", "im0.png", tmp.path());
  const auto right = start_camera("127.0.0.2", "RIGHT01", "im1.png", tmp.path());
  ASSERT_TRUE(left && right);

  const std::string live_endpoint = "ipc://" + (tmp / "live").string();
  test::write_text(tmp / "rig.json", rig_config(live_endpoint));
  const fs::path cap = tmp / "cap";
  std::string out, err;
  ASSERT_EQ(test::run(kStipple,
                      {"record", "--config", (tmp / "rig.json").string(), "-o", cap.string(), "--count",
                       std::to_string(kPairs)},
                      &out, &err, 120s),
            0)
      << err;
  EXPECT_NE(err.find("recorded " + std::to_string(kPairs) + " pairs"), std::string::npos) << err;

  // (a) The served pixels, the rig's ids, clock, formats and calibration.
  const drivers::Capture c = drivers::open_capture(cap);
  const drivers::CaptureManifest& m = c.manifest;
  ASSERT_EQ(m.pairs.size(), kPairs);
  EXPECT_EQ(m.rig, "loopback");
  EXPECT_EQ(m.clock, Clock::HostMonotonic);
  for (int s = 0; s < 2; ++s) {
    EXPECT_EQ(m.cameras[s].serial, s == 0 ? "LEFT01" : "RIGHT01");
    EXPECT_EQ(m.cameras[s].pixel_format, "Mono8");
    EXPECT_EQ(m.cameras[s].bit_depth, 8);
  }
  const cv::Mat im0 = served("im0.png"), im1 = served("im1.png");
  for (size_t i = 0; i < kPairs; ++i) {
    const FramePair p = drivers::read_pair(c, i);
    EXPECT_TRUE(same(p.left.image, im0)) << "pair " << i << " left";
    EXPECT_TRUE(same(p.right.image, im1)) << "pair " << i << " right";
    EXPECT_EQ(m.pairs[i].capture_id, i) << "a fresh rig counts its captures from 0";
    if (i) {
      EXPECT_GT(m.pairs[i].left.timestamp_ns, m.pairs[i - 1].left.timestamp_ns);
      EXPECT_NE(m.pairs[i].left.frame_id, m.pairs[i - 1].left.frame_id);
    }
  }
  const StereoCalibration live_calib = drivers::load_calibration(artl("calib.txt"));
  EXPECT_TRUE(c.calibration.prerectified);
  EXPECT_EQ(c.calibration.disparity_hint, live_calib.disparity_hint);
  EXPECT_EQ(cv::norm(c.calibration.Q, live_calib.Q, cv::NORM_INF), 0.0);
  EXPECT_EQ(cv::norm(c.calibration.P1, live_calib.P1, cv::NORM_INF), 0.0);

  // (b) The live daemon's payloads, then the replay's, by capture id.
  const auto live = collect((tmp / "rig.json").string(), live_endpoint, 6, tmp.path(), [](uint64_t) { return false; });
  ASSERT_GE(live.size(), 2u);
  const std::string replay_endpoint = "ipc://" + (tmp / "replay").string();
  test::write_text(tmp / "replay.json", replay_config(cap, replay_endpoint));
  // The replay loops: ids go on kPairs per loop with the same pixels, as the live
  // rig's do (the simulators serve one image). Stop once past the live ids.
  const uint64_t last_live = live.rbegin()->first;
  const auto replay = collect((tmp / "replay.json").string(), replay_endpoint, 4 * (last_live + 2), tmp.path(),
                              [&](uint64_t id) { return id >= last_live; });
  size_t common = 0, first_loop = 0;
  for (const auto& [id, payload] : replay) {
    const auto l = live.find(id);
    if (l == live.end()) continue;
    ++common;
    first_loop += id < kPairs;
    EXPECT_EQ(payload.size(), kBudget * (payload.size() / kBudget));
    EXPECT_TRUE(payload == l->second) << "capture " << id << ": the replay's payload differs from the live rig's";
  }
  EXPECT_GE(common, 2u) << "live ids " << live.begin()->first << ".." << last_live << ", replay ids "
                        << (replay.empty() ? 0 : replay.begin()->first) << ".."
                        << (replay.empty() ? 0 : replay.rbegin()->first);
  std::cout << common << " capture ids compared (" << first_loop << " of the recording's first loop), payloads of "
            << (live.empty() ? 0 : live.begin()->second.size()) << " bytes\n";

  // And a different seed gives a different payload: the comparison can fail.
  const std::string other_endpoint = "ipc://" + (tmp / "other").string();
  std::string other = replay_config(cap, other_endpoint);
  other.replace(other.find("\"seed\": 7"), 9, "\"seed\": 8");
  test::write_text(tmp / "other.json", other);
  const auto reseeded =
      collect((tmp / "other.json").string(), other_endpoint, 3, tmp.path(), [](uint64_t) { return false; });
  for (const auto& [id, payload] : reseeded)
    if (const auto l = live.find(id); l != live.end()) {
      EXPECT_FALSE(payload == l->second) << "capture " << id;
    }
}

}  // namespace
}  // namespace stipple
