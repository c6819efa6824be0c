// The libcamera driver through its seam (drivers/libcamera/libcamera_api.hpp): a fake
// camera (fake_libcamera.hpp) validates configurations as told and completes requests
// on the test's thread, which plays libcamera's. Checked: every configuration
// adjustment is logged and handled (converted, or a clear error), requests are
// requeued and cancelled ones skipped, the completion handler never blocks on a slow
// consumer (frames dropped and counted instead), time stamps, gaps, disconnects. In
// builds with libcamera, the real CameraManager of this machine is checked too.
#include <gtest/gtest.h>
#include <spdlog/sinks/ringbuffer_sink.h>
#include <spdlog/spdlog.h>

#include <algorithm>
#include <atomic>
#include <chrono>
#include <condition_variable>
#include <mutex>
#include <opencv2/core.hpp>
#include <thread>

#ifdef STIPPLE_HAVE_LIBCAMERA
#include <libcamera/pixel_format.h>
#endif

#include "common/types/error.hpp"
#include "drivers/libcamera/libcamera_driver.hpp"
#include "drivers/rig.hpp"
#include "tests/drivers/fake_libcamera.hpp"
#include "tests/support/test_support.hpp"
#include "tests/support/waiting.hpp"

namespace stipple::drivers {
namespace {

using namespace std::chrono_literals;
using test::eventually;
using test::FakeCameraSpec;
using test::FakeCameraState;
using test::FakeManager;
using test::FakeRequestSpec;
using test::Inbox;
using test::same;

const cv::Size kSize(64, 48);

// Collects what the default logger writes while it lives.
class LogCapture {
 public:
  LogCapture() : sink_(std::make_shared<spdlog::sinks::ringbuffer_sink_mt>(512)) {
    spdlog::default_logger()->sinks().push_back(sink_);
  }
  ~LogCapture() {
    auto& sinks = spdlog::default_logger()->sinks();
    sinks.erase(std::remove(sinks.begin(), sinks.end(), sink_), sinks.end());
  }
  LogCapture(const LogCapture&) = delete;
  LogCapture& operator=(const LogCapture&) = delete;
  std::string text() const {
    std::string s;
    for (const auto& line : sink_->last_formatted()) s += line;
    return s;
  }
  bool has(const std::string& part) const { return text().find(part) != std::string::npos; }

