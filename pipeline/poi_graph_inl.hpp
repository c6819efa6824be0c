#pragma once
// Template bodies of pipeline/poi_graph.hpp.
#include <algorithm>
#include <functional>
#include <limits>

namespace stipple::pipeline {

template <class Visit>
void GeodesicSearch::run(int source, float limit, Visit&& visit) {
  ++now_;
  heap_.clear();
  auto relax = [&](int node, float d) {
    const auto n = static_cast<size_t>(node);
    if (stamp_[n] == now_ && dist_[n] <= d) return;
    stamp_[n] = now_;
    dist_[n] = d;
    heap_.push_back({d, node});
    std::push_heap(heap_.begin(), heap_.end(), std::greater<>{});
  };
  relax(source, 0.0f);
  while (!heap_.empty()) {
    std::pop_heap(heap_.begin(), heap_.end(), std::greater<>{});
    const Item it = heap_.back();
    heap_.pop_back();
    if (it.d > dist_[static_cast<size_t>(it.node)]) continue;  // stale entry
    if (it.d >= limit) break;
    if (!visit(it.node, it.d)) break;
    g_.for_each_neighbour(it.node, [&](int q, float l) {
      const float nd = it.d + l;
      if (nd < limit) relax(q, nd);
    });
  }
}

inline float GeodesicSearch::distance(int node) const {
  const auto n = static_cast<size_t>(node);
  return stamp_[n] == now_ ? dist_[n] : std::numeric_limits<float>::infinity();
}

}  // namespace stipple::pipeline
