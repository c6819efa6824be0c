#include "pipeline/naive2d.hpp"

#include <algorithm>
#include <cmath>

namespace stipple::pipeline {
namespace {

// One dart-throwing pass with squared conflict distance d2 (px^2): a dart conflicts
// with an accepted sample closer than sqrt(d2). Pixel distances are integers' square
// roots, so every radius is equivalent to an integer d2. Stops at `limit` accepted.
class DartPass {
 public:
  DartPass(int width, int height) : w_(width), h_(height), stamp_(static_cast<size_t>(width) * height, 0) {}

  // Returns the number accepted (<= limit); `out` gets the accepted pixels.
  size_t run(const std::vector<int>& darts, int64_t d2, size_t limit, std::vector<int>& out) {
    ++pass_;
    out.clear();
    // Disk rows: dx_max[dy] = largest dx with dx^2 + dy^2 < d2.
    const int reach = static_cast<int>(std::ceil(std::sqrt(static_cast<double>(d2))));
    half_width_.assign(static_cast<size_t>(reach) + 1, -1);
    for (int dy = 0; dy <= reach; ++dy) {
      int dx = reach;
      while (dx >= 0 && int64_t{dx} * dx + int64_t{dy} * dy >= d2) --dx;
      half_width_[static_cast<size_t>(dy)] = dx;
    }
    for (const int p : darts) {
      if (stamp_[static_cast<size_t>(p)] == pass_) continue;  // inside an accepted sample's disk
      out.push_back(p);
      if (out.size() >= limit) break;
      block_disk(p % w_, p / w_, reach);
    }
    return out.size();
  }

 private:
  void block_disk(int u, int v, int reach) {
    for (int dy = -reach; dy <= reach; ++dy) {
      const int y = v + dy;
      const int hw = half_width_[static_cast<size_t>(std::abs(dy))];
      if (y < 0 || y >= h_ || hw < 0) continue;
      const int x0 = std::max(0, u - hw), x1 = std::min(w_ - 1, u + hw);
      uint32_t* row = stamp_.data() + static_cast<size_t>(y) * w_;
      for (int x = x0; x <= x1; ++x) row[x] = pass_;
    }
  }

  int w_, h_;
  std::vector<uint32_t> stamp_;  // == pass_: blocked in this pass (no clearing between passes)
  uint32_t pass_ = 0;
  std::vector<int> half_width_;
};

}  // namespace

Naive2dResult naive2d_sample(const std::vector<int>& darts, int width, int height, uint64_t n,
                             const CancelToken* cancel) {
  Naive2dResult r;
  const size_t want = static_cast<size_t>(std::min<uint64_t>(n, darts.size()));
  if (want == 0) return r;
  if (want == darts.size()) {
    // Every POI pixel is a sample; they are one pixel apart at least.
    r.pixels = darts;
    r.radius_px = 0.5;
    return r;
  }
  if (want == 1) {
    // Any radius fits one sample: report the image diagonal.
    r.pixels = {darts.front()};
    r.radius_px = std::hypot(width, height) / 2;
    return r;
  }
  DartPass pass(width, height);
  std::vector<int> out;
  // Largest integer d2 with count(d2) >= want. d2 = 1 accepts every dart (distinct
  // pixels are >= 1 apart), so it is always feasible.
  int64_t lo = 1, hi = 0;
  r.pixels = darts;  // count(1): all darts, the first `want` of them
  r.pixels.resize(want);
  // Initial guess from random close packing: N disks of radius r fill ~55 % of the area.
  int64_t guess = std::max<int64_t>(2, std::llround(4 * 0.55 * static_cast<double>(darts.size()) / (M_PI * want)));
  while (hi == 0) {
    if (cancel && cancel->cancelled()) {
      r.cancelled = true;
      return r;
    }
    ++r.passes;
    // Beyond the image diagonal every dart conflicts with the first: at most one fits.
    const int64_t beyond = int64_t{width} * width + int64_t{height} * height + 1;
    if (guess < beyond && pass.run(darts, guess, want, out) >= want) {
      lo = guess;
      r.pixels = out;
      guess = std::min(guess * 2, beyond);
    } else {
      hi = guess;
    }
  }
  while (hi - lo > 1) {
    if (cancel && cancel->cancelled()) {
      r.cancelled = true;
      break;
    }
    const int64_t mid = lo + (hi - lo) / 2;
    ++r.passes;
    if (pass.run(darts, mid, want, out) >= want) {
      lo = mid;
      r.pixels = out;
    } else {
      hi = mid;
    }
  }
  r.radius_px = std::sqrt(static_cast<double>(lo)) / 2;
  return r;
}

}  // namespace stipple::pipeline
