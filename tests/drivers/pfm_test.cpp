#include "drivers/pfm.hpp"

#include <gtest/gtest.h>

#include <cmath>
#include <cstring>
#include <functional>
#include <limits>
#include <opencv2/imgcodecs.hpp>

#include "common/types/error.hpp"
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

bool bitwise_equal(const cv::Mat& a, const cv::Mat& b) {
  if (a.size() != b.size() || a.type() != b.type()) return false;
  for (int y = 0; y < a.rows; ++y)
    if (std::memcmp(a.ptr(y), b.ptr(y), a.cols * a.elemSize()) != 0) return false;
  return true;
}

TEST(Pfm, GrayRoundTripKeepsInfAndNan) {
  test::TempDir tmp;
  cv::Mat m(3, 5, CV_32FC1);
  for (int y = 0; y < m.rows; ++y)
    for (int x = 0; x < m.cols; ++x) m.at<float>(y, x) = static_cast<float>(10 * y + x) + 0.25f;
  m.at<float>(0, 1) = std::numeric_limits<float>::infinity();
  m.at<float>(2, 3) = std::numeric_limits<float>::quiet_NaN();
  write_pfm(tmp / "g.pfm", m);
  EXPECT_TRUE(bitwise_equal(read_pfm(tmp / "g.pfm"), m));

  // The file: "Pf\n5 3\n-1\n", then rows bottom first, little-endian.
  const std::string text = test::read_text(tmp / "g.pfm");
  const std::string header = "Pf\n5 3\n-1\n";
  ASSERT_EQ(text.size(), header.size() + 3 * 5 * 4);
  EXPECT_EQ(text.substr(0, header.size()), header);
  float first = 0;
  std::memcpy(&first, text.data() + header.size(), 4);
  EXPECT_EQ(first, 20.25f);  // row 2 (the bottom row), column 0
}

TEST(Pfm, ColourRoundTripKeepsChannelOrder) {
  test::TempDir tmp;
  cv::Mat m(4, 2, CV_32FC3);
  for (int y = 0; y < m.rows; ++y)
    for (int x = 0; x < m.cols; ++x)
      m.at<cv::Vec3f>(y, x) = cv::Vec3f(static_cast<float>(y), static_cast<float>(x), -1);
  write_pfm(tmp / "c.pfm", m);
  const cv::Mat back = read_pfm(tmp / "c.pfm");
  EXPECT_TRUE(bitwise_equal(back, m));
  EXPECT_EQ(test::read_text(tmp / "c.pfm").substr(0, 3), "PF\n");
  EXPECT_EQ(back.at<cv::Vec3f>(3, 1), cv::Vec3f(3, 1, -1));  // channel 0 stays channel 0: no BGR swap
}

TEST(Pfm, ReadsBigEndianAndOtherWhitespace) {
  test::TempDir tmp;
  // 2x1, big-endian (positive scale), header fields separated by spaces.
  std::string text = "Pf 2 1 1.0\n";
  for (const float v : {1.5f, -2.0f}) {
    uint32_t bits = 0;
    std::memcpy(&bits, &v, 4);
    bits = __builtin_bswap32(bits);
    text.append(reinterpret_cast<const char*>(&bits), 4);
  }
  test::write_text(tmp / "be.pfm", text);
  const cv::Mat m = read_pfm(tmp / "be.pfm");
  ASSERT_EQ(m.size(), cv::Size(2, 1));
  EXPECT_EQ(m.at<float>(0, 0), 1.5f);
  EXPECT_EQ(m.at<float>(0, 1), -2.0f);
}

TEST(Pfm, ReadsMiddleburyGroundTruth) {
  const fs::path dir = test::middlebury_dir("Teddy");
  const cv::Mat d = read_pfm(dir / "disp0GT.pfm");
  const cv::Mat im = cv::imread((dir / "im0.png").string());
  ASSERT_EQ(d.type(), CV_32FC1);
  EXPECT_EQ(d.size(), im.size());
  // Known disparities in (0, ndisp]; unknown ones are inf.
  int finite = 0;
  for (int y = 0; y < d.rows; ++y)
    for (int x = 0; x < d.cols; ++x) {
      const float v = d.at<float>(y, x);
      if (!std::isfinite(v)) continue;
      ++finite;
      EXPECT_GT(v, 0);
      ASSERT_LT(v, 256);
    }
  EXPECT_GT(finite, d.rows * d.cols / 2);
  // One PFM reader: the test helper reads the same.
  EXPECT_TRUE(bitwise_equal(test::read_pfm(dir / "disp0GT.pfm"), d));
}

TEST(Pfm, ErrorsNameTheFile) {
  test::TempDir tmp;
  const fs::path f = tmp / "bad.pfm";
  EXPECT_EQ(error_of([&] { read_pfm(tmp / "none.pfm"); }), (tmp / "none.pfm").string() + ": file missing");
  test::write_text(f, "P5\n2 2\n255\n....");
  EXPECT_EQ(error_of([&] { read_pfm(f); }), f.string() + ": not a PFM file (magic 'P5')");
  test::write_text(f, "Pf\n2 x\n-1\n");
  EXPECT_EQ(error_of([&] { read_pfm(f); }), f.string() + ": bad height 'x' in the PFM header");
  test::write_text(f, "Pf\n0 2\n-1\n");
  EXPECT_EQ(error_of([&] { read_pfm(f); }), f.string() + ": bad width '0' in the PFM header");
  test::write_text(f, "Pf\n2 2\n0\n" + std::string(16, '\0'));
  EXPECT_NE(error_of([&] { read_pfm(f); }).find("bad scale '0'"), std::string::npos);
  test::write_text(f, "Pf\n2 2\n-1\n" + std::string(15, '\0'));
  EXPECT_EQ(error_of([&] { read_pfm(f); }), f.string() + ": raster has 15 bytes, 2x2x1 floats need 16");
  test::write_text(f, "Pf\n2 2\n-1\n" + std::string(17, '\0'));
  EXPECT_EQ(error_of([&] { read_pfm(f); }), f.string() + ": raster has 17 bytes, 2x2x1 floats need 16");
  test::write_text(f, "Pf\n2 2\n-1");
  EXPECT_EQ(error_of([&] { read_pfm(f); }), f.string() + ": truncated: no raster after the header");
  EXPECT_NE(error_of([&] { write_pfm(tmp / "u8.pfm", cv::Mat::zeros(2, 2, CV_8UC1)); }).find("CV_32FC1 or CV_32FC3"),
            std::string::npos);
  EXPECT_NE(error_of([&] {
              write_pfm(tmp / "no" / "dir.pfm", cv::Mat::zeros(2, 2, CV_32FC1));
            }).find((tmp / "no" / "dir.pfm").string() + ": cannot create"),
            std::string::npos);
}

}  // namespace
}  // namespace stipple::drivers
