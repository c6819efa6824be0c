#include "pipeline/normals.hpp"

#include <cmath>
#include <limits>
#include <opencv2/core.hpp>

#include "pipeline/simd.hpp"
#include "pipeline/window_sum.hpp"

namespace stipple::pipeline {

namespace {

struct PlaneConstants {
  double q03, q13, q23, offset;  // from Q; offset: Middlebury's doffs
};
constexpr int kOut = 5;  // per pixel: the normal, the fitted disparity, 1 if degenerate

// The plane fits of n pixels of row v, from their window sums (channel c of pixel i
// at S[c * stride + i]; u[i] its column) to out (channel c at out[c * stride + i]).
// A division and a square root per pixel make one pixel a chain of latencies; as
// selects instead of branches the loop vectorises over the row (simd.hpp: cloned for
// AVX2), with the same values as the branches.
STIPPLE_AVX2_CLONE void fit_planes(size_t n, size_t stride, int row, const PlaneConstants& k,
                                   const double* __restrict u_of, const double* __restrict S, float* __restrict out) {
  const double vv = row, q03 = k.q03, q13 = k.q13, q23 = k.q23, offset = k.offset;
  for (size_t i = 0; i < n; ++i) {
    const double u = u_of[i];
    const auto sum = [&](size_t c) { return S[c * stride + i]; };
    const double S1 = sum(0), Sx = sum(1), Sxx = sum(2), Sd = sum(3), Sxd = sum(4);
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
    const bool plane = S1 >= 6 && std::abs(det) > 1e-6 * S1 * S1 * S1;
    const double inv = 1 / (plane ? det : 1.0);  // one division, not three
    const double a = plane ? (Sxd * m00 - Sxy * (Syd * S1 - Sy * Sd) + Sx * (Syd * Sy - Syy * Sd)) * inv : 0.0;
    const double b = plane ? (Sxx * (Syd * S1 - Sy * Sd) - Sxd * m01 + Sx * (Sxy * Sd - Syd * Sx)) * inv : 0.0;
    const double c = plane ? (Sxx * (Syy * Sd - Sy * Syd) - Sxy * (Sxy * Sd - Sx * Syd) + Sxd * m02) * inv : Sd / S1;
    // c is the fitted disparity at (u, v); the plane in absolute coordinates is
    // d = a u' + b v' + (c - a u - b v).
    const double C = c - a * u - b * vv;
    double nx = a, ny = b, nz = (C + offset - a * q03 - b * q13) / q23;
    const double len = std::sqrt(nx * nx + ny * ny + nz * nz);
    const double inv_len = 1 / (len > 0 ? len : 1.0);
    nx *= inv_len, ny *= inv_len, nz *= inv_len;
    // Towards the camera: the pixel's ray and the normal point against each other.
    const bool away = nx * (u + q03) + ny * (vv + q13) + nz * q23 > 0;
    out[i] = static_cast<float>(away ? -nx : nx);
    out[stride + i] = static_cast<float>(away ? -ny : ny);
    out[2 * stride + i] = static_cast<float>(away ? -nz : nz);
    out[3 * stride + i] = static_cast<float>(c);
    out[4 * stride + i] = plane ? 0.0f : 1.0f;
  }
}

}  // namespace

// Cloned for AVX2 (simd.hpp) as a whole: the window sums' row loops inline here.
STIPPLE_AVX2_CLONE Normals estimate_normals(const cv::Mat& disparity, const PoiGraph& g, const cv::Mat& Q,
                                            const NormalsOptions& o) {
  CV_CheckTypeEQ(disparity.type(), CV_32FC1, "disparity px");
  CV_CheckTypeEQ(Q.type(), CV_64FC1, "Q");
  CV_CheckEQ(disparity.cols, g.width(), "");
  CV_CheckEQ(disparity.rows, g.height(), "");
  CV_Assert(Q.at<double>(3, 2) != 0 && Q.at<double>(2, 3) != 0);
  const int w = g.width(), h = g.height(), n = o.window;
  const double q03 = Q.at<double>(0, 3), q13 = Q.at<double>(1, 3), q23 = Q.at<double>(2, 3);
  const double offset = Q.at<double>(3, 3) / Q.at<double>(3, 2);  // Middlebury: doffs

  Normals r;
  // Filled row by row below (outside the POI: a zero normal, NaN disparity): a
  // whole-image fill first would write both images to memory twice.
  r.normals.create(h, w, CV_32FC3);
  r.disparity.create(h, w, CV_32FC1);

  // Row pass: per pixel, sums over its row run of 1, x, x^2, d, x d (x = u' - u); then
  // lifted to the column pass's channels, with y = v' - v moments: the row sums and
  // v' times (1, v' 1, x, d).
  constexpr int kR = 5, kC = 9;
  LinePrefix<kR> pre(w);
  const auto row_values = [&](int v, double* x) STIPPLE_LAMBDA_INLINE {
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
          double* y = x + u;  // channel c at y[c * w]
          y[0] = s1, y[w] = sx, y[2 * w] = suu - 2.0 * u * su + double(u) * u * s1, y[3 * w] = sd;
          y[4 * w] = sud - u * sd, y[5 * w] = vv * s1, y[6 * w] = vv * vv * s1, y[7 * w] = vv * sx;
          y[8 * w] = vv * sd;
        });
  };

  // Column pass: a row's plane fits solved together (fit_planes), written in place.
  const auto stride = static_cast<size_t>(w);
  std::vector<double> us(stride);
  std::vector<float> out(kOut * stride);
  const PlaneConstants k{q03, q13, q23, offset};
  size_t degenerate = 0;
  for_each_window_row<kC>(g, n, row_values, [&](const WindowRow& row) {
    const size_t m = row.size;
    for (size_t i = 0; i < m; ++i) us[i] = row.u[i];
    fit_planes(m, row.stride, row.v, k, us.data(), row.sums, out.data());
    auto* nrm = r.normals.ptr<cv::Vec3f>(row.v);
    auto* disp = r.disparity.ptr<float>(row.v);
    std::fill(nrm, nrm + w, cv::Vec3f(0, 0, 0));
    std::fill(disp, disp + w, std::numeric_limits<float>::quiet_NaN());
    const float* d = disparity.ptr<float>(row.v);
    for (size_t i = 0; i < m; ++i) {
      const int u = row.u[i];
      nrm[u] = cv::Vec3f(out[i], out[stride + i], out[2 * stride + i]);
      disp[u] = o.smooth ? out[3 * stride + i] : d[u];
      degenerate += out[4 * stride + i] != 0;
    }
  });
  r.degenerate = degenerate;
  return r;
}

}  // namespace stipple::pipeline
