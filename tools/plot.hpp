#pragma once
// Line plots as PNG (OpenCV drawing): RAPS and anisotropy curves, the paper's Figs. 11-12.
#include <string>
#include <vector>

namespace stipple::tools {

struct Series {
  std::string name;
  std::vector<double> x, y;
};

// Writes `file` (PNG, 900x500): every series on shared axes, with a legend.
void write_plot(const std::string& file, const std::string& y_label, const std::vector<Series>& series, bool log_y);

}  // namespace stipple::tools
