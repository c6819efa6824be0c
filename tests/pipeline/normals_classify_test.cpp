// Normals, classification and radii on exact synthetic disparity maps: planes, a
// crease, a corner where three planes meet, and a depth discontinuity.
#include <gtest/gtest.h>

#include <cmath>
#include <functional>
#include <opencv2/core.hpp>
#include <string>

#include "common/types/sample_cloud.hpp"
#include "pipeline/classify.hpp"
#include "pipeline/normals.hpp"
#include "pipeline/radius.hpp"
#include "pipeline/triangulate.hpp"
#include "pipeline/window_sum.hpp"

namespace stipple::pipeline {
namespace {

constexpr double kF = 500, kCx = 160, kCy = 120, kB = 0.1;
const cv::Mat kQ = (cv::Mat_<double>(4, 4) << 1, 0, 0, -kCx, 0, 1, 0, -kCy, 0, 0, 0, kF, 0, 0, 1 / kB, 0);

// A scene as planes: each pixel takes the nearest plane its ray hits (n . X = h,
// n towards the camera). Returns the disparity f B / Z.
struct Plane {
  cv::Vec3d n;
  double h;
};
cv::Mat render(const std::vector<Plane>& planes, int w = 320, int h = 240, cv::Mat* id = nullptr) {
  cv::Mat d(h, w, CV_32FC1, cv::Scalar(std::numeric_limits<float>::quiet_NaN()));
  if (id) *id = cv::Mat(h, w, CV_8UC1, cv::Scalar(255));
  for (int v = 0; v < h; ++v)
    for (int u = 0; u < w; ++u) {
      const cv::Vec3d ray((u - kCx) / kF, (v - kCy) / kF, 1.0);
      double best = INFINITY;
      int which = -1;
      for (size_t i = 0; i < planes.size(); ++i) {
        const double t = planes[i].h / planes[i].n.dot(ray);  // Z of the hit (ray has z = 1)
        if (t > 0 && t < best) {
          best = t;
          which = static_cast<int>(i);
        }
      }
      if (which < 0) continue;
      d.at<float>(v, u) = static_cast<float>(kF * kB / best);
      if (id) id->at<uint8_t>(v, u) = static_cast<uint8_t>(which);
    }
  return d;
}

cv::Vec3d unit(cv::Vec3d v) {
  return v / cv::norm(v);
}

struct Fixture {
  cv::Mat disparity, poi;
  PoiGraph graph;
  Normals normals;
  explicit Fixture(const cv::Mat& d, int window = 3) : disparity(d) {
    poi = cv::Mat(d.size(), CV_8UC1);
    for (int v = 0; v < d.rows; ++v)
      for (int u = 0; u < d.cols; ++u) poi.at<uint8_t>(v, u) = std::isfinite(d.at<float>(v, u)) ? 255 : 0;
    graph = PoiGraph(poi, d, {});
    NormalsOptions o;
    o.window = window;
    normals = estimate_normals(d, graph, kQ, o);
  }
};

TEST(Normals, ExactOnATiltedPlaneAndOrientedTowardsTheCamera) {
  // Occupies the whole image: a plane tilted about both axes, facing the camera.
  const cv::Vec3d n = unit({0.3, -0.4, -1.0});
  Fixture fx(render({{n, -1.5}}));
  const int w = fx.poi.cols, h = fx.poi.rows;
  double worst = 0;
  for (int v = 0; v < h; v += 7)
    for (int u = 0; u < w; u += 7) {
      const cv::Vec3f m = fx.normals.normals.at<cv::Vec3f>(v, u);
      worst = std::max(worst, std::acos(std::min(1.0, cv::Vec3d(m).dot(n))));
      EXPECT_NEAR(cv::norm(m), 1.0, 1e-5);
    }
  EXPECT_LT(worst, 1e-3) << "radians";  // planes are planes in disparity space: the fit is exact
  // The fitted disparity is the plane's disparity.
  EXPECT_NEAR(fx.normals.disparity.at<float>(100, 100), fx.disparity.at<float>(100, 100), 1e-3);
}

TEST(Normals, NeverAcrossACutEdge) {
  // A near plane on the left half, a far plane behind: a depth discontinuity.
  cv::Mat d = render({{unit({0, 0, -1}), -3.0}});
  cv::Mat near = render({{unit({0.5, 0, -1}), -1.0}});
  for (int v = 0; v < d.rows; ++v)
    for (int u = 0; u < 160; ++u) d.at<float>(v, u) = near.at<float>(v, u);
  Fixture fx(d, 6);
  // Right next to the discontinuity each side keeps its own normal.
  const cv::Vec3d left = cv::Vec3d(fx.normals.normals.at<cv::Vec3f>(120, 159));
  const cv::Vec3d right = cv::Vec3d(fx.normals.normals.at<cv::Vec3f>(120, 160));
  EXPECT_GT(left.dot(unit({0.5, 0, -1})), 0.9999);
  EXPECT_GT(right.dot(cv::Vec3d(0, 0, -1)), 0.9999);
}

// Two planes meeting in a vertical crease (a convex "roof" seen from the front).
cv::Mat crease(cv::Mat* id = nullptr) {
  return render({{unit({-0.6, 0, -1}), -1.2}, {unit({0.6, 0, -1}), -1.2}}, 320, 240, id);
}

TEST(Classify, FlatIsSmoothAndACreaseIsOneSharpLine) {
  {
    Fixture fx(render({{unit({0.2, 0.1, -1}), -1.5}}));
    const Classification c = classify_pixels(fx.normals.normals, fx.graph, {});
    EXPECT_EQ(cv::countNonZero(c.classes), 0);
    EXPECT_EQ(cv::countNonZero(c.high_curvature), 0);
    const cv::Vec3f l = eigenvalue_map(c.invariants).at<cv::Vec3f>(100, 100);
    EXPECT_NEAR(l[0], 49.0, 1e-3);  // unnormalised: l1 is the window's pixel count on a plane
    EXPECT_NEAR(l[1], 0.0, 1e-4);
  }
  cv::Mat id;
  Fixture fx(crease(&id));
  const Classification c = classify_pixels(fx.normals.normals, fx.graph, {});
  // The crease is the column where the plane id changes.
  int sharp = 0, off = 0;
  for (int v = 0; v < id.rows; ++v)
    for (int u = 0; u < id.cols; ++u) {
      if (c.classes.at<uint8_t>(v, u) != static_cast<uint8_t>(PixelClass::Sharp)) continue;
      ++sharp;
      int du = 99;
      for (int x = 1; x < id.cols; ++x)
        if (id.at<uint8_t>(v, x) != id.at<uint8_t>(v, x - 1)) du = std::min(du, std::abs(u - x));
      off += du > 2;
    }
  EXPECT_GT(sharp, id.rows * 8 / 10) << "a line along the crease";
  EXPECT_EQ(off, 0) << "every sharp pixel within 2 px of the crease";
  EXPECT_EQ(cv::countNonZero(c.classes == static_cast<uint8_t>(PixelClass::Corner)), 0);
}

TEST(Classify, ThreePlanesMeetInACorner) {
  // A cube corner pointing at the camera: three planes, three creases, one vertex.
  const cv::Vec3d a = unit({1, 0.6, -1}), b = unit({-1, 0.6, -1}), c3 = unit({0, -1, -0.6});
  const cv::Vec3d X(0.0, 0.0, 1.0);  // the vertex, on the optical axis
  const cv::Mat d = render({{-a, -a.dot(X)}, {-b, -b.dot(X)}, {-c3, -c3.dot(X)}});
  Fixture fx(d);
  const Classification c = classify_pixels(fx.normals.normals, fx.graph, {});
  double nearest = INFINITY;
  for (int v = 0; v < d.rows; ++v)
    for (int u = 0; u < d.cols; ++u)
      if (c.classes.at<uint8_t>(v, u) == static_cast<uint8_t>(PixelClass::Corner))
        nearest = std::min(nearest, std::hypot(u - kCx, v - kCy));
  EXPECT_LE(nearest, 3.0) << "a corner pixel within 3 px of the projected vertex";
}

TEST(Classify, SpursAreBranchesAndJunctionsCount) {
  cv::Mat s = cv::Mat::zeros(30, 40, CV_8UC1);
  for (int u = 2; u < 38; ++u) s.at<uint8_t>(15, u) = 255;   // a long line
  for (int v = 12; v < 15; ++v) s.at<uint8_t>(v, 20) = 255;  // a 3-pixel spur off it
  EXPECT_EQ(branches(s, 20, 15), 3);
  EXPECT_EQ(branches(s, 10, 15), 2);
  EXPECT_EQ(branches(s, 2, 15), 1);
  prune_spurs(s, 6);
  EXPECT_EQ(s.at<uint8_t>(12, 20), 0);
  EXPECT_EQ(s.at<uint8_t>(14, 20), 0);
  EXPECT_EQ(s.at<uint8_t>(15, 20), 255) << "the junction stays";
  EXPECT_EQ(cv::countNonZero(s), 36) << "the line stays whole";
  cv::Mat dot = cv::Mat::zeros(10, 10, CV_8UC1);
  dot.at<uint8_t>(5, 5) = dot.at<uint8_t>(5, 6) = 255;
  prune_spurs(dot, 6);
  EXPECT_EQ(cv::countNonZero(dot), 0) << "short isolated bits go";
}

// Against OpenCV's Jacobi solver on sums of n n^T as the classifier builds them: flat
// windows (one normal), creases (two), corners (three) and scattered normals; and the
// batched solver against the scalar one.
TEST(Classify, TensorEigenvaluesMatchAJacobiSolver) {
  cv::RNG rng(7);
  TensorBatch batch;
  std::vector<cv::Vec3d> expected;
  const auto unit = [&] {
    cv::Vec3d n(rng.gaussian(1), rng.gaussian(1), rng.gaussian(1));
    return n / cv::norm(n);
  };
  for (int trial = 0; trial < 2000; ++trial) {
    const int kinds = 1 + trial % 4;  // 4: scattered
    std::vector<cv::Vec3d> axes;
    for (int k = 0; k < std::min(kinds, 3); ++k) axes.push_back(unit());
    cv::Matx33d T = cv::Matx33d::zeros();
    const int pixels = 9 + trial % 40;
    for (int i = 0; i < pixels; ++i) {
      cv::Vec3d n = kinds == 4 ? unit() : axes[static_cast<size_t>(i) % axes.size()];
      n += cv::Vec3d(rng.gaussian(1e-3), rng.gaussian(1e-3), rng.gaussian(1e-3));  // stereo noise
      T += n * n.t();
    }
    cv::Mat values;
    cv::eigen(cv::Mat(T), values);  // descending
    const cv::Vec3d l = tensor_eigenvalues(T(0, 0), T(0, 1), T(0, 2), T(1, 1), T(1, 2), T(2, 2));
    for (int k = 0; k < 3; ++k)
      ASSERT_NEAR(l[k], std::max(0.0, values.at<double>(k)), 1e-6 * pixels) << "trial " << trial << " l" << k + 1;
    // The batched solver (what classify_pixels runs) on the float invariants it is given.
    const cv::Vec3d k = tensor_invariants(T(0, 0), T(0, 1), T(0, 2), T(1, 1), T(1, 2), T(2, 2));
    const float t[3] = {static_cast<float>(k[0]), static_cast<float>(k[1]), static_cast<float>(k[2])};
    batch.add(trial, t);
    expected.push_back(invariant_eigenvalues(t[0], t[1], t[2]));
  }
  batch.solve();
  ASSERT_EQ(batch.size(), expected.size());
  for (size_t i = 0; i < batch.size(); ++i) {
    const float got[3] = {batch.l1[i], batch.l2[i], batch.l3[i]};
    for (int k = 0; k < 3; ++k)
      ASSERT_NEAR(got[k], expected[i][k], 1e-5 * std::max(1.0, expected[i][0])) << "batch " << i << " l" << k + 1;
  }
}

// The high-curvature test without eigenvalues (TensorBatch::test_curvature) gives the
// test on the solver's eigenvalues exactly, even with the threshold on a tensor's own
// ratio, where only solving can tell; and outside [0, 1), where it solves all.
TEST(Classify, CurvatureTestAgreesWithTheEigenvaluesAtTheThreshold) {
  cv::RNG rng(11);
  TensorBatch batch;
  for (int trial = 0; trial < 400; ++trial) {
    cv::Matx33d T = cv::Matx33d::zeros();
    const int pixels = 9 + trial % 41;
    const double spread = 0.02 * (trial % 20);  // flat windows to creases and corners
    for (int i = 0; i < pixels; ++i) {
      cv::Vec3d n(rng.gaussian(spread), rng.gaussian(spread), 1.0);
      n /= cv::norm(n);
      T += n * n.t();
    }
    const cv::Vec3d k = tensor_invariants(T(0, 0), T(0, 1), T(0, 2), T(1, 1), T(1, 2), T(2, 2));
    const float t[3] = {static_cast<float>(k[0]), static_cast<float>(k[1]), static_cast<float>(k[2])};
    batch.add(trial, t);
  }
  batch.solve();
  const std::vector<float> l1 = batch.l1, l2 = batch.l2, l3 = batch.l3;
  const size_t n = batch.size();
  std::vector<double> ratio(n);
  for (size_t i = 0; i < n; ++i) ratio[i] = (static_cast<double>(l2[i]) + l3[i]) / l1[i];
  const auto expect_as_solved = [&](double threshold, const std::string& what) {
    batch.test_curvature(threshold);
    for (size_t i = 0; i < n; ++i)
      ASSERT_EQ(batch.high[i] != 0, high_curvature(l1[i], l2[i], l3[i], threshold))
          << what << ", tensor " << i << ": ratio " << ratio[i] << ", threshold " << threshold;
  };
  for (double threshold : {0.0, 0.01, 0.05, 0.2, 0.6, 0.99, 1.0, 1.5, -0.1}) expect_as_solved(threshold, "fixed");
  int curved = 0;
  for (size_t i = 0; i < n; i += 7) {
    if (ratio[i] >= 1) continue;
    ++curved;
    expect_as_solved(ratio[i], "on the ratio");
    EXPECT_TRUE(batch.high[i]) << "tensor " << i;
    expect_as_solved(std::nextafter(ratio[i], 2.0), "just above the ratio");
    EXPECT_FALSE(batch.high[i]) << "tensor " << i;
  }
  EXPECT_GT(curved, 40);
  // And over a whole image: the classifier's set is the test on the eigenvalue map.
  Fixture fx(crease());
  const Classification c = classify_pixels(fx.normals.normals, fx.graph, {});
  const cv::Mat e = eigenvalue_map(c.invariants);
  int high = 0;
  for (int v = 0; v < e.rows; ++v)
    for (int u = 0; u < e.cols; ++u) {
      const cv::Vec3f l = e.at<cv::Vec3f>(v, u);
      ASSERT_EQ(c.high_curvature.at<uint8_t>(v, u) != 0, high_curvature(l[0], l[1], l[2], ClassifyOptions{}.threshold))
          << "pixel (" << u << ", " << v << ")";
      high += c.high_curvature.at<uint8_t>(v, u) != 0;
    }
  EXPECT_GT(high, 100);
}

TEST(Radius, EquationsTwoAndThree) {
  EXPECT_NEAR(base_radius(90000, 100, 0.002), (1.0 / 3.0) * 30 * 0.002, 1e-12);
  cv::Mat poi(1, 3, CV_8UC1, cv::Scalar(255)), cls(1, 3, CV_8UC1), eig(1, 3, CV_32FC3);
  cls.at<uint8_t>(0, 0) = 0;
  cls.at<uint8_t>(0, 1) = 1;
  cls.at<uint8_t>(0, 2) = 2;
  eig.setTo(cv::Scalar(40.0f, 0.2f, 0.05f));
  const cv::Mat f = relative_radius(poi, cls, eig, {}, false);
  EXPECT_NEAR(f.at<float>(0, 0), 1 + std::exp(-6 * 0.2) + std::exp(-6 * 0.05), 1e-6);
  EXPECT_NEAR(f.at<float>(0, 1), 1 + std::exp(-8 * 0.2) + std::exp(-8 * 0.05), 1e-6);
  EXPECT_EQ(f.at<float>(0, 2), 1.0f);
  const cv::Mat u = relative_radius(poi, cls, eig, {}, true);
  EXPECT_EQ(cv::countNonZero(u != 1.0f), 0);
}

// The streamed window sums against their definition, by brute force: for POI pixel
// (u, v), every pixel reached by going along its column (joined edges, at most n rows)
// and then along that row (joined edges, at most n columns). A random POI with holes
// and disparity steps that cut edges; several window sizes.
TEST(WindowSum, EqualsTheLShapedReachableWindowByBruteForce) {
  const int w = 37, h = 29;
  cv::RNG rng(7);
  cv::Mat poi(h, w, CV_8UC1), d(h, w, CV_32FC1), value(h, w, CV_32FC1);
  for (int v = 0; v < h; ++v)
    for (int u = 0; u < w; ++u) {
      poi.at<uint8_t>(v, u) = rng.uniform(0, 100) < 85 ? 255 : 0;
      d.at<float>(v, u) = 20.0f + (u > 20 ? 5.0f : 0.0f) + (v % 9 == 0 ? 3.0f : 0.0f);  // steps: cuts
      value.at<float>(v, u) = static_cast<float>(rng.uniform(-4, 5));
    }
  const PoiGraph g(poi, d, {});
  size_t cut = 0;
  for (int p = 0; p < w * h; ++p) cut += g.in_poi(p) && p % w + 1 < w && g.in_poi(p + 1) && !g.joined(p, 0);
  ASSERT_GT(cut, 10u);  // the steps really cut
  for (int n : {1, 2, 5}) {
    // Brute force.
    // Steps from (u, v) towards (du, dv) along joined edges, at most `limit`.
    const auto run = [&](int u, int v, int du, int dv, int limit) {
      int k = 0;
      for (; k < limit; ++k) {
        const int u1 = u + du * k, v1 = v + dv * k, u2 = u1 + du, v2 = v1 + dv;
        if (u2 < 0 || v2 < 0 || u2 >= w || v2 >= h) break;
        // The pair's forward edge: from its left (dir 0: right) or upper (dir 2: down) pixel.
        if (!g.joined(std::min(v1, v2) * w + std::min(u1, u2), du ? 0 : 2)) break;
      }
      return k;
    };
    cv::Mat expect(h, w, CV_64FC2, cv::Scalar::all(0));
    for (int v = 0; v < h; ++v)
      for (int u = 0; u < w; ++u) {
        if (!g.in_poi(v * w + u)) continue;
        cv::Vec2d sum(0, 0);
        for (int v2 = v - run(u, v, 0, -1, n); v2 <= v + run(u, v, 0, 1, n); ++v2)
          for (int u2 = u - run(u, v2, -1, 0, n); u2 <= u + run(u, v2, 1, 0, n); ++u2)
            sum += cv::Vec2d(1.0, value.at<float>(v2, u2));
        expect.at<cv::Vec2d>(v, u) = sum;
      }
    // Streamed: the row pass as the callers write it.
    LinePrefix<2> pre(w);
    const auto row_values = [&](int v, double* x) {
      pre.reset();
      for (int u = 0; u < w; ++u) {
        const bool in = g.in_poi(v * w + u);
        const double m[2] = {in ? 1.0 : 0.0, in ? value.at<float>(v, u) : 0.0};
        pre.set(u, m);
      }
      std::fill(x, x + 2 * w, 0.0);
      for_each_window_run(
          w, n, [&](int u) { return g.joined(v * w + u, 0); }, [&](int u) { return g.in_poi(v * w + u); },
          [&](int u, int lo, int hi) {
            x[u] = pre.sum(lo, hi, 0);
            x[w + u] = pre.sum(lo, hi, 1);
          });
    };
    int emitted = 0;
    for_each_window_row<2>(g, n, row_values, [&](const WindowRow& r) {
      for (size_t i = 0; i < r.size; ++i) {
        const int u = r.u[i], v = r.v;
        ++emitted;
        ASSERT_TRUE(g.in_poi(v * w + u));
        EXPECT_EQ(r.sum(i, 0), expect.at<cv::Vec2d>(v, u)[0]) << "count at " << u << "," << v << " n " << n;
        EXPECT_EQ(r.sum(i, 1), expect.at<cv::Vec2d>(v, u)[1]) << "sum at " << u << "," << v << " n " << n;
      }
    });
    EXPECT_EQ(emitted, cv::countNonZero(poi));
  }
}

}  // namespace
}  // namespace stipple::pipeline
