#include "pipeline/naive2d.hpp"

#include <algorithm>
#include <cmath>

namespace stipple::pipeline {
namespace {

// Marks the disk |x - c|^2 < d2 in a stamp image (no clearing between passes).
class DiskMarks {
 public:
  DiskMarks(int width, int height) : w_(width), h_(height), stamp_(static_cast<size_t>(width) * height, 0) {}
  void next_pass() { ++pass_; }
  bool marked(int p) const { return stamp_[static_cast<size_t>(p)] == pass_; }
  void mark(int u, int v, double d2) {
    const int reach = static_cast<int>(std::ceil(std::sqrt(d2)));
    for (int dy = -reach; dy <= reach; ++dy) {
      const int y = v + dy;
      if (y < 0 || y >= h_) continue;
      const double rest = d2 - double(dy) * dy;
      if (rest <= 0) continue;
      // Largest dx with dx^2 < rest.
      int hw = static_cast<int>(std::sqrt(rest));
      while (double(hw) * hw >= rest) --hw;
      while (double(hw + 1) * (hw + 1) < rest) ++hw;
      const int x0 = std::max(0, u - hw), x1 = std::min(w_ - 1, u + hw);
      uint32_t* row = stamp_.data() + static_cast<size_t>(y) * w_;
      for (int x = x0; x <= x1; ++x) row[x] = pass_;
    }
  }

 private:
  int w_, h_;
  std::vector<uint32_t> stamp_;
  uint32_t pass_ = 0;
};

// One radius: every accepted sample's disk of squared radius d2 blocks all darts in it.
size_t uniform_pass(DiskMarks& marks, const std::vector<int>& darts, int w, int64_t d2, size_t limit,
                    std::vector<int>& out) {
  marks.next_pass();
  out.clear();
  for (const int p : darts) {
    if (marks.marked(p)) continue;
    out.push_back(p);
    if (out.size() >= limit) break;
    marks.mark(p % w, p / w, static_cast<double>(d2));
  }
  return out.size();
}

// Relative radii: a background grid holds at most one sample per cell (cells are
// smaller than the closest two samples can be), and the marks reject darts that are
// certainly in conflict (within s (f_q + f_min) of a sample q) without a search.
class AdaptivePass {
 public:
  AdaptivePass(int w, int h, const std::vector<float>& f, const std::vector<int>& darts)
      : w_(w), h_(h), f_(f), marks_(w, h) {
    f_min_ = f_max_ = f[static_cast<size_t>(darts.front())];
    for (int p : darts) {
      f_min_ = std::min(f_min_, f[static_cast<size_t>(p)]);
      f_max_ = std::max(f_max_, f[static_cast<size_t>(p)]);
    }
  }

  size_t run(const std::vector<int>& darts, double s, size_t limit, std::vector<int>& out) {
    marks_.next_pass();
    out.clear();
    cell_ = std::max(1e-3, 1.4 * s * f_min_);
    gw_ = static_cast<int>(w_ / cell_) + 1;
    gh_ = static_cast<int>(h_ / cell_) + 1;
    grid_.assign(static_cast<size_t>(gw_) * gh_, -1);
    for (const int p : darts) {
      if (marks_.marked(p)) continue;
      const int u = p % w_, v = p / w_;
      const double fp = f_[static_cast<size_t>(p)];
      if (conflicts(u, v, fp, s)) continue;
      out.push_back(p);
      if (out.size() >= limit) break;
      grid_[cell_index(u, v)] = p;
      const double r = s * (fp + f_min_);
      marks_.mark(u, v, r * r);
    }
    return out.size();
  }

 private:
  size_t cell_index(int u, int v) const {
    return static_cast<size_t>(static_cast<int>(v / cell_)) * gw_ + static_cast<size_t>(static_cast<int>(u / cell_));
  }
  bool conflicts(int u, int v, double fp, double s) const {
    const double reach = s * (fp + f_max_);
    const int gx = static_cast<int>(u / cell_), gy = static_cast<int>(v / cell_);
    const int k = static_cast<int>(std::ceil(reach / cell_));
    for (int y = std::max(0, gy - k); y <= std::min(gh_ - 1, gy + k); ++y)
      for (int x = std::max(0, gx - k); x <= std::min(gw_ - 1, gx + k); ++x) {
        const int q = grid_[static_cast<size_t>(y) * gw_ + x];
        if (q < 0) continue;
        const double du = u - q % w_, dv = v - q / w_;
        const double r = s * (fp + f_[static_cast<size_t>(q)]);
        if (du * du + dv * dv < r * r) return true;
      }
    return false;
  }

