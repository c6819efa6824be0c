#include "pipeline/triangulate.hpp"

#include <cmath>
#include <limits>
#include <opencv2/core.hpp>

namespace stipple::pipeline {

Triangulation triangulate(const cv::Mat& disparity, const cv::Mat& poi, const cv::Mat& Q) {
  CV_CheckTypeEQ(disparity.type(), CV_32FC1, "disparity in px, float");
  CV_CheckTypeEQ(poi.type(), CV_8UC1, "POI mask");
  CV_CheckEQ(Q.rows, 4, "Q is 4x4");
  CV_CheckEQ(Q.cols, 4, "Q is 4x4");
  CV_CheckTypeEQ(Q.type(), CV_64FC1, "Q is CV_64F");
  CV_Assert(disparity.size() == poi.size());

  double q[4][4];
  for (int i = 0; i < 4; ++i)
    for (int j = 0; j < 4; ++j) q[i][j] = Q.at<double>(i, j);
  Triangulation t;
  t.points.create(disparity.size(), CV_32FC3);
  t.poi = poi.clone();
  const float nan = std::numeric_limits<float>::quiet_NaN();
  for (int v = 0; v < disparity.rows; ++v) {
    const auto* d = disparity.ptr<float>(v);
    auto* m = t.poi.ptr<uint8_t>(v);
    auto* p = t.points.ptr<cv::Vec3f>(v);
    for (int u = 0; u < disparity.cols; ++u) {
      p[u] = {nan, nan, nan};
      if (!m[u]) continue;
      const double in[4] = {static_cast<double>(u), static_cast<double>(v), static_cast<double>(d[u]), 1.0};
      double out[4];
      for (int i = 0; i < 4; ++i) out[i] = q[i][0] * in[0] + q[i][1] * in[1] + q[i][2] * in[2] + q[i][3] * in[3];
      if (!(out[3] > 0) || !std::isfinite(d[u])) {
        m[u] = 0;
        continue;
      }
      p[u] = {static_cast<float>(out[0] / out[3]), static_cast<float>(out[1] / out[3]),
              static_cast<float>(out[2] / out[3])};
    }
  }
  return t;
}

}  // namespace stipple::pipeline