 private:
  std::shared_ptr<spdlog::sinks::ringbuffer_sink_mt> sink_;
};

cv::Mat random_image(int type, uint64_t seed, int max = 256) {
  cv::Mat m(kSize, type);
  cv::RNG rng(seed);
  rng.fill(m, cv::RNG::UNIFORM, 0, max);
  return m;
}

LibcameraRigOptions rig_options(const std::string& format = "auto") {
  LibcameraRigOptions o;
  o.cameras[0].id = "/base/fake/left";
  o.cameras[1].id = "/base/fake/right";
  o.pixel_format = format;
  o.queue_frames = 64;  // tests complete requests in bursts; only the slow-consumer test wants drops
  o.reconnect_initial_ms = 10;
  o.reconnect_max_ms = 40;
  return o;
}

std::unique_ptr<LibcameraCamera> left_camera(const std::shared_ptr<FakeManager>& m,
                                             const LibcameraRigOptions& o = rig_options()) {
  return std::make_unique<LibcameraCamera>(o.cameras[0], o, Side::Left, kSize, m);
}

std::string input_error(const std::function<void()>& f) {
  try {
    f();
  } catch (const InputError& e) {
    return e.what();
  }
  return "(no InputError)";
}

// Starts `cam` and waits until libcamera (the fake) holds all its requests.
void start_and_wait(LibcameraCamera& cam, FakeCameraState& state, Inbox<Frame>& inbox) {
  cam.start(inbox.sink());
  ASSERT_TRUE(state.wait_for_queued(static_cast<int>(state.stats().requests), 3s));
  ASSERT_TRUE(eventually([&] { return cam.state() == DriverState::Streaming; }));
}

TEST(LibcameraDriver, ValidConfigurationStreamsExactPixels) {
  LogCapture log;
  auto m = std::make_shared<FakeManager>();
  FakeCameraSpec spec;
  spec.formats = {"R8"};
  spec.row_padding = 16;
  auto state = m->add("/base/fake/left", spec);
  auto cam = left_camera(m, rig_options("R8"));
  EXPECT_TRUE(
      log.has("libcamera:left:/base/fake/left: configuration valid: R8 64x48, 4 buffers (raw stream), stride 80"))
      << log.text();
  Inbox<Frame> inbox;
  start_and_wait(*cam, *state, inbox);
  std::vector<cv::Mat> sent;
  for (int i = 0; i < 3; ++i) {
    sent.push_back(random_image(CV_8UC1, i));
    ASSERT_TRUE(state->complete({sent.back()}));
  }
  ASSERT_TRUE(inbox.wait_for(3));
  cam->stop();
  const auto frames = inbox.take();
  for (int i = 0; i < 3; ++i) {
    EXPECT_TRUE(same(frames[i].image, sent[i])) << i;
    EXPECT_EQ(frames[i].bit_depth, 8);
    EXPECT_EQ(frames[i].frame_id, static_cast<uint64_t>(i + 1));
    EXPECT_EQ(frames[i].side, Side::Left);
  }
  EXPECT_EQ(cam->counters().delivered, 3u);
  EXPECT_EQ(state->stats().asked_format, "R8");
  EXPECT_EQ(state->stats().asked_buffers, 4u);
}

TEST(LibcameraDriver, AutoPicksTheMonochromeFormatFirst) {
  auto m = std::make_shared<FakeManager>();
  FakeCameraSpec spec;
  spec.formats = {"XRGB8888", "YUYV", "R10_CSI2P"};
  auto state = m->add("/base/fake/left", spec);
  auto cam = left_camera(m);  // auto
  EXPECT_EQ(state->stats().asked_format, "R10_CSI2P");
  Inbox<Frame> inbox;
  start_and_wait(*cam, *state, inbox);
  const cv::Mat img = random_image(CV_16UC1, 5, 1024);
  ASSERT_TRUE(state->complete({img}));
  ASSERT_TRUE(inbox.wait_for(1));
  cam->stop();
  const Frame f = inbox.take()[0];
  EXPECT_EQ(f.bit_depth, 10);
  EXPECT_TRUE(same(f.image, img));  // unpacked from CSI-2 RAW10
}

TEST(LibcameraDriver, AdjustmentsAreLoggedAndConverted) {
  LogCapture log;
  auto m = std::make_shared<FakeManager>();
  FakeCameraSpec spec;
  spec.formats = {"YUYV"};
  spec.max_buffers = 2;
  auto state = m->add("/base/fake/left", spec);
  auto cam = left_camera(m, rig_options("R8"));
  EXPECT_TRUE(log.has("libcamera:left:/base/fake/left: libcamera adjusted the pixel format R8 to YUYV")) << log.text();
  EXPECT_TRUE(log.has("libcamera:left:/base/fake/left: libcamera adjusted the buffer count 4 to 2")) << log.text();
  EXPECT_TRUE(log.has("configuration adjusted: YUYV 64x48, 2 buffers")) << log.text();
  EXPECT_FALSE(log.has("adjusted the size")) << log.text();
  EXPECT_EQ(state->stats().requests, 2u);
  Inbox<Frame> inbox;
  start_and_wait(*cam, *state, inbox);
  const cv::Mat img = random_image(CV_8UC1, 9);
  ASSERT_TRUE(state->complete({img}));
  ASSERT_TRUE(inbox.wait_for(1));
  cam->stop();
  EXPECT_TRUE(same(inbox.take()[0].image, img));  // Y of YUYV
}

TEST(LibcameraDriver, UnusableConfigurationsAreClearErrors) {
  auto m = std::make_shared<FakeManager>();
  FakeCameraSpec rgb;
  rgb.formats = {"XRGB8888", "BGR888"};
  auto state = m->add("/base/fake/left", rgb);
  EXPECT_EQ(input_error([&] { left_camera(m, rig_options("R8")); }),
            "libcamera:left:/base/fake/left: pixel format XRGB8888 (libcamera's adjustment of R8) is not one stipple "
            "converts (R8, R10, R12, R10_CSI2P, YUYV, UYVY, NV12, NV21, YUV420, SRGGB8, SGRBG8, SGBRG8, SBGGR8, "
            "SRGGB10, SGRBG10, SGBRG10, SBGGR10, SRGGB12, SGRBG12, SGBRG12, SBGGR12, SRGGB16, SGRBG16, SGBRG16, "
            "SBGGR16, SRGGB10_CSI2P, SGRBG10_CSI2P, SGBRG10_CSI2P, SBGGR10_CSI2P, SRGGB12_CSI2P, SGRBG12_CSI2P, "
            "SGBRG12_CSI2P, SBGGR12_CSI2P)");
  EXPECT_NE(input_error([&] { left_camera(m); }).find("the raw stream offers XRGB8888, BGR888, none of which"),
            std::string::npos);
  EXPECT_EQ(state->stats().acquires, state->stats().releases);  // released after each failure

  m = std::make_shared<FakeManager>();
  FakeCameraSpec small;
  small.size = cv::Size(32, 24);
  m->add("/base/fake/left", small);
  EXPECT_EQ(input_error([&] { left_camera(m); }),
            "libcamera:left:/base/fake/left: libcamera gives 32x24 frames, the calibration is for 64x48 (use a "
            "calibration made at a size the camera offers)");

  m = std::make_shared<FakeManager>();
  FakeCameraSpec invalid;
  invalid.invalid = true;
  m->add("/base/fake/left", invalid);
  EXPECT_EQ(input_error([&] { left_camera(m); }),
            "libcamera:left:/base/fake/left: libcamera rejects the configuration R8 64x48, 4 buffers (raw stream; it "
            "offers R8, YUYV)");

  EXPECT_EQ(input_error([&] { left_camera(m, rig_options("RGB565")); }),
            "libcamera:left:/base/fake/left: unsupported pixel format \"RGB565\" (supported: auto, R8, R10, R12, "
            "R10_CSI2P, YUYV, UYVY, NV12, NV21, YUV420, SRGGB8, SGRBG8, SGBRG8, SBGGR8, SRGGB10, SGRBG10, SGBRG10, "
            "SBGGR10, SRGGB12, SGRBG12, SGBRG12, SBGGR12, SRGGB16, SGRBG16, SGBRG16, SBGGR16, SRGGB10_CSI2P, "
            "SGRBG10_CSI2P, SGBRG10_CSI2P, SBGGR10_CSI2P, SRGGB12_CSI2P, SGRBG12_CSI2P, SGBRG12_CSI2P, SBGGR12_CSI2P)");
}

TEST(LibcameraDriver, RequestsAreRequeuedAndCancelledOnesSkipped) {
  auto m = std::make_shared<FakeManager>();
  auto state = m->add("/base/fake/left");
  auto cam = left_camera(m);
  Inbox<Frame> inbox;
  start_and_wait(*cam, *state, inbox);
  EXPECT_EQ(state->stats().queue_calls, 4);
  for (int i = 0; i < 20; ++i) ASSERT_TRUE(state->complete({random_image(CV_8UC1, i)})) << i;
  ASSERT_TRUE(inbox.wait_for(20));
  EXPECT_EQ(state->stats().queue_calls, 4 + 20);  // each completed request went back
  EXPECT_EQ(state->stats().queued_now, 4);

  // A request cancelled mid-stream: not delivered, not requeued, not a failure.
  ASSERT_TRUE(state->cancel_one());
  std::this_thread::sleep_for(20ms);
  EXPECT_EQ(state->stats().queued_now, 3);
  EXPECT_EQ(state->stats().queue_calls, 24);
  EXPECT_EQ(cam->counters().failures, 0u);

  cam->stop();  // the camera cancels its 3 queued requests; none is requeued
  const auto s = state->stats();
  EXPECT_EQ(s.cancelled, 1 + 3);
  EXPECT_EQ(s.queue_calls, 24);
  EXPECT_EQ(s.stops, 1);
  EXPECT_EQ(s.releases, 1);
  EXPECT_EQ(cam->counters().delivered, 20u);
  EXPECT_EQ(inbox.size(), 20u);
}

TEST(LibcameraDriver, HandlerNeverBlocksOnASlowConsumer) {
  auto m = std::make_shared<FakeManager>();
  auto state = m->add("/base/fake/left");
  LibcameraRigOptions o = rig_options();
  o.queue_frames = 2;
  auto cam = left_camera(m, o);
  std::mutex gate;
  std::unique_lock<std::mutex> closed(gate);  // the sink blocks until the test opens it
  std::atomic<int> sunk{0};
  cam->start([&](Frame&&) {
    std::lock_guard wait_for_the_test(gate);
    ++sunk;
  });
  ASSERT_TRUE(state->wait_for_queued(4, 3s));
  // The first frame enters the sink and blocks it; 30 more arrive meanwhile.
  ASSERT_TRUE(state->complete({random_image(CV_8UC1, 0)}));
  ASSERT_TRUE(eventually([&] { return state->stats().queued_now == 4; }));
  // delivered counts a frame as it enters the sink: the capture thread is stuck there.
  ASSERT_TRUE(eventually([&] { return cam->counters().delivered == 1; }));
  std::chrono::nanoseconds slowest{0};
  for (int i = 1; i <= 30; ++i) {
    std::chrono::nanoseconds took{0};
    ASSERT_TRUE(state->complete({random_image(CV_8UC1, i)}, &took)) << i;
    slowest = std::max(slowest, took);
  }
  // Every completion returned at once and requeued its request, although the consumer
  // has not taken a frame for the whole burst.
  EXPECT_LT(slowest, 500ms);  // blocked on the consumer would be forever (the gate is shut)
  EXPECT_EQ(state->stats().queued_now, 4);
  EXPECT_EQ(state->stats().queue_calls, 4 + 31);
  EXPECT_EQ(cam->counters().underruns, 30u - 2u);  // the queue keeps the newest 2
  closed.unlock();
  ASSERT_TRUE(eventually([&] { return sunk.load() == 3; }));
  cam->stop();
  const DriverCounters c = cam->counters();
  EXPECT_EQ(c.delivered, 3u);
  EXPECT_EQ(c.delivered + c.underruns, 31u);  // every frame delivered or counted
}

TEST(LibcameraDriver, SensorTimestampIsTheFrameTime) {
  auto m = std::make_shared<FakeManager>();
  auto state = m->add("/base/fake/left");
  auto cam = left_camera(m);
  Inbox<Frame> inbox;
  start_and_wait(*cam, *state, inbox);
  FakeRequestSpec a{random_image(CV_8UC1, 1)};
  a.sensor_timestamp_ns = 777'000'000'123;
  a.buffer_timestamp_ns = 1;
  ASSERT_TRUE(state->complete(a));
  FakeRequestSpec b{random_image(CV_8UC1, 2)};
  b.buffer_timestamp_ns = 555'000'000'000;  // no SensorTimestamp: the buffer's
  ASSERT_TRUE(state->complete(b));
  const int64_t before = now_ns();
  ASSERT_TRUE(state->complete({random_image(CV_8UC1, 3)}));  // neither: host at completion
  ASSERT_TRUE(inbox.wait_for(3));
  const int64_t after = now_ns();
  cam->stop();
  const auto f = inbox.take();
  EXPECT_EQ(f[0].timestamp_ns, 777'000'000'123);
  EXPECT_EQ(f[1].timestamp_ns, 555'000'000'000);
  EXPECT_GE(f[2].timestamp_ns, before);
  EXPECT_LE(f[2].timestamp_ns, after);
  for (const auto& x : f) EXPECT_EQ(x.clock, Clock::HostMonotonic);
}

TEST(LibcameraDriver, SequenceGapsAndFrameErrorsAreCounted) {
  auto m = std::make_shared<FakeManager>();
  auto state = m->add("/base/fake/left");
  auto cam = left_camera(m);
  Inbox<Frame> inbox;
  start_and_wait(*cam, *state, inbox);
  for (uint32_t s : {0u, 1u, 4u}) {
    FakeRequestSpec r{random_image(CV_8UC1, s)};
    r.sequence = s;
    ASSERT_TRUE(state->complete(r));
  }
  FakeRequestSpec bad{random_image(CV_8UC1, 5)};
  bad.frame_error = true;  // sequence 5
  ASSERT_TRUE(state->complete(bad));
  ASSERT_TRUE(state->complete({random_image(CV_8UC1, 6)}));  // sequence 6
  ASSERT_TRUE(inbox.wait_for(4));
  cam->stop();
  const auto f = inbox.take();
  ASSERT_EQ(f.size(), 4u);
  EXPECT_EQ(f[2].frame_id, 5u);
  EXPECT_EQ(f[3].frame_id, 7u);
  EXPECT_EQ(cam->counters().sequence_gaps, 2u);
  EXPECT_EQ(cam->counters().failures, 1u);
  EXPECT_EQ(state->stats().queue_calls, 4 + 5);  // the error frame's request went back too
}

TEST(LibcameraDriver, FrameRateSetsFrameDurationLimits) {
  auto m = std::make_shared<FakeManager>();
  auto state = m->add("/base/fake/left");
  LibcameraRigOptions o = rig_options();
  o.frame_rate = 25;
  auto cam = left_camera(m, o);
  Inbox<Frame> inbox;
  start_and_wait(*cam, *state, inbox);
  EXPECT_EQ(state->stats().frame_duration_us, 40000);
  cam->stop();
  o.frame_rate = 0;
  cam = left_camera(m, o);
  start_and_wait(*cam, *state, inbox);
  EXPECT_FALSE(state->stats().frame_duration_us.has_value());
  cam->stop();
}

TEST(LibcameraDriver, DisconnectAndReturnReconnects) {
  auto m = std::make_shared<FakeManager>();
  auto state = m->add("/base/fake/left");
  auto cam = left_camera(m);
  Inbox<Frame> inbox;
  start_and_wait(*cam, *state, inbox);
  ASSERT_TRUE(state->complete({random_image(CV_8UC1, 1)}));
  ASSERT_TRUE(inbox.wait_for(1));

  m->remove("/base/fake/left");
  state->disconnect();
  ASSERT_TRUE(eventually([&] { return state->stats().releases == 1; }));
  EXPECT_TRUE(eventually([&] { return cam->state() == DriverState::Reconnecting; })) << to_string(cam->state());
  m->add(state);
  ASSERT_TRUE(eventually([&] { return cam->counters().reconnects == 1; }));
  ASSERT_TRUE(state->wait_for_queued(4, 3s));
  ASSERT_TRUE(state->complete({random_image(CV_8UC1, 2)}));
  ASSERT_TRUE(inbox.wait_for(2));
  cam->stop();
  const auto f = inbox.take();
  EXPECT_EQ(f[1].frame_id, 2u);  // continues although the camera's sequence restarted
  EXPECT_EQ(state->stats().starts, 2);
}

TEST(LibcameraDriver, StallTimeoutRestartsTheCamera) {
  auto m = std::make_shared<FakeManager>();
  auto state = m->add("/base/fake/left");
  LibcameraRigOptions o = rig_options();
  o.stall_timeout_ms = 150;
  auto cam = left_camera(m, o);
  Inbox<Frame> inbox;
  cam->start(inbox.sink());
  ASSERT_TRUE(eventually([&] { return cam->counters().reconnects >= 1; }));
  cam->stop();
  EXPECT_GE(state->stats().starts, 2);
}

TEST(LibcameraDriver, AbsentCameraIsNamedAndRetried) {
  LogCapture log;
  auto m = std::make_shared<FakeManager>();
  m->add("/base/other");
  auto cam = left_camera(m);  // not a start-up failure
  EXPECT_TRUE(
      log.has("libcamera:left:/base/fake/left: libcamera has no camera \"/base/fake/left\" (it sees: "
              "\"/base/other\"); will keep trying once started"))
      << log.text();
  Inbox<Frame> inbox;
  cam->start(inbox.sink());
  std::this_thread::sleep_for(60ms);
  EXPECT_EQ(cam->state(), DriverState::Opening);
  auto state = m->add("/base/fake/left");
  ASSERT_TRUE(state->wait_for_queued(4, 3s));
  ASSERT_TRUE(state->complete({random_image(CV_8UC1, 1)}));
  ASSERT_TRUE(inbox.wait_for(1));
  cam->stop();
  EXPECT_EQ(cam->counters().reconnects, 0u);
}

TEST(LibcameraDriver, BusyCameraIsRetried) {
  auto m = std::make_shared<FakeManager>();
  FakeCameraSpec busy;
  busy.busy = true;
  m->add("/base/fake/left", busy);
  LogCapture log;
  auto cam = left_camera(m);
  EXPECT_TRUE(log.has("cannot acquire \"/base/fake/left\": busy; will keep trying once started")) << log.text();
}

TEST(LibcameraDriver, DefaultSyncIsByTimestamp) {
  const SyncOptions s = default_libcamera_sync(rig_options());
  EXPECT_EQ(s.by, PairBy::Timestamp);
  EXPECT_EQ(s.tolerance_ns, static_cast<int64_t>(0.5e9 / 30.0));
}

#ifdef STIPPLE_HAVE_LIBCAMERA
// --- this machine's libcamera ---

TEST(SystemLibcamera, FormatNamesAreLibcamera003s) {
  for (const auto& name : libcamera_pixel_formats()) {
    const libcamera::PixelFormat f = libcamera::PixelFormat::fromString(name);
    EXPECT_TRUE(f.isValid()) << name;
    EXPECT_EQ(f.toString(), name);
  }
}

TEST(SystemLibcamera, ManagerStartsAndListsItsCameras) {
  const auto manager = lc::system_manager();
  ASSERT_TRUE(manager);
  EXPECT_EQ(lc::system_manager(), manager);  // one CameraManager per process
  EXPECT_FALSE(manager->version().empty());
  const auto cams = manager->cameras();
  std::cout << "libcamera " << manager->version() << " sees " << cams.size() << " camera(s)\n";
  for (const auto& c : cams) {
    EXPECT_FALSE(c.id.empty());
    EXPECT_NE(manager->camera(c.id), nullptr) << c.id;
  }
  EXPECT_EQ(manager->camera("stipple-test-absent-camera"), nullptr);
}

TEST(SystemLibcamera, AbsentCameraGivesAClearErrorNamingIt) {
  LogCapture log;
  LibcameraRigOptions o;
  o.cameras[0].id = "stipple-test-absent-left";
  o.cameras[1].id = "stipple-test-absent-right";
  o.reconnect_initial_ms = 20;
  auto cams = make_libcamera_cameras(o, kSize, lc::system_manager());
  EXPECT_TRUE(log.has("libcamera:left:stipple-test-absent-left: libcamera has no camera \"stipple-test-absent-left\""))
      << log.text();
  EXPECT_TRUE(log.has("libcamera has no camera \"stipple-test-absent-right\"")) << log.text();
  Inbox<Frame> inbox;
  cams[0]->start(inbox.sink());
  std::this_thread::sleep_for(80ms);
  EXPECT_EQ(cams[0]->state(), DriverState::Opening);
  const auto t0 = std::chrono::steady_clock::now();
  cams[0]->stop();
  EXPECT_LT(std::chrono::steady_clock::now() - t0, 500ms);
  EXPECT_EQ(inbox.size(), 0u);
}

TEST(SystemLibcamera, RigOffersTheDriver) {
  RigOptions o;
  o.driver = "libcamera";
  o.libcamera.cameras[0].id = "stipple-test-absent-left";
  o.libcamera.cameras[1].id = "stipple-test-absent-right";
  o.calibration = test::bundled_capture() / "calibration.yml";
  Rig rig(o);
  EXPECT_EQ(rig.status().cameras[0].name, "libcamera:left:stipple-test-absent-left");
  EXPECT_EQ(rig.status().cameras[1].name, "libcamera:right:stipple-test-absent-right");
}
#else
TEST(SystemLibcamera, NotInThisBuild) {
  const auto names = rig_driver_names();
  EXPECT_EQ(std::find(names.begin(), names.end(), "libcamera"), names.end());
  GTEST_SKIP() << "built without libcamera (-DSTIPPLE_WITH_LIBCAMERA=OFF or libcamera-dev missing)";
}
#endif

}  // namespace
}  // namespace stipple::drivers
