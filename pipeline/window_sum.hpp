#pragma once
// Sums over the (2n+1)^2 window of each POI pixel, restricted to the pixels that are
// reachable without crossing a cut edge (DESIGN.md reading 4), at a cost per pixel
// that does not grow with n.
//
// Reachable here means: by an L-shaped path — first along the pixel's own column,
// then along the reached row — through POI pixels joined by uncut edges. The sums are
// separable: a pass along each row sums over the pixel's run of joined pixels clipped
// to [u-n, u+n] (prefix sums over the run), then a pass along each column sums those
// row sums the same way. Every pixel counted is reachable; pixels reachable only by
// paths that wind around a cut are left out, which errs on the side of not mixing
// surfaces.
#include <algorithm>
#include <cstdint>
#include <vector>

#include "pipeline/poi_graph.hpp"
#include "pipeline/simd.hpp"

namespace stipple::pipeline {

// One line (row or column) of `len` cells. joined(i): cell i and i+1 are joined (both
// POI, edge not cut); member(i): cell i takes part. For each member cell i, calls
// emit(i, lo, hi) with the clipped run [lo, hi] (inclusive) around it.
template <class Joined, class Member, class Emit>
STIPPLE_CLONE_INLINE void for_each_window_run(int len, int n, Joined&& joined, Member&& member, Emit&& emit) {
  int start = 0;
  while (start < len) {
    if (!member(start)) {
      ++start;
      continue;
    }
    int end = start;
    while (end + 1 < len && joined(end)) ++end;
    for (int i = start; i <= end; ++i) emit(i, i - n < start ? start : i - n, i + n > end ? end : i + n);
    start = end + 1;
  }
}

// Prefix sums of K channels along one line, in double: sum(lo, hi, k) in O(1).
// reset() reuses the buffer for the next line. K is a template argument so that the
// per-cell loops unroll.
template <int K>
class LinePrefix {
 public:
  explicit LinePrefix(int len) : s_(static_cast<size_t>(len + 1) * K, 0.0) {}
  void reset() { std::fill(s_.begin(), s_.begin() + K, 0.0); }
  STIPPLE_CLONE_INLINE void set(int i, const double* x) {
    const double* a = s_.data() + idx(i, 0);
    double* b = s_.data() + idx(i + 1, 0);
    for (int c = 0; c < K; ++c) b[c] = a[c] + x[c];
  }
  STIPPLE_CLONE_INLINE double sum(int lo, int hi, int c) const { return s_[idx(hi + 1, c)] - s_[idx(lo, c)]; }

