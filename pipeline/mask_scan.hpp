#pragma once
// Visiting the set pixels of a sparse 8-bit mask (skeletons, candidate lists): eight
// bytes at a time past the zeros, which are most of the image.
#include <cstdint>
#include <cstring>
#include <opencv2/core/mat.hpp>

namespace stipple::pipeline {

// Calls f(u, v) for every non-zero pixel of the CV_8UC1 mask m, in raster order.
template <class F>
void for_each_set(const cv::Mat& m, F&& f) {
  for (int v = 0; v < m.rows; ++v) {
    const uint8_t* row = m.ptr<uint8_t>(v);
    int u = 0;
    for (; u + 8 <= m.cols; u += 8) {
      uint64_t word;
      std::memcpy(&word, row + u, sizeof word);
      if (word == 0) continue;
      for (int i = u; i < u + 8; ++i)
        if (row[i]) f(i, v);
    }
    for (; u < m.cols; ++u)
      if (row[u]) f(u, v);
  }
}

}  // namespace stipple::pipeline
