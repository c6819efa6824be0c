#pragma once
// The `naive2d` sampler: the paper's naive 2D baseline ("Analysis of the sampling
// quality"). Dart throwing over the POI pixels in a seeded random order, with
// distances measured in the image plane (pixels), and one radius solved so that
// exactly N samples are returned: the largest radius r (found by bisection) whose
// dart-throwing pass still accepts N darts; the first N accepted are returned. Samples
// are then at least 2r pixels apart.
#include <cstdint>
#include <vector>

#include "common/types/sample_cloud.hpp"
#include "pipeline/cancel.hpp"
#include "pipeline/surface.hpp"

namespace stipple::pipeline {

struct Naive2dResult {
  std::vector<int> pixels;  // accepted pixel indices (v * width + u), in acceptance order
  double radius_px = 0;     // r: half the guaranteed minimum distance
  int passes = 0;           // dart-throwing passes of the bisection
  bool cancelled = false;
};

// darts: POI pixel indices in throwing order. Returns min(n, darts.size()) pixels.
Naive2dResult naive2d_sample(const std::vector<int>& darts, int width, int height, uint64_t n,
                             const CancelToken* cancel = nullptr);

}  // namespace stipple::pipeline
