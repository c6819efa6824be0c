#pragma once
// Stage 4: sampling (paper: "Sampling"). One entry point over every sampler mode.
//
// "Exactly N" means min(N, eligible POI pixels); fewer is flagged. Every mode is
// deterministic for a given seed.
#include <cstdint>
#include <optional>
#include <string>
#include <string_view>

#include "common/types/sample_cloud.hpp"
#include "pipeline/cancel.hpp"
#include "pipeline/surface.hpp"

namespace stipple::pipeline {

enum class SamplerMode {
  Naive2d,  // the paper's naive baseline: image-plane distances, exactly N
};

std::string_view to_string(SamplerMode m);
std::optional<SamplerMode> sampler_mode_from_string(std::string_view s);

struct SamplerOptions {
  SamplerMode mode = SamplerMode::Naive2d;
  uint64_t budget = 2000;  // N, samples per capture
  uint64_t seed = 1;       // capture k samples with mix_seed(seed, k)
  bool uniform = false;    // no feature priority, eq. (2) everywhere
};

// Samples `surface` with the per-capture seed `seed` (already mixed).
SampleCloud sample_surface(const Surface& surface, const SamplerOptions& options, uint64_t seed,
                           const CancelToken* cancel = nullptr);

// Fills a record from the surface at pixel (u, v). radius_m in metres.
Sample make_sample(const Surface& surface, int u, int v, float radius_m);

}  // namespace stipple::pipeline
