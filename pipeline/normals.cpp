#include "pipeline/normals.hpp"

#include <cmath>
#include <limits>
#include <opencv2/core.hpp>

#include "pipeline/window_sum.hpp"

namespace stipple::pipeline {

Normals estimate_normals(const cv::Mat& disparity, const PoiGraph& g, const cv::Mat& Q, const NormalsOptions& o) {
  CV_CheckTypeEQ(disparity.type(), CV_32FC1, "disparity px");
  CV_CheckTypeEQ(Q.type(), CV_64FC1, "Q");
  CV_CheckEQ(disparity.cols, g.width(), "");
  CV_CheckEQ(disparity.rows, g.height(), "");
  CV_Assert(Q.at<double>(3, 2) != 0 && Q.at<double>(2, 3) != 0);
  const int w = g.width(), h = g.height(), n = o.window;
  const double q03 = Q.at<double>(0, 3), q13 = Q.at<double>(1, 3), q23 = Q.at<double>(2, 3);
  const double offset = Q.at<double>(3, 3) / Q.at<double>(3, 2);  // Middlebury: doffs

  Normals r;
  r.normals = cv::Mat(h, w, CV_32FC3, cv::Scalar::all(0));
  r.disparity = cv::Mat(h, w, CV_32FC1, cv::Scalar::all(std::numeric_limits<float>::quiet_NaN()));

  // Row pass: per pixel, sums over its row run of 1, x, x^2, d, x d (x = u' - u); then
  // lifted to the column pass's channels, with y = v' - v moments: the row sums and
  // v' times (1, v' 1, x, d).
  constexpr int kR = 5, kC = 9;
  LinePrefix<kR> pre(w);
  const auto row_values = [&](int v, double* x) {
    const float* d = disparity.ptr<float>(v);
    pre.reset();
    for (int u = 0; u < w; ++u) {
      const bool in = g.in_poi(v * w + u);
      const double m[kR] = {in ? 1.0 : 0.0, in ? u : 0.0, in ? double(u) * u : 0.0, in ? d[u] : 0.0,
                            in ? double(u) * d[u] : 0.0};
      pre.set(u, m);
    }
    std::fill(x, x + static_cast<size_t>(w) * kC, 0.0);
    const double vv = v;
    for_each_window_run(
        w, n, [&](int u) { return g.joined(v * w + u, 0); }, [&](int u) { return g.in_poi(v * w + u); },
        [&](int u, int lo, int hi) {
          const double s1 = pre.sum(lo, hi, 0), su = pre.sum(lo, hi, 1), suu = pre.sum(lo, hi, 2);
          const double sd = pre.sum(lo, hi, 3), sud = pre.sum(lo, hi, 4);
          const double sx = su - u * s1;
          double* y = x + static_cast<size_t>(u) * kC;
          y[0] = s1, y[1] = sx, y[2] = suu - 2.0 * u * su + double(u) * u * s1, y[3] = sd, y[4] = sud - u * sd;
          y[5] = vv * s1, y[6] = vv * vv * s1, y[7] = vv * sx, y[8] = vv * sd;
        });
  };

  // Column pass: the window sums, then the 3x3 solve, written in place.
  size_t degenerate = 0;
  for_each_window_sum<kC>(g, n, row_values, [&](int u, int v, const double* lo, const double* hi) {
    const auto sum = [&](int c) { return hi[c] - lo[c]; };
    const double S1 = sum(0), Sx = sum(1), Sxx = sum(2), Sd = sum(3), Sxd = sum(4);
    const double vv = v;
    const double Sy = sum(5) - vv * S1;
    const double Syy = sum(6) - 2 * vv * sum(5) + vv * vv * S1;
    const double Sxy = sum(7) - vv * Sx;
    const double Syd = sum(8) - vv * Sd;
    // Normal equations of d = a x + b y + c over the window, by Cramer's rule:
    // [Sxx Sxy Sx; Sxy Syy Sy; Sx Sy S1] (a b c) = (Sxd Syd Sd).
    const double m00 = Syy * S1 - Sy * Sy, m01 = Sxy * S1 - Sy * Sx, m02 = Sxy * Sy - Syy * Sx;
    const double det = Sxx * m00 - Sxy * m01 + Sx * m02;
    // A degenerate window (a line of pixels, too few points) has no plane: keep its
    // mean disparity and a fronto-parallel normal.
    double a = 0, b = 0, c = Sd / S1;
    if (S1 >= 6 && std::abs(det) > 1e-6 * S1 * S1 * S1) {
      const double inv = 1 / det;  // one division, not three: the loop is division-bound
      a = (Sxd * m00 - Sxy * (Syd * S1 - Sy * Sd) + Sx * (Syd * Sy - Syy * Sd)) * inv;
      b = (Sxx * (Syd * S1 - Sy * Sd) - Sxd * m01 + Sx * (Sxy * Sd - Syd * Sx)) * inv;
      c = (Sxx * (Syy * Sd - Sy * Syd) - Sxy * (Sxy * Sd - Sx * Syd) + Sxd * m02) * inv;
    } else {
      ++degenerate;
    }
    // c is the fitted disparity at (u, v); the plane in absolute coordinates is
    // d = a u' + b v' + (c - a u - b v).
    const double C = c - a * u - b * vv;
    double nx = a, ny = b, nz = (C + offset - a * q03 - b * q13) / q23;
    const double len = std::sqrt(nx * nx + ny * ny + nz * nz);
    if (len > 0) {
      const double inv_len = 1 / len;
      nx *= inv_len, ny *= inv_len, nz *= inv_len;
    }
    // Towards the camera: the pixel's ray and the normal point against each other.
    if (nx * (u + q03) + ny * (vv + q13) + nz * q23 > 0) nx = -nx, ny = -ny, nz = -nz;
    r.normals.at<cv::Vec3f>(v, u) = cv::Vec3f(static_cast<float>(nx), static_cast<float>(ny), static_cast<float>(nz));
    r.disparity.at<float>(v, u) = o.smooth ? static_cast<float>(c) : disparity.at<float>(v, u);
  });
  r.degenerate = degenerate;
  return r;
}

}  // namespace stipple::pipeline
