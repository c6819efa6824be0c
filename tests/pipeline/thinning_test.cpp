// Our Zhang-Suen thinning against cv::ximgproc::thinning, pixel for pixel.
#include "pipeline/thinning.hpp"

#include <gtest/gtest.h>

#include <opencv2/core.hpp>
#include <opencv2/imgproc.hpp>
#include <opencv2/ximgproc.hpp>

#include "pipeline/random.hpp"

namespace stipple::pipeline {
namespace {

void expect_same_as_opencv(const cv::Mat& mask) {
  cv::Mat ref;
  cv::ximgproc::thinning(mask, ref, cv::ximgproc::THINNING_ZHANGSUEN);
  const cv::Mat ours = zhang_suen_thinning(mask);
  ASSERT_EQ(ours.size(), ref.size());
  EXPECT_EQ(cv::countNonZero(ours != ref), 0)
      << "skeleton pixels: ours " << cv::countNonZero(ours) << ", OpenCV " << cv::countNonZero(ref);
}

TEST(Thinning, SameAsOpenCvOnRandomBlobs) {
  Rng rng(11);
  for (int trial = 0; trial < 20; ++trial) {
    cv::Mat m = cv::Mat::zeros(120, 160, CV_8UC1);
    for (int k = 0; k < 12; ++k) {
      const cv::Point c(static_cast<int>(rng.below(160)), static_cast<int>(rng.below(120)));
      switch (rng.below(3)) {
        case 0: cv::circle(m, c, 2 + static_cast<int>(rng.below(15)), 255, cv::FILLED); break;
        case 1:
          cv::line(m, c, {static_cast<int>(rng.below(160)), static_cast<int>(rng.below(120))}, 255,
                   1 + static_cast<int>(rng.below(9)));
          break;
        default:
          cv::rectangle(m, c, c + cv::Point(static_cast<int>(rng.below(40)), static_cast<int>(rng.below(40))), 255,
                        cv::FILLED);
      }
    }
    expect_same_as_opencv(m);
  }
}

TEST(Thinning, SameAsOpenCvOnNoiseAndBorders) {
  Rng rng(3);
  cv::Mat m(64, 64, CV_8UC1);
  for (int v = 0; v < 64; ++v)
    for (int u = 0; u < 64; ++u) m.at<uint8_t>(v, u) = rng.below(100) < 55 ? 255 : 0;
  expect_same_as_opencv(m);  // includes foreground on the image border
  expect_same_as_opencv(cv::Mat(10, 10, CV_8UC1, cv::Scalar(255)));
  expect_same_as_opencv(cv::Mat::zeros(10, 10, CV_8UC1));
}

}  // namespace
}  // namespace stipple::pipeline
