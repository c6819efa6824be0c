#include "pipeline/poi_graph.hpp"

#include <algorithm>
#include <cmath>
#include <limits>
#include <opencv2/core.hpp>

#include "pipeline/simd.hpp"

namespace stipple::pipeline {

namespace {

// One row's edges in direction `dir`, from pixel i (mask m0, disparity d0) to its
// neighbour (m1, d1): joined (length 0 until measured) when both are POI pixels whose
// disparities differ by at most `cut`, else absent (-1). Returns the cut ones. As
// selects so that the loop vectorises (simd.hpp).
STIPPLE_AVX2_CLONE size_t join_row(size_t n, size_t dir, float cut, const uint8_t* __restrict m0,
                                   const uint8_t* __restrict m1, const float* __restrict d0, const float* __restrict d1,
                                   std::array<float, 4>* __restrict len) {
  size_t cuts = 0;
  for (size_t i = 0; i < n; ++i) {
    const bool both = (m0[i] != 0) & (m1[i] != 0);
    const bool near = std::abs(d0[i] - d1[i]) <= cut;
    len[i][dir] = (both & near) ? 0.0f : -1.0f;
    cuts += both & !near;
  }
  return cuts;
}

// The lengths of one row's edges in direction `dir` (du, dstep = dv * width): from p0[i]
// to p1[i]; cut or absent edges (negative) stay so, a joined edge to a pixel that left
// the POI becomes absent. As selects so that the loop vectorises (simd.hpp).
STIPPLE_AVX2_CLONE void measure_row(size_t n, size_t dir, int du, int dstep, const float* __restrict p0,
                                    const float* __restrict p1, const uint8_t* __restrict poi,
                                    std::array<float, 4>* __restrict len) {
  const int step = dstep + du;
  for (size_t i = 0; i < n; ++i) {
    const float l = len[i][dir];
    const float e0 = p1[3 * i] - p0[3 * i], e1 = p1[3 * i + 1] - p0[3 * i + 1], e2 = p1[3 * i + 2] - p0[3 * i + 2];
    float dd = e0 * e0;  // in cv::Vec3f::dot's order: the same value
    dd += e1 * e1;
    dd += e2 * e2;
    const bool both = (poi[i] != 0) & (poi[static_cast<ptrdiff_t>(i) + step] != 0);
    const float measured = both ? std::sqrt(dd) : -1.0f;
    len[i][dir] = l < 0 ? l : measured;
  }
}

// The interior of a row that has one below (1 <= u < w - 1: every direction stays in
// the image): join_row's and link_bits' work for all four directions in one loop, so
// that a pixel's four lengths and its bits are written together. Row v: m0, d0; row
// v + 1: m1, d1; all from u = 0.
STIPPLE_AVX2_CLONE size_t join_interior(size_t w, float cut, const uint8_t* __restrict m0, const uint8_t* __restrict m1,
                                        const float* __restrict d0, const float* __restrict d1,
                                        std::array<float, 4>* __restrict len, uint8_t* __restrict links) {
  size_t cuts = 0;
  for (size_t i = 1; i + 1 < w; ++i) {
    const bool in = m0[i] != 0;
    const float d = d0[i];
    int bits = 0;
    const auto join = [&](int dir, uint8_t mq, float dq) {
      const bool both = in & (mq != 0);
      const bool near = std::abs(d - dq) <= cut;
      len[i][static_cast<size_t>(dir)] = (both & near) ? 0.0f : -1.0f;
      cuts += both & !near;
      bits |= int{both & near} << dir;
    };
    join(0, m0[i + 1], d0[i + 1]);
    join(1, m1[i - 1], d1[i - 1]);
    join(2, m1[i], d1[i]);
    join(3, m1[i + 1], d1[i + 1]);
    links[i] = static_cast<uint8_t>(bits);
  }
  return cuts;
}

// measure_row's and link_bits' work for the interior of a row that has one below, all
// four directions in one loop (as join_interior). Points p0 (row v), p1 (row v + 1) and
// masks from u = 0.
STIPPLE_AVX2_CLONE void measure_interior(size_t w, const float* __restrict p0, const float* __restrict p1,
                                         const uint8_t* __restrict m0, const uint8_t* __restrict m1,
                                         std::array<float, 4>* __restrict len, uint8_t* __restrict links) {
  for (size_t i = 1; i + 1 < w; ++i) {
    const float x = p0[3 * i], y = p0[3 * i + 1], z = p0[3 * i + 2];
    const bool in = m0[i] != 0;
    int bits = 0;
    const auto measure = [&](int dir, const float* q, uint8_t mq) {
      const float l = len[i][static_cast<size_t>(dir)];
      const float e0 = q[0] - x, e1 = q[1] - y, e2 = q[2] - z;
      float dd = e0 * e0;  // as measure_row: the same value
      dd += e1 * e1;
      dd += e2 * e2;
      const bool both = in & (mq != 0);
      const float measured = both ? std::sqrt(dd) : -1.0f;
      const float out = l < 0 ? l : measured;
      len[i][static_cast<size_t>(dir)] = out;
      bits |= int{out >= 0} << dir;
    };
    measure(0, p0 + 3 * (i + 1), m0[i + 1]);
    measure(1, p1 + 3 * (i - 1), m1[i - 1]);
    measure(2, p1 + 3 * i, m1[i]);
    measure(3, p1 + 3 * (i + 1), m1[i + 1]);
    links[i] = static_cast<uint8_t>(bits);
  }
}

// Bit dir of links[i]: whether len[i][dir] is an edge (vectorised, simd.hpp).
STIPPLE_AVX2_CLONE void link_bits(size_t n, const std::array<float, 4>* __restrict len, uint8_t* __restrict links) {
  for (size_t i = 0; i < n; ++i)
    links[i] = static_cast<uint8_t>(int{len[i][0] >= 0} | int{len[i][1] >= 0} << 1 | int{len[i][2] >= 0} << 2 |
                                    int{len[i][3] >= 0} << 3);
}

// A row's pixels whose point is not finite leave the POI (vectorised, simd.hpp).
STIPPLE_AVX2_CLONE void keep_finite(size_t n, const float* __restrict p, uint8_t* __restrict poi) {
  constexpr float kMax = std::numeric_limits<float>::max();
  for (size_t i = 0; i < n; ++i) {
    const int finite =
        int{std::abs(p[3 * i]) <= kMax} & int{std::abs(p[3 * i + 1]) <= kMax} & int{std::abs(p[3 * i + 2]) <= kMax};
    poi[i] = finite ? poi[i] : uint8_t{0};
  }
}

// Row by row, all directions (one pass through memory): the interior of every row that
// has one below in one loop, interior(v); the first and last column, and the last row,
// one direction at a time, columns(v, ua, ub) for pixels [ua, ub).
template <class Columns, class Interior>
void by_rows(int w, int h, Columns&& columns, Interior&& interior) {
  for (int v = 0; v < h; ++v) {
    if (v + 1 == h || w < 3) {
      columns(v, 0, w);
      continue;
    }
    columns(v, 0, 1);
    interior(v);
    columns(v, w - 1, w);
  }
}

}  // namespace

PoiGraph::PoiGraph(const cv::Mat& poi, const cv::Mat& disparity, const PoiGraphOptions& o)
    : w_(poi.cols), h_(poi.rows), options_(o) {
  CV_CheckTypeEQ(poi.type(), CV_8UC1, "POI mask");
  CV_CheckTypeEQ(disparity.type(), CV_32FC1, "disparity px");
  CV_Assert(poi.size() == disparity.size());
  const size_t n = static_cast<size_t>(w_) * static_cast<size_t>(h_);
  poi_.resize(n);
  for (int v = 0; v < h_; ++v) {
    const auto* m = poi.ptr<uint8_t>(v);
    for (int u = 0; u < w_; ++u) poi_[static_cast<size_t>(v * w_ + u)] = m[u] ? 1 : 0;
  }
  const auto cut = static_cast<float>(o.cut_disparity);
  len_.resize(n);
  links_.resize(n);
  // Pixels [ua, ub) of row v, one direction at a time.
  const auto join_columns = [&](int v, int ua, int ub) {
    const auto row = static_cast<size_t>(v * w_);
    for (size_t dir = 0; dir < 4; ++dir) {
      const int du = kDu[dir], dv = kDv[dir];
      // No forward edge leaves the image: the last row (down) and the first or last
      // column (diagonals, right) have none.
      const int u0 = std::max({ua, 0, -du}), u1 = v + dv < h_ ? std::min({ub, w_, w_ - du}) : u0;
      for (int u = ua; u < std::min(u0, ub); ++u) len_[row + static_cast<size_t>(u)][dir] = -1.0f;
      for (int u = std::max({ua, u0, u1}); u < ub; ++u) len_[row + static_cast<size_t>(u)][dir] = -1.0f;
      if (u1 <= u0) continue;
      cut_ +=
          join_row(static_cast<size_t>(u1 - u0), dir, cut, poi.ptr<uint8_t>(v) + u0, poi.ptr<uint8_t>(v + dv) + u0 + du,
                   disparity.ptr<float>(v) + u0, disparity.ptr<float>(v + dv) + u0 + du, len_.data() + row + u0);
    }
    link_bits(static_cast<size_t>(ub - ua), len_.data() + row + ua, links_.data() + row + ua);
  };
  by_rows(w_, h_, join_columns, [&](int v) {
    const auto row = static_cast<size_t>(v * w_);
    cut_ += join_interior(static_cast<size_t>(w_), cut, poi.ptr<uint8_t>(v), poi.ptr<uint8_t>(v + 1),
                          disparity.ptr<float>(v), disparity.ptr<float>(v + 1), len_.data() + row, links_.data() + row);
  });
}

PoiGraph::PoiGraph(const cv::Mat& poi, const std::array<std::vector<float>, 4>& length, const PoiGraphOptions& o)
    : w_(poi.cols), h_(poi.rows), options_(o) {
  CV_CheckTypeEQ(poi.type(), CV_8UC1, "POI mask");
  const size_t n = static_cast<size_t>(w_) * static_cast<size_t>(h_);
  poi_.resize(n);
  for (int v = 0; v < h_; ++v)
    for (int u = 0; u < w_; ++u) poi_[static_cast<size_t>(v * w_ + u)] = poi.at<uint8_t>(v, u) ? 1 : 0;
  for (const auto& l : length) CV_CheckEQ(l.size(), n, "one length per node");
  len_.resize(n);
  for (size_t dir = 0; dir < 4; ++dir)
    for (int v = 0; v < h_; ++v)
      for (int u = 0; u < w_; ++u) {
        const auto p = static_cast<size_t>(v * w_ + u);
        const bool inside = u + kDu[dir] >= 0 && u + kDu[dir] < w_ && v + kDv[dir] < h_;
        len_[p][dir] = inside ? length[dir][p] : -1.0f;
      }
  links_.resize(n);
  link_bits(n, len_.data(), links_.data());
}

void PoiGraph::measure(const cv::Mat& points) {
  CV_CheckTypeEQ(points.type(), CV_32FC3, "points m");
  CV_CheckEQ(points.cols, w_, "");
  CV_CheckEQ(points.rows, h_, "");
  for (int v = 0; v < h_; ++v)
    keep_finite(static_cast<size_t>(w_), points.ptr<float>(v), poi_.data() + static_cast<size_t>(v * w_));
  // Pixels [ua, ub) of row v, one direction at a time.
  const auto measure_columns = [&](int v, int ua, int ub) {
    const auto row = static_cast<size_t>(v * w_);
    for (size_t dir = 0; dir < 4; ++dir) {
      const int du = kDu[dir], dv = kDv[dir];
      if (v + dv >= h_) continue;
      const int u0 = std::max({ua, 0, -du}), u1 = std::min({ub, w_, w_ - du});
      if (u1 <= u0) continue;
      measure_row(static_cast<size_t>(u1 - u0), dir, du, w_ * dv, points.ptr<float>(v) + 3 * u0,
                  points.ptr<float>(v + dv) + 3 * (u0 + du), poi_.data() + row + u0, len_.data() + row + u0);
    }
    link_bits(static_cast<size_t>(ub - ua), len_.data() + row + ua, links_.data() + row + ua);
  };
  by_rows(w_, h_, measure_columns, [&](int v) {
    const auto row = static_cast<size_t>(v * w_);
    measure_interior(static_cast<size_t>(w_), points.ptr<float>(v), points.ptr<float>(v + 1), poi_.data() + row,
                     poi_.data() + row + static_cast<size_t>(w_), len_.data() + row, links_.data() + row);
  });
}

double PoiGraph::median_horizontal_edge() const {
  std::vector<float> l;
  l.reserve(len_.size() / 2);
  for (const auto& x : len_)
    if (x[0] > 0) l.push_back(x[0]);
  if (l.empty()) return 0;
  std::nth_element(l.begin(), l.begin() + static_cast<long>(l.size() / 2), l.end());
  return l[l.size() / 2];
}

GeodesicSearch::GeodesicSearch(const PoiGraph& graph)
    : g_(graph),
      dist_(std::make_unique_for_overwrite<float[]>(static_cast<size_t>(graph.width()) *
                                                    static_cast<size_t>(graph.height()))),
      stamp_(static_cast<size_t>(graph.width()) * static_cast<size_t>(graph.height()), 0) {}

bool GeodesicSearch::within(int source, int target, float limit, const cv::Mat& points) {
  const auto* pts = points.ptr<cv::Vec3f>(0);
  const cv::Vec3f goal = pts[target];
  auto h = [&](int node) {
    const cv::Vec3f d = pts[node] - goal;
    return std::sqrt(d.dot(d));
  };
  ++now_;
  heap_.clear();
  auto relax = [&](int node, float d) {
    const auto n = static_cast<size_t>(node);
    if (stamp_[n] == now_ && dist_[n] <= d) return;
    const float key = d + h(node);
    if (key >= limit) return;
    stamp_[n] = now_;
    dist_[n] = d;
    heap_.push_back({key, node});
    std::push_heap(heap_.begin(), heap_.end(), std::greater<>{});
  };
  relax(source, 0.0f);
  while (!heap_.empty()) {
    std::pop_heap(heap_.begin(), heap_.end(), std::greater<>{});
    const Item it = heap_.back();
    heap_.pop_back();
    const float d = dist_[static_cast<size_t>(it.node)];
    if (it.d > d + h(it.node) + 1e-7f) continue;  // stale entry
    if (it.node == target) return true;
    g_.for_each_neighbour(it.node, [&](int q, float l) { relax(q, d + l); });
  }
  return false;
}

}  // namespace stipple::pipeline
