#pragma once
// The `fast` sampler (the default): the paper's metric (geodesics on the POI graph,
// discontinuities cut), feature order (corners, sharp, smooth) and relative radii
// f of eq. (3), with one global scale s solved so that exactly N samples are returned
// (min(N, eligible pixels)). Why this algorithm: pipeline/README.md, "fast".
//
// 1. One dart-throwing pass, darts in feature order, at a scale a little below the one
//    predicted to fit N (so that it fits about 1.15 N). Conflicts are exact, with no
//    search per dart: the pass keeps the additively weighted geodesic field
//    G(x) = min over samples q of d(x, q) - s f_q, and a dart p conflicts iff
//    G(p) < s f_p. Each accepted sample updates G by one Dijkstra limited to
//    G < s f_max. After the pass, the samples whose regions of G touch are neighbours
//    (Voronoi neighbours, additively weighted), each pair with the shortest path
//    across their common boundary.
// 2. The multi-resolution graph's geodesics are approximate, so pairs that may be too
//    close are checked on the full-resolution graph: every pair closer in 3D than
//    s (f_a + f_b) (the geodesic is never shorter than the straight line) gets a
//    Dijkstra bounded by that distance, and the later of a conflicting pair goes.
// 3. The surplus is eliminated, most crowded smooth samples first (weighted sample
//    elimination, Yuksel 2015, over the recorded neighbour pairs), down to exactly N.
//    If the pass fell short, the scale is corrected and the pass repeated.
// 4. With `progressive`, the N samples are reordered farthest-point first (in 3D, a
//    lower bound of the geodesic), so that every prefix is itself well spread.
#include <cstdint>
#include <vector>

#include "pipeline/cancel.hpp"
#include "pipeline/sampling_graph.hpp"

namespace stipple::pipeline {

struct FastResult {
  std::vector<int> nodes;  // accepted graph nodes, in output order
  double scale = 0;        // s (m): a sample's radius is s * f
  int passes = 0;
  size_t thrown = 0;      // samples the last pass accepted before elimination
  size_t suspicious = 0;  // pairs checked on the full-resolution graph
  size_t conflicts = 0;   // of which closer than s (f_a + f_b) there
  double pass_ms = 0, check_ms = 0, eliminate_ms = 0;
  bool cancelled = false;
};

// surface: its points and full-resolution graph; graph: the multi-resolution graph over
// it; darts: graph nodes in feature order; f: the relative radius per node; smooth: per
// node, whether it may be eliminated first.
FastResult fast_sample(const Surface& surface, const SamplingGraph& graph, const std::vector<int>& darts,
                       const std::vector<float>& f, const std::vector<uint8_t>& smooth, uint64_t n, bool progressive,
                       const CancelToken* cancel = nullptr);

}  // namespace stipple::pipeline
