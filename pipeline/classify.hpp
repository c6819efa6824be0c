#pragma once
// Stage 2: pixel classification (paper: "Pixel classification", eq. 1; DESIGN.md
// reading 4).
//
// T(p) = sum of N N^T over the (2n+1)^2 window of p's neighbours reachable without
// crossing a cut edge (the text's dot is an outer product). Eigenvalues
// l1 >= l2 >= l3 of that sum, unnormalised (l1 is about the number of window pixels
// on a flat patch). High curvature where (l2 + l3) / l1 >= threshold. The
// high-curvature set is thinned (Zhang-Suen, cv::ximgproc::thinning) and spurs
// shorter than spur_length are pruned; a skeleton pixel where three or more branches
// meet is a corner, other skeleton pixels are sharp, the rest smooth.
//
// Where three creases meet, the thinned band's junction sits off the vertex (the
// band's outline rounds the vertex off: 5-6 px on BOX's bottom corner), while each
// branch follows its crease within a pixel or two further out. So each junction is
// moved to where its branches, extended as straight lines, meet (least squares), when
// that point is within corner_search pixels and on the POI; a junction with fewer than
// three branches long enough to fit (short bits of skeleton touching) is no corner.
#include <array>
#include <opencv2/core/mat.hpp>
#include <vector>

#include "pipeline/poi_graph.hpp"

namespace stipple::pipeline {

struct ClassifyOptions {
  int window = 3;           // n of eq. (1)
  double threshold = 0.05;  // (l2 + l3) / l1 at or above this: high curvature
  int spur_length = 15;     // px: skeleton branches ending freely and shorter than this are removed
  int corner_search = 8;    // px: how far a junction may move to its branches' meeting point (0: stays)
};

struct Classification {
  // CV_32FC3: per POI pixel, the invariants c2 c1 c0 of T of eq. (1) — its
  // characteristic polynomial det(l I - T) = l^3 - c2 l^2 + c1 l - c0 (trace, sum of
  // principal minors, determinant), from the window sums in double; 0 outside the POI.
  // They give the eigenvalues (invariant_eigenvalues) and the high-curvature test.
  cv::Mat invariants;
  cv::Mat high_curvature;  // CV_8UC1 255 where (l2 + l3) / l1 >= threshold
  cv::Mat skeleton;        // CV_8UC1 255 on the thinned, pruned high-curvature set
  cv::Mat classes;         // CV_8UC1 PixelClass (0 smooth, 1 sharp, 2 corner); 0 outside the POI
};

// normals: CV_32FC3 unit normals (zero outside the POI). The high-curvature test needs
// no eigenvalues (TensorBatch::test_curvature), so the invariants are kept instead:
// the fast sampler solves them only at its nodes, a tenth of the pixels.
Classification classify_pixels(const cv::Mat& normals, const PoiGraph& graph, const ClassifyOptions& options);

// The eigenvalues l1 >= l2 >= l3 of every pixel's tensor, from classify_pixels'
// `invariants`: CV_32FC3, 0 outside the POI.
cv::Mat eigenvalue_map(const cv::Mat& invariants);

// The high-curvature test on eigenvalues l1 >= l2 >= l3: (l2 + l3) / l1 >= threshold.
inline bool high_curvature(float l1, float l2, float l3, double threshold) {
  return l1 > 0 && (static_cast<double>(l2) + l3) / l1 >= threshold;
}

// Number of skeleton branches leaving pixel (u, v): the crossing number, 0 -> 1
// transitions around its 8-neighbourhood. skeleton: CV_8UC1, non-zero on the skeleton.
int branches(const cv::Mat& skeleton, int u, int v);

// The invariants c2 c1 c0 of the symmetric matrix [xx xy xz; xy yy yz; xz yz zz]:
// det(l I - T) = l^3 - c2 l^2 + c1 l - c0.
inline cv::Vec3d tensor_invariants(double xx, double xy, double xz, double yy, double yz, double zz) {
  return {xx + yy + zz, xx * yy + xx * zz + yy * zz - xy * xy - xz * xz - yz * yz,
          xx * (yy * zz - yz * yz) - xy * (xy * zz - yz * xz) + xz * (xy * yz - yy * xz)};
}

// Eigenvalues l1 >= l2 >= l3 (clamped at 0) of a symmetric positive semi-definite
// matrix with invariants c2 c1 c0: the largest root of the characteristic polynomial
// by Newton's method from an upper bound near it (from which Newton descends
// monotonically), the other two from the remaining quadratic. No trigonometry: four
// times cheaper than the closed form on this machine.
cv::Vec3d invariant_eigenvalues(double c2, double c1, double c0);

// The same from the matrix's entries.
inline cv::Vec3d tensor_eigenvalues(double xx, double xy, double xz, double yy, double yz, double zz) {
  const cv::Vec3d c = tensor_invariants(xx, xy, xz, yy, yz, zz);
  return invariant_eigenvalues(c[0], c[1], c[2]);
}

struct WindowRow;

// invariant_eigenvalues for many tensors at once (a row of pixels), vectorised: add()
// each tensor's invariants (c2 c1 c0, as float) with its column, or assign() a row's
// window sums (window_sum.hpp, 6 channels xx xy xz yy yz zz), which replaces what the
// batch held; solve(), read l1 l2 l3 (the first size() entries). Or
// test_curvature(threshold), read high: high_curvature() of what solve() would give,
// mostly without solving.
struct TensorBatch {
  std::vector<int> u;
  std::array<std::vector<float>, 3> c;  // c2, c1, c0
  std::vector<float> l1, l2, l3, late, verdict;
  std::vector<uint8_t> high;
  void add(int pixel_u, const float* invariants);
  void assign(const WindowRow& row);
  void solve();
  void test_curvature(double threshold);
  size_t size() const { return n_; }
  void clear() { n_ = 0; }

 private:
  void solve(size_t first, size_t count);
  size_t n_ = 0;
};

// Removes branches that end freely and are shorter than `length` pixels.
void prune_spurs(cv::Mat& skeleton, int length);

}  // namespace stipple::pipeline
