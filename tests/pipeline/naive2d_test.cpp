#include "pipeline/naive2d.hpp"

#include <gtest/gtest.h>

#include <cmath>
#include <cstring>
#include <map>

#include "pipeline/pipeline.hpp"
#include "pipeline/random.hpp"
#include "pipeline/sampler.hpp"
#include "tests/pipeline/middlebury.hpp"
#include "tests/support/test_support.hpp"

namespace stipple::pipeline {
namespace {

double min_pixel_distance(const std::vector<Sample>& s) {
  double best = INFINITY;
  for (size_t i = 0; i < s.size(); ++i)
    for (size_t j = i + 1; j < s.size(); ++j)
      best = std::min<double>(best, std::hypot(s[i].u - s[j].u, s[i].v - s[j].v));
  return best;
}

// DESIGN.md's relative radius in the image plane: d_min / sqrt(2 A / (sqrt(3) N)), A = #POI px.
double image_rho(const std::vector<Sample>& s, uint64_t poi_pixels) {
  const double dmax =
      std::sqrt(2.0 * static_cast<double>(poi_pixels) / (std::sqrt(3.0) * static_cast<double>(s.size())));
  return min_pixel_distance(s) / dmax;
}

class Surfaces {
 public:
  static const Surface& get(const std::string& scene) {
    static std::map<std::string, Surface> cache;
    auto it = cache.find(scene);
    if (it == cache.end()) {
      const test::Scene sc = test::load_scene(scene);
      const Pipeline pl(sc.capture.calibration, PipelineOptions{});
      it = cache.emplace(scene, pl.surface(sc.pair)).first;
    }
    return it->second;
  }
};

class Naive2dScene : public ::testing::TestWithParam<std::tuple<std::string, uint64_t>> {};

TEST_P(Naive2dScene, ExactlyNWithImagePlaneRhoAtLeastHalf) {
  const auto& [scene, n] = GetParam();
  const Surface& s = Surfaces::get(scene);
  SamplerOptions o;
  o.mode = SamplerMode::Naive2d;
  o.budget = n;
  const SampleCloud c = sample_surface(s, o, 7);
  ASSERT_EQ(c.samples.size(), n);
  EXPECT_FALSE(c.flags.budget_clamped);
  EXPECT_FALSE(c.flags.below_budget);
  const double rho = image_rho(c.samples, c.poi_pixels);
  std::printf("[ figures  ] %-11s N=%-5llu naive2d image-plane rho %.3f\n", scene.c_str(),
              static_cast<unsigned long long>(n), rho);
  EXPECT_GE(rho, 0.5);
  for (const Sample& smp : c.samples) {
    const int u = static_cast<int>(smp.u), v = static_cast<int>(smp.v);
    ASSERT_EQ(s.poi.at<uint8_t>(v, u), 255) << "samples lie on POI pixels";
    EXPECT_EQ(+smp.z, s.points.at<cv::Vec3f>(v, u)[2]);
    EXPECT_GT(+smp.radius, 0);  // +: copies (Sample is packed)
  }
}

INSTANTIATE_TEST_SUITE_P(AllScenes, Naive2dScene,
                         ::testing::Combine(::testing::ValuesIn(test::middlebury_scenes()),
                                            ::testing::Values(uint64_t{500}, uint64_t{2000})),
                         [](const auto& param_info) {
                           return std::get<0>(param_info.param) + "_" + std::to_string(std::get<1>(param_info.param));
                         });

// A synthetic POI: a disk with a hole, on a 200x150 grid.
std::vector<int> disk_darts(int w, int h, uint64_t seed) {
  std::vector<int> darts;
  for (int v = 0; v < h; ++v)
    for (int u = 0; u < w; ++u) {
      const double r = std::hypot(u - w / 2.0, v - h / 2.0);
      if (r < 70 && r > 15) darts.push_back(v * w + u);
    }
  Rng rng(seed);
  shuffle(darts, rng);
  return darts;
}

TEST(Naive2d, ReturnsExactlyNAndHonoursItsRadius) {
  for (uint64_t n : {1, 2, 37, 500, 3000}) {
    const auto darts = disk_darts(200, 150, n);
    const Naive2dResult r = naive2d_sample(darts, 200, 150, n);
    ASSERT_EQ(r.pixels.size(), n);
    double dmin = INFINITY;
    for (size_t i = 0; i < r.pixels.size(); ++i)
      for (size_t j = i + 1; j < r.pixels.size(); ++j)
        dmin = std::min(dmin, std::hypot(r.pixels[i] % 200 - r.pixels[j] % 200, r.pixels[i] / 200 - r.pixels[j] / 200));
    if (n > 1) {
      EXPECT_GE(dmin, 2 * r.scale_px - 1e-9) << n;
    }
  }
}

TEST(Naive2d, RadiusIsTheLargestThatFitsN) {
  const auto darts = disk_darts(200, 150, 3);
  const Naive2dResult r = naive2d_sample(darts, 200, 150, 400);
  // One more squared pixel of distance and a full pass no longer fits 400.
  const int64_t d2 = std::llround(4 * r.scale_px * r.scale_px);
  std::vector<int> accepted;
  std::vector<char> taken(200 * 150, 0);
  for (int p : darts) {
    bool ok = true;
    for (int q : accepted) {
      const int du = p % 200 - q % 200, dv = p / 200 - q / 200;
      if (int64_t{du} * du + int64_t{dv} * dv < d2 + 1) ok = false;
      if (!ok) break;
    }
    if (ok) accepted.push_back(p);
  }
  EXPECT_LT(accepted.size(), 400u);
}

TEST(Naive2d, SameSeedSameOutputOtherSeedOtherOutput) {
  const Surface& s = Surfaces::get("Teddy");
  SamplerOptions o;
  o.mode = SamplerMode::Naive2d;
  o.budget = 800;
  const SampleCloud a = sample_surface(s, o, 11), b = sample_surface(s, o, 11), c = sample_surface(s, o, 12);
  ASSERT_EQ(a.samples.size(), b.samples.size());
  EXPECT_EQ(std::memcmp(a.samples.data(), b.samples.data(), a.samples.size() * sizeof(Sample)), 0);
  EXPECT_NE(std::memcmp(a.samples.data(), c.samples.data(), a.samples.size() * sizeof(Sample)), 0);
}

TEST(Naive2d, BudgetAboveThePoiIsClampedAndFlagged) {
  Surface s;
  s.poi = cv::Mat::zeros(20, 20, CV_8UC1);
  s.points = cv::Mat(20, 20, CV_32FC3, cv::Scalar(0.1f, 0.2f, 1.0f));
  s.poi(cv::Rect(2, 2, 5, 4)).setTo(255);
  s.focal_px = 100;
  SamplerOptions o;
  o.mode = SamplerMode::Naive2d;
  o.budget = 100;
  const SampleCloud c = sample_surface(s, o, 1);
  EXPECT_EQ(c.samples.size(), 20u);
  EXPECT_TRUE(c.flags.budget_clamped);
  EXPECT_FALSE(c.flags.below_budget);
  EXPECT_EQ(c.eligible_pixels, 20u);
}

TEST(Naive2d, EmptyPoiGivesAnEmptyFlaggedCloud) {
  Surface s;
  s.poi = cv::Mat::zeros(20, 20, CV_8UC1);
  s.points = cv::Mat(20, 20, CV_32FC3, cv::Scalar(0, 0, 1.0f));
  s.focal_px = 100;
  const SampleCloud c = sample_surface(s, SamplerOptions{}, 1);
  EXPECT_TRUE(c.samples.empty());
  EXPECT_TRUE(c.flags.empty_surface);
}

TEST(Random, MixSeedAndRngAreFixedFunctions) {
  // Replays depend on these values never changing.
  EXPECT_EQ(splitmix64(0), 0xe220a8397b1dcdafull);
  Rng r(42);
  const uint64_t first = r();
  Rng r2(42);
  EXPECT_EQ(first, r2());
  EXPECT_NE(mix_seed(1, 0), mix_seed(1, 1));
  Rng b(5);
  for (int i = 0; i < 1000; ++i) EXPECT_LT(b.below(7), 7u);
}

}  // namespace
}  // namespace stipple::pipeline