  int w_, h_;
  const std::vector<float>& f_;
  DiskMarks marks_;
  float f_min_ = 1, f_max_ = 1;
  double cell_ = 1;
  int gw_ = 0, gh_ = 0;
  std::vector<int> grid_;
};

}  // namespace

Naive2dResult naive2d_sample(const std::vector<int>& darts, int width, int height, uint64_t n,
                             const std::vector<float>* relative, const CancelToken* cancel) {
  Naive2dResult r;
  const size_t want = static_cast<size_t>(std::min<uint64_t>(n, darts.size()));
  if (want == 0) return r;
  if (want == darts.size()) {
    // Every POI pixel is a sample; distinct pixels are at least one apart.
    r.pixels = darts;
    r.scale_px = 0.5 / (relative ? *std::max_element(relative->begin(), relative->end()) : 1.0);
    return r;
  }
  if (want == 1) {
    r.pixels = {darts.front()};
    r.scale_px = std::hypot(width, height) / 2;
    return r;
  }
  std::vector<int> out;
  r.pixels.assign(darts.begin(), darts.begin() + static_cast<long>(want));  // the pass with every dart accepted
  if (!relative) {
    // Largest integer d2 with count(d2) >= want. d2 = 1 accepts every dart.
    DiskMarks marks(width, height);
    const int64_t beyond = int64_t{width} * width + int64_t{height} * height + 1;
    int64_t lo = 1, hi = 0;
    int64_t guess = std::max<int64_t>(2, std::llround(4 * 0.55 * static_cast<double>(darts.size()) / (M_PI * want)));
    while (hi == 0) {
      if (cancel && cancel->cancelled()) return r.cancelled = true, r;
      ++r.passes;
      if (guess < beyond && uniform_pass(marks, darts, width, guess, want, out) >= want) {
        lo = guess;
        r.pixels = out;
        guess = std::min(guess * 2, beyond);
      } else {
        hi = guess;
      }
    }
    while (hi - lo > 1) {
      if (cancel && cancel->cancelled()) return r.cancelled = true, r;
      const int64_t mid = lo + (hi - lo) / 2;
      ++r.passes;
      if (uniform_pass(marks, darts, width, mid, want, out) >= want) {
        lo = mid;
        r.pixels = out;
      } else {
        hi = mid;
      }
    }
    r.scale_px = std::sqrt(static_cast<double>(lo)) / 2;
    return r;
  }

  AdaptivePass pass(width, height, *relative, darts);
  double mean_f = 0;
  for (int p : darts) mean_f += (*relative)[static_cast<size_t>(p)];
  mean_f /= static_cast<double>(darts.size());
  double lo = 0, hi = 0;
  double s = 0.42 * std::sqrt(static_cast<double>(darts.size()) / static_cast<double>(want)) / mean_f;
  for (int i = 0; i < 60 && (lo == 0 || hi == 0); ++i) {
    if (cancel && cancel->cancelled()) return r.cancelled = true, r;
    ++r.passes;
    if (pass.run(darts, s, want, out) >= want) {
      lo = s;
      r.pixels = out;
      s *= 1.5;
    } else {
      hi = s;
      s /= 1.5;
    }
  }
  if (lo == 0) return r;  // no scale fitted (degenerate): every dart accepted stands
  while (hi - lo > 1e-4 * lo) {
    if (cancel && cancel->cancelled()) return r.cancelled = true, r;
    const double mid = 0.5 * (lo + hi);
    ++r.passes;
    if (pass.run(darts, mid, want, out) >= want) {
      lo = mid;
      r.pixels = out;
    } else {
      hi = mid;
    }
  }
  r.scale_px = lo;
  return r;
}

}  // namespace stipple::pipeline
