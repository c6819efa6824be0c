#include "pipeline/sampler.hpp"

#include <cmath>
#include <opencv2/core.hpp>

#include "pipeline/naive2d.hpp"
#include "pipeline/random.hpp"

namespace stipple::pipeline {

std::string_view to_string(SamplerMode m) {
  switch (m) {
    case SamplerMode::Naive2d: return "naive2d";
  }
  return "naive2d";
}

std::optional<SamplerMode> sampler_mode_from_string(std::string_view s) {
  if (s == "naive2d") return SamplerMode::Naive2d;
  return std::nullopt;
}

Sample make_sample(const Surface& s, int u, int v, float radius_m) {
  const cv::Vec3f p = s.points.at<cv::Vec3f>(v, u);
  const cv::Vec3f n = s.normals.empty() ? cv::Vec3f(0, 0, 0) : s.normals.at<cv::Vec3f>(v, u);
  const uint8_t cls = s.classes.empty() ? static_cast<uint8_t>(PixelClass::Smooth) : s.classes.at<uint8_t>(v, u);
  return Sample{p[0], p[1], p[2], n[0], n[1], n[2], radius_m, static_cast<float>(u), static_cast<float>(v), cls};
}

SampleCloud sample_surface(const Surface& surface, const SamplerOptions& options, uint64_t seed,
                           const CancelToken* cancel) {
  CV_CheckTypeEQ(surface.poi.type(), CV_8UC1, "surface POI mask");
  CV_CheckTypeEQ(surface.points.type(), CV_32FC3, "surface points");
  SampleCloud cloud;
  cloud.budget = options.budget;
  cloud.mode = std::string(to_string(options.mode));
  cloud.uniform = options.uniform;
  cloud.seed = seed;

  std::vector<int> darts;
  darts.reserve(static_cast<size_t>(cv::countNonZero(surface.poi)));
  const int w = surface.poi.cols;
  for (int v = 0; v < surface.poi.rows; ++v) {
    const auto* m = surface.poi.ptr<uint8_t>(v);
    for (int u = 0; u < w; ++u)
      if (m[u]) darts.push_back(v * w + u);
  }
  cloud.poi_pixels = darts.size();
  cloud.eligible_pixels = darts.size();
  cloud.flags.empty_surface = darts.empty();
  cloud.flags.budget_clamped = options.budget > darts.size();
  if (darts.empty()) return cloud;

  Rng rng(seed);
  shuffle(darts, rng);
  const Naive2dResult r = naive2d_sample(darts, w, surface.poi.rows, options.budget, cancel);
  cloud.flags.cancelled = r.cancelled;
  cloud.samples.reserve(r.pixels.size());
  for (const int p : r.pixels) {
    const int u = p % w, v = p / w;
    const float z = surface.points.at<cv::Vec3f>(v, u)[2];
    // The pixel radius's footprint on the surface, seen frontally.
    const auto radius_m = static_cast<float>(r.radius_px * z / surface.focal_px);
    cloud.samples.push_back(make_sample(surface, u, v, radius_m));
  }
  cloud.flags.below_budget = cloud.samples.size() < std::min<uint64_t>(options.budget, cloud.eligible_pixels);
  return cloud;
}

}  // namespace stipple::pipeline
