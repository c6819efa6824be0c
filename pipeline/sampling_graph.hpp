#pragma once
// The fast sampler's multi-resolution geodesic graph. The image is cut into k x k
// blocks; a block that is simple — its POI pixels joined to each other by uncut edges
// inside the block (small holes allowed) — becomes one node, standing for one
// representative pixel (a corner pixel if it has one, else a sharp one, else the one
// nearest its centre). Every pixel of any other block (a cut or a hole that splits
// it) stays a node of its own. An edge
// joins two nodes wherever a fine edge joins two of their pixels; its length is the
// fine edge's plus, on each side, the 3D distance from the node's representative to
// the pixel it leaves from. So the graph separates only what the fine graph
// separates, is fine where the surface is intricate, and coarse where it is simple.
// k = 1 is the full-resolution graph: its nodes are the POI pixels and its edges are
// read from the surface's graph (no copy).
//
// Its geodesics stay within a few per cent of the full-resolution graph's at the
// distances sampling cares about (tests/pipeline/fast_sampler_test.cpp measures it).
#include <cstdint>
#include <vector>

#include "pipeline/surface.hpp"

namespace stipple::pipeline {

class SamplingGraph {
 public:
  SamplingGraph(const Surface& surface, int k);

  int block_size() const { return k_; }
  size_t size() const { return pixel_.size(); }
  int pixel(int node) const { return pixel_[static_cast<size_t>(node)]; }        // representative (v * W + u)
  float area(int node) const { return area_[static_cast<size_t>(node)]; }        // m^2 of surface it stands for
  int node_of(int pixel) const { return node_of_[static_cast<size_t>(pixel)]; }  // -1 outside the POI
  size_t simple_blocks() const { return simple_; }

  // Calls f(neighbour, length) for every neighbour of `node`. Hot loops call the two
  // below directly, choosing once (a branch per node costs the dart pass 10 %).
  template <class F>
  void for_each_neighbour(int node, F&& f) const {
    if (k_ == 1)
      for_each_fine_neighbour(node, f);
    else
      for_each_block_neighbour(node, f);
  }
  template <class F>
  void for_each_block_neighbour(int node, F&& f) const {  // k > 1
    const auto n = static_cast<size_t>(node);
    for (uint32_t i = offset_[n]; i < offset_[n + 1]; ++i) f(edges_[i].to, edges_[i].len);
  }
  // Starts loading a node's edges (k > 1): a search calls it when it queues the node.
  void prefetch_block_edges(int node) const { __builtin_prefetch(edges_.data() + offset_[static_cast<size_t>(node)]); }
  template <class F>
  void for_each_fine_neighbour(int node, F&& f) const {  // k == 1
    fine_->for_each_neighbour(pixel_[static_cast<size_t>(node)], [&](int q, float l) {
      if (const int m = node_of_[static_cast<size_t>(q)]; m >= 0) f(m, l);
    });
  }

 private:
  int k_;
  const PoiGraph* fine_;
  std::vector<int> pixel_;
  std::vector<float> area_;
  std::vector<int> node_of_;
  std::vector<uint32_t> offset_;
  struct Edge {
    int to;
    float len;
  };
  std::vector<Edge> edges_;  // CSR: one load per neighbour
  size_t simple_ = 0;
};

}  // namespace stipple::pipeline
