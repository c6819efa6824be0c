#include "drivers/capture.hpp"

#include <gtest/gtest.h>

#include <opencv2/imgcodecs.hpp>

#include "common/types/error.hpp"
#include "drivers/calibration.hpp"
#include "tests/support/test_support.hpp"

namespace stipple::drivers {
namespace {
namespace fs = std::filesystem;

std::string error_of(const std::function<void()>& f) {
  try {
    f();
  } catch (const InputError& e) {
    return e.what();
  }
  return "(no error)";
}

TEST(Capture, OpensTheBundledCapture) {
  const Capture c = open_capture(test::bundled_capture());
  EXPECT_FALSE(c.middlebury);
  EXPECT_EQ(c.manifest.rig, "adirondack");
  ASSERT_EQ(c.manifest.pairs.size(), 1u);
  EXPECT_EQ(c.manifest.pairs[0].left.frame_id, 1000u);
  EXPECT_EQ(c.manifest.pairs[0].right.frame_id, 2000u);
  EXPECT_EQ(c.calibration.image_size, cv::Size(718, 496));
  EXPECT_EQ(c.calibration.disparity_hint, 80);
}

TEST(Capture, OpensAMiddleburySceneAsOnePair) {
  const Capture c = open_capture(test::middlebury_dir("Teddy"));
  EXPECT_TRUE(c.middlebury);
  ASSERT_EQ(c.manifest.pairs.size(), 1u);
  EXPECT_EQ(c.manifest.pairs[0].left.image, "im0.png");
  const cv::Mat img = read_capture_image(c.image_path("im0.png"), c.calibration.image_size);
  EXPECT_EQ(img.type(), CV_8UC1);  // colour becomes gray
}

TEST(Capture, ManifestRoundTrip) {
  CaptureManifest m;
  m.rig = "r";
  m.clock = Clock::Ptp;
  m.cameras[0] = {"L1", "Mono16", 12};
  m.cameras[1] = {"R1", "Mono16", 12};
  m.pairs.push_back({0, 17, {5, 100, "left/a.png"}, {9, 101, "right/a.png"}});
  const auto back = parse_manifest(manifest_json(m), "m.json");
  EXPECT_EQ(back.clock, Clock::Ptp);
  EXPECT_EQ(back.cameras[1].bit_depth, 12);
  ASSERT_EQ(back.pairs.size(), 1u);
  EXPECT_EQ(back.pairs[0].capture_id, 17u);
  EXPECT_EQ(back.pairs[0].right.frame_id, 9u);
  EXPECT_EQ(back.pairs[0].right.image, "right/a.png");
}

TEST(Capture, ManifestErrorsNameThePointer) {
  CaptureManifest m;
  m.pairs.push_back({0, 0, {1, 1, "left/a.png"}, {1, 1, "right/a.png"}});
  const std::string good = manifest_json(m);
  auto with = [&](const std::string& from, const std::string& to) {
    std::string s = good;
    const auto at = s.find(from);
    EXPECT_NE(at, std::string::npos) << from;
    return s.replace(at, from.size(), to);
  };
  EXPECT_EQ(error_of([&] { parse_manifest(with("\"format_version\": 1", "\"format_version\": 9"), "m.json"); }),
            "m.json: /format_version: unsupported version 9 (this build reads 1)");
  EXPECT_EQ(error_of([&] { parse_manifest(with("\"left/a.png\"", "\"../../etc/passwd\""), "m.json"); }),
            "m.json: /pairs/0/left/image: must stay inside the capture directory, got \"../../etc/passwd\"");
  EXPECT_EQ(error_of([&] { parse_manifest(with("\"timestamp_ns\": 1", "\"timestamp_ns\": \"x\""), "m.json"); }),
            "m.json: /pairs/0/left/timestamp_ns: expected an integer, got \"x\"");
  EXPECT_EQ(error_of([&] { parse_manifest(with("\"index\": 0", "\"index\": 3"), "m.json"); }),
            "m.json: /pairs/0/index: expected 0 (pairs in order from 0), got 3");
  EXPECT_EQ(
      error_of([&] { parse_manifest(with("\"clock\": \"host_monotonic\"", "\"clock\": \"sundial\""), "m.json"); }),
      "m.json: /clock: must be camera, ptp, host_monotonic or host_realtime");
  EXPECT_EQ(error_of([&] { parse_manifest(with("\"rig\"", "\"rigg\""), "m.json"); }),
            "m.json: /rig: missing required field");
}

TEST(Capture, MissingImagesAndSizeMismatchAreRefusedAtOpen) {
  test::TempDir tmp;
  fs::copy(test::bundled_capture(), tmp.path() / "c", fs::copy_options::recursive);
  fs::remove(tmp.path() / "c" / "right" / "000000.png");
  EXPECT_EQ(error_of([&] { open_capture(tmp.path() / "c"); }),
            (tmp.path() / "c").string() + "/manifest.json: /pairs/0/right/image: file " +
                (tmp.path() / "c" / "right" / "000000.png").string() + " does not exist");
  // An image whose size differs from the calibration.
  cv::imwrite((tmp.path() / "c" / "right" / "000000.png").string(), cv::Mat(100, 100, CV_8UC1, cv::Scalar(5)));
  EXPECT_EQ(
      error_of([&] { open_capture(tmp.path() / "c"); }),
      (tmp.path() / "c" / "right" / "000000.png").string() + ": image is 100x100 but the calibration says 718x496");
  EXPECT_EQ(error_of([&] { open_capture(tmp.path() / "nothing"); }),
            (tmp.path() / "nothing").string() + ": capture directory does not exist");
}

TEST(Capture, WriterLeavesAValidCaptureAfterEveryPair) {
  test::TempDir tmp;
  const auto calib = load_middlebury_calibration(test::middlebury_dir("ArtL") / "calib.txt");
  CaptureManifest header;
  header.rig = "w";
  header.cameras[0] = {"L", "Mono8", 8};
  header.cameras[1] = {"R", "Mono8", 8};
  CaptureWriter w(tmp / "cap", header, calib);
  EXPECT_EQ(open_capture(tmp / "cap").manifest.pairs.size(), 0u);  // valid while empty
  for (int i = 0; i < 3; ++i) {
    FramePair p;
    p.capture_id = 10 + static_cast<uint64_t>(i);
    p.left.image = cv::Mat(calib.image_size, CV_8UC1, cv::Scalar(i));
    p.right.image = cv::Mat(calib.image_size, CV_8UC1, cv::Scalar(i + 1));
    p.left.frame_id = static_cast<uint64_t>(i);
    p.right.frame_id = static_cast<uint64_t>(i) + 7;
    w.append(p);
    const Capture c = open_capture(tmp / "cap");
    ASSERT_EQ(c.manifest.pairs.size(), static_cast<size_t>(i + 1));
    EXPECT_EQ(c.manifest.pairs.back().capture_id, p.capture_id);
    EXPECT_EQ(c.manifest.pairs.back().right.frame_id, p.right.frame_id);
    EXPECT_EQ(read_capture_image(c.image_path(c.manifest.pairs.back().right.image), calib.image_size).at<uint8_t>(0, 0),
              i + 1);
  }
  // Nothing temporary is left behind.
  for (const auto& e : fs::recursive_directory_iterator(tmp / "cap"))
    EXPECT_NE(e.path().extension(), ".tmp") << e.path();
  EXPECT_EQ(error_of([&] { CaptureWriter again(tmp / "cap", header, calib); }),
            (tmp / "cap").string() + ": output directory exists and is not empty");
}

}  // namespace
}  // namespace stipple::drivers
