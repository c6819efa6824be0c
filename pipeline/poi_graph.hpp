#pragma once
// The geodesic graph of the POI (paper: "Sampling", Fig. 8; DESIGN.md reading 6):
// 8-connected POI pixels, each edge as long as the 3D distance between its two
// pixels' points. An edge whose disparity jump exceeds `cut_disparity` is cut: a
// depth discontinuity, which no path, window or normal may cross.
//
// Pixels are indexed p = v * width + u. Edge lengths are stored once per undirected
// edge, for the four "forward" directions, the four of a pixel together (searches
// touch all of them at once); the four backward ones read the neighbour's entry.
#include <array>
#include <cstdint>
#include <memory>
#include <opencv2/core/mat.hpp>
#include <vector>

namespace stipple::pipeline {

struct PoiGraphOptions {
  double cut_disparity = 2.0;  // px: an 8-neighbour disparity jump above this is a depth discontinuity
};

class PoiGraph {
 public:
  // Forward directions: right (1,0), down-left (-1,1), down (0,1), down-right (1,1).
  static constexpr std::array<int, 4> kDu = {1, -1, 0, 1};
  static constexpr std::array<int, 4> kDv = {0, 1, 1, 1};

  PoiGraph() = default;
  // The graph's edges and cuts. poi: CV_8UC1; disparity: CV_32FC1 px. Every joined
  // edge has length 0 until measure().
  PoiGraph(const cv::Mat& poi, const cv::Mat& disparity, const PoiGraphOptions& options);
  // A graph with the given edges: length[dir][p] (m) of the forward edge from p, or
  // negative for none (edges that would leave the image are dropped).
  PoiGraph(const cv::Mat& poi, const std::array<std::vector<float>, 4>& length, const PoiGraphOptions& options);
  // Edge lengths from the points (CV_32FC3 m) of the two pixels. A pixel whose point
  // is not finite leaves the graph.
  void measure(const cv::Mat& points);

  int width() const { return w_; }
  int height() const { return h_; }
  bool in_poi(int p) const { return poi_[static_cast<size_t>(p)] != 0; }
  // Length (m) of the forward edge `dir` from p, or a negative value if absent or cut.
  float forward(int p, int dir) const { return len_[static_cast<size_t>(p)][static_cast<size_t>(dir)]; }
  // True when pixels p and its forward neighbour in `dir` are joined (no cut).
  bool joined(int p, int dir) const { return (links_[static_cast<size_t>(p)] >> dir) & 1u; }
  // The same for whole rows: byte p holds bit dir = joined(p, dir); and the POI mask,
  // one byte per pixel (non-zero: in the POI). Row-major, width() bytes a row.
  const uint8_t* links() const { return links_.data(); }
  const uint8_t* poi_bytes() const { return poi_.data(); }

  // Calls f(q, length) for every neighbour q joined to p.
  template <class F>
  void for_each_neighbour(int p, F&& f) const {
    for (size_t dir = 0; dir < 4; ++dir) {
      const int step = kDv[dir] * w_ + kDu[dir];
      const float l = len_[static_cast<size_t>(p)][dir];
      if (l >= 0) f(p + step, l);
      // The backward edge: the neighbour q = p - step owns it. No forward edge leaves
      // the image, so a joined one from q ends at p itself (no column test needed).
      const int q = p - step;
      if (q >= 0) {
        const float lb = len_[static_cast<size_t>(q)][dir];
        if (lb >= 0) f(q, lb);
      }
    }
  }

  // Median length of the horizontal edges: the spatial resolution S_r (m per pixel).
  double median_horizontal_edge() const;
  size_t cut_edges() const { return cut_; }
  const PoiGraphOptions& options() const { return options_; }

 private:
  int w_ = 0, h_ = 0;
  std::vector<uint8_t> poi_;
  std::vector<std::array<float, 4>> len_;  // per pixel, by forward direction
  // Per pixel, bit dir: len_[p][dir] >= 0. The window sums and the sampling graph
  // scan joins over the whole image: a byte a pixel instead of 16.
  std::vector<uint8_t> links_;
  size_t cut_ = 0;
  PoiGraphOptions options_;
};

// Dijkstra on the graph from one source, reusable without clearing (stamps).
class GeodesicSearch {
 public:
  explicit GeodesicSearch(const PoiGraph& graph);
  // Visits nodes in increasing geodesic distance from `source`, calling
  // visit(node, distance) -> bool (false stops the search), up to `limit` metres.
  template <class Visit>
  void run(int source, float limit, Visit&& visit);
  // Distance of `node` in the last search (infinity if not reached).
  float distance(int node) const;
  // Whether `target` is joined to `source` by a path shorter than `limit` (m): A* with
  // the straight-line distance to the target as the heuristic (edges are 3D chords, so
  // it never overestimates), which explores about an ellipse around the two rather
  // than a disk. points: CV_32FC3, the graph's points.
  bool within(int source, int target, float limit, const cv::Mat& points);

 private:
  struct Item {
    float d;
    int node;
    bool operator>(const Item& o) const { return d > o.d; }
  };
  const PoiGraph& g_;
  std::unique_ptr<float[]> dist_;  // meaningful where stamp_ is now_: never cleared
  std::vector<uint32_t> stamp_;
  uint32_t now_ = 0;
  std::vector<Item> heap_;
};

}  // namespace stipple::pipeline

#include "pipeline/poi_graph_inl.hpp"
