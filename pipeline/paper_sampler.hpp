#pragma once
// The `paper` sampler: the paper's dart throwing with geodesic disks ("Sampling";
// DESIGN.md reading 7), literally. Darts are POI pixels in the given order (corners,
// then sharp, then smooth, each shuffled); a dart p is accepted unless an accepted
// sample q lies at geodesic distance d(p, q) < R_p + R_q on the POI graph (Dijkstra
// from p, stopped at the first conflict or at R_p + the largest accepted radius).
// Stops at N samples or when the darts run out ("no dart fits").
//
// One shortcut keeps it honest rather than slow, without changing its output: each
// accepted q marks the pixels within R_q + R_min of it (R_min the smallest radius of
// any dart), where every dart conflicts with q; such darts are rejected without a
// search.
#include <cstdint>
#include <vector>

#include "pipeline/cancel.hpp"
#include "pipeline/poi_graph.hpp"

namespace stipple::pipeline {

struct PaperResult {
  std::vector<int> pixels;  // accepted, in acceptance order
  bool exhausted = false;   // every dart was tried before N were accepted
  bool cancelled = false;
  size_t searches = 0;  // Dijkstra searches run (darts not rejected by the marks)
};

// radius_m: per pixel (index v * width + u), metres, > 0 on every dart.
PaperResult paper_sample(const PoiGraph& graph, const std::vector<int>& darts, const std::vector<float>& radius_m,
                         uint64_t n, const CancelToken* cancel = nullptr);

}  // namespace stipple::pipeline
