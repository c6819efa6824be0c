// The Aravis driver over real GVCP/GVSP on loopback: two GigE Vision simulators
// (tests/support/fake_gv_camera: 127.0.0.1 LEFT01 and 127.0.0.2 RIGHT01) serve the
// ArtL Middlebury pair; the driver and the rig must deliver exactly those pixels,
// pair the triggered frames, count packet loss and recover from a camera that goes
// away. Tests that need the second loopback address skip when it cannot be added.
#include <gtest/gtest.h>
#include <signal.h>

#include <chrono>
#include <condition_variable>
#include <mutex>
#include <opencv2/core.hpp>
#include <opencv2/imgcodecs.hpp>
#include <opencv2/imgproc.hpp>
#include <set>
#include <thread>

#include "common/types/error.hpp"
#include "drivers/aravis/aravis_driver.hpp"
#include "drivers/aravis/aravis_frames.hpp"
#include "drivers/rig.hpp"
#include "tests/support/test_support.hpp"
#include "tests/support/waiting.hpp"

namespace stipple::drivers {
namespace {

using namespace std::chrono_literals;
using test::Inbox;
using test::same;
const std::string kFake = STIPPLE_FAKE_GV_CAMERA;
const std::string kStipple = STIPPLE_STIPPLE;

std::filesystem::path artl(const std::string& file) {
  return test::middlebury_dir("ArtL") / file;
}
cv::Mat gray(const std::string& file) {
  cv::Mat gray;  // as fake_gv_camera --image converts it
  cv::cvtColor(cv::imread(artl(file).string(), cv::IMREAD_COLOR), gray, cv::COLOR_BGR2GRAY);
  return gray;
}
// The second camera needs its own address (NOTES.md: two simulators on one address
// both claim to run, but all control traffic reaches the first).
const std::string& second_address_problem() {
  static const std::string problem = [] {
    auto present = [] {
      std::string out;
      test::run("ip", {"-4", "-o", "addr", "show", "dev", "lo"}, &out);
      return out.find("127.0.0.2/") != std::string::npos;
    };
    if (present()) return std::string();
    std::string out, err;
    const int code = test::run("ip", {"addr", "add", "127.0.0.2/8", "dev", "lo", "label", "lo:1"}, &out, &err);
    if (present()) return std::string();
    return "127.0.0.2 is not on lo and `ip addr add 127.0.0.2/8 dev lo label lo:1` failed (exit " +
           std::to_string(code) + ": " + err + "); run the tests as root";
  }();
  return problem;
}

// One simulator process; waits for its "ready" line.
class FakeCamera {
 public:
  FakeCamera(std::string address, std::string serial, std::string image, std::vector<std::string> extra,
             const std::filesystem::path& logs)
      : address_(std::move(address)),
        serial_(std::move(serial)),
        image_(std::move(image)),
        extra_(std::move(extra)),
        logs_(logs) {
    start();
  }
  void start() {
    std::vector<std::string> args = {"--interface", address_, "--serial", serial_, "--image", image_};
    args.insert(args.end(), extra_.begin(), extra_.end());
    process_ = std::make_unique<test::Process>(kFake, args, logs_);
    const auto end = std::chrono::steady_clock::now() + 5s;
    while (process_->out().find("ready") == std::string::npos) {
      if (!process_->running() || std::chrono::steady_clock::now() > end) {
        ADD_FAILURE() << "fake camera " << serial_ << " on " << address_ << " did not start: " << process_->err();
        return;
      }
      std::this_thread::sleep_for(10ms);
    }
  }
  void kill() {
    process_->signal(SIGKILL);
    process_->wait(2s);
  }
  test::Process& process() { return *process_; }
  std::string id() const { return "Aravis-Fake-" + serial_; }

