// The V4L2 driver through its system-call seam: a fake kernel (fake_v4l2.hpp) plays
// the device, so format negotiation, the mmap buffer loop, time stamps, sequence
// gaps, error-flagged buffers, unplug and re-plug and the side-by-side split are
// checked call by call. A few tests use the real kernel: those needing a camera skip
// when there is no /dev/video*.
#include <fcntl.h>
#include <gtest/gtest.h>
#include <linux/videodev2.h>

#include <chrono>
#include <condition_variable>
#include <mutex>
#include <opencv2/core.hpp>
#include <opencv2/imgproc.hpp>
#include <random>
#include <thread>

#include "common/types/error.hpp"
#include "drivers/pixel_layout.hpp"
#include "drivers/rig.hpp"
#include "drivers/v4l2/v4l2_driver.hpp"
#include "drivers/v4l2/v4l2_formats.hpp"
#include "tests/drivers/fake_v4l2.hpp"
#include "tests/support/test_support.hpp"
#include "tests/support/waiting.hpp"

namespace stipple::drivers {
namespace {

using namespace std::chrono_literals;
using test::eventually;
using test::FakeV4l2;
using test::FakeV4l2Frame;
using test::FakeV4l2Node;
using test::FakeV4l2Stats;
using test::Inbox;
using test::same;

const cv::Size kSize(64, 48);  // the calibration's image size in most tests

cv::Mat random_image(cv::Size size, int type, uint64_t seed) {
  cv::Mat m(size, type);
  cv::RNG rng(seed);
  rng.fill(m, cv::RNG::UNIFORM, 0, type == CV_16UC1 ? 65536 : 256);
  return m;
}

V4l2RigOptions two_devices(const std::string& left = "/dev/video0", const std::string& right = "/dev/video2") {
  V4l2RigOptions o;
  o.cameras[0].device = left;
  o.cameras[1].device = right;
  o.reconnect_initial_ms = 10;
  o.reconnect_max_ms = 40;
  return o;
}

// The left camera of a two-device rig, over `fake` (the right device is plugged too).
struct LeftCamera {
  explicit LeftCamera(const std::shared_ptr<FakeV4l2>& fake, V4l2RigOptions o = two_devices(), cv::Size size = kSize) {
    cams = make_v4l2_cameras(o, size, fake);
  }
  CameraDriver& left() { return *cams[0]; }
  std::vector<std::unique_ptr<CameraDriver>> cams;
};

std::shared_ptr<FakeV4l2> fake_rig(FakeV4l2Node left = {}, FakeV4l2Node right = {}) {
  auto fake = std::make_shared<FakeV4l2>();
  right.bus_info = "usb-fake-2";
  fake->plug("/dev/video0", std::move(left));
  fake->plug("/dev/video2", std::move(right));
  return fake;
}

std::string input_error(const std::function<void()>& f) {
  try {
    f();
  } catch (const InputError& e) {
    return e.what();
  }
  return "(no InputError)";
}

TEST(PixelLayout, ConvertsEveryLayout) {
  const cv::Mat gray = random_image({8, 4}, CV_8UC1, 1);
  // Gray8 with padded rows.
  std::vector<uint8_t> buf(12 * 4, 0xEE);
  for (int y = 0; y < 4; ++y) std::memcpy(buf.data() + 12 * y, gray.ptr(y), 8);
  EXPECT_TRUE(same(to_gray(buf.data(), buf.size(), 8, 4, 12, {PixelLayout::Gray8, 8, -1}), gray));
  // YUYV and UYVY: Y at even / odd bytes.
  std::vector<uint8_t> yuyv(16 * 4), uyvy(16 * 4);
  for (int y = 0; y < 4; ++y)
    for (int x = 0; x < 8; ++x) {
      yuyv[16 * y + 2 * x] = gray.at<uint8_t>(y, x);
      yuyv[16 * y + 2 * x + 1] = 0x80;
      uyvy[16 * y + 2 * x + 1] = gray.at<uint8_t>(y, x);
      uyvy[16 * y + 2 * x] = 0x33;
    }
  EXPECT_TRUE(same(to_gray(yuyv.data(), yuyv.size(), 8, 4, 0, {PixelLayout::Yuyv, 8, -1}), gray));
  EXPECT_TRUE(same(to_gray(uyvy.data(), uyvy.size(), 8, 4, 0, {PixelLayout::Uyvy, 8, -1}), gray));
  // RAW10 and RAW12 packing.
  const cv::Mat v10 = random_image({8, 2}, CV_16UC1, 2) / 64;  // 10 bit
  std::vector<uint8_t> p10;
  for (int y = 0; y < 2; ++y)
    for (int x = 0; x < 8; x += 4) {
      uint8_t low = 0;
      for (int i = 0; i < 4; ++i) {
        const uint16_t v = v10.at<uint16_t>(y, x + i);
        p10.push_back(static_cast<uint8_t>(v >> 2));
        low = static_cast<uint8_t>(low | ((v & 3) << (2 * i)));
      }
      p10.push_back(low);
    }
  EXPECT_TRUE(same(to_gray(p10.data(), p10.size(), 8, 2, 0, {PixelLayout::Packed10, 10, -1}), v10));
  const cv::Mat v12 = random_image({8, 2}, CV_16UC1, 3) / 16;
  std::vector<uint8_t> p12;
  for (int y = 0; y < 2; ++y)
    for (int x = 0; x < 8; x += 2) {
      const uint16_t a = v12.at<uint16_t>(y, x), b = v12.at<uint16_t>(y, x + 1);
      p12.push_back(static_cast<uint8_t>(a >> 4));
      p12.push_back(static_cast<uint8_t>(b >> 4));
      p12.push_back(static_cast<uint8_t>((a & 0xf) | ((b & 0xf) << 4)));
    }
  EXPECT_TRUE(same(to_gray(p12.data(), p12.size(), 8, 2, 0, {PixelLayout::Packed12, 12, -1}), v12));
  // A mosaic is demosaiced as OpenCV does it, with the shifted name.
  cv::Mat expected;
  cv::cvtColor(gray, expected, cv::COLOR_BayerBG2GRAY);
  EXPECT_TRUE(
      same(to_gray(gray.data, gray.total(), 8, 4, 0, {PixelLayout::Gray8, 8, bayer_to_gray("RGGB")}), expected));
  EXPECT_EQ(bayer_to_gray("XXXX"), -1);
  // Short data and bad widths are errors that say why.
  try {
    to_gray(buf.data(), 40, 8, 4, 12, {PixelLayout::Gray8, 8, -1});
    FAIL();
  } catch (const std::runtime_error& e) {
    EXPECT_STREQ(e.what(), "8x4 image needs 44 bytes, frame has 40");
  }
  EXPECT_THROW(to_gray(yuyv.data(), yuyv.size(), 7, 4, 16, {PixelLayout::Yuyv, 8, -1}), std::runtime_error);
  EXPECT_THROW(to_gray(buf.data(), buf.size(), 8, 4, 4, {PixelLayout::Gray8, 8, -1}), std::runtime_error);
}

TEST(V4l2Formats, NamesCodesAndTheConfigList) {
  EXPECT_EQ(v4l2::pixel_format_code("GREY"), V4L2_PIX_FMT_GREY);
  EXPECT_EQ(v4l2::pixel_format_code("Y16"), V4L2_PIX_FMT_Y16);
  EXPECT_EQ(v4l2::fourcc_name(V4L2_PIX_FMT_Y16), "Y16");
  EXPECT_EQ(v4l2::fourcc_name(V4L2_PIX_FMT_RGB24), "RGB3");
  EXPECT_FALSE(v4l2::pixel_layout(V4L2_PIX_FMT_RGB24).has_value());
  for (const auto& name : v4l2_pixel_formats()) {
    const auto code = v4l2::pixel_format_code(name);
    ASSERT_TRUE(code.has_value()) << name;
    EXPECT_EQ(v4l2::fourcc_name(*code), name);
    EXPECT_TRUE(v4l2::pixel_layout(*code).has_value()) << name;
  }
}

TEST(V4l2Driver, StreamsGreyHonouringPaddedRows) {
  FakeV4l2Node node;
  node.row_padding = 24;  // bytesperline 88 for 64 px
  auto fake = fake_rig(node);
  LeftCamera cam(fake);
  Inbox<Frame> inbox;
  cam.left().start(inbox.sink());
  std::vector<cv::Mat> sent;
  for (int i = 0; i < 3; ++i) {
    sent.push_back(random_image(kSize, CV_8UC1, 10 + i));
    fake->push("/dev/video0", {sent.back()});
  }
  ASSERT_TRUE(inbox.wait_for(3));
  cam.left().stop();
  const auto frames = inbox.take();
  for (int i = 0; i < 3; ++i) {
    EXPECT_TRUE(same(frames[i].image, sent[i])) << i;
    EXPECT_EQ(frames[i].bit_depth, 8);
    EXPECT_EQ(frames[i].frame_id, static_cast<uint64_t>(i + 1));
    EXPECT_EQ(frames[i].side, Side::Left);
  }
  EXPECT_EQ(cam.left().counters().delivered, 3u);
  EXPECT_EQ(fake->stats("/dev/video0").asked_format, V4L2_PIX_FMT_GREY);
  EXPECT_EQ(cam.left().describe(), "v4l2:left:/dev/video0");
}

TEST(V4l2Driver, Y16KeepsSixteenBits) {
  auto fake = fake_rig();
  V4l2RigOptions o = two_devices();
  o.pixel_format = "Y16";
  LeftCamera cam(fake, o);
  Inbox<Frame> inbox;
  cam.left().start(inbox.sink());
  const cv::Mat img = random_image(kSize, CV_16UC1, 7);
  fake->push("/dev/video0", {img});
  ASSERT_TRUE(inbox.wait_for(1));
  cam.left().stop();
  const Frame f = inbox.take()[0];
  EXPECT_EQ(f.image.type(), CV_16UC1);
  EXPECT_EQ(f.bit_depth, 16);
  EXPECT_TRUE(same(f.image, img));
}

TEST(V4l2Driver, DeviceThatAnswersYuyvForGreyIsConverted) {
  FakeV4l2Node node;
  node.formats = {V4L2_PIX_FMT_YUYV, V4L2_PIX_FMT_MJPEG};
  node.row_padding = 8;
  auto fake = fake_rig(node);
  LeftCamera cam(fake);  // asks for GREY
  Inbox<Frame> inbox;
  cam.left().start(inbox.sink());
  const cv::Mat img = random_image(kSize, CV_8UC1, 3);
  fake->push("/dev/video0", {img});
  ASSERT_TRUE(inbox.wait_for(1));
  cam.left().stop();
  EXPECT_EQ(fake->stats("/dev/video0").asked_format, V4L2_PIX_FMT_GREY);
  EXPECT_TRUE(same(inbox.take()[0].image, img));  // the Y channel, not the chroma bytes
}

TEST(V4l2Driver, UnconvertibleFormatOrAnotherSizeIsAClearError) {
  FakeV4l2Node rgb;
  rgb.formats = {V4L2_PIX_FMT_RGB24, V4L2_PIX_FMT_BGR24};
  auto fake = fake_rig(rgb);
  EXPECT_EQ(input_error([&] { LeftCamera cam(fake); }),
            "v4l2:left:/dev/video0: /dev/video0: asked for GREY, the device answers RGB3, which stipple cannot convert "
            "(the device offers: RGB3, BGR3; stipple converts: GREY, Y10, Y12, Y16, Y10P, YUYV, UYVY, MJPG, BA81, "
            "GBRG, GRBG, RGGB)");
  FakeV4l2Node small;
  small.size = cv::Size(32, 24);
  fake = fake_rig(small);
  EXPECT_EQ(input_error([&] { LeftCamera cam(fake); }),
            "v4l2:left:/dev/video0: /dev/video0: asked for 64x48, the device answers 32x24 (GREY); the calibration is "
            "for 64x48 (set a size the device offers, or use the matching calibration)");
  // The device was released again after the failed configuration.
  EXPECT_EQ(fake->stats("/dev/video0").open_fds, 0);
}

TEST(V4l2Driver, MjpegIsDecoded) {
  FakeV4l2Node node;
  node.formats = {V4L2_PIX_FMT_MJPEG};
  auto fake = fake_rig(node);
  V4l2RigOptions o = two_devices();
  o.pixel_format = "MJPG";
  LeftCamera cam(fake, o);
  Inbox<Frame> inbox;
  cam.left().start(inbox.sink());
  cv::Mat img(kSize, CV_8UC1);
  for (int y = 0; y < img.rows; ++y)
    for (int x = 0; x < img.cols; ++x) img.at<uint8_t>(y, x) = static_cast<uint8_t>(2 * x + 3 * y);
  fake->push("/dev/video0", {img});
  ASSERT_TRUE(inbox.wait_for(1));
  cam.left().stop();
  const Frame f = inbox.take()[0];
  ASSERT_EQ(f.image.size(), kSize);
  double max_diff = 0;
  cv::minMaxLoc(cv::abs(f.image - img) + cv::abs(img - f.image), nullptr, &max_diff);
  EXPECT_LE(max_diff, 4.0);  // JPEG at quality 100 of a smooth ramp
}

TEST(V4l2Driver, BuffersAreAlwaysRequeued) {
  auto fake = fake_rig();
  V4l2RigOptions o = two_devices();
  o.buffers = 4;
  LeftCamera cam(fake, o);
  EXPECT_EQ(fake->stats("/dev/video0").asked_buffers, 4u);
  Inbox<Frame> inbox;
  cam.left().start(inbox.sink());
  // 25 frames through 4 buffers: 3 error-flagged, 2 short; only a driver that gives
  // every buffer back sees them all.
  int good = 0;
  for (int i = 0; i < 25; ++i) {
    FakeV4l2Frame f{random_image(kSize, CV_8UC1, 100 + i)};
    if (i % 8 == 3) f.error = true;
    if (i == 5 || i == 17) f.bytesused = 100;
    if (!f.error && !f.bytesused) ++good;
    fake->push("/dev/video0", f);
  }
  ASSERT_TRUE(inbox.wait_for(static_cast<size_t>(good))) << inbox.size();
  ASSERT_TRUE(fake->wait_for(
      "/dev/video0", [](const FakeV4l2Stats& s) { return s.queued == 4; }, 2s));
  FakeV4l2Stats s = fake->stats("/dev/video0");
  EXPECT_EQ(s.dqbufs, 25);
  EXPECT_EQ(s.qbufs, 4 + 25);  // the initial QBUFs and one per dequeued buffer
  EXPECT_EQ(s.held, 0);
  EXPECT_EQ(s.pending, 0);
  EXPECT_EQ(cam.left().counters().failures, 5u);
  EXPECT_EQ(cam.left().counters().delivered, static_cast<uint64_t>(good));
  cam.left().stop();
  s = fake->stats("/dev/video0");
  EXPECT_EQ(s.streamons, 1);
  EXPECT_EQ(s.streamoffs, 1);
  EXPECT_EQ(s.mmaps, 4);
  EXPECT_EQ(s.munmaps, 4);
  EXPECT_EQ(s.buffers, 0);  // REQBUFS(0)
  EXPECT_EQ(s.open_fds, 0);
}

TEST(V4l2Driver, ErrorFlaggedBuffersAreSkipped) {
  auto fake = fake_rig();
  LeftCamera cam(fake);
  Inbox<Frame> inbox;
  cam.left().start(inbox.sink());
  const cv::Mat a = random_image(kSize, CV_8UC1, 1), bad = random_image(kSize, CV_8UC1, 2),
                b = random_image(kSize, CV_8UC1, 3);
  fake->push("/dev/video0", {a});
  FakeV4l2Frame corrupt{bad};
  corrupt.error = true;
  fake->push("/dev/video0", corrupt);
  fake->push("/dev/video0", {b});
  ASSERT_TRUE(inbox.wait_for(2));
  ASSERT_TRUE(fake->wait_for(
      "/dev/video0", [](const FakeV4l2Stats& s) { return s.dqbufs == 3; }, 2s));
  cam.left().stop();
  const auto frames = inbox.take();
  ASSERT_EQ(frames.size(), 2u);
  EXPECT_TRUE(same(frames[0].image, a));
  EXPECT_TRUE(same(frames[1].image, b));
  // The corrupt frame had its own sequence number: a failure, not a gap.
  EXPECT_EQ(frames[1].frame_id, frames[0].frame_id + 2);
  EXPECT_EQ(cam.left().counters().failures, 1u);
  EXPECT_EQ(cam.left().counters().sequence_gaps, 0u);
}

TEST(V4l2Driver, KernelTimestampsWhenMonotonic) {
  auto fake = fake_rig();  // V4L2_BUF_FLAG_TIMESTAMP_MONOTONIC
  LeftCamera cam(fake);
  Inbox<Frame> inbox;
  cam.left().start(inbox.sink());
  FakeV4l2Frame f{random_image(kSize, CV_8UC1, 1)};
  f.timestamp_ns = 123'456'789'000;
  const int64_t before = now_ns();
  fake->push("/dev/video0", f);
  ASSERT_TRUE(inbox.wait_for(1));
  const int64_t after = now_ns();
  cam.left().stop();
  const Frame got = inbox.take()[0];
  EXPECT_EQ(got.timestamp_ns, 123'456'789'000);
  EXPECT_EQ(got.clock, Clock::HostMonotonic);
  EXPECT_GE(got.host_arrival_ns, before);
  EXPECT_LE(got.host_arrival_ns, after);
}

TEST(V4l2Driver, HostTimestampsWhenTheDeviceIsNotMonotonic) {
  FakeV4l2Node node;
  node.timestamp_flags = V4L2_BUF_FLAG_TIMESTAMP_UNKNOWN;
  auto fake = fake_rig(node);
  LeftCamera cam(fake);
  Inbox<Frame> inbox;
  cam.left().start(inbox.sink());
  FakeV4l2Frame f{random_image(kSize, CV_8UC1, 1)};
  f.timestamp_ns = 5'000'000'000;  // meaningless: must not be used
  const int64_t before = now_ns();
  fake->push("/dev/video0", f);
  ASSERT_TRUE(inbox.wait_for(1));
  const int64_t after = now_ns();
  cam.left().stop();
  const Frame got = inbox.take()[0];
  EXPECT_NE(got.timestamp_ns, 5'000'000'000);
  EXPECT_GE(got.timestamp_ns, before);
  EXPECT_LE(got.timestamp_ns, after);
  EXPECT_EQ(got.timestamp_ns, got.host_arrival_ns);  // taken at dequeue
  EXPECT_EQ(got.clock, Clock::HostMonotonic);
}

TEST(V4l2Driver, SequenceGapsAreCountedDrops) {
  auto fake = fake_rig();
  LeftCamera cam(fake);
  Inbox<Frame> inbox;
  cam.left().start(inbox.sink());
  const uint32_t seqs[] = {0, 1, 2, 5, 6, 10};
  for (uint32_t s : seqs) {
    FakeV4l2Frame f{random_image(kSize, CV_8UC1, s)};
    f.sequence = s;
    fake->push("/dev/video0", f);
  }
  ASSERT_TRUE(inbox.wait_for(6));
  cam.left().stop();
  const auto frames = inbox.take();
  for (size_t i = 0; i < 6; ++i) EXPECT_EQ(frames[i].frame_id, seqs[i] + 1u);  // ids follow the sequence
  EXPECT_EQ(cam.left().counters().sequence_gaps, 2u + 3u);
  EXPECT_EQ(cam.left().counters().failures, 0u);
}

TEST(V4l2Driver, SequenceWrapsPast32Bits) {
  auto fake = fake_rig();
  LeftCamera cam(fake);
  Inbox<Frame> inbox;
  cam.left().start(inbox.sink());
  for (uint32_t s : {0xfffffffeu, 0xffffffffu, 0u, 1u}) {
    FakeV4l2Frame f{random_image(kSize, CV_8UC1, 1)};
    f.sequence = s;
    fake->push("/dev/video0", f);
  }
  ASSERT_TRUE(inbox.wait_for(4));
  cam.left().stop();
  const auto frames = inbox.take();
  for (size_t i = 0; i < 4; ++i) EXPECT_EQ(frames[i].frame_id, i + 1);
  EXPECT_EQ(cam.left().counters().sequence_gaps, 0u);
}

TEST(V4l2Driver, UnplugAndReplugReconnectsAndResumes) {
  auto fake = fake_rig();
  LeftCamera cam(fake);
  Inbox<Frame> inbox;
  cam.left().start(inbox.sink());
  for (int i = 0; i < 3; ++i) fake->push("/dev/video0", {random_image(kSize, CV_8UC1, i)});
  ASSERT_TRUE(inbox.wait_for(3));
  EXPECT_EQ(cam.left().state(), DriverState::Streaming);

  fake->unplug("/dev/video0");  // POLLERR, then ENODEV
  ASSERT_TRUE(eventually([&] {
    const auto s = cam.left().state();
    return s == DriverState::Stalled || s == DriverState::Reconnecting;
  }));
  // Everything of the dead device was given back.
  ASSERT_TRUE(fake->wait_for(
      "/dev/video0", [](const FakeV4l2Stats& s) { return s.open_fds == 0; }, 2s));
  EXPECT_EQ(fake->stats("/dev/video0").mapped, 0);
  EXPECT_TRUE(eventually([&] { return cam.left().state() == DriverState::Reconnecting; }));
  std::this_thread::sleep_for(100ms);  // several failed attempts (backoff 10..40 ms)
  EXPECT_EQ(cam.left().state(), DriverState::Reconnecting);
  EXPECT_EQ(cam.left().counters().reconnects, 0u);

  fake->plug("/dev/video0");
  ASSERT_TRUE(eventually([&] { return cam.left().state() == DriverState::Streaming; }));
  for (int i = 0; i < 3; ++i) fake->push("/dev/video0", {random_image(kSize, CV_8UC1, 10 + i)});
  ASSERT_TRUE(inbox.wait_for(6));
  cam.left().stop();
  const auto frames = inbox.take();
  EXPECT_EQ(cam.left().counters().reconnects, 1u);
  EXPECT_EQ(fake->stats("/dev/video0").streamons, 2);
  // Ids continue after the reconnect although the new stream's sequence restarted at 0.
  for (size_t i = 0; i < 6; ++i) EXPECT_EQ(frames[i].frame_id, i + 1);
}

TEST(V4l2Driver, DqbufEnodevReconnects) {
  auto fake = fake_rig();
  LeftCamera cam(fake);
  Inbox<Frame> inbox;
  cam.left().start(inbox.sink());
  fake->push("/dev/video0", {random_image(kSize, CV_8UC1, 1)});
  ASSERT_TRUE(inbox.wait_for(1));
  fake->fail_next_dqbuf("/dev/video0", ENODEV);
  ASSERT_TRUE(eventually([&] { return cam.left().counters().reconnects == 1; }));
  fake->push("/dev/video0", {random_image(kSize, CV_8UC1, 2)});
  ASSERT_TRUE(inbox.wait_for(2));
  cam.left().stop();
  EXPECT_EQ(fake->stats("/dev/video0").opens, 2);
}

TEST(V4l2Driver, DqbufEioGetsTheSwallowedBufferBack) {
  auto fake = fake_rig();
  LeftCamera cam(fake);
  Inbox<Frame> inbox;
  cam.left().start(inbox.sink());
  ASSERT_TRUE(fake->wait_for(
      "/dev/video0", [](const FakeV4l2Stats& s) { return s.streaming; }, 2s));
  fake->fail_next_dqbuf("/dev/video0", EIO, true);
  ASSERT_TRUE(eventually([&] { return cam.left().counters().failures == 1; }));
  ASSERT_TRUE(fake->wait_for(
      "/dev/video0", [](const FakeV4l2Stats& s) { return s.queued == 4 && s.held == 0; }, 2s));
  fake->push("/dev/video0", {random_image(kSize, CV_8UC1, 1)});
  ASSERT_TRUE(inbox.wait_for(1));
  cam.left().stop();
  EXPECT_EQ(cam.left().counters().reconnects, 0u);  // a transient error, not an unplug
}

TEST(V4l2Driver, StallTimeoutReopens) {
  auto fake = fake_rig();
  V4l2RigOptions o = two_devices();
  o.stall_timeout_ms = 150;
  LeftCamera cam(fake, o);
  Inbox<Frame> inbox;
  cam.left().start(inbox.sink());
  ASSERT_TRUE(eventually([&] { return cam.left().counters().reconnects >= 1; }));
  fake->push("/dev/video0", {random_image(kSize, CV_8UC1, 1)});
  ASSERT_TRUE(inbox.wait_for(1));
  cam.left().stop();
}

TEST(V4l2Driver, ReopensByBusInfoOnAnotherNode) {
  FakeV4l2Node node;
  node.bus_info = "usb-0000:00:14.0-3";
  auto fake = fake_rig(node);
  V4l2RigOptions o = two_devices();
  o.cameras[0].bus_info = "usb-0000:00:14.0-3";
  LeftCamera cam(fake, o);
  Inbox<Frame> inbox;
  cam.left().start(inbox.sink());
  fake->push("/dev/video0", {random_image(kSize, CV_8UC1, 1)});
  ASSERT_TRUE(inbox.wait_for(1));

  // Re-plugged, the camera comes back as /dev/video4, beside its metadata node and an
  // unrelated camera.
  fake->unplug("/dev/video0");
  FakeV4l2Node meta = node;
  meta.device_caps = V4L2_CAP_META_CAPTURE | V4L2_CAP_STREAMING;
  fake->plug("/dev/video5", meta);
  FakeV4l2Node other;
  other.bus_info = "usb-0000:00:14.0-9";
  fake->plug("/dev/video1", other);
  fake->plug("/dev/video4", node);
  ASSERT_TRUE(eventually([&] { return cam.left().counters().reconnects == 1; }));
  fake->push("/dev/video4", {random_image(kSize, CV_8UC1, 2)});
  ASSERT_TRUE(inbox.wait_for(2));
  cam.left().stop();
  EXPECT_EQ(fake->stats("/dev/video1").streamons, 0);
  EXPECT_EQ(fake->stats("/dev/video5").streamons, 0);
  EXPECT_EQ(fake->stats("/dev/video4").streamons, 1);
}

TEST(V4l2Driver, AbsentAtStartUpIsRetriedNotFatal) {
  auto fake = std::make_shared<FakeV4l2>();
  fake->plug("/dev/video2");
  LeftCamera cam(fake);  // /dev/video0 is not there
  Inbox<Frame> inbox;
  cam.left().start(inbox.sink());
  std::this_thread::sleep_for(60ms);
  EXPECT_EQ(cam.left().state(), DriverState::Opening);
  fake->plug("/dev/video0");
  ASSERT_TRUE(eventually([&] { return cam.left().state() == DriverState::Streaming; }));
  fake->push("/dev/video0", {random_image(kSize, CV_8UC1, 1)});
  ASSERT_TRUE(inbox.wait_for(1));
  cam.left().stop();
  EXPECT_EQ(cam.left().counters().reconnects, 0u);  // a first open, not a reconnect
}

TEST(V4l2Driver, BadNodesAndOptionsFailStartUp) {
  FakeV4l2Node meta;
  meta.device_caps = V4L2_CAP_META_CAPTURE | V4L2_CAP_STREAMING;
  meta.card = "UVC Metadata";
  auto fake = fake_rig(meta);
  EXPECT_EQ(input_error([&] { LeftCamera cam(fake); }),
            "v4l2:left:/dev/video0: /dev/video0 (UVC Metadata) is not a video capture device with streaming I/O");
  fake = fake_rig();
  V4l2RigOptions o = two_devices();
  o.pixel_format = "RGB3";
  EXPECT_EQ(input_error([&] { LeftCamera cam(fake, o); }),
            "v4l2:left:/dev/video0: unsupported pixel format \"RGB3\" (supported: GREY, Y10, Y12, Y16, Y10P, YUYV, "
            "UYVY, MJPG, BA81, GBRG, GRBG, RGGB)");
  o = two_devices();
  o.width = 100;
  o.height = 48;
  EXPECT_EQ(input_error([&] { LeftCamera cam(fake, o); }),
            "v4l2:left:/dev/video0: width x height 100x48 does not give the calibration's 64x48 views");
}

TEST(V4l2Driver, FrameRateAndBufferCountAreNegotiated) {
  FakeV4l2Node node;
  node.max_buffers = 3;
  auto fake = fake_rig(node);
  V4l2RigOptions o = two_devices();
  o.frame_rate = 15;
  o.buffers = 6;
  LeftCamera cam(fake, o);
  const FakeV4l2Stats s = fake->stats("/dev/video0");
  EXPECT_DOUBLE_EQ(s.asked_fps, 15.0);
  EXPECT_EQ(s.asked_buffers, 6u);
  EXPECT_EQ(s.buffers, 3);
  Inbox<Frame> inbox;
  cam.left().start(inbox.sink());
  for (int i = 0; i < 5; ++i) fake->push("/dev/video0", {random_image(kSize, CV_8UC1, i)});
  ASSERT_TRUE(inbox.wait_for(5));  // three buffers are enough when each comes back
  cam.left().stop();
}

TEST(V4l2Driver, SideBySideHalvesShareIdAndTimestampAndPair) {
  auto fake = std::make_shared<FakeV4l2>();
  fake->plug("/dev/video0");
  V4l2RigOptions o;
  o.split = V4l2Split::SideBySide;
  o.cameras[0].device = "/dev/video0";
  auto cams = make_v4l2_cameras(o, kSize, fake);
  ASSERT_EQ(cams.size(), 2u);
  EXPECT_EQ(cams[0]->describe(), "v4l2:left:/dev/video0 (left half)");
  EXPECT_EQ(cams[1]->describe(), "v4l2:right:/dev/video0 (right half)");
  EXPECT_EQ(fake->stats("/dev/video0").opens, 1);  // one device for both halves

  const SyncOptions sync = default_v4l2_sync(o);
  EXPECT_EQ(sync.by, PairBy::FrameId);
  std::mutex m;
  std::vector<FramePair> pairs;
  RigSynchronizer rs(sync, [&](FramePair&& p) {
    std::lock_guard lock(m);
    pairs.push_back(std::move(p));
  });
  Inbox<Frame> left, right;
  cams[0]->start([&](Frame&& f) {
    left.push(Frame(f));
    rs.push(std::move(f));
  });
  std::this_thread::sleep_for(30ms);
  EXPECT_EQ(fake->stats("/dev/video0").streamons, 0);  // waits for the other half
  cams[1]->start([&](Frame&& f) {
    right.push(Frame(f));
    rs.push(std::move(f));
  });
  std::vector<cv::Mat> ls, rs_img;
  for (int i = 0; i < 5; ++i) {
    ls.push_back(random_image(kSize, CV_8UC1, 2 * i));
    rs_img.push_back(random_image(kSize, CV_8UC1, 2 * i + 1));
    cv::Mat whole;
    cv::hconcat(ls.back(), rs_img.back(), whole);
    FakeV4l2Frame f{whole};
    f.timestamp_ns = 1'000'000'000 + i * 33'333'000;
    fake->push("/dev/video0", f);
  }
  ASSERT_TRUE(left.wait_for(5));
  ASSERT_TRUE(right.wait_for(5));
  cams[1]->stop();  // either half stops the shared thread
  EXPECT_EQ(cams[0]->state(), DriverState::Stopped);
  const auto lf = left.take(), rf = right.take();
  for (int i = 0; i < 5; ++i) {
    EXPECT_TRUE(same(lf[i].image, ls[i])) << i;
    EXPECT_TRUE(same(rf[i].image, rs_img[i])) << i;
    EXPECT_EQ(lf[i].side, Side::Left);
    EXPECT_EQ(rf[i].side, Side::Right);
    EXPECT_EQ(lf[i].frame_id, rf[i].frame_id);
    EXPECT_EQ(lf[i].timestamp_ns, rf[i].timestamp_ns);
  }
  std::lock_guard lock(m);
  ASSERT_EQ(pairs.size(), 5u);
  EXPECT_TRUE(same(pairs[2].left.image, ls[2]));
  EXPECT_TRUE(same(pairs[2].right.image, rs_img[2]));
  EXPECT_EQ(rs.counters().unpaired_left + rs.counters().unpaired_right, 0u);
  EXPECT_EQ(cams[0]->counters().delivered, 5u);
  EXPECT_EQ(cams[1]->counters().delivered, 5u);
}

TEST(V4l2Driver, TwoDevicesPairByTimestampByDefault) {
  const SyncOptions s = default_v4l2_sync(two_devices());
  EXPECT_EQ(s.by, PairBy::Timestamp);
  EXPECT_EQ(s.tolerance_ns, static_cast<int64_t>(0.5e9 / 30.0));
}

TEST(V4l2Driver, ListsDevicesWithCapabilitiesAndFormats) {
  auto fake = fake_rig();
  FakeV4l2Node meta;
  meta.device_caps = V4L2_CAP_META_CAPTURE | V4L2_CAP_STREAMING;
  fake->plug("/dev/video1", meta);
  const auto devices = list_v4l2_devices(*fake);
  ASSERT_EQ(devices.size(), 3u);
  EXPECT_EQ(devices[0].path, "/dev/video0");
  EXPECT_EQ(devices[0].card, "Fake Camera");
  EXPECT_EQ(devices[0].bus_info, "usb-fake-1");
  EXPECT_TRUE(devices[0].capture);
  EXPECT_EQ(devices[0].pixel_formats, (std::vector<std::string>{"GREY", "Y16", "YUYV"}));
  EXPECT_EQ(devices[0].capabilities_names, (std::vector<std::string>{"capture", "streaming"}));
  EXPECT_FALSE(devices[1].capture);
  EXPECT_EQ(devices[1].capabilities_names, (std::vector<std::string>{"metadata", "streaming"}));
  EXPECT_EQ(fake->stats("/dev/video0").open_fds, 0);
}

// --- the real kernel ---

TEST(KernelV4l2, NonV4l2NodeIsAClearError) {
  V4l2RigOptions o = two_devices("/dev/null", "/dev/null");
  try {
    make_v4l2_cameras(o, kSize);
    FAIL() << "no error";
  } catch (const InputError& e) {
    EXPECT_EQ(std::string(e.what()).find("v4l2:left:/dev/null: /dev/null is not a V4L2 device (VIDIOC_QUERYCAP: "), 0u)
        << e.what();
  }
}

TEST(KernelV4l2, AbsentNodeIsRetriedAndStopsPromptly) {
  auto cams = make_v4l2_cameras(two_devices("/dev/video-stipple-absent-0", "/dev/video-stipple-absent-1"), kSize);
  Inbox<Frame> inbox;
  cams[0]->start(inbox.sink());
  std::this_thread::sleep_for(50ms);
  EXPECT_EQ(cams[0]->state(), DriverState::Opening);
  const auto t0 = std::chrono::steady_clock::now();
  cams[0]->stop();
  EXPECT_LT(std::chrono::steady_clock::now() - t0, 500ms);
  EXPECT_EQ(inbox.size(), 0u);
}

TEST(KernelV4l2, ListsTheVideoNodes) {
  const auto devices = list_v4l2_devices();
  if (devices.empty()) GTEST_SKIP() << "no /dev/video* on this machine";
  for (const auto& d : devices) {
    EXPECT_TRUE(d.path.starts_with("/dev/video")) << d.path;
    if (d.error.empty()) {
      EXPECT_FALSE(d.driver.empty()) << d.path;
    }
  }
}

TEST(KernelV4l2, StreamsFromARealCaptureDevice) {
  // Any capture node offering a format stipple converts, split in two halves so that
  // one device serves both cameras.
  for (const auto& d : list_v4l2_devices()) {
    if (!d.capture) continue;
    std::string format;
    for (const auto& f : d.pixel_formats)
      if (f == "GREY" || f == "YUYV" || f == "MJPG") format = f;
    if (format.empty()) continue;
    auto sys = kernel_v4l2();
    const int fd = sys->open(d.path, O_RDWR | O_NONBLOCK);
    ASSERT_GE(fd, 0) << d.path;
    v4l2_format fmt{};
    fmt.type = V4L2_BUF_TYPE_VIDEO_CAPTURE;
    const int r = sys->ioctl(fd, VIDIOC_G_FMT, &fmt);
    sys->close(fd);
    ASSERT_EQ(r, 0) << d.path;
    V4l2RigOptions o;
    o.split = V4l2Split::SideBySide;
    o.cameras[0].device = d.path;
    o.pixel_format = format;
    o.frame_rate = 0;
    auto cams = make_v4l2_cameras(o, {static_cast<int>(fmt.fmt.pix.width) / 2, static_cast<int>(fmt.fmt.pix.height)});
    Inbox<Frame> left, right;
    cams[0]->start(left.sink());
    cams[1]->start(right.sink());
    EXPECT_TRUE(left.wait_for(3, 10s)) << d.path << " (" << d.card << ")";
    cams[0]->stop();
    return;
  }
  GTEST_SKIP() << "no V4L2 capture device offering GREY, YUYV or MJPG on this machine";
}

TEST(RigWiring, V4l2IsADriverOfEveryBuild) {
  const auto names = rig_driver_names();
  EXPECT_NE(std::find(names.begin(), names.end(), "v4l2"), names.end());
#ifdef STIPPLE_HAVE_LIBCAMERA
  EXPECT_NE(std::find(names.begin(), names.end(), "libcamera"), names.end());
#else
  EXPECT_EQ(std::find(names.begin(), names.end(), "libcamera"), names.end());
#endif
  RigOptions o;
  o.driver = "v4l2";
  o.v4l2 = two_devices("/dev/video-stipple-absent-0", "/dev/video-stipple-absent-1");
  EXPECT_THROW(Rig{o}, InputError);  // no calibration
  o.calibration = test::bundled_capture() / "calibration.yml";
  ASSERT_TRUE(std::filesystem::exists(o.calibration)) << o.calibration;
  Rig rig(o);  // absent cameras are retried, not fatal
  const RigStatus s = rig.status();
  EXPECT_EQ(s.cameras[0].name, "v4l2:left:/dev/video-stipple-absent-0");
  EXPECT_EQ(s.cameras[1].name, "v4l2:right:/dev/video-stipple-absent-1");
}

TEST(StippleCameras, ListsV4l2AndLibcamera) {
  std::string out, err;
  ASSERT_EQ(test::run(STIPPLE_STIPPLE, {"cameras"}, &out, &err, 30s), 0) << err;
  EXPECT_NE(out.find("v4l2: "), std::string::npos) << out;
  EXPECT_NE(out.find("libcamera: "), std::string::npos) << out;
  const auto devices = list_v4l2_devices();
  for (const auto& d : devices) EXPECT_NE(out.find(d.path), std::string::npos) << d.path << " not in:\n" << out;
  if (devices.empty()) {
    EXPECT_NE(out.find("v4l2: 0 devices"), std::string::npos) << out;
  }
}

}  // namespace
}  // namespace stipple::drivers
