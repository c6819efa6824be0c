#include "tools/plot.hpp"

#include <fmt/format.h>

#include <cmath>
#include <opencv2/imgcodecs.hpp>
#include <opencv2/imgproc.hpp>

#include "common/types/error.hpp"

namespace stipple::tools {

void write_plot(const std::string& file, const std::string& y_label, const std::vector<Series>& series, bool log_y) {
  const int W = 900, H = 500, left = 70, right = 20, top = 20, bottom = 50;
  cv::Mat img(H, W, CV_8UC3, cv::Scalar(255, 255, 255));
  double x0 = INFINITY, x1 = -INFINITY, y0 = INFINITY, y1 = -INFINITY;
  auto ty = [&](double y) { return log_y ? std::log10(std::max(y, 1e-6)) : y; };
  for (const auto& s : series)
    for (size_t i = 0; i < s.x.size(); ++i) {
      x0 = std::min(x0, s.x[i]), x1 = std::max(x1, s.x[i]);
      y0 = std::min(y0, ty(s.y[i])), y1 = std::max(y1, ty(s.y[i]));
    }
  if (!(x1 > x0)) x1 = x0 + 1;
  if (!(y1 > y0)) y1 = y0 + 1;
  auto px = [&](double x, double y) {
    return cv::Point(left + static_cast<int>((x - x0) / (x1 - x0) * (W - left - right)),
                     H - bottom - static_cast<int>((ty(y) - y0) / (y1 - y0) * (H - top - bottom)));
  };
  cv::rectangle(img, {left, top}, {W - right, H - bottom}, cv::Scalar(0, 0, 0), 1);
  for (int t = 0; t <= 4; ++t) {
    const double xv = x0 + (x1 - x0) * t / 4, yv = y0 + (y1 - y0) * t / 4;
    const int xp = left + (W - left - right) * t / 4, yp = H - bottom - (H - top - bottom) * t / 4;
    cv::putText(img, fmt::format("{:.2f}", xv), {xp - 15, H - bottom + 18}, cv::FONT_HERSHEY_SIMPLEX, 0.4, {0, 0, 0});
    cv::putText(img, fmt::format("{:.2f}", log_y ? std::pow(10, yv) : yv), {5, yp + 4}, cv::FONT_HERSHEY_SIMPLEX, 0.4,
                {0, 0, 0});
    cv::line(img, {xp, top}, {xp, H - bottom}, {230, 230, 230});
    cv::line(img, {left, yp}, {W - right, yp}, {230, 230, 230});
  }
  cv::putText(img, "frequency / sqrt(N)", {W / 2 - 60, H - 12}, cv::FONT_HERSHEY_SIMPLEX, 0.5, {0, 0, 0});
  cv::putText(img, y_label, {left + 5, top + 15}, cv::FONT_HERSHEY_SIMPLEX, 0.5, {0, 0, 0});
  const cv::Scalar colours[] = {{200, 60, 0}, {0, 0, 220}, {0, 150, 0}, {150, 0, 150}, {0, 140, 220}};
  for (size_t k = 0; k < series.size(); ++k) {
    const cv::Scalar c = colours[k % 5];
    for (size_t i = 1; i < series[k].x.size(); ++i)
      cv::line(img, px(series[k].x[i - 1], series[k].y[i - 1]), px(series[k].x[i], series[k].y[i]), c, 2, cv::LINE_AA);
    cv::putText(img, series[k].name, {W - right - 160, top + 20 + 18 * static_cast<int>(k)}, cv::FONT_HERSHEY_SIMPLEX,
                0.5, c, 1);
  }
  if (!cv::imwrite(file, img)) throw InputError(file, "cannot write PNG");
}

}  // namespace stipple::tools
