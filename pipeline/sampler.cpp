#include "pipeline/sampler.hpp"

#include <spdlog/spdlog.h>
#include <algorithm>
#include <chrono>
#include <cmath>
#include <opencv2/core.hpp>

#include "pipeline/classify.hpp"
#include "pipeline/fast_sampler.hpp"
#include "pipeline/naive2d.hpp"
#include "pipeline/paper_sampler.hpp"
#include "pipeline/random.hpp"
#include "pipeline/sampling_graph.hpp"

namespace stipple::pipeline {

std::string_view to_string(SamplerMode m) {
  switch (m) {
    case SamplerMode::Naive2d: return "naive2d";
    case SamplerMode::Paper: return "paper";
    case SamplerMode::Fast: return "fast";
  }
  return "naive2d";
}

std::optional<SamplerMode> sampler_mode_from_string(std::string_view s) {
  if (s == "naive2d") return SamplerMode::Naive2d;
  if (s == "paper") return SamplerMode::Paper;
  if (s == "fast") return SamplerMode::Fast;
  return std::nullopt;
}

Sample make_sample(const Surface& s, int u, int v, float radius_m) {
  const cv::Vec3f p = s.points.at<cv::Vec3f>(v, u);
  const cv::Vec3f n = s.normals.empty() ? cv::Vec3f(0, 0, 0) : s.normals.at<cv::Vec3f>(v, u);
  const uint8_t cls = s.classes.empty() ? static_cast<uint8_t>(PixelClass::Smooth) : s.classes.at<uint8_t>(v, u);
  return Sample{p[0], p[1], p[2], n[0], n[1], n[2], radius_m, static_cast<float>(u), static_cast<float>(v), cls};
}

int fast_level(size_t poi_pixels, uint64_t budget) {
  if (budget == 0) return 1;
  // 3 x 3 blocks while samples are two blocks apart or more: their geodesics stay
  // within 5 % of the full graph's for over 90 % of pairs (2 x 2 blocks, whose
  // representatives cannot be central, and 5 x 5 blocks do worse: pipeline/README.md),
  // and the full-resolution check removes what conflicts. Measured on Aloe at N = 20k
  // (6.5 px apart): rho 0.733 against 0.755 at full resolution, in a quarter of the time.
  const double spacing = std::sqrt(static_cast<double>(poi_pixels) / static_cast<double>(budget));
  return spacing >= 6.0 ? 3 : 1;
}

std::vector<int> dart_order(const cv::Mat& poi, const cv::Mat& classes, bool uniform, uint64_t rng_seed) {
  const int w = poi.cols;
  std::vector<int> by_class[3];
  const bool ordered = !uniform && !classes.empty();
  for (int v = 0; v < poi.rows; ++v) {
    const auto* m = poi.ptr<uint8_t>(v);
    const uint8_t* c = ordered ? classes.ptr<uint8_t>(v) : nullptr;
    for (int u = 0; u < w; ++u)
      if (m[u]) by_class[c ? std::min<int>(c[u], 2) : 0].push_back(v * w + u);
  }
  Rng rng(rng_seed);
  std::vector<int> darts;
  darts.reserve(by_class[0].size() + by_class[1].size() + by_class[2].size());
  for (int cls : {2, 1, 0}) {  // corners first, then sharp, then smooth
    shuffle(by_class[cls], rng);
    darts.insert(darts.end(), by_class[cls].begin(), by_class[cls].end());
  }
  return darts;
}

namespace {

// Element p = v * cols + u of a matrix: without a division when it is continuous.
template <class T>
const T& at_pixel(const cv::Mat& m, int p) {
  return m.isContinuous() ? m.ptr<T>(0)[p] : m.at<T>(p / m.cols, p % m.cols);
}

// The factor of eq. (3) per pixel, from the surface's classes and tensors.
cv::Mat relative_radius(const Surface& s, const SamplerOptions& o) {
  const cv::Mat eigen =
      o.uniform || s.classes.empty() || s.invariants.empty() ? cv::Mat() : eigenvalue_map(s.invariants);
  return relative_radius(s.poi, s.classes, eigen, o.radius, o.uniform);
}

void sample_naive2d(const Surface& surface, const SamplerOptions& options, uint64_t seed, const CancelToken* cancel,
                    SampleCloud& cloud) {
  const int w = surface.poi.cols;
  const std::vector<int> darts = dart_order(surface.poi, surface.classes, options.uniform, seed);
  const cv::Mat rel = relative_radius(surface, options);
  const std::vector<float> f(rel.begin<float>(), rel.end<float>());
  bool adaptive = false;
  for (int p : darts) adaptive |= f[static_cast<size_t>(p)] != 1.0f;

  const Naive2dResult r = naive2d_sample(darts, w, surface.poi.rows, options.budget, adaptive ? &f : nullptr, cancel);
  cloud.flags.cancelled = r.cancelled;
  cloud.samples.reserve(r.pixels.size());
  for (const int p : r.pixels) {
    const int u = p % w, v = p / w;
    const float z = surface.points.at<cv::Vec3f>(v, u)[2];
    // The pixel radius's footprint on the surface, seen frontally.
    const auto radius_m = static_cast<float>(r.scale_px * f[static_cast<size_t>(p)] * z / surface.focal_px);
    cloud.samples.push_back(make_sample(surface, u, v, radius_m));
  }
}

void sample_paper(const Surface& surface, const SamplerOptions& options, uint64_t seed, const CancelToken* cancel,
                  SampleCloud& cloud) {
  const int w = surface.poi.cols;
  const std::vector<int> darts = dart_order(surface.poi, surface.classes, options.uniform, seed);
  const cv::Mat rel = relative_radius(surface, options);
  const std::vector<float> f(rel.begin<float>(), rel.end<float>());

  const double s_r = options.radius.spatial_resolution > 0 ? options.radius.spatial_resolution
                                                           : surface.graph.median_horizontal_edge();
  const double r_base = base_radius(darts.size(), options.budget, s_r);
  std::vector<float> radius(f.size());
  for (size_t i = 0; i < f.size(); ++i) radius[i] = static_cast<float>(r_base * f[i]);
  const PaperResult r = paper_sample(surface.graph, darts, radius, options.budget, cancel);
  cloud.flags.cancelled = r.cancelled;
  cloud.flags.no_dart_fits = r.exhausted;
  for (const int p : r.pixels)
    cloud.samples.push_back(make_sample(surface, p % w, p / w, radius[static_cast<size_t>(p)]));
}

void sample_fast(const Surface& surface, const SamplerOptions& options, uint64_t seed, const CancelToken* cancel,
                 SampleCloud& cloud) {
  const int w = surface.poi.cols;

  const auto t0 = std::chrono::steady_clock::now();
  auto ms = [&t0] { return std::chrono::duration<double, std::milli>(std::chrono::steady_clock::now() - t0).count(); };
  const int k = options.level > 0 ? options.level : fast_level(cloud.eligible_pixels, options.budget);
  const SamplingGraph g(surface, k);
  const double t_graph = ms();
  // Darts: the graph's nodes in feature order, by their representatives' classes.
  std::vector<int> by_class[3];
  const bool ordered = !options.uniform && !surface.classes.empty();
  for (int node = 0; node < static_cast<int>(g.size()); ++node) {
    const int p = g.pixel(node);
    by_class[ordered ? std::min<int>(at_pixel<uint8_t>(surface.classes, p), 2) : 0].push_back(node);
  }
  Rng rng(seed);
  std::vector<int> nodes;
  nodes.reserve(g.size());
  for (int cls : {2, 1, 0}) {
    shuffle(by_class[cls], rng);
    nodes.insert(nodes.end(), by_class[cls].begin(), by_class[cls].end());
  }
  // Eq. (3) at the nodes: their tensors' eigenvalues, solved together.
  std::vector<float> fn(g.size(), 1.0f);
  std::vector<uint8_t> smooth(g.size(), 1);
  if (ordered) {
    const bool adaptive = !surface.invariants.empty();
    TensorBatch eig;
    for (size_t node = 0; adaptive && node < g.size(); ++node)
      eig.add(static_cast<int>(node), at_pixel<cv::Vec3f>(surface.invariants, g.pixel(static_cast<int>(node))).val);
    eig.solve();
    for (size_t node = 0; node < g.size(); ++node) {
      const auto cls = static_cast<PixelClass>(at_pixel<uint8_t>(surface.classes, g.pixel(static_cast<int>(node))));
      if (adaptive) fn[node] = relative_radius(cls, eig.l2[node], eig.l3[node], options.radius);
      smooth[node] = cls == PixelClass::Smooth;
    }
  }
  const double t_prep = ms();
  const FastResult r = fast_sample(surface, g, nodes, fn, smooth, options.budget, options.progressive, cancel);
  spdlog::debug(
      "fast: level {}, {} nodes ({} blocks), graph {:.1f} ms, darts {:.1f} ms, sample {:.1f} ms (pass {:.1f}, check "
      "{:.1f}, eliminate {:.1f}; {} passes, {} thrown, {} pairs checked, {} conflicts)",
      k, g.size(), g.simple_blocks(), t_graph, t_prep - t_graph, ms() - t_prep, r.pass_ms, r.check_ms, r.eliminate_ms,
      r.passes, r.thrown, r.suspicious, r.conflicts);
  cloud.flags.cancelled = r.cancelled;
  cloud.samples.reserve(r.nodes.size());
  for (const int node : r.nodes) {
    const int p = g.pixel(node);
    cloud.samples.push_back(
        make_sample(surface, p % w, p / w, static_cast<float>(r.scale * fn[static_cast<size_t>(node)])));
  }
}

}  // namespace

SampleCloud sample_surface(const Surface& surface, const SamplerOptions& options, uint64_t seed,
                           const CancelToken* cancel) {
  CV_CheckTypeEQ(surface.poi.type(), CV_8UC1, "surface POI mask");
  CV_CheckTypeEQ(surface.points.type(), CV_32FC3, "surface points");
  SampleCloud cloud;
  cloud.budget = options.budget;
  cloud.mode = std::string(to_string(options.mode));
  cloud.uniform = options.uniform;
  cloud.seed = seed;
  const auto eligible = static_cast<size_t>(cv::countNonZero(surface.poi));
  cloud.poi_pixels = eligible;
  cloud.eligible_pixels = eligible;
  cloud.flags.empty_surface = eligible == 0;
  cloud.flags.budget_clamped = options.budget > eligible;
  if (eligible == 0) return cloud;
  switch (options.mode) {
    case SamplerMode::Naive2d: sample_naive2d(surface, options, seed, cancel, cloud); break;
    case SamplerMode::Paper: sample_paper(surface, options, seed, cancel, cloud); break;
    case SamplerMode::Fast: sample_fast(surface, options, seed, cancel, cloud); break;
  }
  cloud.flags.below_budget = cloud.samples.size() < std::min<uint64_t>(options.budget, cloud.eligible_pixels);
  return cloud;
}

}  // namespace stipple::pipeline
