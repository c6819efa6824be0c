#pragma once
// Stage 4: sampling (paper: "Sampling"). One entry point over every sampler mode.
//
// "Exactly N" means min(N, eligible POI pixels); fewer is flagged. Every mode is
// deterministic for a given seed.
#include <cstdint>
#include <optional>
#include <string>
#include <string_view>
#include <vector>

#include "common/types/sample_cloud.hpp"
#include "pipeline/cancel.hpp"
#include "pipeline/radius.hpp"
#include "pipeline/surface.hpp"

namespace stipple::pipeline {

enum class SamplerMode {
  Naive2d,  // the paper's naive baseline: image-plane distances, exactly N
  Paper,    // the paper's dart throwing with geodesic disks; stops at N or when no dart fits
  Fast,     // the default: the paper's metric, order and relative radii, exactly N
};

std::string_view to_string(SamplerMode m);
std::optional<SamplerMode> sampler_mode_from_string(std::string_view s);

struct SamplerOptions {
  SamplerMode mode = SamplerMode::Fast;
  uint64_t budget = 2000;  // N, samples per capture
  uint64_t seed = 1;       // capture k samples with mix_seed(seed, k)
  bool uniform = false;    // no feature priority, eq. (2) everywhere
  RadiusOptions radius;
  bool progressive = false;  // fast: order the output so that every prefix is well spread
  int level = 0;             // fast: block size of the multi-resolution graph (0: chosen from N, see fast_level)
};

// fast: the block size used for a budget over a POI of `poi_pixels`: 3 when the
// expected sample spacing spans two blocks or more, else 1 (full resolution).
int fast_level(size_t poi_pixels, uint64_t budget);

// Darts in throwing order: corners, then sharp, then smooth pixels, each class shuffled
// with `rng_seed`; with `uniform` (or no classes) all POI pixels shuffled together.
// poi: CV_8UC1; classes: CV_8UC1 PixelClass or empty.
std::vector<int> dart_order(const cv::Mat& poi, const cv::Mat& classes, bool uniform, uint64_t rng_seed);

// Samples `surface` with the per-capture seed `seed` (already mixed).
SampleCloud sample_surface(const Surface& surface, const SamplerOptions& options, uint64_t seed,
                           const CancelToken* cancel = nullptr);

// Fills a record from the surface at pixel (u, v). radius_m in metres.
Sample make_sample(const Surface& surface, int u, int v, float radius_m);

}  // namespace stipple::pipeline
