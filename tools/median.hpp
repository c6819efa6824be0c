#pragma once
// The median the bench commands report: of an odd count the middle value, of an even
// one the mean of the middle two. (The upper of the two, used before, flattered every
// ratio where higher is better: two steady rounds of 0.83x and 0.86x read 0.86x.)
#include <algorithm>
#include <vector>

namespace stipple::tools {

inline double median(std::vector<double> v) {
  if (v.empty()) return 0;
  std::sort(v.begin(), v.end());
  const size_t n = v.size();
  return n % 2 ? v[n / 2] : 0.5 * (v[n / 2 - 1] + v[n / 2]);
}

}  // namespace stipple::tools
