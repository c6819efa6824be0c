// Classification, feature-preserving sampling and geodesics against the exact ground
// truth of `stipple synth` scenes (BOX, PIPE). Thresholds are the floors.
#include <gtest/gtest.h>

#include <cmath>
#include <map>
#include <opencv2/core.hpp>
#include <opencv2/imgproc.hpp>

#include "pipeline/pipeline.hpp"
#include "pipeline/random.hpp"
#include "pipeline/sampler.hpp"
#include "tools/synth.hpp"

namespace stipple::pipeline {
namespace {

struct Rendered {
  std::unique_ptr<tools::SynthRenderer> renderer;
  Surface surface;
  cv::Mat edge_distance;    // px to the nearest true edge pixel
  cv::Mat corner_distance;  // px to the nearest true corner
};

cv::Mat distance_to(const cv::Mat& mask) {
  cv::Mat inverted = mask == 0, d;
  cv::distanceTransform(inverted, d, cv::DIST_L2, cv::DIST_MASK_PRECISE);
  return d;
}

const Rendered& scene(tools::SynthScene which) {
  static std::map<tools::SynthScene, Rendered> cache;
  auto it = cache.find(which);
  if (it != cache.end()) return it->second;
  Rendered r;
  tools::SynthOptions o;
  o.scene = which;
  r.renderer = std::make_unique<tools::SynthRenderer>(o);
  FramePair pair;
  pair.left.image = r.renderer->render(Side::Left, 0);
  pair.right.image = r.renderer->render(Side::Right, 0);
  PipelineOptions po;
  po.match.num_disparities = r.renderer->num_disparities();
  r.surface = Pipeline(r.renderer->calibration(), po).surface(pair);
  r.edge_distance = distance_to(r.renderer->ground_truth().edges);
  r.corner_distance = distance_to(r.renderer->ground_truth().corners);
  return cache.emplace(which, std::move(r)).first->second;
}

std::vector<cv::Point> pixels_of(const cv::Mat& mask) {
  std::vector<cv::Point> p;
  cv::findNonZero(mask, p);
  return p;
}

TEST(SynthFeatures, BoxClassificationAgainstTrueEdgesAndCorners) {
  const Rendered& r = scene(tools::SynthScene::Box);
  const cv::Mat& cls = r.surface.classes;
  const auto corners = pixels_of(r.renderer->ground_truth().corners);
  ASSERT_EQ(corners.size(), 2u) << "BOX shows two true corners";
  const auto corner_px = pixels_of(cls == static_cast<uint8_t>(PixelClass::Corner));
  const auto sharp_px = pixels_of(cls == static_cast<uint8_t>(PixelClass::Sharp));
  ASSERT_FALSE(corner_px.empty());
  ASSERT_GT(sharp_px.size(), 200u);
  // Every true corner has a corner-class pixel within 3 px.
  for (const cv::Point c : corners) {
    double best = INFINITY;
    for (const cv::Point p : corner_px) best = std::min(best, cv::norm(p - c));
    EXPECT_LE(best, 3.0) << "true corner at " << c;
  }
  // At least 80 % of corner-class pixels within 3 px of a true corner or edge.
  size_t near = 0;
  for (const cv::Point p : corner_px)
    near += std::min(r.corner_distance.at<float>(p), r.edge_distance.at<float>(p)) <= 3.0f;
  const double corner_share = static_cast<double>(near) / static_cast<double>(corner_px.size());
  // At least 80 % of sharp-class pixels within 2 px of a true edge.
  near = 0;
  for (const cv::Point p : sharp_px) near += r.edge_distance.at<float>(p) <= 2.0f;
  const double sharp_share = static_cast<double>(near) / static_cast<double>(sharp_px.size());
  std::printf(
      "[ figures  ] BOX: %zu corner px (%.1f %% within 3 px of a true corner or edge), %zu sharp px (%.1f %% "
      "within 2 px of a true edge)\n",
      corner_px.size(), 100 * corner_share, sharp_px.size(), 100 * sharp_share);
  EXPECT_GE(corner_share, 0.80);
  EXPECT_GE(sharp_share, 0.80);
}

TEST(SynthFeatures, PipeIsSmooth) {
  const Rendered& r = scene(tools::SynthScene::Pipe);
  const double poi = cv::countNonZero(r.surface.poi);
  const double smooth = cv::countNonZero((r.surface.poi != 0) & (r.surface.classes == 0));
  std::printf("[ figures  ] PIPE: %.2f %% of POI pixels smooth\n", 100 * smooth / poi);
  EXPECT_GE(smooth / poi, 0.95);
}

struct SampleFigures {
  double enrichment = 0, feature_on_edge = 0;
  bool corners_sampled = true;
};

SampleFigures box_sample_figures(SamplerMode mode) {
  const Rendered& r = scene(tools::SynthScene::Box);
  SamplerOptions o;
  o.mode = mode;
  o.budget = 1000;
  const SampleCloud c = sample_surface(r.surface, o, 7);
  EXPECT_GT(c.samples.size(), 500u);
  SampleFigures f;
  for (const cv::Point corner : pixels_of(r.renderer->ground_truth().corners)) {
    double best = INFINITY;
    for (const Sample& s : c.samples) best = std::min<double>(best, std::hypot(s.u - corner.x, s.v - corner.y));
    f.corners_sampled &= best <= 3.0;
  }
  // Edge enrichment: share of samples within 2 px of a true edge over the share of POI
  // pixels there.
  double poi = 0, poi_near = 0;
  for (int v = 0; v < r.surface.poi.rows; ++v)
    for (int u = 0; u < r.surface.poi.cols; ++u)
      if (r.surface.poi.at<uint8_t>(v, u)) {
        ++poi;
        poi_near += r.edge_distance.at<float>(v, u) <= 2.0f;
      }
  double near = 0, features = 0, features_near = 0;
  for (const Sample& s : c.samples) {
    const float d = r.edge_distance.at<float>(static_cast<int>(s.v), static_cast<int>(s.u));
    near += d <= 2.0f;
    if (s.cls != 0) {
      ++features;
      features_near += d <= 3.0f;
    }
  }
  f.enrichment = (near / static_cast<double>(c.samples.size())) / (poi_near / poi);
  f.feature_on_edge = features > 0 ? features_near / features : 0;
  std::printf(
      "[ figures  ] BOX N=1000 %s: %zu samples, corners sampled %s, edge enrichment %.2f, %.1f %% of %g "
      "feature samples within 3 px of a true edge\n",
      std::string(to_string(mode)).c_str(), c.samples.size(), f.corners_sampled ? "yes" : "NO", f.enrichment,
      100 * f.feature_on_edge, features);
  return f;
}

class BoxSamples : public ::testing::TestWithParam<SamplerMode> {};

TEST_P(BoxSamples, CornersSampledEdgesEnriched) {
  const SampleFigures f = box_sample_figures(GetParam());
  EXPECT_TRUE(f.corners_sampled);
  EXPECT_GE(f.enrichment, 2.0);
  EXPECT_GE(f.feature_on_edge, 0.60);
}

INSTANTIATE_TEST_SUITE_P(Modes, BoxSamples, ::testing::Values(SamplerMode::Paper, SamplerMode::Fast),
                         [](const auto& param_info) { return std::string(to_string(param_info.param)); });

// A uniform sampler ignores features: its enrichment is about 1 (the test above can fail).
TEST(SynthFeatures, UniformSamplesAreNotEnriched) {
  const Rendered& r = scene(tools::SynthScene::Box);
  SamplerOptions o;
  o.mode = SamplerMode::Fast;
  o.budget = 1000;
  o.uniform = true;
  const SampleCloud c = sample_surface(r.surface, o, 7);
  double poi = cv::countNonZero(r.surface.poi), poi_near = 0, near = 0;
  for (int v = 0; v < r.surface.poi.rows; ++v)
    for (int u = 0; u < r.surface.poi.cols; ++u)
      poi_near += r.surface.poi.at<uint8_t>(v, u) && r.edge_distance.at<float>(v, u) <= 2.0f;
  for (const Sample& s : c.samples)
    near += r.edge_distance.at<float>(static_cast<int>(s.v), static_cast<int>(s.u)) <= 2.0f;
  const double enrichment = (near / static_cast<double>(c.samples.size())) / (poi_near / poi);
  EXPECT_LT(enrichment, 1.6);
}

// Geodesics on PIPE against the cylinder's: unrolled, the geodesic between two points
// of the side is sqrt(ds^2 + (R dtheta)^2). The bound for the 8-connected metric: a
// straight segment between two graph edges e1, e2 at angle phi is a e1 + b e2, and
// |a e1 + b e2|^2 >= (a|e1| + b|e2|)^2 (1 + cos phi) / 2, so the graph's path is at
// most 1 / cos(phi_max / 2) times longer than the geodesic, phi_max the widest angle
// between neighbouring edge directions as the surface sees them (45 degrees on a grid
// seen square-on, 1.0824; wider where the cylinder turns away and foreshortens the
// grid). Its edges being chords, it is never more than a hair shorter. The test keeps
// the part of the pipe that faces the camera within 60 degrees (a band whose geodesics
// stay inside it), where phi_max is measured.
TEST(SynthFeatures, PipeGeodesicsWithinTheOctileBound) {
  const Rendered& r = scene(tools::SynthScene::Pipe);
  const auto& gt = r.renderer->ground_truth();
  nlohmann::json cyl;
  for (const auto& p : gt.scene["primitives"])
    if (p["type"] == "cylinder") cyl = p;
  ASSERT_FALSE(cyl.is_null());
  const cv::Vec3d c0(cyl["point"][0], cyl["point"][1], cyl["point"][2]);
  const cv::Vec3d axis = cv::normalize(cv::Vec3d(cyl["direction"][0], cyl["direction"][1], cyl["direction"][2]));
  const double R = cyl["radius"];
  const cv::Vec3d ref = cv::normalize(cv::Vec3d(0, 0, -1) - cv::Vec3d(0, 0, -1).dot(axis) * axis);
  auto cyl_coords = [&](const cv::Vec3d& p) {
    const cv::Vec3d d = p - c0;
    const double s = d.dot(axis);
    const cv::Vec3d radial = d - s * axis;
    const double theta = std::atan2(axis.cross(ref).dot(radial), ref.dot(radial));
    return cv::Vec2d(s, theta);
  };
  // The exact surface: ground-truth depth on the pipe's pixels.
  const cv::Mat& Q = r.renderer->calibration().Q;
  cv::Mat poi = (gt.faces == 2) & (r.surface.poi != 0);
  for (int v = 0; v < poi.rows; ++v)
    for (int u = 0; u < poi.cols; ++u) {
      const cv::Vec3f n = gt.normals.at<cv::Vec3f>(v, u);
      const cv::Vec3d ray =
          cv::normalize(cv::Vec3d(u - (-Q.at<double>(0, 3)), v - (-Q.at<double>(1, 3)), Q.at<double>(2, 3)));
      if (poi.at<uint8_t>(v, u) && -cv::Vec3d(n).dot(ray) < 0.5) poi.at<uint8_t>(v, u) = 0;
    }
  cv::Mat disp(gt.depth.size(), CV_32FC1, cv::Scalar(std::numeric_limits<float>::quiet_NaN()));
  cv::Mat pts(gt.depth.size(), CV_32FC3, cv::Scalar::all(std::numeric_limits<float>::quiet_NaN()));
  const double f = Q.at<double>(2, 3), cx = -Q.at<double>(0, 3), cy = -Q.at<double>(1, 3);
  for (int v = 0; v < poi.rows; ++v)
    for (int u = 0; u < poi.cols; ++u)
      if (poi.at<uint8_t>(v, u)) {
        const double z = gt.depth.at<float>(v, u);
        disp.at<float>(v, u) = gt.disparity.at<float>(v, u);
        pts.at<cv::Vec3f>(v, u) = cv::Vec3f(static_cast<float>((u - cx) * z / f), static_cast<float>((v - cy) * z / f),
                                            static_cast<float>(z));
      }
  PoiGraph exact(poi, disp, {});
  exact.measure(pts);
  // phi, the widest angle between neighbouring edge directions on the surface, over
  // the pipe's pixels: where the grid is most foreshortened.
  double phi = 0;
  for (int v = 1; v + 1 < poi.rows; v += 4)
    for (int u = 1; u + 1 < poi.cols; u += 4) {
      if (!poi.at<uint8_t>(v, u) || !poi.at<uint8_t>(v, u + 1) || !poi.at<uint8_t>(v + 1, u)) continue;
      const cv::Vec3d o = pts.at<cv::Vec3f>(v, u);
      const cv::Vec3d eu = cv::Vec3d(pts.at<cv::Vec3f>(v, u + 1)) - o, ev = cv::Vec3d(pts.at<cv::Vec3f>(v + 1, u)) - o;
      std::vector<double> ang;
      for (const auto& [a, b] :
           std::vector<std::pair<int, int>>{{1, 0}, {1, 1}, {0, 1}, {-1, 1}, {-1, 0}, {-1, -1}, {0, -1}, {1, -1}}) {
        const cv::Vec3d e = a * eu + b * ev;
        ang.push_back(std::atan2(e.dot(cv::normalize(eu.cross(ev).cross(eu))), e.dot(cv::normalize(eu))));
      }
      std::sort(ang.begin(), ang.end());
      for (size_t i = 0; i < ang.size(); ++i)
        phi = std::max(phi, (i + 1 < ang.size() ? ang[i + 1] : ang[0] + 2 * M_PI) - ang[i]);
    }
  const double bound = 1.0 / std::cos(phi / 2);
  std::printf("[ figures  ] PIPE: widest neighbour angle %.1f deg, octile bound %.4f\n", phi * 180 / M_PI, bound);
  ASSERT_LT(bound, 1.5);  // a sanity check on the measured phi_max
  GeodesicSearch exact_search(exact), stereo_search(r.surface.graph);
  Rng rng(2);
  std::vector<cv::Point> sources;
  cv::findNonZero(poi, sources);
  double worst_exact = 1, least_exact = 1;
  std::vector<double> stereo_ratios;
  for (int k = 0; k < 25; ++k) {
    const cv::Point src = sources[rng.below(sources.size())];
    const int p = src.y * poi.cols + src.x;
    exact_search.run(p, 0.25f, [](int, float) { return true; });
    stereo_search.run(p, 0.3f, [](int, float) { return true; });
    const cv::Vec2d a = cyl_coords(cv::Vec3d(pts.at<cv::Vec3f>(src)));
    for (size_t i = 0; i < sources.size(); i += 211) {
      const cv::Point q = sources[i];
      const cv::Vec2d b = cyl_coords(cv::Vec3d(pts.at<cv::Vec3f>(q)));
      const double truth = std::hypot(b[0] - a[0], R * (b[1] - a[1]));
      if (truth < 0.03 || truth > 0.2) continue;
      const float de = exact_search.distance(q.y * poi.cols + q.x);
      if (!std::isfinite(de)) continue;  // the straight geodesic leaves the visible side
      worst_exact = std::max(worst_exact, de / truth);
      least_exact = std::min(least_exact, de / truth);
      const float ds = stereo_search.distance(q.y * poi.cols + q.x);
      if (std::isfinite(ds)) stereo_ratios.push_back(ds / truth);
    }
  }
  std::sort(stereo_ratios.begin(), stereo_ratios.end());
  ASSERT_GT(stereo_ratios.size(), 200u);
  const double stereo_median = stereo_ratios[stereo_ratios.size() / 2];
  std::printf(
      "[ figures  ] PIPE geodesics / analytic: exact surface %.4f..%.4f, stereo surface median %.4f (p95 %.4f)\n",
      least_exact, worst_exact, stereo_median, stereo_ratios[stereo_ratios.size() * 95 / 100]);
  EXPECT_LE(worst_exact, bound + 1e-3);
  EXPECT_GE(least_exact, 1.0 - 1e-3);
  EXPECT_LE(stereo_median, bound);
  EXPECT_GE(stereo_median, 0.98);
}

}  // namespace
}  // namespace stipple::pipeline
