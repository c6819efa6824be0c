#include "pipeline/sampling_graph.hpp"

#include <algorithm>
#include <array>
#include <cmath>
#include <memory>
#include <opencv2/core.hpp>

namespace stipple::pipeline {
namespace {

struct Slot {
  int node;
  float len;
};

// A node's edges while they are collected (at most eight).
struct Slots {
  std::array<Slot, 8> slot;
  int n;
  void add(int to, float len) { slot[static_cast<size_t>(n++)] = {to, len}; }
  // Keeps the shortest edge to `to`.
  void keep(int to, float len) {
    for (int i = 0; i < n; ++i)
      if (slot[static_cast<size_t>(i)].node == to) {
        slot[static_cast<size_t>(i)].len = std::min(slot[static_cast<size_t>(i)].len, len);
        return;
      }
    if (n < 8) add(to, len);
  }
  const Slot* begin() const { return slot.data(); }
  const Slot* end() const { return slot.data() + n; }
};

float distance(const cv::Vec3f& a, const cv::Vec3f& b) {
  const cv::Vec3f d = a - b;
  return std::sqrt(d.dot(d));
}

}  // namespace

SamplingGraph::SamplingGraph(const Surface& s, int k) : k_(std::max(1, k)), fine_(&s.graph) {
  const PoiGraph& g = s.graph;
  const int W = g.width(), H = g.height();
  const size_t cells = static_cast<size_t>(W) * static_cast<size_t>(H);
  const auto* pts = s.points.ptr<cv::Vec3f>(0);
  node_of_.assign(cells, -1);
  const bool classified = !s.classes.empty();
  const int bw = k_ > 1 ? W / k_ : 0, bh = k_ > 1 ? H / k_ : 0;
  // A block's pixels (local index l = dv * k + du) ranked by distance from its centre,
  // the first in raster order on ties: the representative is the pixel of the highest
  // class, the best ranked among those. As one key: class * k^2 + (k^2 - 1 - rank).
  const int kk = k_ * k_;
  std::vector<int> rank(static_cast<size_t>(kk));
  {
    std::vector<int> by_distance(rank.size());
    for (int l = 0; l < kk; ++l) by_distance[static_cast<size_t>(l)] = l;
    const auto d2 = [&](int l) {
      const double c = (k_ - 1) / 2.0, du = l % k_ - c, dv = l / k_ - c;
      return du * du + dv * dv;
    };
    std::stable_sort(by_distance.begin(), by_distance.end(), [&](int a, int b) { return d2(a) < d2(b); });
    for (int r = 0; r < kk; ++r) rank[static_cast<size_t>(by_distance[static_cast<size_t>(r)])] = r;
  }
  // Simple blocks first, in raster order; block_node[by * bw + bx] is the node or -1.
  std::vector<int> block_node(static_cast<size_t>(bw) * bh, -1);
  std::vector<int> local(static_cast<size_t>(kk)), parent(local.size());  // union-find of a block's pixels
  std::vector<int> members(static_cast<size_t>(kk));
  std::vector<uint16_t> count;  // per simple block node: its POI pixels (up to 16 x 16)
  for (int by = 0; by < bh; ++by)
    for (int bx = 0; bx < bw; ++bx) {
      const int u0 = bx * k_, v0 = by * k_;
      // One scan: the POI pixels (local index, or -1), whether the block is whole
      // (every pixel, every inner right and down edge), and the representative.
      int m = 0, rep = -1, best = -1;
      bool whole = true;
      for (int dv = 0, l = 0; dv < k_; ++dv) {
        const int v = v0 + dv;
        const uint8_t* cls = classified ? s.classes.ptr<uint8_t>(v) : nullptr;
        for (int du = 0; du < k_; ++du, ++l) {
          const int u = u0 + du, p = v * W + u;
          if (!g.in_poi(p)) {
            local[static_cast<size_t>(l)] = -1;
            whole = false;
            continue;
          }
          local[static_cast<size_t>(l)] = m;
          members[static_cast<size_t>(m++)] = p;
          whole = whole && (du + 1 == k_ || g.joined(p, 0)) && (dv + 1 == k_ || g.joined(p, 2));
          const int key = (cls ? cls[u] : 0) * kk + (kk - 1 - rank[static_cast<size_t>(l)]);
          if (key > best) best = key, rep = p;
        }
      }
      if (m == 0) continue;
      // Simple: the POI pixels joined to each other inside the block. A block with
      // holes or inner cuts is checked with a union-find over its pixels.
      if (!whole) {
        auto root = [&](int i) {
          while (parent[static_cast<size_t>(i)] != i) i = parent[static_cast<size_t>(i)];
          return i;
        };
        for (int i = 0; i < m; ++i) parent[static_cast<size_t>(i)] = i;
        int groups = m;
        for (int i = 0; i < m; ++i) {
          const int pi = members[static_cast<size_t>(i)];
          const int lu = pi % W - u0, lv = pi / W - v0;
          for (size_t dir = 0; dir < 4; ++dir) {
            const int nu = lu + PoiGraph::kDu[dir], nv = lv + PoiGraph::kDv[dir];
            if (nu < 0 || nu >= k_ || nv >= k_ || !g.joined(pi, static_cast<int>(dir))) continue;
            const int a = root(i), b = root(local[static_cast<size_t>(nv * k_ + nu)]);
            if (a != b) parent[static_cast<size_t>(a)] = b, --groups;
          }
        }
        if (groups != 1) continue;
      }
      const int node = static_cast<int>(pixel_.size());
      block_node[static_cast<size_t>(by * bw + bx)] = node;
      pixel_.push_back(rep);
      count.push_back(static_cast<uint16_t>(m));
      for (int i = 0; i < m; ++i) node_of_[static_cast<size_t>(members[static_cast<size_t>(i)])] = node;
    }
  simple_ = pixel_.size();
  // Then every other POI pixel, in raster order: those of the blocks that are not
  // simple, and of the margins right of and below the last whole blocks.
  const auto add_pixels = [&](int v, int u0, int u1) {
    for (int p = v * W + u0; p < v * W + u1; ++p)
      if (g.in_poi(p) && node_of_[static_cast<size_t>(p)] < 0) {
        node_of_[static_cast<size_t>(p)] = static_cast<int>(pixel_.size());
        pixel_.push_back(p);
      }
  };
  for (int v = 0; v < H; ++v) {
    if (v >= bh * k_) {
      add_pixels(v, 0, W);
      continue;
    }
    const int* row_nodes = block_node.data() + static_cast<size_t>(v / k_) * bw;
    for (int bx = 0; bx < bw; ++bx)
      if (row_nodes[bx] < 0) add_pixels(v, bx * k_, (bx + 1) * k_);
    add_pixels(v, bw * k_, W);
  }
  const size_t n = pixel_.size();
  // Area a node stands for: its pixels times the area of its representative's pixel
  // (the parallelogram of its right and down edges; a frontal pixel's where those are
  // missing). Only the scale prediction uses it.
  area_.resize(n);
  for (size_t node = 0; node < n; ++node) {
    const int p = pixel_[node];
    const cv::Vec3f o = pts[p];
    float a = o[2] * o[2] / static_cast<float>(s.focal_px * s.focal_px);
    if (g.joined(p, 0) && g.joined(p, 2)) {
      const cv::Vec3f c = (pts[p + 1] - o).cross(pts[p + W] - o);
      a = std::sqrt(c.dot(c));
    }
    area_[node] = a * static_cast<float>(node < simple_ ? count[node] : 1);
  }
  if (k_ == 1) return;  // edges: the surface's graph's

  // Edges. Between two neighbouring simple blocks (joined across their border): the
  // chord between their representatives — both blocks are surface joined inside (small
  // holes at most), so the chord is about the short path through them (and never longer than the fine one:
  // the full-resolution check guards the other side). In one of eight slots. An edge
  // with a pixel node on one end lives in that pixel's list (at most eight
  // neighbours), its length the fine edge's plus the chord from the block's
  // representative to the pixel the edge enters it by.
  // Not value-initialised (2 MB a capture): only the counts are.
  const auto slots = std::make_unique_for_overwrite<Slots[]>(n);
  for (size_t a = 0; a < n; ++a) slots[a].n = 0;
  constexpr int kBu[4] = {1, -1, 0, 1}, kBv[4] = {0, 1, 1, 1};
  for (int by = 0; by < bh; ++by)
    for (int bx = 0; bx < bw; ++bx) {
      const int a = block_node[static_cast<size_t>(by * bw + bx)];
      if (a < 0) continue;
      for (int d = 0; d < 4; ++d) {
        const int nx = bx + kBu[d], ny = by + kBv[d];
        if (nx < 0 || nx >= bw || ny >= bh) continue;
        const int b = block_node[static_cast<size_t>(ny * bw + nx)];
        if (b < 0) continue;
        // Joined across the border: a fine edge in the same direction from one of A's
        // pixels on the side (or corner) facing B; failing that (holes), any fine edge
        // from A's side into B or, to the right, from B's side into A.
        const int x0 = bx * k_, x1 = (bx + 1) * k_ - 1, y0 = by * k_, y1 = (by + 1) * k_ - 1;
        bool joined = false;
        if (d == 0 || d == 2) {
          for (int i = 0; i < k_ && !joined; ++i) joined = g.joined(d == 0 ? (y0 + i) * W + x1 : y1 * W + x0 + i, d);
        } else {
          joined = g.joined(y1 * W + (d == 1 ? x0 : x1), d);
        }
        auto into = [&](int p, int to) {
          for (size_t e = 0; e < 4; ++e)
            if (g.joined(p, static_cast<int>(e)) &&
                node_of_[static_cast<size_t>(p + PoiGraph::kDv[e] * W + PoiGraph::kDu[e])] == to)
              return true;
          return false;
        };
        if (!joined && (d == 0 || d == 2))
          for (int i = 0; i < k_ && !joined; ++i)
            joined = d == 0 ? into((y0 + i) * W + x1, b) || into((y0 + i) * W + x1 + 1, a) : into(y1 * W + x0 + i, b);
        if (!joined) continue;
        const float l = distance(pts[pixel_[static_cast<size_t>(a)]], pts[pixel_[static_cast<size_t>(b)]]);
        // Each pair of blocks is met once (forward directions only), and blocks'
        // lists hold only blocks.
        slots[static_cast<size_t>(a)].add(b, l);
        slots[static_cast<size_t>(b)].add(a, l);
      }
    }
  for (size_t a = simple_; a < n; ++a) {
    const int p = pixel_[a];
    g.for_each_neighbour(p, [&](int q, float l) {
      const int b = node_of_[static_cast<size_t>(q)];
      if (b < 0 || b == static_cast<int>(a)) return;
      const int rb = pixel_[static_cast<size_t>(b)];
      slots[a].keep(b, l + (rb == q ? 0.0f : distance(pts[rb], pts[q])));
    });
  }
  // CSR. A block's pixel-node neighbours are those whose lists hold the block.
  std::vector<uint32_t> extra(n + 1, 0);
  for (size_t a = simple_; a < n; ++a)
    for (const Slot& sl : slots[a])
      if (static_cast<size_t>(sl.node) < simple_) ++extra[static_cast<size_t>(sl.node)];
  offset_.assign(n + 1, 0);
  for (size_t a = 0; a < n; ++a) {
    offset_[a + 1] = offset_[a] + (a < simple_ ? extra[a] : 0) + static_cast<uint32_t>(slots[a].n);
  }
  edges_.resize(offset_[n]);
  std::vector<uint32_t> fill(offset_.begin(), offset_.end() - 1);
  for (size_t a = 0; a < n; ++a)
    for (const Slot& sl : slots[a]) {
      const auto b = static_cast<size_t>(sl.node);
      edges_[fill[a]++] = {sl.node, sl.len};
      if (a >= simple_ && b < simple_) edges_[fill[b]++] = {static_cast<int>(a), sl.len};
    }
}

}  // namespace stipple::pipeline
