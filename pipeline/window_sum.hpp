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
#include <opencv2/core/mat.hpp>
#include <vector>

namespace stipple::pipeline {

// One line (row or column) of `len` cells. joined(i): cell i and i+1 are joined (both
// POI, edge not cut); member(i): cell i takes part. For each member cell i, calls
// emit(i, lo, hi) with the clipped run [lo, hi] (inclusive) around it.
template <class Joined, class Member, class Emit>
void for_each_window_run(int len, int n, Joined&& joined, Member&& member, Emit&& emit) {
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
// reset() reuses the buffer for the next line.
class LinePrefix {
 public:
  LinePrefix(int len, int channels) : k_(channels), s_(static_cast<size_t>(len + 1) * channels, 0.0) {}
  void reset() { std::fill(s_.begin(), s_.begin() + k_, 0.0); }
  void set(int i, const double* x) {
    for (int c = 0; c < k_; ++c) s_[idx(i + 1, c)] = s_[idx(i, c)] + x[c];
  }
  double sum(int lo, int hi, int c) const { return s_[idx(hi + 1, c)] - s_[idx(lo, c)]; }

 private:
  size_t idx(int i, int c) const { return static_cast<size_t>(i) * static_cast<size_t>(k_) + static_cast<size_t>(c); }
  int k_;
  std::vector<double> s_;
};

// The column pass runs on transposed data, so that both passes read memory in order
// (a column of a row-major image is one cache line per pixel). These masks, built
// once per graph, say for the transposed image which cells take part and which are
// joined to the next one in their (transposed) row.
struct TransposedJoins {
  cv::Mat member;  // CV_8UC1, W x H (transposed): POI
  cv::Mat joined;  // CV_8UC1, W x H: joined to the pixel below in the original image
};

}  // namespace stipple::pipeline