 private:
  std::string address_, serial_, image_;
  std::vector<std::string> extra_;
  std::filesystem::path logs_;
  std::unique_ptr<test::Process> process_;
};

AravisRigOptions fast_options(AravisAcquisition acquisition, double fps) {
  AravisRigOptions o;
  o.acquisition = acquisition;
  o.frame_rate = fps;
  o.stall_timeout_ms = 1000;
  // The machine may be busy (CI runs tests in parallel): a simulator preempted in the
  // middle of a frame must not look like packet loss.
  o.frame_retention_ms = 400;
  return o;
}

AravisCameraOptions camera_by_id(const std::string& id) {
  AravisCameraOptions c;
  c.id = id;
  return c;
}

const cv::Size kArtL(347, 277);

// --- conversions, no camera needed ---

TEST(AravisFrames, BayerNamesAreShiftedAgainstOpenCV) {
  // A uniform colour as each GenICam mosaic: gray must be 0.299 R + 0.587 G + 0.114 B.
  const int r = 200, g = 100, b = 30;
  const double expected = 0.299 * r + 0.587 * g + 0.114 * b;  // 121.9; R and B swapped: 90.5
  struct Case {
    const char* name;
    int tile[2][2];  // the colour at (row, col) of the 2x2 tile: 0 R, 1 G, 2 B
  };
  for (const Case& c : {Case{"BayerRG8", {{0, 1}, {1, 2}}}, Case{"BayerBG8", {{2, 1}, {1, 0}}},
                        Case{"BayerGR8", {{1, 0}, {2, 1}}}, Case{"BayerGB8", {{1, 2}, {0, 1}}}}) {
    cv::Mat mosaic(16, 16, CV_8UC1);
    for (int y = 0; y < 16; ++y)
      for (int x = 0; x < 16; ++x) {
        const int colour = c.tile[y % 2][x % 2];
        mosaic.at<uint8_t>(y, x) = static_cast<uint8_t>(colour == 0 ? r : colour == 1 ? g : b);
      }
    int bits = 0;
    const cv::Mat out = aravis::to_gray(mosaic.data, mosaic.total(), 16, 16, *aravis::pixel_format_code(c.name), &bits);
    ASSERT_EQ(out.type(), CV_8UC1);
    EXPECT_EQ(bits, 8);
    EXPECT_NEAR(out.at<uint8_t>(8, 8), expected, 2.0) << c.name;
  }
}

TEST(AravisFrames, MonoCopiesAndChecksSizes) {
  cv::Mat m16(4, 6, CV_16UC1);
  cv::randu(m16, 0, 65535);
  int bits = 0;
  const cv::Mat out = aravis::to_gray(m16.data, m16.total() * 2, 6, 4, *aravis::pixel_format_code("Mono16"), &bits);
  EXPECT_TRUE(same(out, m16));
  EXPECT_NE(out.data, m16.data);  // the frame owns its pixels
  EXPECT_EQ(bits, 16);
  EXPECT_EQ(aravis::to_gray(m16.data, m16.total() * 2, 6, 4, *aravis::pixel_format_code("Mono12"), &bits).type(),
            CV_16UC1);
  EXPECT_EQ(bits, 12);
  EXPECT_THROW(aravis::to_gray(m16.data, 10, 6, 4, *aravis::pixel_format_code("Mono16"), &bits), std::runtime_error);
  EXPECT_THROW(aravis::to_gray(m16.data, 48, 6, 4, 0x02180014 /* RGB8 */, &bits), std::runtime_error);
  // Padded rows.
  cv::Mat padded(3, 8, CV_8UC1);
  cv::randu(padded, 0, 255);
  const cv::Mat cut = aravis::to_gray(padded.data, padded.total(), 5, 3, *aravis::pixel_format_code("Mono8"), &bits, 8);
  EXPECT_TRUE(same(cut, padded.colRange(0, 5)));
}

TEST(AravisFrames, ConfigAndConverterKnowTheSameFormats) {
  EXPECT_EQ(aravis::supported_pixel_formats(), aravis_pixel_formats());
}

TEST(AravisFrames, BlockIdsUnwrapPast65535) {
  aravis::BlockIdUnwrapper u;
  EXPECT_EQ(u.unwrap(65400), 65400u);
  EXPECT_EQ(u.unwrap(65535), 65535u);
  EXPECT_EQ(u.unwrap(1), 65536u);  // 0 is skipped
  EXPECT_EQ(u.unwrap(3), 65538u);
  EXPECT_EQ(u.unwrap(2), 65537u);  // late frame: its own, smaller, id
  EXPECT_EQ(u.unwrap(4), 65539u);
  EXPECT_EQ(u.unwrap(0), 0u);                   // invalid
  EXPECT_EQ(u.unwrap(1ull << 40), 1ull << 40);  // extended ids as they are
}

TEST(AravisFrames, SystemTimestampsBecomeMonotonic) {
  const int64_t mono = aravis::realtime_to_monotonic_ns(now_ns(CLOCK_REALTIME) - 5'000'000);
  EXPECT_NEAR(static_cast<double>(now_ns() - mono), 5e6, 2e6);
}

TEST(AravisOptions, DefaultSyncFollowsTheAcquisition) {
  AravisRigOptions o;
  o.acquisition = AravisAcquisition::SoftwareTrigger;
  EXPECT_EQ(default_aravis_sync(o).by, PairBy::FrameId);
  o.acquisition = AravisAcquisition::HardwareTrigger;
  EXPECT_EQ(default_aravis_sync(o).by, PairBy::FrameId);
  o.acquisition = AravisAcquisition::FreeRunning;
  o.frame_rate = 20;
  EXPECT_EQ(default_aravis_sync(o).by, PairBy::Timestamp);
  EXPECT_EQ(default_aravis_sync(o).tolerance_ns, 25'000'000);
}

// --- over GVCP/GVSP on loopback ---

class AravisLoopback : public ::testing::Test {
 protected:
  std::unique_ptr<FakeCamera> left(std::vector<std::string> extra = {}, const std::string& image = "im0.png") {
    return std::make_unique<FakeCamera>("127.0.0.1", "LEFT01", artl(image).string(), std::move(extra), tmp_.path());
  }
  std::unique_ptr<FakeCamera> right(std::vector<std::string> extra = {}) {
    return std::make_unique<FakeCamera>("127.0.0.2", "RIGHT01", artl("im1.png").string(), std::move(extra),
                                        tmp_.path());
  }
  test::TempDir tmp_;
};

TEST_F(AravisLoopback, DeliversThePngPixelsExactly) {
  auto fake = left();
  // Software-triggered tests run at 2.5 fps: on a loaded CI machine a frame can arrive
  // over 100 ms after its trigger, and one later than a period is (rightly) dropped as a
  // second frame for the next trigger (a failure).
  const cv::Mat expected = gray("im0.png");
  AravisCamera camera(camera_by_id(fake->id()), fast_options(AravisAcquisition::SoftwareTrigger, 2.5), Side::Left,
                      kArtL);
  Inbox<Frame> inbox;
  const int64_t t0 = now_ns();
  camera.start([&](Frame&& f) { inbox.push(std::move(f)); });
  ASSERT_TRUE(inbox.wait_for(10, 15s)) << "got " << inbox.size() << " frames; fake: " << fake->process().err();
  camera.stop();
  const size_t after_stop = inbox.size();
  std::this_thread::sleep_for(200ms);
  EXPECT_EQ(inbox.size(), after_stop) << "a sink call after stop()";
  EXPECT_EQ(camera.state(), DriverState::Stopped);

  const auto frames = inbox.take();
  for (size_t i = 0; i < frames.size(); ++i) {
    const Frame& f = frames[i];
    EXPECT_TRUE(same(f.image, expected)) << "frame " << i;
    EXPECT_EQ(f.bit_depth, 8);
    EXPECT_EQ(f.side, Side::Left);
    EXPECT_EQ(f.clock, Clock::HostMonotonic);
    EXPECT_EQ(f.timestamp_ns, f.host_arrival_ns);
    EXPECT_GT(f.host_arrival_ns, t0);
    EXPECT_LT(f.host_arrival_ns, now_ns());
    if (i) {
      EXPECT_GT(f.frame_id, frames[i - 1].frame_id);  // trigger indices
      EXPECT_GT(f.host_arrival_ns, frames[i - 1].host_arrival_ns);
    }
  }
  const DriverCounters c = camera.counters();
  EXPECT_EQ(c.delivered, frames.size());
  EXPECT_EQ(c.failures, 0u);
  EXPECT_EQ(c.missing_packets, 0u);
  EXPECT_EQ(c.reconnects, 0u);
  EXPECT_EQ(camera.stream_info().at("n_completed_buffers"), frames.size());
}

TEST_F(AravisLoopback, Mono16FreeRunningAndTheRegionReadBack) {
  // The simulator starts at 320x240; the driver sets the calibration's region and
  // checks what the camera actually took.
  auto fake = left({"--width", "320", "--height", "240"});
  AravisCameraOptions opts = camera_by_id(fake->id());
  try {
    AravisCamera wrong(opts, fast_options(AravisAcquisition::FreeRunning, 20), Side::Left, kArtL);
    ADD_FAILURE() << "a 320x240 camera against a 347x277 calibration must fail at start-up";
  } catch (const InputError& e) {
    EXPECT_NE(std::string(e.what()).find("320x240"), std::string::npos) << e.what();
    EXPECT_NE(std::string(e.what()).find("347x277"), std::string::npos) << e.what();
  }
  opts.roi = AravisRoi{0, 0, 347, 277};
  opts.pixel_format = "Mono16";
  AravisCamera camera(opts, fast_options(AravisAcquisition::FreeRunning, 20), Side::Left, kArtL);
  Inbox<Frame> inbox;
  camera.start([&](Frame&& f) { inbox.push(std::move(f)); });
  ASSERT_TRUE(inbox.wait_for(5, 5s)) << fake->process().err();
  camera.stop();
  cv::Mat expected;
  gray("im0.png").convertTo(expected, CV_16UC1, 256.0);  // the simulator sends gray << 8
  for (const Frame& f : inbox.take()) {
    EXPECT_TRUE(same(f.image, expected));
    EXPECT_EQ(f.bit_depth, 16);
  }
  EXPECT_EQ(camera.counters().failures, 0u);
}

TEST_F(AravisLoopback, RigPairsSoftwareTriggeredFrames) {
  if (!second_address_problem().empty()) GTEST_SKIP() << second_address_problem();
  auto l = left();
  auto r = right();
  RigOptions o;
  o.driver = "aravis";
  o.calibration = artl("calib.txt");
  // 2.5 Hz: the simulator answers a trigger within 40 ms, but 100 ms for the first frame
  // and sometimes under load (seen in CI), so frames of one trigger are less than half
  // a period (200 ms) apart and frames of neighbouring triggers more.
  o.aravis = fast_options(AravisAcquisition::SoftwareTrigger, 2.5);
  o.aravis.timestamps = AravisTimestamps::Camera;  // both simulators stamp with the host's wall clock
  o.aravis.cameras[0] = camera_by_id(l->id());
  o.aravis.cameras[1].serial = "RIGHT01";  // by serial: through the device list
  Rig rig(o);
  Inbox<FramePair> inbox;
  rig.start([&](FramePair&& p) { inbox.push(std::move(p)); });
  ASSERT_TRUE(inbox.wait_for(10, 20s)) << "got " << inbox.size() << " pairs";
  rig.stop();
  const cv::Mat im0 = gray("im0.png"), im1 = gray("im1.png");
  const auto pairs = inbox.take();
  for (size_t i = 0; i < pairs.size(); ++i) {
    const FramePair& p = pairs[i];
    EXPECT_EQ(p.capture_id, i);
    EXPECT_EQ(p.left.frame_id, p.right.frame_id);
    // The same trigger: camera time stamps less than half a period apart.
    EXPECT_LT(std::llabs(p.left.timestamp_ns - p.right.timestamp_ns), 200'000'000) << "pair " << i;
    EXPECT_EQ(p.clock, Clock::Camera);
    EXPECT_TRUE(same(p.left.image, im0)) << "pair " << i;
    EXPECT_TRUE(same(p.right.image, im1)) << "pair " << i;
    if (i) {
      EXPECT_GT(p.left.frame_id, pairs[i - 1].left.frame_id);
    }
  }
  const RigStatus s = rig.status();
  EXPECT_GE(s.sync.pairs, 10u);
  // A frame of the first trigger may miss its partner while the other camera starts.
  EXPECT_LE(s.sync.unpaired_left + s.sync.unpaired_right, 2u);
  EXPECT_EQ(s.cameras[0].counters.failures + s.cameras[1].counters.failures, 0u);
  std::cout << "pairs " << s.sync.pairs << ", unpaired " << s.sync.unpaired_left << "+" << s.sync.unpaired_right
            << ", delivered " << s.cameras[0].counters.delivered << "+" << s.cameras[1].counters.delivered << "\n";
}

TEST_F(AravisLoopback, PacketLossIsCountedAndIncompleteFramesDropped) {
  auto fake = left({"--lost-packet-ratio", "0.01"});
  const cv::Mat expected = gray("im0.png");
  AravisRigOptions o = fast_options(AravisAcquisition::FreeRunning, 20);
  o.stall_timeout_ms = 3000;
  o.frame_retention_ms = 100;  // the default: frames that lost packets time out quickly
  AravisCamera camera(camera_by_id(fake->id()), o, Side::Left, kArtL);
  Inbox<Frame> inbox;
  camera.start([&](Frame&& f) { inbox.push(std::move(f)); });
  ASSERT_TRUE(inbox.wait_for(5, 10s)) << inbox.size();
  const size_t half = inbox.size();
  ASSERT_TRUE(inbox.wait_for(half + 10, 10s)) << "the stream stopped after " << half << " frames";
  camera.stop();
  for (const Frame& f : inbox.take()) EXPECT_TRUE(same(f.image, expected)) << "frame " << f.frame_id;
  const DriverCounters c = camera.counters();
  const auto info = camera.stream_info();
  std::cout << "lost 1% of packets: delivered " << c.delivered << ", failures " << c.failures << ", missing packets "
            << c.missing_packets << ", resend requests " << info.at("n_resend_requests") << ", resent packets "
            << c.resent_packets << ", timeouts " << c.timeouts << ", sequence gaps " << c.sequence_gaps << "\n";
  EXPECT_EQ(c.delivered, inbox.size());
  EXPECT_GT(c.failures, 0u);
  EXPECT_GT(c.missing_packets, 0u);
  EXPECT_GT(info.at("n_resend_requests"), 0u);
  EXPECT_EQ(c.failures, info.at("n_failures"));  // every failed buffer dropped, none delivered
  // This simulator does not answer resend requests (0.8.26 has no PACKETRESEND
  // handler), so nothing is resent and incomplete frames time out.
  EXPECT_EQ(c.resent_packets, 0u);
  EXPECT_GT(c.sequence_gaps, 0u);  // the dropped frames' numbers (those after the last delivered one not yet)
}

TEST_F(AravisLoopback, ReconnectsAfterTheCameraProcessRestarts) {
  auto fake = left();
  const cv::Mat expected = gray("im0.png");
  // 2.5 fps, as in DeliversThePngPixelsExactly.
  AravisCamera camera(camera_by_id(fake->id()), fast_options(AravisAcquisition::SoftwareTrigger, 2.5), Side::Left,
                      kArtL);
  Inbox<Frame> inbox;
  camera.start([&](Frame&& f) { inbox.push(std::move(f)); });
  ASSERT_TRUE(inbox.wait_for(5, 10s));
  const size_t before = inbox.size();

  const auto t_kill = std::chrono::steady_clock::now();
  fake->kill();
  std::set<DriverState> seen;
  auto watch = [&](std::chrono::milliseconds d) {
    for (const auto end = std::chrono::steady_clock::now() + d; std::chrono::steady_clock::now() < end;) {
      seen.insert(camera.state());
      std::this_thread::sleep_for(5ms);
    }
  };
  watch(4s);  // the camera stays away for 4 s
  EXPECT_TRUE(seen.count(DriverState::Stalled)) << "never stalled";
  EXPECT_TRUE(seen.count(DriverState::Reconnecting)) << "never reconnecting";
  EXPECT_LE(inbox.size(), before + 1);

  fake->start();
  const auto t_restart = std::chrono::steady_clock::now();
  ASSERT_TRUE(inbox.wait_for(before + 5, 15s)) << "no frames after the restart; state " << to_string(camera.state());
  const auto t_resumed = std::chrono::steady_clock::now();
  seen.insert(camera.state());
  camera.stop();
  const DriverCounters c = camera.counters();
  EXPECT_EQ(c.reconnects, 1u);
  EXPECT_EQ(c.failures, 0u);
  EXPECT_GT(c.sequence_gaps, 0u);  // the triggers of the outage
  const auto frames = inbox.take();
  for (size_t i = 0; i < frames.size(); ++i) {
    EXPECT_TRUE(same(frames[i].image, expected));
    if (i) {
      EXPECT_GT(frames[i].frame_id, frames[i - 1].frame_id);
    }
  }
  using ms = std::chrono::milliseconds;
  std::cout << "killed for " << std::chrono::duration_cast<ms>(t_restart - t_kill).count() << " ms; frames again "
            << std::chrono::duration_cast<ms>(t_resumed - t_restart).count() << " ms after the restart (5 frames)\n";
}

TEST_F(AravisLoopback, ReconnectsAfterSigstopAndSigcont) {
  auto fake = left();
  AravisCamera camera(camera_by_id(fake->id()), fast_options(AravisAcquisition::FreeRunning, 20), Side::Left, kArtL);
  Inbox<Frame> inbox;
  camera.start([&](Frame&& f) { inbox.push(std::move(f)); });
  ASSERT_TRUE(inbox.wait_for(5, 5s));
  std::string states;  // every state change, for the failure message
  auto note = [&] {
    const std::string s = to_string(camera.state());
    if (!states.ends_with(s)) states += (states.empty() ? "" : " -> ") + s;
  };
  // Stopped for longer than its 3 s heartbeat timeout: the simulator drops the old
  // controller when it wakes up.
  fake->process().signal(SIGSTOP);
  for (const auto end = std::chrono::steady_clock::now() + 3500ms; std::chrono::steady_clock::now() < end;) {
    note();
    std::this_thread::sleep_for(5ms);
  }
  const size_t paused = inbox.size();
  fake->process().signal(SIGCONT);
  EXPECT_NE(states.find("stalled"), std::string::npos) << states;
  const auto t_cont = std::chrono::steady_clock::now();
  bool resumed = false;
  for (const auto end = t_cont + 15s; !resumed && std::chrono::steady_clock::now() < end;) {
    note();
    resumed = inbox.size() >= paused + 5;
    std::this_thread::sleep_for(5ms);
  }
  camera.stop();
  const DriverCounters c = camera.counters();
  ASSERT_TRUE(resumed) << "no frames after SIGCONT; states " << states;
  EXPECT_EQ(c.reconnects, 1u) << "states " << states << "; failures " << c.failures;
  std::cout << "SIGSTOP 3.5 s: states " << states << "; 5 frames "
            << std::chrono::duration_cast<std::chrono::milliseconds>(std::chrono::steady_clock::now() - t_cont).count()
            << " ms after SIGCONT\n";
}

TEST_F(AravisLoopback, AbsentAtStartUpIsRetriedNotFatal) {
  AravisCamera camera(camera_by_id("Aravis-Fake-LEFT01"), fast_options(AravisAcquisition::SoftwareTrigger, 5),
                      Side::Left, kArtL);  // no simulator yet: no throw
  Inbox<Frame> inbox;
  camera.start([&](Frame&& f) { inbox.push(std::move(f)); });
  std::this_thread::sleep_for(300ms);
  EXPECT_NE(camera.state(), DriverState::Streaming);
  auto fake = left();
  ASSERT_TRUE(inbox.wait_for(3, 10s)) << to_string(camera.state());
  camera.stop();
  EXPECT_EQ(camera.counters().reconnects, 0u);  // a first open, not a reconnect
}

TEST_F(AravisLoopback, HardwareTriggerChecksTheSourceAndWaitsForPulses) {
  auto fake = left();
  AravisRigOptions o = fast_options(AravisAcquisition::HardwareTrigger, 10);
  o.stall_timeout_ms = 400;
  o.trigger_source = "Line1";  // the simulator has Line0 and Software only
  try {
    AravisCamera wrong(camera_by_id(fake->id()), o, Side::Left, kArtL);
    ADD_FAILURE() << "an unknown trigger source must fail at start-up";
  } catch (const InputError& e) {
    EXPECT_NE(std::string(e.what()).find("\"Line1\" not offered by the camera (it has: Line0, Software)"),
              std::string::npos)
        << e.what();
  }
  // No pulse ever comes on Line0: a camera that still answers is waiting, not stalled.
  o.trigger_source = "Line0";
  AravisCamera camera(camera_by_id(fake->id()), o, Side::Left, kArtL);
  Inbox<Frame> inbox;
  camera.start([&](Frame&& f) { inbox.push(std::move(f)); });
  std::set<DriverState> seen;
  for (const auto end = std::chrono::steady_clock::now() + 1500ms; std::chrono::steady_clock::now() < end;) {
    seen.insert(camera.state());
    std::this_thread::sleep_for(5ms);
  }
  camera.stop();
  EXPECT_FALSE(seen.count(DriverState::Stalled));
  EXPECT_EQ(camera.counters().reconnects, 0u);
  EXPECT_EQ(camera.counters().failures, 0u);
}

TEST_F(AravisLoopback, StippleCamerasListsBothSimulators) {
  if (!second_address_problem().empty()) GTEST_SKIP() << second_address_problem();
  auto l = left();
  auto r = right();
  std::string out, err;
  ASSERT_EQ(test::run(kStipple, {"cameras"}, &out, &err, 20s), 0) << err;
  for (const char* s : {"Aravis-Fake-LEFT01", "LEFT01", "127.0.0.1", "Aravis-Fake-RIGHT01", "RIGHT01", "127.0.0.2"})
    EXPECT_NE(out.find(s), std::string::npos) << s << " not in:\n" << out;
}

}  // namespace
}  // namespace stipple::drivers
