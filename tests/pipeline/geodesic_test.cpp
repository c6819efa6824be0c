// Geodesics on the POI graph: stereo noise against ground truth (Middlebury), and the
// 8-connected metric's discretisation on synthetic planes.
#include <gtest/gtest.h>

#include <algorithm>
#include <cmath>

#include "pipeline/analysis.hpp"
#include "pipeline/pipeline.hpp"
#include "pipeline/poi_graph.hpp"
#include "pipeline/random.hpp"
#include "pipeline/triangulate.hpp"
#include "tests/pipeline/middlebury.hpp"
#include "tests/support/test_support.hpp"

namespace stipple::pipeline {
namespace {

// Median over sampled pairs of (stereo graph geodesic) / (ground-truth graph geodesic),
// for pairs between 3 and 10 cm apart on the ground-truth surface. The reference is the
// ground truth smoothed by the same plane fit as the stereo surface: ArtL's and Teddy's
// ground truth is quantised to 1/4 px, whose staircase would lengthen the reference
// itself (on the 2014 scenes, whose ground truth is sub-pixel, the smoothing changes it
// by well under 1 %: GroundTruthSmoothingIsNeutralOnSubpixelScenes).
double geodesic_noise_ratio(const test::Scene& scene, bool smooth, bool smooth_reference = true) {
  PipelineOptions o;
  o.normals.smooth = smooth;
  o.classification = false;
  const Pipeline pl(scene.capture.calibration, o);
  const Surface s = pl.surface(scene.pair);
  // Ground truth on the same pixels: the POI where the ground truth is known.
  cv::Mat poi = s.poi.clone();
  for (int v = 0; v < poi.rows; ++v)
    for (int u = 0; u < poi.cols; ++u)
      if (!std::isfinite(scene.gt_disparity.at<float>(v, u))) poi.at<uint8_t>(v, u) = 0;
  cv::Mat gt_disp = scene.gt_disparity.clone();
  gt_disp.setTo(std::numeric_limits<float>::quiet_NaN(), poi == 0);
  if (smooth_reference) {
    const PoiGraph cuts(poi, gt_disp, o.graph);
    NormalsOptions no = o.normals;
    no.smooth = true;
    gt_disp = estimate_normals(gt_disp, cuts, scene.capture.calibration.Q, no).disparity;
  }
  const Triangulation gt = triangulate(gt_disp, poi, scene.capture.calibration.Q);
  PoiGraph g_gt(gt.poi, gt_disp, o.graph);
  g_gt.measure(gt.points);
  PoiGraph g_st(gt.poi, s.disparity, o.graph);  // same pixels, the stereo surface
  cv::Mat st_points = s.points.clone();
  g_st.measure(st_points);

  std::vector<int> nodes;
  for (int p = 0; p < poi.rows * poi.cols; ++p)
    if (g_gt.in_poi(p) && g_st.in_poi(p)) nodes.push_back(p);
  Rng rng(5);
  GeodesicSearch a(g_gt), b(g_st);
  std::vector<double> ratios;
  for (int k = 0; k < 40; ++k) {
    const int src = nodes[rng.below(nodes.size())];
    std::vector<std::pair<int, float>> reached;
    a.run(src, 0.10f, [&](int q, float d) {
      if (d >= 0.03f) reached.emplace_back(q, d);
      return true;
    });
    b.run(src, 0.5f, [&](int, float) { return true; });
    for (size_t i = 0; i < reached.size(); i += 97) {
      const float ds = b.distance(reached[i].first);
      if (std::isfinite(ds)) ratios.push_back(ds / reached[i].second);
    }
  }
  EXPECT_GT(ratios.size(), 200u);
  std::nth_element(ratios.begin(), ratios.begin() + static_cast<long>(ratios.size() / 2), ratios.end());
  return ratios[ratios.size() / 2];
}

class GeodesicNoise : public ::testing::TestWithParam<std::string> {};

// DESIGN.md reading 6: smooth depth inside the POI if stereo geodesics are inflated
// by more than 10 %. The raw ratio is the measurement; the smoothed one must pass.
TEST_P(GeodesicNoise, SmoothedStereoGeodesicsWithinTenPercentOfGroundTruth) {
  const test::Scene scene = test::load_scene(GetParam());
  const double raw = geodesic_noise_ratio(scene, false);
  const double smoothed = geodesic_noise_ratio(scene, true);
  std::printf("[ figures  ] %-11s geodesic noise ratio (stereo / ground truth, median): raw %.3f, smoothed %.3f\n",
              GetParam().c_str(), raw, smoothed);
  EXPECT_LT(smoothed, 1.03);
  EXPECT_GT(smoothed, 0.97);
}

TEST(GeodesicNoise, GroundTruthSmoothingIsNeutralOnSubpixelScenes) {
  const test::Scene scene = test::load_scene("Adirondack");
  const double a = geodesic_noise_ratio(scene, true, true), b = geodesic_noise_ratio(scene, true, false);
  std::printf("[ figures  ] Adirondack  smoothed stereo against smoothed / raw ground truth: %.4f / %.4f\n", a, b);
  EXPECT_NEAR(a / b, 1.0, 0.01);
}

INSTANTIATE_TEST_SUITE_P(AllScenes, GeodesicNoise, ::testing::ValuesIn(test::middlebury_scenes()),
                         [](const auto& param_info) { return param_info.param; });

// A plane seen frontally: graph geodesics exceed the Euclidean distance by at most the
// octile bound 1 / cos(22.5 deg) = 1.0824 and never fall below it.
TEST(PoiGraph, PlaneGeodesicsWithinTheOctileBound) {
  const int w = 200, h = 150;
  cv::Mat poi(h, w, CV_8UC1, cv::Scalar(255)), disp(h, w, CV_32FC1, cv::Scalar(40.0f)), pts(h, w, CV_32FC3);
  for (int v = 0; v < h; ++v)
    for (int u = 0; u < w; ++u) pts.at<cv::Vec3f>(v, u) = cv::Vec3f(0.002f * u, 0.002f * v, 1.0f);
  PoiGraph g(poi, disp, {});
  g.measure(pts);
  GeodesicSearch s(g);
  const int src = 75 * w + 100;
  s.run(src, 1.0f, [](int, float) { return true; });
  double worst = 1, best = 2;
  for (int v = 0; v < h; v += 3)
    for (int u = 0; u < w; u += 3) {
      const double e = 0.002 * std::hypot(u - 100, v - 75);
      if (e < 0.02) continue;
      worst = std::max(worst, s.distance(v * w + u) / e);
      best = std::min(best, s.distance(v * w + u) / e);
    }
  EXPECT_LE(worst, 1.0 / std::cos(M_PI / 8) + 1e-4);
  EXPECT_GT(worst, 1.07);  // the bound is attained near 22.5 degrees
  EXPECT_GE(best, 1.0 - 1e-5);
}

TEST(PoiGraph, CutEdgesSeparateSurfaces) {
  const int w = 40, h = 20;
  cv::Mat poi(h, w, CV_8UC1, cv::Scalar(255)), disp(h, w, CV_32FC1), pts(h, w, CV_32FC3);
  for (int v = 0; v < h; ++v)
    for (int u = 0; u < w; ++u) {
      disp.at<float>(v, u) = u < 20 ? 30.0f : 60.0f;  // a depth discontinuity at u = 20
      pts.at<cv::Vec3f>(v, u) = cv::Vec3f(0.01f * u, 0.01f * v, u < 20 ? 2.0f : 1.0f);
    }
  PoiGraph g(poi, disp, {});
  g.measure(pts);
  EXPECT_EQ(g.cut_edges(), static_cast<size_t>(h + 2 * (h - 1)));  // right, down-left, down-right across the jump
  GeodesicSearch s(g);
  s.run(10 * w + 5, 100.0f, [](int, float) { return true; });
  EXPECT_TRUE(std::isinf(s.distance(10 * w + 25)));
  EXPECT_NEAR(s.distance(10 * w + 15), 0.10, 1e-5);
  EXPECT_NEAR(g.median_horizontal_edge(), 0.01, 1e-6);
}

// Geodesic spacing of samples snapped to pixels (Open3D's in the bench): two in one
// pixel are as far apart as their points, not 0; and the nearest neighbour is the
// nearest after that correction, not the first one the search reaches.
TEST(GeodesicSpacing, SamplesSharingAPixelMeasureTheirPointsDistance) {
  const int w = 60, h = 40;
  cv::Mat poi(h, w, CV_8UC1, cv::Scalar(255)), disp(h, w, CV_32FC1, cv::Scalar(40.0f)), pts(h, w, CV_32FC3);
  for (int v = 0; v < h; ++v)
    for (int u = 0; u < w; ++u) pts.at<cv::Vec3f>(v, u) = cv::Vec3f(0.01f * u, 0.01f * v, 1.0f);
  PoiGraph g(poi, disp, {});
  g.measure(pts);
  auto at = [](float x, float y, int u, int v) { return Sample{x, y, 1.0f, 0, 0, 1, 0, float(u), float(v), 0}; };
  // a and b share pixel (20, 20), 4 mm apart; c is two pixels (2 cm) away from them.
  const std::vector<Sample> samples = {at(0.200f, 0.200f, 20, 20), at(0.204f, 0.200f, 20, 20),
                                       at(0.220f, 0.200f, 22, 20)};
  const double area = 0.6 * 0.4;
  const Spacing sp = geodesic_spacing(samples, g, area, 1e3);
  EXPECT_NEAR(sp.d_min, 0.004, 1e-6);
  EXPECT_NEAR(sp.rho, 0.004 / hexagonal_spacing(area, 3), 1e-6);
  // Each sample on its own pixel: the graph's distance.
  const std::vector<Sample> apart = {at(0.20f, 0.20f, 20, 20), at(0.23f, 0.20f, 23, 20)};
  EXPECT_NEAR(geodesic_spacing(apart, g, area, 1e3).d_min, 0.03, 1e-5);
}

}  // namespace
}  // namespace stipple::pipeline
