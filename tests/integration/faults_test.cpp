// Faults injected into a running stippled (issue 7): a corrupt PNG inside a capture,
// a calibration whose image size disagrees with the images, and a SIGHUP storm while
// the config file is rewritten under load. Each with real processes and sockets.
#include <gtest/gtest.h>
#include <signal.h>

#include <chrono>
#include <filesystem>
#include <fstream>
#include <nlohmann/json.hpp>
#include <opencv2/core.hpp>
#include <optional>
#include <set>
#include <thread>
#include <zmq.hpp>

#include "common/wire/samples_message.hpp"
#include "tests/support/test_support.hpp"

namespace stipple {
namespace {
namespace fs = std::filesystem;
using namespace std::chrono_literals;

const std::string kStippled = STIPPLE_STIPPLED;

// The bundled capture's one pair three times over (capture ids 0, 1, 2), all pointing
// at the same PNGs except where a test swaps one for a damaged copy.
fs::path three_pair_capture(const fs::path& dir) {
  const fs::path src = test::bundled_capture();
  fs::create_directories(dir);
  fs::copy(src, dir, fs::copy_options::recursive);
  nlohmann::json m = nlohmann::json::parse(test::read_text(dir / "manifest.json"));
  const nlohmann::json pair = m["pairs"][0];
  m["pairs"] = nlohmann::json::array();
  for (int k = 0; k < 3; ++k) {
    nlohmann::json p = pair;
    p["index"] = k;
    p["capture_id"] = k;
    p["left"]["frame_id"] = 1000 + k;
    p["right"]["frame_id"] = 2000 + k;
    p["left"]["timestamp_ns"] = 5'000'000'000 + k * 100'000'000LL;
    p["right"]["timestamp_ns"] = 5'000'000'300 + k * 100'000'000LL;
    m["pairs"].push_back(p);
  }
  test::write_text(dir / "manifest.json", m.dump(1));
  return dir;
}

struct Cloud {
  uint64_t capture_id = 0;
  size_t count = 0;
};

// Receives one cloud within the socket's receive timeout.
std::optional<Cloud> next_cloud(zmq::socket_t& sub) {
  std::vector<zmq::message_t> parts;
  zmq::message_t m;
  do {
    if (!sub.recv(m)) return std::nullopt;
    parts.push_back(std::move(m));
  } while (sub.get(zmq::sockopt::rcvmore));
  if (parts.size() != 3) return std::nullopt;
  const auto d = wire::decode_samples(parts[0].to_string_view(), parts[1].to_string_view(), parts[2].to_string_view());
  return Cloud{d.header.capture_id, d.samples.size()};
}

zmq::socket_t subscriber(zmq::context_t& ctx, const std::string& endpoint) {
  zmq::socket_t sub(ctx, zmq::socket_type::sub);
  sub.set(zmq::sockopt::subscribe, std::string(wire::kSamplesTopicPrefix));
  sub.set(zmq::sockopt::rcvtimeo, 30000);
  sub.connect(endpoint);
  return sub;
}

TEST(Faults, CorruptPngInACaptureIsSkippedAndCountedAndTheStreamGoesOn) {
  test::TempDir tmp;
  const fs::path cap = three_pair_capture(tmp / "capture");
  // Pair 1's left image: the first half of the PNG (a truncated file).
  const std::string png = test::read_text(cap / "left" / "000000.png");
  test::write_text(cap / "left" / "000001.png", png.substr(0, png.size() / 2));
  nlohmann::json m = nlohmann::json::parse(test::read_text(cap / "manifest.json"));
  m["pairs"][1]["left"]["image"] = "left/000001.png";
  test::write_text(cap / "manifest.json", m.dump(1));

  const std::string endpoint = "ipc://" + (tmp / "samples").string();
  test::Process daemon(kStippled,
                       {"--replay", cap.string(), "--loop", "--pace", "fast", "--budget", "800", "--publish", endpoint,
                        "--control", "off"},
                       tmp.path());
  zmq::context_t ctx(1);
  zmq::socket_t sub = subscriber(ctx, endpoint);
  std::set<uint64_t> residues;
  for (int k = 0; k < 8; ++k) {
    const auto c = next_cloud(sub);
    ASSERT_TRUE(c) << "cloud " << k << " missing; daemon log:\n" << daemon.err();
    EXPECT_EQ(c->count, 800u);
    residues.insert(c->capture_id % 3);
  }
  // Pairs 0 and 2 of every loop came through; pair 1 never did.
  EXPECT_EQ(residues, (std::set<uint64_t>{0, 2}));
  EXPECT_TRUE(daemon.running());
  daemon.signal(SIGTERM);
  EXPECT_EQ(daemon.wait(10s), 0) << daemon.err();
  const std::string log = daemon.err();
  EXPECT_NE(log.find("000001.png"), std::string::npos) << "the log must name the bad file:\n" << log;
}

TEST(Faults, CalibrationAndImageSizesDisagreeIsRefusedAtStartUp) {
  test::TempDir tmp;
  const fs::path cap = tmp / "capture";
  fs::copy(test::bundled_capture(), cap, fs::copy_options::recursive);
  // The calibration says 10 px wider than the images are.
  std::string yml = test::read_text(cap / "calibration.yml");
  const std::string key = "image_width: ";
  const size_t at = yml.find(key);
  ASSERT_NE(at, std::string::npos) << yml;
  const size_t eol = yml.find('\n', at);
  const int width = std::stoi(yml.substr(at + key.size(), eol - at - key.size()));
  yml.replace(at, eol - at, key + std::to_string(width + 10));
  test::write_text(cap / "calibration.yml", yml);
  const cv::Size size(width, 0);
  std::string out, err;
  const int rc =
      test::run(kStippled, {"--replay", cap.string(), "--publish", "ipc://" + (tmp / "s").string(), "--control", "off"},
                &out, &err, 60s);
  EXPECT_EQ(rc, 2) << err;
  EXPECT_NE(err.find("000000.png"), std::string::npos) << err;
  EXPECT_NE(err.find(std::to_string(size.width + 10)), std::string::npos) << "the error must give the sizes:\n" << err;
}

TEST(Faults, SighupStormUnderLoadLastValidConfigWins) {
  test::TempDir tmp;
  const std::string endpoint = "ipc://" + (tmp / "samples").string();
  const fs::path config = tmp / "stippled.json";
  auto write_config = [&](uint64_t budget, bool valid) {
    nlohmann::json c = {{"rig", "storm"},
                        {"driver", "replay"},
                        {"replay", {{"path", test::bundled_capture().string()}, {"pace", "fast"}, {"loop", true}}},
                        {"sampler", {{"budget", budget}}},
                        {"publish", {{"endpoint", endpoint}}},
                        {"control", {{"endpoint", "off"}}}};
    if (!valid) c["sampler"]["no_such_key"] = 1;
    // Written in place (not renamed) so a reload may also catch a half-written file.
    std::ofstream(config) << c.dump();
  };
  write_config(700, true);
  test::Process daemon(kStippled, {"--config", config.string()}, tmp.path());
  zmq::context_t ctx(1);
  zmq::socket_t sub = subscriber(ctx, endpoint);
  ASSERT_TRUE(next_cloud(sub)) << daemon.err();

  for (int k = 0; k < 40; ++k) {
    write_config(900 + static_cast<uint64_t>(k), k % 3 != 2);
    daemon.signal(SIGHUP);
    std::this_thread::sleep_for(20ms);
  }
  write_config(1234, true);
  daemon.signal(SIGHUP);
  // Clouds keep coming, and settle on the last valid config's budget.
  bool settled = false;
  for (int k = 0; k < 30 && !settled; ++k) {
    const auto c = next_cloud(sub);
    ASSERT_TRUE(c) << "no cloud after the storm; daemon log:\n" << daemon.err();
    settled = c->count == 1234;
  }
  EXPECT_TRUE(settled) << daemon.err();
  for (int k = 0; k < 3; ++k) {
    const auto c = next_cloud(sub);
    ASSERT_TRUE(c);
    EXPECT_EQ(c->count, 1234u);
  }
  ASSERT_TRUE(daemon.running()) << daemon.err();
  daemon.signal(SIGTERM);
  EXPECT_EQ(daemon.wait(10s), 0) << daemon.err();
  EXPECT_NE(daemon.err().find("no_such_key"), std::string::npos) << "refused reloads must say why";
}

}  // namespace
}  // namespace stipple
