// Stages 1-3 against Middlebury ground truth, on every scene in tests/data.
#include <gtest/gtest.h>

#include <algorithm>
#include <cmath>
#include <opencv2/core.hpp>
#include <opencv2/imgproc.hpp>

#include "pipeline/match.hpp"
#include "pipeline/pipeline.hpp"
#include "pipeline/triangulate.hpp"
#include "tests/pipeline/middlebury.hpp"
#include "tests/support/test_support.hpp"

namespace stipple::pipeline {
namespace {

class MiddleburyScene : public ::testing::TestWithParam<std::string> {};

TEST_P(MiddleburyScene, DepthErrorAndCoverage) {
  const test::Scene scene = test::load_scene(GetParam());
  const Pipeline pl(scene.capture.calibration, PipelineOptions{});
  const Surface s = pl.surface(scene.pair);
  std::vector<double> rel;
  size_t visible = 0, covered = 0;
  for (int v = 0; v < s.poi.rows; ++v)
    for (int u = 0; u < s.poi.cols; ++u) {
      const double z_gt = test::gt_depth(scene, u, v);
      const bool nocc = scene.nonoccluded.at<uint8_t>(v, u) == 255 && std::isfinite(z_gt);
      visible += nocc;
      if (!s.poi.at<uint8_t>(v, u)) continue;
      covered += nocc;
      if (std::isfinite(z_gt)) rel.push_back(std::abs(s.points.at<cv::Vec3f>(v, u)[2] - z_gt) / z_gt);
    }
  ASSERT_FALSE(rel.empty());
  std::nth_element(rel.begin(), rel.begin() + static_cast<long>(rel.size() / 2), rel.end());
  const double median = rel[rel.size() / 2];
  const double coverage = static_cast<double>(covered) / static_cast<double>(visible);
  RecordProperty("median_rel_depth_error", std::to_string(median));
  RecordProperty("coverage_nonoccluded", std::to_string(coverage));
  std::printf("[ figures  ] %-11s median relative depth error %.3f %%, POI coverage of non-occluded %.1f %%\n",
              GetParam().c_str(), 100 * median, 100 * coverage);
  EXPECT_LT(median, 0.015);
  EXPECT_GT(coverage, 0.60);
}

INSTANTIATE_TEST_SUITE_P(AllScenes, MiddleburyScene, ::testing::ValuesIn(test::middlebury_scenes()),
                         [](const auto& param_info) { return param_info.param; });

// The left-right check removes mostly wrong disparities: among the pixels it removes,
// errors above 1 px (against ground truth) are far more common than among those kept.
TEST(Match, LeftRightCheckRemovesWrongDisparities) {
  const test::Scene scene = test::load_scene("Teddy");
  const cv::Mat l = scene.pair.left.image, r = scene.pair.right.image;
  MatchOptions with, without;
  without.lr_max_diff = -1;
  const int nd = num_disparities(with, scene.capture.calibration.disparity_hint);
  const auto a = poi_mask(l, r, with, nd);
  const auto b = poi_mask(l, r, without, nd);
  double removed = 0, removed_bad = 0, kept = 0, kept_bad = 0;
  for (int v = 0; v < l.rows; ++v)
    for (int u = 0; u < l.cols; ++u) {
      const float gt = scene.gt_disparity.at<float>(v, u);
      if (!b.poi.at<uint8_t>(v, u) || !std::isfinite(gt)) continue;
      ASSERT_TRUE(!a.poi.at<uint8_t>(v, u) || b.poi.at<uint8_t>(v, u)) << "the check only removes";
      const bool bad = std::abs(b.disparity.at<float>(v, u) - gt) > 1.0f;
      (a.poi.at<uint8_t>(v, u) ? kept : removed) += 1;
      (a.poi.at<uint8_t>(v, u) ? kept_bad : removed_bad) += bad;
    }
  ASSERT_GT(removed, 1000);
  EXPECT_GT(removed_bad / removed, 3 * kept_bad / kept)
      << "bad among removed " << removed_bad / removed << ", among kept " << kept_bad / kept;
}

TEST(Match, SmallComponentsAreDropped) {
  const test::Scene scene = test::load_scene("ArtL");
  MatchOptions o;
  o.min_component_px = 5000;
  const auto m = poi_mask(scene.pair.left.image, scene.pair.right.image, o, 64);
  cv::Mat labels, stats, centroids;
  const int n = cv::connectedComponentsWithStats(m.poi, labels, stats, centroids, 8);
  for (int i = 1; i < n; ++i) EXPECT_GE(stats.at<int>(i, cv::CC_STAT_AREA), 5000);
  for (int v = 0; v < m.poi.rows; ++v)
    for (int u = 0; u < m.poi.cols; ++u)
      EXPECT_EQ(m.poi.at<uint8_t>(v, u) != 0, std::isfinite(m.disparity.at<float>(v, u)));
}

TEST(Match, NumDisparitiesRoundsUpTo16) {
  MatchOptions o;
  EXPECT_EQ(num_disparities(o, 73), 80);
  EXPECT_EQ(num_disparities(o, 0), 128);
  o.num_disparities = 65;
  EXPECT_EQ(num_disparities(o, 73), 80);
}

TEST(Triangulate, InvertsTheProjection) {
  // Q of a rectified pair: f = 500, cx = 100, cy = 80, B = 0.1 m, doffs = 4.
  cv::Mat Q = (cv::Mat_<double>(4, 4) << 1, 0, 0, -100, 0, 1, 0, -80, 0, 0, 0, 500, 0, 0, 10, 40);
  cv::Mat disp(3, 3, CV_32FC1, cv::Scalar(21.0f)), poi(3, 3, CV_8UC1, cv::Scalar(255));
  disp.at<float>(1, 1) = -4.0f;  // d + doffs = 0: no depth
  const Triangulation t = triangulate(disp, poi, Q);
  const double z = 500 * 0.1 / (21 + 4);
  const cv::Vec3f p = t.points.at<cv::Vec3f>(2, 0);
  EXPECT_NEAR(p[2], z, 1e-6);
  EXPECT_NEAR(p[0], (0 - 100) * z / 500, 1e-6);
  EXPECT_NEAR(p[1], (2 - 80) * z / 500, 1e-6);
  EXPECT_EQ(t.poi.at<uint8_t>(1, 1), 0);
  EXPECT_TRUE(std::isnan(t.points.at<cv::Vec3f>(1, 1)[2]));
  EXPECT_EQ(cv::countNonZero(t.poi), 8);
}

TEST(Rectify, SixteenBitFramesKeepTheirTopEightBits) {
  cv::Mat img(1, 3, CV_16UC1);
  img.at<uint16_t>(0, 0) = 4095;
  img.at<uint16_t>(0, 1) = 16;
  img.at<uint16_t>(0, 2) = 65535;  // above a 12-bit range: saturates
  const cv::Mat g = to_gray8(img, 12);
  EXPECT_EQ(g.type(), CV_8UC1);
  EXPECT_EQ(g.at<uint8_t>(0, 0), 255);
  EXPECT_EQ(g.at<uint8_t>(0, 1), 1);
  EXPECT_EQ(g.at<uint8_t>(0, 2), 255);
}

TEST(Rectify, SizeMismatchIsAnExplainedError) {
  StereoCalibration c;
  c.image_size = {64, 48};
  c.prerectified = true;
  const RectifyMaps maps = rectify_maps(c);
  try {
    rectify(maps, cv::Mat(48, 60, CV_8UC1), cv::Mat(48, 64, CV_8UC1));
    FAIL();
  } catch (const cv::Exception& e) {
    EXPECT_NE(std::string(e.what()).find("left image width differs from the calibration"), std::string::npos);
    EXPECT_NE(std::string(e.what()).find("60"), std::string::npos);
  }
}

}  // namespace
}  // namespace stipple::pipeline
