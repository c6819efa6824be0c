// The `paper` sampler: no two samples conflict on the geodesic graph, with radii the
// test recomputes itself from the stored classes and eigenvalues (eq. 2 and 3).
#include "pipeline/paper_sampler.hpp"

#include <gtest/gtest.h>

#include <cmath>
#include <opencv2/core.hpp>

#include "pipeline/classify.hpp"
#include "pipeline/pipeline.hpp"
#include "pipeline/sampler.hpp"
#include "tests/pipeline/middlebury.hpp"

namespace stipple::pipeline {
namespace {

double eq3_radius(const Surface& s, int u, int v, double r_base, bool uniform) {
  if (uniform) return r_base;
  const int cls = s.classes.at<uint8_t>(v, u);
  if (cls == 2) return r_base;
  const double C = cls == 1 ? -8.0 : -6.0;
  const cv::Vec3f t = s.invariants.at<cv::Vec3f>(v, u);
  const cv::Vec3d l = invariant_eigenvalues(t[0], t[1], t[2]);
  return r_base * (1 + std::exp(C * l[1]) + std::exp(C * l[2]));
}

void expect_no_conflicts(const Surface& s, const SampleCloud& c, uint64_t budget, bool uniform) {
  const int w = s.poi.cols;
  const double r_base = base_radius(c.poi_pixels, budget, s.graph.median_horizontal_edge());
  std::vector<int> at(static_cast<size_t>(w) * s.poi.rows, -1);
  double r_max = 0;
  std::vector<double> radius;
  for (size_t i = 0; i < c.samples.size(); ++i) {
    const int u = static_cast<int>(c.samples[i].u), v = static_cast<int>(c.samples[i].v);
    at[static_cast<size_t>(v * w + u)] = static_cast<int>(i);
    radius.push_back(eq3_radius(s, u, v, r_base, uniform));
    EXPECT_NEAR(c.samples[i].radius, radius.back(), 1e-6 * radius.back() + 1e-9) << "the stored radius is eq. 3's";
    r_max = std::max(r_max, radius.back());
  }
  GeodesicSearch search(s.graph);
  size_t pairs_checked = 0, conflicts = 0;
  for (size_t i = 0; i < c.samples.size(); ++i) {
    const int p = static_cast<int>(c.samples[i].v) * w + static_cast<int>(c.samples[i].u);
    // Beyond the conflict range too, so that the test sees neighbours at all.
    search.run(p, static_cast<float>(3 * (radius[i] + r_max)), [&](int q, float d) {
      const int j = at[static_cast<size_t>(q)];
      if (j >= 0 && static_cast<size_t>(j) != i) {
        ++pairs_checked;
        // Float geodesics: allow the rounding of a float sum of edge lengths.
        if (d < radius[i] + radius[static_cast<size_t>(j)] - 1e-6) ++conflicts;
      }
      return true;
    });
  }
  EXPECT_EQ(conflicts, 0u);
  EXPECT_GT(pairs_checked, c.samples.size()) << "neighbours were within reach: the test checked something";
}

TEST(PaperSampler, NoTwoSamplesConflictOnTheGraph) {
  const test::Scene scene = test::load_scene("Teddy");
  const Pipeline pl(scene.capture.calibration, PipelineOptions{});
  const Surface s = pl.surface(scene.pair);
  for (bool uniform : {false, true}) {
    SamplerOptions o;
    o.mode = SamplerMode::Paper;
    o.budget = 1500;
    o.uniform = uniform;
    const SampleCloud c = sample_surface(s, o, 3);
    ASSERT_GT(c.samples.size(), 100u);
    EXPECT_EQ(c.flags.no_dart_fits, c.samples.size() < o.budget);
    EXPECT_EQ(c.flags.below_budget, c.samples.size() < o.budget);
    expect_no_conflicts(s, c, o.budget, uniform);
  }
}

TEST(PaperSampler, CornersAndSharpPixelsGoFirst) {
  const test::Scene scene = test::load_scene("ArtL");
  const Pipeline pl(scene.capture.calibration, PipelineOptions{});
  const Surface s = pl.surface(scene.pair);
  const std::vector<int> darts = dart_order(s.poi, s.classes, false, 9);
  const int w = s.poi.cols;
  int last = 2;
  for (int p : darts) {
    const int cls = s.classes.at<uint8_t>(p / w, p % w);
    EXPECT_LE(cls, last) << "corners, then sharp, then smooth";
    last = cls;
  }
  EXPECT_EQ(darts.size(), static_cast<size_t>(cv::countNonZero(s.poi)));
}

TEST(PaperSampler, StopsWhenNoDartFits) {
  const test::Scene scene = test::load_scene("ArtL");
  const Pipeline pl(scene.capture.calibration, PipelineOptions{});
  const Surface s = pl.surface(scene.pair);
  const std::vector<int> darts = dart_order(s.poi, s.classes, true, 1);
  // A radius so large that only a handful fit.
  std::vector<float> radius(static_cast<size_t>(s.poi.rows * s.poi.cols), 0.2f);
  const PaperResult r = paper_sample(s.graph, darts, radius, 1000);
  EXPECT_TRUE(r.exhausted);
  EXPECT_LT(r.pixels.size(), 100u);
  EXPECT_GT(r.pixels.size(), 0u);
}

}  // namespace
}  // namespace stipple::pipeline