 private:
  static size_t idx(int i, int c) { return static_cast<size_t>(i) * K + static_cast<size_t>(c); }
  std::vector<double> s_;
};

// The window sums of one row's POI pixels, channel by channel, so that row-wide loops
// read them in order: pixel i (column u[i]) has the sum of channel c at
// sums[c * stride + i].
struct WindowRow {
  int v = 0;
  size_t size = 0;
  const int* u = nullptr;
  const double* sums = nullptr;
  size_t stride = 0;  // between channels
  double sum(size_t i, size_t c) const { return sums[c * stride + i]; }
};

// One row of run lengths along columns, clipped to n: out[u] = min(n, from[u] + 1)
// where the cell's edge to the next row (link bit 2, down) is joined, else 0.
STIPPLE_CLONE_INLINE void reach_step(int w, int n, const uint8_t* __restrict links, const uint16_t* __restrict from,
                                     uint16_t* __restrict out) {
  for (int u = 0; u < w; ++u) {
    const int reach = std::min(n, from[u] + 1);
    out[u] = static_cast<uint16_t>((links[u] & 4u) ? reach : 0);
  }
}

// Window sums of K channels for every POI pixel, streamed row by row. The row pass is
// the caller's: row_values(v, x) fills x[c * w + u] (c < K) with cell u's row-run sums
// lifted to the column pass's channels (zero for cells outside the POI). Column prefix
// sums of those rows are kept in a ring 2n + 2 rows deep, enough for every window of
// the row being emitted, so memory is O(w K n) instead of O(w h K) and every pass reads
// memory in order. emit_row(r) gets every row, in order (WindowRow; size 0 where the
// row has no POI pixel), so that callers can fill whole output rows while they are in
// cache.
template <int K, class RowValues, class EmitRow>
STIPPLE_CLONE_INLINE void for_each_window_row(const PoiGraph& g, int n, RowValues&& row_values, EmitRow&& emit_row) {
  const int w = g.width(), h = g.height();
  const auto wk = static_cast<size_t>(w) * K;
  // Rows of its column run each pixel reaches below itself (at most n), bottom up;
  // above: the same upwards, for the current row. Row-wide loops on raw bytes, without
  // branches: which edges are cut is data.
  const uint8_t* links = g.links();
  const uint8_t* poi = g.poi_bytes();
  std::vector<uint16_t> below(static_cast<size_t>(w) * static_cast<size_t>(h));
  for (int v = h - 2; v >= 0; --v)
    reach_step(w, n, links + static_cast<size_t>(v) * w, below.data() + static_cast<size_t>(v + 1) * w,
               below.data() + static_cast<size_t>(v) * w);
  std::vector<uint16_t> above(static_cast<size_t>(w), 0), above_next(above.size());
  const int slots = 2 * n + 2;
  std::vector<double> prefix(static_cast<size_t>(slots) * wk), x(wk);
  const auto row = [&](int r) { return prefix.data() + static_cast<size_t>(r % slots) * wk; };
  std::fill(row(0), row(0) + wk, 0.0);
  // The ring rows row v's windows use, by offset from v - n: looked up once a row
  // instead of a modulo per pixel.
  std::vector<const double*> near(static_cast<size_t>(slots));
  std::vector<int> us(static_cast<size_t>(w));
  std::vector<double> sums(wk);
  int computed = 0;  // prefix rows 0..computed are in the ring
  for (int v = 0; v < h; ++v) {
    for (; computed < std::min(h, v + n + 1); ++computed) {
      row_values(computed, x.data());
      const double* a = row(computed);
      double* b = row(computed + 1);
      for (size_t i = 0; i < wk; ++i) b[i] = a[i] + x[i];
    }
    for (int k = 0; k < slots; ++k) near[static_cast<size_t>(k)] = row(std::max(0, v - n + k));
    if (v > 0) {
      reach_step(w, n, links + static_cast<size_t>(v - 1) * w, above.data(), above_next.data());
      above.swap(above_next);
    }
    const uint8_t* in = poi + static_cast<size_t>(v) * w;
    const uint16_t* down = below.data() + static_cast<size_t>(v) * w;
    size_t m = 0;
    for (int u = 0; u < w; ++u) {  // every cell written, the POI ones kept
      us[m] = u;
      m += in[u] != 0;
    }
    // Pixel i's sums: prefix row n + down + 1 minus prefix row n - above, at its column.
    // A run of neighbouring pixels whose columns reach n rows both ways (most of a
    // surface) reads the same two rows side by side: channel by channel, vectorised.
    const auto full = [&](int u) { return above[static_cast<size_t>(u)] == n && down[u] == n; };
    const size_t stride = static_cast<size_t>(w);
    for (size_t i = 0; i < m;) {
      const int u0 = us[i];
      size_t j = i;
      while (j < m && us[j] == u0 + static_cast<int>(j - i) && full(us[j])) ++j;
      if (j > i) {
        const double* lo = near[0] + u0;
        const double* hi = near[static_cast<size_t>(2 * n + 1)] + u0;
        for (size_t c = 0; c < K; ++c) {
          double* __restrict out = sums.data() + c * stride + i;
          const double* __restrict a = lo + c * stride, * __restrict b = hi + c * stride;
          for (size_t t = 0; t < j - i; ++t) out[t] = b[t] - a[t];
        }
        i = j;
        continue;
      }
      const double* lo = near[static_cast<size_t>(n - above[static_cast<size_t>(u0)])] + u0;
      const double* hi = near[static_cast<size_t>(n + down[u0] + 1)] + u0;
      for (size_t c = 0; c < K; ++c) sums[c * stride + i] = hi[c * stride] - lo[c * stride];
      ++i;
    }
    emit_row(WindowRow{v, m, us.data(), sums.data(), stride});
  }
}

}  // namespace stipple::pipeline
