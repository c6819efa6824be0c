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

  // Row pass: per pixel, sums over its row run of 1, x, x^2, d, x d (x = u' - u); a
  // sixth channel pads the element to 24 bytes, which cv::transpose handles.
  constexpr int kH = 6;
  cv::Mat hs(h, w, CV_32FC(kH));
  cv::Mat down(h, w, CV_8UC1), poi(h, w, CV_8UC1);
  LinePrefix pre(w, 5);
  for (int v = 0; v < h; ++v) {
    const float* d = disparity.ptr<float>(v);
    pre.reset();
    for (int u = 0; u < w; ++u) {
      const bool in = g.in_poi(v * w + u);
      poi.at<uint8_t>(v, u) = in;
      down.at<uint8_t>(v, u) = g.joined(v * w + u, 2);
      const double x[5] = {in ? 1.0 : 0.0, in ? u : 0.0, in ? double(u) * u : 0.0, in ? d[u] : 0.0,
                           in ? double(u) * d[u] : 0.0};
      pre.set(u, x);
    }
    float* out = hs.ptr<float>(v);
    std::fill(out, out + static_cast<size_t>(w) * kH, 0.0f);  // the column pass sums every cell
    for_each_window_run(
        w, n, [&](int u) { return g.joined(v * w + u, 0); }, [&](int u) { return g.in_poi(v * w + u); },
        [&](int u, int lo, int hi) {
          const double s1 = pre.sum(lo, hi, 0), su = pre.sum(lo, hi, 1), suu = pre.sum(lo, hi, 2);
          const double sd = pre.sum(lo, hi, 3), sud = pre.sum(lo, hi, 4);
          float* o6 = out + static_cast<size_t>(u) * kH;
          o6[0] = static_cast<float>(s1);
          o6[1] = static_cast<float>(su - u * s1);
          o6[2] = static_cast<float>(suu - 2.0 * u * su + double(u) * u * s1);
          o6[3] = static_cast<float>(sd);
          o6[4] = static_cast<float>(sud - u * sd);
        });
  }
  cv::Mat hsT, downT, poiT;
  cv::transpose(hs, hsT);
  cv::transpose(down, downT);
  cv::transpose(poi, poiT);

  // Column pass on the transposed sums (row u of hsT is column u): sums of the row sums
  // with y = v' - v moments, then the 3x3 solve. Output: normal x y z and the fitted
  // disparity, transposed.
  cv::Mat outT(w, h, CV_32FC4);  // read only at POI cells
  size_t degenerate = 0;
  LinePrefix col(h, 9);
  for (int u = 0; u < w; ++u) {
    const float* hv = hsT.ptr<float>(u);
    const uint8_t* jv = downT.ptr<uint8_t>(u);
    const uint8_t* mv = poiT.ptr<uint8_t>(u);
    col.reset();
    for (int v = 0; v < h; ++v) {
      const float* x6 = hv + static_cast<size_t>(v) * kH;
      const double vv = v;
      const double x[9] = {x6[0], x6[1], x6[2], x6[3], x6[4], vv * x6[0], vv * vv * x6[0], vv * x6[1], vv * x6[3]};
      col.set(v, x);
    }
    float* out = outT.ptr<float>(u);
    for_each_window_run(
        h, n, [&](int v) { return jv[v] != 0; }, [&](int v) { return mv[v] != 0; },
        [&](int v, int lo, int hi) {
          const double S1 = col.sum(lo, hi, 0), Sx = col.sum(lo, hi, 1), Sxx = col.sum(lo, hi, 2);
          const double Sd = col.sum(lo, hi, 3), Sxd = col.sum(lo, hi, 4);
          const double vv = v;
          const double Sy = col.sum(lo, hi, 5) - vv * S1;
          const double Syy = col.sum(lo, hi, 6) - 2 * vv * col.sum(lo, hi, 5) + vv * vv * S1;
          const double Sxy = col.sum(lo, hi, 7) - vv * Sx;
          const double Syd = col.sum(lo, hi, 8) - vv * Sd;
          // Normal equations of d = a x + b y + c over the window, by Cramer's rule:
          // [Sxx Sxy Sx; Sxy Syy Sy; Sx Sy S1] (a b c) = (Sxd Syd Sd).
          const double m00 = Syy * S1 - Sy * Sy, m01 = Sxy * S1 - Sy * Sx, m02 = Sxy * Sy - Syy * Sx;
          const double det = Sxx * m00 - Sxy * m01 + Sx * m02;
          // A degenerate window (a line of pixels, too few points) has no plane: keep its
          // mean disparity and a fronto-parallel normal.
          double a = 0, b = 0, c = Sd / S1;
          if (S1 >= 6 && std::abs(det) > 1e-6 * S1 * S1 * S1) {
            a = (Sxd * m00 - Sxy * (Syd * S1 - Sy * Sd) + Sx * (Syd * Sy - Syy * Sd)) / det;
            b = (Sxx * (Syd * S1 - Sy * Sd) - Sxd * m01 + Sx * (Sxy * Sd - Syd * Sx)) / det;
            c = (Sxx * (Syy * Sd - Sy * Syd) - Sxy * (Sxy * Sd - Sx * Syd) + Sxd * m02) / det;
          } else {
            ++degenerate;
          }
          // c is the fitted disparity at (u, v); the plane in absolute coordinates is
          // d = a u' + b v' + (c - a u - b v).
          const double C = c - a * u - b * vv;
          double nx = a, ny = b, nz = (C + offset - a * q03 - b * q13) / q23;
          const double len = std::sqrt(nx * nx + ny * ny + nz * nz);
          if (len > 0) nx /= len, ny /= len, nz /= len;
          // Towards the camera: the pixel's ray and the normal point against each other.
          if (nx * (u + q03) + ny * (vv + q13) + nz * q23 > 0) nx = -nx, ny = -ny, nz = -nz;
          float* o4 = out + static_cast<size_t>(v) * 4;
          o4[0] = static_cast<float>(nx);
          o4[1] = static_cast<float>(ny);
          o4[2] = static_cast<float>(nz);
          o4[3] = static_cast<float>(c);
        });
  }
  cv::Mat out;
  cv::transpose(outT, out);
  Normals r;
  r.degenerate = degenerate;
  r.normals.create(h, w, CV_32FC3);
  r.disparity.create(h, w, CV_32FC1);
  const float nan = std::numeric_limits<float>::quiet_NaN();
  for (int v = 0; v < h; ++v) {
    const float* o4 = out.ptr<float>(v);
    const float* d = disparity.ptr<float>(v);
    auto* nrm = r.normals.ptr<cv::Vec3f>(v);
    float* dd = r.disparity.ptr<float>(v);
    for (int u = 0; u < w; ++u, o4 += 4) {
      const bool in = g.in_poi(v * w + u);
      nrm[u] = in ? cv::Vec3f(o4[0], o4[1], o4[2]) : cv::Vec3f(0, 0, 0);
      dd[u] = !in ? nan : (o.smooth ? o4[3] : d[u]);
    }
  }
  return r;
}

}  // namespace stipple::pipeline
