#include "pipeline/triangulate.hpp"

#include <cmath>
#include <limits>
#include <opencv2/core.hpp>

#include "pipeline/simd.hpp"

namespace stipple::pipeline {

namespace {

// One row: the points (x y z a pixel) of its POI pixels, NaN elsewhere; a pixel whose
// disparity is not finite or whose point lies behind the camera leaves the POI. As
// selects so that the loop vectorises (simd.hpp), with the values of the branches.
STIPPLE_AVX2_CLONE void triangulate_row(size_t n, int row, const double (&q)[4][4], const float* __restrict d,
                                        uint8_t* __restrict m, float* __restrict p) {
  const float nan = std::numeric_limits<float>::quiet_NaN();
  const double vv = row;
  double k[4][4];  // a copy in registers: the loop then vectorises
  for (int i = 0; i < 4; ++i)
    for (int j = 0; j < 4; ++j) k[i][j] = q[i][j];
  for (size_t u = 0; u < n; ++u) {
    const double in[4] = {static_cast<double>(static_cast<int>(u)), vv, static_cast<double>(d[u]), 1.0};
    double out[4];
    for (int i = 0; i < 4; ++i) out[i] = k[i][0] * in[0] + k[i][1] * in[1] + k[i][2] * in[2] + k[i][3] * in[3];
    const int ok = int{m[u] != 0} & int{out[3] > 0} & int{std::abs(d[u]) <= std::numeric_limits<float>::max()};
    const float x = static_cast<float>(out[0] / out[3]), y = static_cast<float>(out[1] / out[3]),
                z = static_cast<float>(out[2] / out[3]);
    p[3 * u] = ok ? x : nan;
    p[3 * u + 1] = ok ? y : nan;
    p[3 * u + 2] = ok ? z : nan;
    m[u] = ok ? m[u] : uint8_t{0};
  }
}

}  // namespace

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
  for (int v = 0; v < disparity.rows; ++v)
    triangulate_row(static_cast<size_t>(disparity.cols), v, q, disparity.ptr<float>(v), t.poi.ptr<uint8_t>(v),
                    t.points.ptr<float>(v));
  return t;
}

}  // namespace stipple::pipeline
