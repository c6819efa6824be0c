#pragma once
// The `naive2d` sampler: the paper's naive 2D baseline ("Analysis of the sampling
// quality"). Dart throwing over the POI pixels in the given order (feature order:
// corners, sharp, smooth), with distances measured in the image plane (pixels): darts
// p and q conflict when |p - q| < s (f_p + f_q), f the relative radius of eq. (3) and
// s one global scale. s is solved so that exactly N samples are returned: the largest
// s (by bisection) whose dart-throwing pass still accepts N darts; the first N accepted
// are the samples.
//
// With one radius everywhere (f = 1) pixel distances are square roots of integers, so
// the bisection runs over integer squared distances and is exact.
#include <cstdint>
#include <vector>

#include "pipeline/cancel.hpp"

namespace stipple::pipeline {

struct Naive2dResult {
  std::vector<int> pixels;  // accepted pixel indices (v * width + u), in acceptance order
  double scale_px = 0;      // s: a sample's radius is s * f pixels
  int passes = 0;           // dart-throwing passes of the bisection
  bool cancelled = false;
};

// darts: POI pixel indices in throwing order. relative: per pixel (v * width + u) the
// factor f > 0, or nullptr for f = 1. Returns min(n, darts.size()) pixels.
Naive2dResult naive2d_sample(const std::vector<int>& darts, int width, int height, uint64_t n,
                             const std::vector<float>* relative = nullptr, const CancelToken* cancel = nullptr);

}  // namespace stipple::pipeline
