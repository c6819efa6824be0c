#include "pipeline/fast_sampler.hpp"

#include <algorithm>
#include <array>
#include <chrono>
#include <cmath>
#include <functional>
#include <limits>
#include <opencv2/core.hpp>
#include <tuple>
#include <unordered_map>

#include "pipeline/min_heap.hpp"

namespace stipple::pipeline {
namespace {

constexpr float kInf = std::numeric_limits<float>::infinity();
// Jamming coverage of random sequential adsorption of disks in 2D (Feder 1980):
// a saturated dart-throwing set of disks of radius r covers this share of the area.
constexpr double kJamming = 0.547;
constexpr double kSurplus = 1.15;  // the pass aims at this many times N

struct Neighbour {
  int sample;
  float d;  // geodesic distance (m), through their common boundary
};

// Each sample's neighbours, in the order they were met (CSR).
struct Neighbours {
  std::vector<uint32_t> offset;
  std::vector<Neighbour> list;
  struct Range {
    const Neighbour *b, *e;
    const Neighbour* begin() const { return b; }
    const Neighbour* end() const { return e; }
  };
  Range operator[](size_t a) const { return {list.data() + offset[a], list.data() + offset[a + 1]}; }
};

class DartPass {
 public:
  explicit DartPass(const SamplingGraph& g) : g_(g) { cells_.assign(g.size(), {kInf, -1}); }

  // Throws every dart once at scale s; returns the accepted nodes.
  std::vector<int> run(const std::vector<int>& darts, const std::vector<float>& f, float f_max, float s,
                       const CancelToken* cancel, bool& cancelled) {
    std::fill(cells_.begin(), cells_.end(), Cell{kInf, -1});
    std::vector<int> samples;
    sf_.clear();
    const float cap = s * f_max;
    for (size_t i = 0; i < darts.size(); ++i) {
      if (cancel && (i & 4095) == 0 && cancel->cancelled()) {
        cancelled = true;
        return samples;
      }
      const int p = darts[i];
      const float sp = s * f[static_cast<size_t>(p)];
      if (cells_[static_cast<size_t>(p)].field < sp) continue;  // within s (f_p + f_q) of some q
      const int id = static_cast<int>(samples.size());
      samples.push_back(p);
      sf_.push_back(sp);
      if (g_.block_size() == 1)
        grow<true>(p, id, -sp, cap);
      else
        grow<false>(p, id, -sp, cap);
    }
    return samples;
  }

  // The pairs of samples whose regions touch in the final field (Voronoi neighbours,
  // additively weighted), each with its shortest path across their common boundary:
  // the least d(a, x) + l + d(q, b) over the edges (x, q) from a's region into b's,
  // where d(a, x) = G(x) + s f_a. Found after the pass rather than in each search,
  // where every relaxation that failed against another region had to look it up.
  Neighbours neighbours(size_t samples) const {
    struct Pair {
      uint32_t a, b;
      float d;
    };
    // The boundary's edges, each from the side of its lower sample, in node order
    // (which reads the edge lists in memory order).
    std::vector<Pair> edges;
    edges.reserve(16 * samples);  // about 12 a sample (Adirondack, N = 5000): not regrown
    for (size_t x = 0; x < cells_.size(); ++x) {
      const int a = cells_[x].owner;
      if (a < 0) continue;
      const float from_a = cells_[x].field + sf_[static_cast<size_t>(a)];
      g_.for_each_neighbour(static_cast<int>(x), [&](int q, float l) {
        const Cell& c = cells_[static_cast<size_t>(q)];
        if (c.owner <= a) return;  // each pair once, from its first sample
        edges.push_back({static_cast<uint32_t>(a), static_cast<uint32_t>(c.owner),
                         (from_a + l) + (c.field + sf_[static_cast<size_t>(c.owner)])});
      });
    }
    // Grouped by the lower sample (a counting sort, node order kept within one); the
    // first edge to each other sample makes the pair, the rest keep its shortest.
    std::vector<uint32_t> first(samples + 1, 0);
    for (const Pair& e : edges) ++first[e.a + 1];
    for (size_t a = 0; a < samples; ++a) first[a + 1] += first[a];
    std::vector<Pair> by_a(edges.size());
    {
      std::vector<uint32_t> fill(first.begin(), first.end() - 1);
      for (const Pair& e : edges) by_a[fill[e.a]++] = e;
    }
    std::vector<Pair> pairs;
    pairs.reserve(4 * samples);  // about 3 a sample
    std::vector<int> met_by(samples, -1);
    std::vector<uint32_t> slot(samples);
    for (const Pair& e : by_a)
      if (met_by[e.b] != static_cast<int>(e.a)) {
        met_by[e.b] = static_cast<int>(e.a);
        slot[e.b] = static_cast<uint32_t>(pairs.size());
        pairs.push_back(e);
      } else {
        pairs[slot[e.b]].d = std::min(pairs[slot[e.b]].d, e.d);
      }
    Neighbours nb;
    nb.offset.assign(samples + 1, 0);
    for (const Pair& p : pairs) ++nb.offset[p.a + 1], ++nb.offset[p.b + 1];
    for (size_t a = 0; a < samples; ++a) nb.offset[a + 1] += nb.offset[a];
    nb.list.resize(nb.offset[samples]);
    std::vector<uint32_t> fill(nb.offset.begin(), nb.offset.end() - 1);
    for (const Pair& p : pairs) {
      nb.list[fill[p.a]++] = {static_cast<int>(p.b), p.d};
      nb.list[fill[p.b]++] = {static_cast<int>(p.a), p.d};
    }
    return nb;
  }

