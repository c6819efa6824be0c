// The `fast` sampler: exactly N, deterministic, conflict-free on the full-resolution
// graph, well spread prefixes, and the multi-resolution graph's tolerance.
#include "pipeline/fast_sampler.hpp"

#include <gtest/gtest.h>

#include <algorithm>
#include <cmath>
#include <cstring>
#include <map>
#include <queue>

#include "pipeline/analysis.hpp"
#include "pipeline/classify.hpp"
#include "pipeline/pipeline.hpp"
#include "pipeline/random.hpp"
#include "pipeline/sampler.hpp"
#include "pipeline/sampling_graph.hpp"
#include "tests/pipeline/middlebury.hpp"
#include "tests/support/test_support.hpp"
#include "tools/synth.hpp"

namespace stipple::pipeline {
namespace {

const Surface& surface_of(const std::string& scene) {
  static std::map<std::string, Surface> cache;
  auto it = cache.find(scene);
  if (it == cache.end()) {
    const test::Scene sc = test::load_scene(scene);
    it = cache.emplace(scene, Pipeline(sc.capture.calibration, PipelineOptions{}).surface(sc.pair)).first;
  }
  return it->second;
}

SamplerOptions fast(uint64_t n, bool uniform = false) {
  SamplerOptions o;
  o.mode = SamplerMode::Fast;
  o.budget = n;
  o.uniform = uniform;
  return o;
}

class FastScene : public ::testing::TestWithParam<std::string> {};

TEST_P(FastScene, ExactlyNForSeveralBudgetsAndSeeds) {
  const Surface& s = surface_of(GetParam());
  for (uint64_t n : {300, 1000, 4000})
    for (uint64_t seed : {1, 2}) {
      const SampleCloud c = sample_surface(s, fast(n), seed);
      EXPECT_EQ(c.samples.size(), n) << GetParam() << " N=" << n << " seed=" << seed;
      EXPECT_FALSE(c.flags.below_budget);
      EXPECT_FALSE(c.flags.budget_clamped);
    }
}

// At least 95 % of neighbour pairs with d >= 0.9 (R_a + R_b), radii recomputed by the
// test from the stored classes and eigenvalues (eq. 3) and the scale the samples carry.
TEST_P(FastScene, NeighbourPairsKeepTheirRadii) {
  const Surface& s = surface_of(GetParam());
  for (bool uniform : {true, false}) {
    const SampleCloud c = sample_surface(s, fast(1500, uniform), 5);
    ASSERT_EQ(c.samples.size(), 1500u);
    std::vector<Sample> recomputed = c.samples;
    // The global scale: corners (f = 1) carry it as their radius; else any sample's
    // radius over its own recomputed f.
    double scale = 0;
    auto f_of = [&](const Sample& smp) {
      if (uniform) return 1.0;
      const int u = static_cast<int>(smp.u), v = static_cast<int>(smp.v);
      const int cls = s.classes.at<uint8_t>(v, u);
      if (cls == 2) return 1.0;
      const cv::Vec3f t = s.invariants.at<cv::Vec3f>(v, u);
      const cv::Vec3d l = invariant_eigenvalues(t[0], t[1], t[2]);
      const double C = cls == 1 ? -8.0 : -6.0;
      return 1 + std::exp(C * l[1]) + std::exp(C * l[2]);
    };
    scale = c.samples[0].radius / f_of(c.samples[0]);
    for (auto& smp : recomputed) {
      const double f = f_of(smp);
      EXPECT_NEAR(smp.radius, scale * f, 1e-4 * scale * f);
      smp.radius = static_cast<float>(scale * f);
    }
    const PairRatios r = radius_ratios(recomputed, s.graph);
    ASSERT_GT(r.pairs, 1000u);
    EXPECT_GE(r.share_at_least_0_9, 0.95) << GetParam() << (uniform ? " uniform" : "");
    // Stronger: the full-resolution check removes every conflict.
    EXPECT_GE(r.min, 1.0 - 1e-3) << GetParam();
  }
}

TEST_P(FastScene, MultiResolutionGeodesicsWithinFivePercent) {
  const Surface& s = surface_of(GetParam());
  const SamplingGraph g(s, 3);
  ASSERT_GT(g.simple_blocks(), 1000u);  // the graph is multi-resolution indeed
  const int W = s.poi.cols;
  GeodesicSearch fine(s.graph);
  Rng rng(3);
  std::vector<double> ratios;
  for (int t = 0; t < 40; ++t) {
    const int node = static_cast<int>(rng.below(g.size()));
    const int p = g.pixel(node);
    std::vector<float> d(g.size(), INFINITY);
    std::priority_queue<std::pair<float, int>, std::vector<std::pair<float, int>>, std::greater<>> q;
    d[static_cast<size_t>(node)] = 0;
    q.emplace(0.0f, node);
    while (!q.empty()) {
      const float dd = q.top().first;  // not a structured binding: clang 14 cannot capture those
      const int x = q.top().second;
      q.pop();
      if (dd > d[static_cast<size_t>(x)]) continue;
      if (dd > 0.06f) break;
      g.for_each_neighbour(x, [&](int y, float l) {
        if (dd + l < d[static_cast<size_t>(y)]) {
          d[static_cast<size_t>(y)] = dd + l;
          q.emplace(dd + l, y);
        }
      });
    }
    fine.run(p, 0.06f, [](int, float) { return true; });
    for (size_t m = 0; m < g.size(); m += 5) {
      if (!(d[m] <= 0.06f)) continue;
      const int pm = g.pixel(static_cast<int>(m));
      if (std::hypot(pm % W - p % W, pm / W - p / W) < 10) continue;  // sampling distances: 10 px and more
      const float df = fine.distance(pm);
      if (std::isfinite(df)) ratios.push_back(d[m] / df);
    }
  }
  ASSERT_GT(ratios.size(), 300u);
  std::sort(ratios.begin(), ratios.end());
  const double median = ratios[ratios.size() / 2];
  const double within = static_cast<double>(std::count_if(ratios.begin(), ratios.end(),
                                                          [](double r) { return std::abs(r - 1) <= 0.05; })) /
                        static_cast<double>(ratios.size());
  std::printf("[ figures  ] %-11s 3x3 graph geodesics / full: median %.4f, within 5 %%: %.1f %% of %zu pairs\n",
              GetParam().c_str(), median, 100 * within, ratios.size());
  EXPECT_NEAR(median, 1.0, 0.01);
  EXPECT_GE(within, 0.90);
}

INSTANTIATE_TEST_SUITE_P(AllScenes, FastScene, ::testing::ValuesIn(test::middlebury_scenes()),
                         [](const auto& param_info) { return param_info.param; });

// The synthetic scenes too: exactly N with and without features.
TEST(FastSampler, ExactlyNOnSyntheticScenes) {
  for (const auto scene : {tools::SynthScene::Box, tools::SynthScene::Pipe, tools::SynthScene::Wall}) {
    tools::SynthOptions so;
    so.scene = scene;
    so.camera = tools::SynthCamera::with_size(640, 480);
    const tools::SynthRenderer r(so);
    FramePair pair;
    pair.left.image = r.render(Side::Left, 0);
    pair.right.image = r.render(Side::Right, 0);
    PipelineOptions po;
    po.match.num_disparities = r.num_disparities();
    const Surface s = Pipeline(r.calibration(), po).surface(pair);
    for (uint64_t n : {500, 2500})
      for (bool uniform : {false, true}) {
        const SampleCloud c = sample_surface(s, fast(n, uniform), 3);
        EXPECT_EQ(c.samples.size(), n) << tools::to_string(scene) << " N=" << n << (uniform ? " uniform" : "");
      }
  }
}

TEST(FastSampler, SameSeedSameOutputOtherSeedOther) {
  const Surface& s = surface_of("Teddy");
  const SampleCloud a = sample_surface(s, fast(900), 4), b = sample_surface(s, fast(900), 4);
  const SampleCloud c = sample_surface(s, fast(900), 5);
  ASSERT_EQ(a.samples.size(), b.samples.size());
  EXPECT_EQ(std::memcmp(a.samples.data(), b.samples.data(), a.samples.size() * sizeof(Sample)), 0);
  EXPECT_NE(std::memcmp(a.samples.data(), c.samples.data(), a.samples.size() * sizeof(Sample)), 0);
}

TEST(FastSampler, FewerEligiblePixelsThanNIsClampedAndFlagged) {
  Surface s;
  s.poi = cv::Mat::zeros(30, 30, CV_8UC1);
  s.poi(cv::Rect(5, 5, 6, 5)).setTo(255);
  s.points = cv::Mat(30, 30, CV_32FC3, cv::Scalar(0, 0, 1.0f));
  for (int v = 0; v < 30; ++v)
    for (int u = 0; u < 30; ++u) s.points.at<cv::Vec3f>(v, u) = {0.001f * u, 0.001f * v, 1.0f};
  s.disparity = cv::Mat(30, 30, CV_32FC1, cv::Scalar(40.0f));
  s.graph = PoiGraph(s.poi, s.disparity, {});
  s.graph.measure(s.points);
  s.focal_px = 1000;
  const SampleCloud c = sample_surface(s, fast(100), 1);
  EXPECT_EQ(c.samples.size(), 30u);
  EXPECT_TRUE(c.flags.budget_clamped);
  EXPECT_FALSE(c.flags.below_budget);
}

// Every prefix of 10 % or more of a progressive cloud is itself well spread.
TEST(FastSampler, ProgressivePrefixesAreWellSpread) {
  const Surface& s = surface_of("Piano");
  SamplerOptions o = fast(2000, true);
  o.progressive = true;
  const SampleCloud c = sample_surface(s, o, 8);
  ASSERT_EQ(c.samples.size(), 2000u);
  const double area = poi_area(s);
  for (size_t n = 200; n <= 2000; n += 200) {
    const std::vector<Sample> prefix(c.samples.begin(), c.samples.begin() + static_cast<long>(n));
    const Spacing sp = geodesic_spacing(prefix, s.graph, area, 3.0);
    EXPECT_GE(sp.rho, 0.5) << "prefix " << n;
  }
  // Not progressive: an arbitrary prefix is not as well spread (the test can fail).
  const SampleCloud plain = sample_surface(s, fast(2000, true), 8);
  const std::vector<Sample> head(plain.samples.begin(), plain.samples.begin() + 200);
  const Spacing sp = geodesic_spacing(head, s.graph, area, 3.0);
  EXPECT_LT(sp.rho,
            geodesic_spacing(std::vector<Sample>(c.samples.begin(), c.samples.begin() + 200), s.graph, area, 3.0).rho);
}

}  // namespace
}  // namespace stipple::pipeline
