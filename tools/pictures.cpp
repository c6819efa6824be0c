#include "tools/pictures.hpp"

#include <opencv2/imgproc.hpp>

namespace stipple::tools {
namespace {
const cv::Scalar kClassColour[3] = {{0, 220, 255}, {0, 0, 255}, {255, 60, 0}};  // BGR: smooth, sharp, corner
}

cv::Mat draw_samples(const cv::Mat& left, const std::vector<Sample>& samples) {
  cv::Mat out;
  cv::cvtColor(left, out, cv::COLOR_GRAY2BGR);
  out = out * 0.7;
  const int r = std::max(1, std::min(out.cols, out.rows) / 300);
  // Features last, so they stay visible.
  for (int cls : {0, 1, 2})
    for (const Sample& s : samples)
      if (s.cls == cls)
        cv::circle(out, cv::Point(static_cast<int>(s.u), static_cast<int>(s.v)), r + (cls > 0), kClassColour[cls],
                   cv::FILLED, cv::LINE_AA);
  return out;
}

cv::Mat draw_classes(const cv::Mat& poi, const cv::Mat& classes, const cv::Mat& high_curvature) {
  cv::Mat out(poi.size(), CV_8UC3, cv::Scalar(0, 0, 0));
  for (int v = 0; v < poi.rows; ++v)
    for (int u = 0; u < poi.cols; ++u) {
      if (!poi.at<uint8_t>(v, u)) continue;
      cv::Vec3b c(255, 255, 255);
      if (!high_curvature.empty() && high_curvature.at<uint8_t>(v, u)) c = {255, 200, 140};
      if (!classes.empty() && classes.at<uint8_t>(v, u) == 1) c = {0, 0, 255};
      if (!classes.empty() && classes.at<uint8_t>(v, u) == 2) c = {255, 0, 0};
      out.at<cv::Vec3b>(v, u) = c;
    }
  // Corners are single pixels: ring them so they can be seen.
  if (!classes.empty())
    for (int v = 0; v < poi.rows; ++v)
      for (int u = 0; u < poi.cols; ++u)
        if (classes.at<uint8_t>(v, u) == 2) cv::circle(out, {u, v}, 4, cv::Scalar(255, 0, 0), 1);
  return out;
}

}  // namespace stipple::tools