 private:
  // Dijkstra from `source` with start value `start` (= -s f_source): lowers the field
  // where the new sample is the nearest (additively weighted), up to `cap`.
  template <bool kFine>
  void grow(int source, int id, float start, float cap) {
    heap_.clear();
    cells_[static_cast<size_t>(source)] = {start, id};
    heap_.push(start, source);
    while (!heap_.empty()) {
      const MinHeap::Item it = heap_.pop();
      const auto node = static_cast<size_t>(it.node);
      if (it.key > cells_[node].field || cells_[node].owner != id) continue;
      auto relax = [&](int q, float l) {
        const float val = it.key + l;
        Cell& c = cells_[static_cast<size_t>(q)];
        if (val < c.field && val < cap) {
          c = {val, id};
          heap_.push(val, q);
          if constexpr (!kFine) g_.prefetch_block_edges(q);  // popped soon: its edges are a cache miss
        }
      };
      if constexpr (kFine)
        g_.for_each_fine_neighbour(it.node, relax);
      else
        g_.for_each_block_neighbour(it.node, relax);
    }
  }

  const SamplingGraph& g_;
  // Per node: the field G and the sample it comes from (one load for both).
  struct Cell {
    float field;
    int owner;
  };
  std::vector<Cell> cells_;
  MinHeap heap_;
  std::vector<float> sf_;  // per sample: s f
};

// Removes `count` samples, the most crowded first (weight: sum over neighbours of
// (2 - d / (s (f_a + f_b)))^8 while d < 2 s (f_a + f_b)), smooth ones before features.
std::vector<char> eliminate(const std::vector<int>& samples, const Neighbours& nb, const std::vector<float>& f,
                            const std::vector<uint8_t>& smooth, float s, size_t count, const std::vector<char>& gone) {
  const size_t m = samples.size();
  std::vector<char> removed = gone;
  if (count == 0) return removed;
  auto contribution = [&](size_t a, const Neighbour& n) {
    const double r =
        s * (f[static_cast<size_t>(samples[a])] + f[static_cast<size_t>(samples[static_cast<size_t>(n.sample)])]);
    const double x = 2.0 - n.d / r;
    if (x <= 0) return 0.0;
    const double x2 = x * x, x4 = x2 * x2;
    return x4 * x4;  // x^8, without pow
  };
  std::vector<double> weight(m, 0);
  for (size_t a = 0; a < m; ++a)
    for (const Neighbour& n : nb[a])
      if (!removed[static_cast<size_t>(n.sample)]) weight[a] += contribution(a, n);
  // Max-heap on (tier, weight, index): smooth samples (tier 1) go before features.
  using Key = std::tuple<int, double, int>;
  std::vector<Key> heap;
  heap.reserve(m);
  for (size_t a = 0; a < m; ++a)
    if (!removed[a])
      heap.emplace_back(smooth[static_cast<size_t>(samples[a])] ? 1 : 0, weight[a], -static_cast<int>(a));
  std::make_heap(heap.begin(), heap.end());
  size_t done = 0;
  while (done < count && !heap.empty()) {
    std::pop_heap(heap.begin(), heap.end());
    const auto [tier, w, neg] = heap.back();
    (void)tier;
    heap.pop_back();
    const auto a = static_cast<size_t>(-neg);
    if (removed[a] || w != weight[a]) continue;  // stale
    removed[a] = 1;
    ++done;
    for (const Neighbour& n : nb[a]) {
      const auto b = static_cast<size_t>(n.sample);
      if (removed[b]) continue;
      weight[b] -= contribution(b, {static_cast<int>(a), n.d});
      heap.emplace_back(smooth[static_cast<size_t>(samples[b])] ? 1 : 0, weight[b], -static_cast<int>(b));
      std::push_heap(heap.begin(), heap.end());
    }
  }
  return removed;
}

// Farthest-point order of the samples, in 3D: each next sample is the one farthest
// (straight-line) from those before it. The straight line is a lower bound of the
// geodesic, so each prefix keeps at least that spacing on the surface; the coarse
// graph's geodesics would not do (where they overestimate, a close sample looks far).
// After choosing q, only samples nearer to q than the current largest distance can
// change, found with a grid of cells of the final spacing.
std::vector<int> farthest_point_order(const Surface& surface, const SamplingGraph& g, const std::vector<int>& nodes) {
  const size_t m = nodes.size();
  if (m < 3) return nodes;
  const int W = surface.poi.cols;
  std::vector<cv::Vec3f> p(m);
  cv::Vec3f lo(INFINITY, INFINITY, INFINITY), hi(-INFINITY, -INFINITY, -INFINITY);
  for (size_t i = 0; i < m; ++i) {
    const int px = g.pixel(nodes[i]);
    p[i] = surface.points.at<cv::Vec3f>(px / W, px % W);
    for (int c = 0; c < 3; ++c) lo[c] = std::min(lo[c], p[i][c]), hi[c] = std::max(hi[c], p[i][c]);
  }
  // Cells of about the final spacing: the box's volume would give m^(1/3) cells a
  // side; a surface gives about sqrt(m) in its two directions.
  const float extent = std::max({hi[0] - lo[0], hi[1] - lo[1], hi[2] - lo[2], 1e-6f});
  const float cell = extent / std::max(1.0f, std::sqrt(static_cast<float>(m)));
  auto cell_of = [&](const cv::Vec3f& x, int c) { return static_cast<int>((x[c] - lo[c]) / cell); };
  const int nx = cell_of(hi, 0) + 1, ny = cell_of(hi, 1) + 1, nz = cell_of(hi, 2) + 1;
  std::unordered_map<int64_t, std::vector<int>> grid;
  auto key = [&](int x, int y, int z) { return (static_cast<int64_t>(z) * ny + y) * nx + x; };
  for (size_t i = 0; i < m; ++i)
    grid[key(cell_of(p[i], 0), cell_of(p[i], 1), cell_of(p[i], 2))].push_back(static_cast<int>(i));
  std::vector<float> dist(m, INFINITY);
  std::vector<char> taken(m, 0);
  std::vector<std::pair<float, int>> heap;  // lazy max-heap of (distance, sample)
  std::vector<int> order;
  order.reserve(m);
  auto update = [&](size_t i, const cv::Vec3f& q) {
    if (taken[i]) return;
    const cv::Vec3f d = p[i] - q;
    const float dd = std::sqrt(d.dot(d));
    if (dd < dist[i]) {
      dist[i] = dd;
      heap.emplace_back(dd, static_cast<int>(i));
      std::push_heap(heap.begin(), heap.end());
    }
  };
  size_t next = 0;  // features come first: start from the first sample
  float radius = INFINITY;
  for (;;) {
    taken[next] = 1;
    order.push_back(nodes[next]);
    if (order.size() == m) break;
    const cv::Vec3f q = p[next];
    const int reach = std::isfinite(radius) ? static_cast<int>(radius / cell) + 1 : INT32_MAX;
    if (reach > 8) {
      for (size_t i = 0; i < m; ++i) update(i, q);
    } else {
      const int cx = cell_of(q, 0), cy = cell_of(q, 1), cz = cell_of(q, 2);
      for (int z = std::max(0, cz - reach); z <= std::min(nz - 1, cz + reach); ++z)
        for (int y = std::max(0, cy - reach); y <= std::min(ny - 1, cy + reach); ++y)
          for (int x = std::max(0, cx - reach); x <= std::min(nx - 1, cx + reach); ++x) {
            const auto it = grid.find(key(x, y, z));
            if (it != grid.end())
              for (int i : it->second) update(static_cast<size_t>(i), q);
          }
    }
    // The farthest untaken sample; stale heap entries are skipped.
    next = SIZE_MAX;
    while (!heap.empty()) {
      std::pop_heap(heap.begin(), heap.end());
      const auto [d, i] = heap.back();
      heap.pop_back();
      if (!taken[static_cast<size_t>(i)] && d == dist[static_cast<size_t>(i)]) {
        next = static_cast<size_t>(i);
        radius = d;
        break;
      }
    }
    if (next == SIZE_MAX) break;
  }
  return order;
}

}  // namespace

// Pairs of samples closer in 3D than s (f_a + f_b), checked on the full-resolution
// graph; returns per sample whether it conflicts with an earlier one.
std::vector<char> fine_conflicts(const Surface& surface, const SamplingGraph& g, const std::vector<int>& samples,
                                 const std::vector<float>& f, float s, FastResult& r) {
  const size_t m = samples.size();
  std::vector<char> out(m, 0);
  if (g.block_size() == 1 || m < 2) return out;  // the graph is the full-resolution graph: exact already
  float f_max = 0;
  for (int node : samples) f_max = std::max(f_max, f[static_cast<size_t>(node)]);
  // Pairs are closer than s (f_a + f_b) <= L = 2 s f_max. A hash grid of cells 2L
  // wide (with a margin for rounding): the L-ball around a point stays within the two
  // cells nearest it along each axis, so 8 cells are read, not 27 of cells L wide
  // (each holds about 4 times as many samples: they lie on a surface). Samples are
  // bucketed by their cell's slot, with what the 3D test reads, so candidates are read
  // in order; cells that share a slot only add candidates the 3D test removes.
  const double cell = 4.0 * s * f_max * (1 + 1e-4);
  const auto* pts = surface.points.ptr<cv::Vec3f>(0);
  std::vector<cv::Vec3f> point(m);
  std::vector<std::array<int64_t, 3>> lower(m);  // per axis: the first of the two cells
  std::vector<uint32_t> home(m);                 // the slot of the sample's own cell
  size_t slots = 1;
  while (slots < 2 * m) slots *= 2;
  constexpr uint64_t kPrime[3] = {73856093, 19349663, 83492791};
  constexpr size_t kAhead = 16;  // the samples' points are scattered over the image: cache misses
  for (size_t i = 0; i < m; ++i) {
    if (i + kAhead < m) __builtin_prefetch(pts + g.pixel(samples[i + kAhead]));
    point[i] = pts[g.pixel(samples[i])];
    uint64_t h = 0;
    for (size_t c = 0; c < 3; ++c) {
      const double x = point[i][static_cast<int>(c)] / cell, k = std::floor(x);
      h ^= static_cast<uint64_t>(static_cast<int64_t>(k)) * kPrime[c];
      lower[i][c] = static_cast<int64_t>(k) - (x - k < 0.5 ? 1 : 0);
    }
    home[i] = static_cast<uint32_t>(h & (slots - 1));
  }
  struct Entry {
    cv::Vec3f p;
    float f;
    uint32_t j;
  };
  std::vector<uint32_t> start(slots + 1, 0);
  for (size_t i = 0; i < m; ++i) ++start[home[i] + 1];
  for (size_t sl = 0; sl < slots; ++sl) start[sl + 1] += start[sl];
  std::vector<Entry> entries(m);  // by slot, in index order within one
  {
    std::vector<uint32_t> fill(start.begin(), start.end() - 1);
    for (size_t i = 0; i < m; ++i)
      entries[fill[home[i]]++] = {point[i], f[static_cast<size_t>(samples[i])], static_cast<uint32_t>(i)};
  }
  GeodesicSearch search(surface.graph);
  std::vector<uint32_t> seen(slots, UINT32_MAX);  // per slot: the last sample that read it
  for (size_t i = 0; i < m; ++i) {
    if (out[i]) continue;
    const cv::Vec3f a = point[i];
    const float fa = f[static_cast<size_t>(samples[i])];
    // The order does not matter: a check of (i, j) only ever marks j.
    for (int c = 0; c < 8; ++c) {
      uint64_t h = 0;
      for (size_t axis = 0; axis < 3; ++axis)
        h ^= static_cast<uint64_t>(lower[i][axis] + ((c >> axis) & 1)) * kPrime[axis];
      const auto sl = static_cast<size_t>(h & (slots - 1));
      if (seen[sl] == i) continue;
      seen[sl] = static_cast<uint32_t>(i);
      for (uint32_t k = start[sl]; k < start[sl + 1]; ++k) {
        const Entry& e = entries[k];
        if (e.j <= i || out[e.j]) continue;
        const float limit = s * (fa + e.f);
        const cv::Vec3f d = e.p - a;
        if (d.dot(d) >= limit * limit) continue;
        ++r.suspicious;
        if (search.within(g.pixel(samples[i]), g.pixel(samples[e.j]), limit, surface.points)) {
          ++r.conflicts;
          out[e.j] = 1;  // the later one: samples are in acceptance (feature) order
        }
      }
    }
  }
  return out;
}

FastResult fast_sample(const Surface& surface, const SamplingGraph& g, const std::vector<int>& darts,
                       const std::vector<float>& f, const std::vector<uint8_t>& smooth, uint64_t n, bool progressive,
                       const CancelToken* cancel) {
  FastResult r;
  const auto t_start = std::chrono::steady_clock::now();
  const size_t want = static_cast<size_t>(std::min<uint64_t>(n, darts.size()));
  if (want == 0) return r;
  if (want == darts.size()) {
    r.nodes = darts;
    return r;
  }
  float f_max = 0;
  double weighted_area = 0;  // sum of a / f^2: what N disks of radius s f cover, up to s^2
  for (int p : darts) {
    const double fp = f[static_cast<size_t>(p)];
    f_max = std::max(f_max, static_cast<float>(fp));
    weighted_area += g.area(p) / (fp * fp);
  }
  // Saturated dart throwing: N pi s^2 = jamming * sum(a / f^2).
  double s = std::sqrt(kJamming * weighted_area / (M_PI * kSurplus * static_cast<double>(want)));
  DartPass pass(g);
  std::vector<int> samples;
  for (int attempt = 0; attempt < 6; ++attempt) {
    ++r.passes;
    samples = pass.run(darts, f, f_max, static_cast<float>(s), cancel, r.cancelled);
    if (r.cancelled) return r;
    if (samples.size() >= want) break;
    // Short: the count goes as 1 / s^2; aim at the surplus again.
    s *= std::sqrt(static_cast<double>(samples.size()) / (kSurplus * static_cast<double>(want)));
  }
  r.thrown = samples.size();
  r.scale = s;
  const auto t_pass = std::chrono::steady_clock::now();
  const std::vector<char> conflict = fine_conflicts(surface, g, samples, f, static_cast<float>(s), r);
  const auto t_fine = std::chrono::steady_clock::now();
  size_t kept = 0;
  for (char c : conflict) kept += !c;
  if (kept < want) {
    // Pathological (a graph too small for its darts): return what fitted, flagged by the caller.
    for (size_t i = 0; i < samples.size(); ++i)
      if (!conflict[i]) r.nodes.push_back(samples[i]);
    return r;
  }
  const std::vector<char> removed =
      eliminate(samples, pass.neighbours(samples.size()), f, smooth, static_cast<float>(s), kept - want, conflict);
  for (size_t i = 0; i < samples.size(); ++i)
    if (!removed[i]) r.nodes.push_back(samples[i]);
  const auto t_elim = std::chrono::steady_clock::now();
  r.pass_ms = std::chrono::duration<double, std::milli>(t_pass - t_start).count();
  r.check_ms = std::chrono::duration<double, std::milli>(t_fine - t_pass).count();
  r.eliminate_ms = std::chrono::duration<double, std::milli>(t_elim - t_fine).count();
  if (progressive) r.nodes = farthest_point_order(surface, g, r.nodes);
  return r;
}

}  // namespace stipple::pipeline
