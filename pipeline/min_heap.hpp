#pragma once
// A 4-ary min-heap of (key, node) for the Dijkstra searches. Against std::push_heap /
// pop_heap on a binary heap: half the levels, and a node's four children share a
// cache line, so a pop costs about half (the dart pass spends most of its time here).
// Equal keys may leave in another order than the binary heap's; the distances a
// search settles do not depend on it.
#include <cstddef>
#include <vector>

namespace stipple::pipeline {

class MinHeap {
 public:
  struct Item {
    float key;
    int node;
  };

  bool empty() const { return items_.empty(); }
  void clear() { items_.clear(); }

  void push(float key, int node) {
    size_t i = items_.size();
    items_.push_back({key, node});
    while (i > 0) {  // sift the hole up
      const size_t parent = (i - 1) / 4;
      if (!(key < items_[parent].key)) break;
      items_[i] = items_[parent];
      i = parent;
    }
    items_[i] = {key, node};
  }

  Item pop() {
    const Item top = items_.front();
    const Item last = items_.back();
    items_.pop_back();
    const size_t n = items_.size();
    if (n == 0) return top;
    size_t i = 0;
    for (;;) {  // sift the hole down to where `last` fits
      const size_t c = 4 * i + 1;
      if (c >= n) break;
      size_t best = c;
      const size_t end = c + 4 < n ? c + 4 : n;
      for (size_t k = c + 1; k < end; ++k) best = items_[k].key < items_[best].key ? k : best;
      if (!(items_[best].key < last.key)) break;
      items_[i] = items_[best];
      i = best;
    }
    items_[i] = last;
    return top;
  }

 private:
  std::vector<Item> items_;
};

}  // namespace stipple::pipeline
