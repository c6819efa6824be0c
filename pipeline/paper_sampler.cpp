#include "pipeline/paper_sampler.hpp"

#include <algorithm>
#include <limits>

namespace stipple::pipeline {

PaperResult paper_sample(const PoiGraph& g, const std::vector<int>& darts, const std::vector<float>& radius, uint64_t n,
                         const CancelToken* cancel) {
  PaperResult r;
  if (darts.empty() || n == 0) return r;
  float r_min = std::numeric_limits<float>::infinity();
  for (int p : darts) r_min = std::min(r_min, radius[static_cast<size_t>(p)]);
  const size_t cells = static_cast<size_t>(g.width()) * static_cast<size_t>(g.height());
  std::vector<uint8_t> marked(cells, 0);  // certainly in conflict with an accepted sample
  std::vector<uint8_t> sample(cells, 0);  // accepted samples
  GeodesicSearch search(g);
  std::vector<int> reached;
  float r_max_accepted = 0;
  for (size_t i = 0; i < darts.size() && r.pixels.size() < n; ++i) {
    if (cancel && (i & 1023) == 0 && cancel->cancelled()) {
      r.cancelled = true;
      return r;
    }
    const int p = darts[i];
    if (marked[static_cast<size_t>(p)]) continue;
    const float rp = radius[static_cast<size_t>(p)];
    bool conflict = false;
    reached.clear();
    ++r.searches;
    search.run(p, rp + std::max(r_max_accepted, r_min), [&](int q, float d) {
      if (sample[static_cast<size_t>(q)] && d < rp + radius[static_cast<size_t>(q)]) {
        conflict = true;
        return false;
      }
      if (d < rp + r_min) reached.push_back(q);
      return true;
    });
    if (conflict) continue;
    r.pixels.push_back(p);
    sample[static_cast<size_t>(p)] = 1;
    r_max_accepted = std::max(r_max_accepted, rp);
    for (int q : reached) marked[static_cast<size_t>(q)] = 1;
  }
  r.exhausted = r.pixels.size() < n;
  return r;
}

}  // namespace stipple::pipeline
