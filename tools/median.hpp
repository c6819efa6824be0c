#pragma once
// The median the bench commands report: of an odd count the middle value, of an even
// one the upper of the middle two (a value that was measured, not an interpolation).
#include <algorithm>
#include <vector>

namespace stipple::tools {

inline double median(std::vector<double> v) {
  if (v.empty()) return 0;
  std::sort(v.begin(), v.end());
  return v[v.size() / 2];
}

}  // namespace stipple::tools
