#include "pipeline/classify.hpp"

#include <array>
#include <bit>
#include <opencv2/core.hpp>
#include <optional>

#include "common/types/sample_cloud.hpp"
#include "pipeline/mask_scan.hpp"
#include "pipeline/simd.hpp"
#include "pipeline/thinning.hpp"
#include "pipeline/window_sum.hpp"

namespace stipple::pipeline {
namespace {

// Neighbours in circular order (for the crossing number): E, NE, N, NW, W, SW, S, SE.
constexpr int kCu[8] = {1, 1, 0, -1, -1, -1, 0, 1};
constexpr int kCv[8] = {0, -1, -1, -1, 0, 1, 1, 1};

bool on(const cv::Mat& s, int u, int v) {
  return u >= 0 && v >= 0 && u < s.cols && v < s.rows && s.at<uint8_t>(v, u);
}

// The 8-neighbourhood of (u, v) as bits in circular order (bit i: neighbour i is on).
// Branchless inside the image: which neighbours are on is data.
unsigned neighbour_bits(const cv::Mat& s, int u, int v) {
  if (u > 0 && v > 0 && u + 1 < s.cols && v + 1 < s.rows) {
    const uint8_t* c = s.ptr<uint8_t>(v) + u;
    const auto step = static_cast<ptrdiff_t>(s.step[0]);
    return unsigned{c[1] != 0} | unsigned{c[1 - step] != 0} << 1 | unsigned{c[-step] != 0} << 2 |
           unsigned{c[-1 - step] != 0} << 3 | unsigned{c[-1] != 0} << 4 | unsigned{c[step - 1] != 0} << 5 |
           unsigned{c[step] != 0} << 6 | unsigned{c[step + 1] != 0} << 7;
  }
  unsigned bits = 0;
  for (int i = 0; i < 8; ++i) bits |= unsigned{on(s, u + kCu[i], v + kCv[i])} << i;
  return bits;
}

// Crossing numbers of all 256 neighbourhoods: 0 -> 1 transitions in circular order.
std::array<uint8_t, 256> crossing_table() {
  std::array<uint8_t, 256> t{};
  for (unsigned bits = 0; bits < 256; ++bits)
    for (unsigned i = 0; i < 8; ++i) t[bits] += !(bits >> i & 1) && (bits >> ((i + 1) % 8) & 1);
  return t;
}

// Calls f(r) for every row, r (window_sum.hpp) holding for its POI pixels 6 channels
// of T = sum N N^T over each pixel's cut-aware window: xx xy xz yy yz zz.
template <class F>
STIPPLE_CLONE_INLINE void for_each_tensor_row(const cv::Mat& normals, const PoiGraph& g, int n, F&& f) {
  const int w = g.width();
  constexpr int kC = 6;
  LinePrefix<kC> pre(w);
  const auto row_values = [&](int v, double* x) STIPPLE_LAMBDA_INLINE {
    const auto* nv = normals.ptr<cv::Vec3f>(v);
    pre.reset();
    for (int u = 0; u < w; ++u) {
      const double a = nv[u][0], b = nv[u][1], c = nv[u][2];
      const double t[kC] = {a * a, a * b, a * c, b * b, b * c, c * c};
      pre.set(u, t);
    }
    std::fill(x, x + static_cast<size_t>(w) * kC, 0.0);
    for_each_window_run(
        w, n, [&](int u) { return g.joined(v * w + u, 0); }, [&](int u) { return g.in_poi(v * w + u); },
        [&](int u, int lo, int hi) {
          for (int c = 0; c < kC; ++c) x[static_cast<size_t>(c * w + u)] = pre.sum(lo, hi, c);
        });
  };
  for_each_window_row<kC>(g, n, row_values, f);
}

// The least-squares meeting point of the straight lines through a junction's branches.
// Falls back to the cluster's first pixel.
// Branch pixels between these distances (along the skeleton) from the junction are
// fitted: nearer ones bend into the rounded-off junction. Measured on BOX: fitting
// 4-20 px leaves the corners 2-3.6 px off, 8-40 px puts both on their true pixel.
constexpr int kBranchNear = 8, kBranchFar = 40;
// Breadth-first search state along the skeleton, reused across junctions (stamped).
// The search never leaves a square around the cluster's first pixel: the cluster lies
// within 2 px of it and the search goes kBranchFar steps of at most 1 px, so a grid of
// that square (64 KB, in cache) holds it instead of one of the whole image.
struct BranchWalk {
  static constexpr int kReach = kBranchFar + 2, kSide = 2 * kReach + 1;
  // A pixel's state in one record: one cache miss per pixel reached, not three.
  // dist and branch are read only where stamped.
  struct Cell {
    int stamp;
    int16_t dist;    // <= kBranchFar
    int16_t branch;  // < 8 per cluster pixel
  };
  std::vector<Cell> cell = std::vector<Cell>(kSide * kSide, Cell{0, 0, 0});
  cv::Point origin;  // the grid's centre: the cluster's first pixel
  int now = 0;
  Cell& at(cv::Point p) {
    return cell[static_cast<size_t>((p.y - origin.y + kReach) * kSide + (p.x - origin.x + kReach))];
  }
  // Buffers kept across junctions: the queue, and the fitted pixels with their branch.
  std::vector<cv::Point> queue;
  struct Fitted {
    int branch;
    cv::Point2d p;
  };
  std::vector<Fitted> fitted;
};

std::optional<cv::Point> branch_meeting_point(const cv::Mat& skel, const std::vector<cv::Point>& cluster, int max_move,
                                              const cv::Mat& allowed, BranchWalk& walk) {
  const cv::Point start = cluster.front();
  if (max_move <= 0) return start;
  const int w = skel.cols, h = skel.rows;
  // Breadth-first from the cluster along the skeleton, labelling pixels by branch.
  ++walk.now;
  walk.origin = start;
  std::vector<cv::Point>& queue = walk.queue;
  queue.assign(cluster.begin(), cluster.end());
  walk.fitted.clear();
  for (const cv::Point p : cluster) walk.at(p) = {walk.now, 0, -1};
  int branches_found = 0;
  for (size_t qi = 0; qi < queue.size(); ++qi) {
    const cv::Point p = queue[qi];
    const BranchWalk::Cell here = walk.at(p);
    const int dp = here.dist;
    if (dp >= kBranchFar) continue;
    for (unsigned bits = neighbour_bits(skel, p.x, p.y); bits; bits &= bits - 1) {
      const int i = std::countr_zero(bits);  // in circular order, as the queue's order depends on it
      const cv::Point q(p.x + kCu[i], p.y + kCv[i]);
      BranchWalk::Cell& next = walk.at(q);
      if (next.stamp == walk.now) continue;
      const int b = here.branch >= 0 ? here.branch : branches_found++;
      next = {walk.now, static_cast<int16_t>(dp + 1), static_cast<int16_t>(b)};
      if (dp + 1 >= kBranchNear) walk.fitted.push_back({b, cv::Point2d(q.x, q.y)});
      queue.push_back(q);
    }
  }
  // Sum over lines of (I - n n^T) x = sum (I - n n^T) p, n the line's direction.
  cv::Matx22d A(0, 0, 0, 0);
  cv::Vec2d b(0, 0);
  // Each branch's line: its mean, then its scatter about the mean, each summed in
  // the order the pixels were reached.
  struct Line {
    size_t n = 0;
    cv::Point2d mean{0, 0};
    double sxx = 0, sxy = 0, syy = 0;
  };
  std::vector<Line> line(static_cast<size_t>(branches_found));
  for (const auto& [br, p] : walk.fitted) {
    Line& l = line[static_cast<size_t>(br)];
    l.mean += p;
    ++l.n;
  }
  for (Line& l : line)
    if (l.n) l.mean /= static_cast<double>(l.n);
  for (const auto& [br, p] : walk.fitted) {
    Line& l = line[static_cast<size_t>(br)];
    const cv::Point2d d = p - l.mean;
    l.sxx += d.x * d.x, l.sxy += d.x * d.y, l.syy += d.y * d.y;
  }
  int lines = 0;
  for (const Line& l : line) {
    if (l.n < 5) continue;
    const double angle = 0.5 * std::atan2(2 * l.sxy, l.sxx - l.syy);
    const cv::Vec2d n(std::cos(angle), std::sin(angle));
    const cv::Matx22d P(1 - n[0] * n[0], -n[0] * n[1], -n[0] * n[1], 1 - n[1] * n[1]);
    A += P;
    b += P * cv::Vec2d(l.mean.x, l.mean.y);
    ++lines;
  }
  if (lines < 3) return std::nullopt;
  if (std::abs(cv::determinant(A)) < 1e-6) return start;
  const cv::Vec2d x = A.inv() * b;
  const cv::Point meet(static_cast<int>(std::lround(x[0])), static_cast<int>(std::lround(x[1])));
  if (meet.x < 0 || meet.y < 0 || meet.x >= w || meet.y >= h || cv::norm(meet - start) > max_move ||
      !allowed.at<uint8_t>(meet))
    return start;
  return meet;
}

// invariant_eigenvalues with a fixed number of Newton steps, as selects instead of
// branches so that the compiler vectorises it (restrict: the arrays do not overlap);
// late[i] > 0 where the last step was not yet negligible (near-triple roots converge
// slowly): the caller redoes those one by one. Cloned for AVX2 (simd.hpp).
STIPPLE_AVX2_CLONE void eigenvalues_fixed_steps(size_t n, const float* __restrict i2, const float* __restrict i1,
                                                const float* __restrict i0, float* __restrict l1, float* __restrict l2,
                                                float* __restrict l3, float* __restrict late) {
  for (size_t i = 0; i < n; ++i) {
    const double c2 = i2[i], c1 = i1[i], c0 = i0[i];
    const double c2s = c2 > 0 ? c2 : 1;
    double l = c2 - (c1 > 0 ? c1 : 0) / c2s, step = 0;
    const auto newton = [&] {  // divisions unconditional, then selected: no branch
      const double p = ((l - c2) * l + c1) * l - c0;
      const double dp = (3 * l - 2 * c2) * l + c1;
      const double quotient = p / (dp > 0 ? dp : 1);
      step = dp > 0 ? quotient : 0;
      l -= step;
    };
    newton(), newton(), newton(), newton();
    const double ratio = c0 / (l > 0 ? l : 1);
    const double rest = c2 - l, q = l > 0 ? ratio : 0;
    const double disc2 = rest * rest - 4 * q;
    const double disc = std::sqrt(disc2 > 0 ? disc2 : 0);
    const double m2 = 0.5 * (rest + disc), m3 = 0.5 * (rest - disc);
    const double e2 = m2 > 0 ? m2 : 0, e3 = m3 > 0 ? (m3 < e2 ? m3 : e2) : 0;
    l1[i] = static_cast<float>(c2 > 0 ? l : 0);
    l2[i] = static_cast<float>(c2 > 0 ? e2 : 0);
    l3[i] = static_cast<float>(c2 > 0 ? e3 : 0);
    // A float, not a flag: byte lanes beside double ones stop GCC vectorising.
    late[i] = static_cast<float>(c2 > 0 ? std::abs(step) - 1e-9 * c2 : 0);
  }
}

// The high-curvature test without eigenvalues. As l2 + l3 = c2 - l1, the test
// (l2 + l3) / l1 >= t is l1 <= x = c2 / (1 + t). For 0 <= t < 1, x lies above l2
// (<= c2 / 2), so l1 <= x exactly where the characteristic polynomial
// p(x) = (x - l1)(x - l2)(x - l3) is >= 0. As |p(x)| <= |x - l1| x^2, wherever
// |p(x)| > 1e-5 c2 x^2, l1 is over 1e-5 c2 from x, far beyond the float eigenvalues'
// rounding (about 1e-7 c2): the sign gives the test's answer on them. verdict[i]: 1
// high curvature, -1 not, 0 too near to call (the caller solves those). No division
// or square root, unlike the solver. Cloned for AVX2 (simd.hpp).
STIPPLE_AVX2_CLONE void curvature_verdicts(size_t n, const float* __restrict i2, const float* __restrict i1,
                                           const float* __restrict i0, double threshold, float* __restrict verdict) {
  const double shrink = 1 / (1 + threshold);
  for (size_t i = 0; i < n; ++i) {
    const double c2 = i2[i], c1 = i1[i], c0 = i0[i];
    const double x = c2 * shrink;
    const double p = ((x - c2) * x + c1) * x - c0;
    const double margin = 1e-5 * c2 * x * x;
    // c2 <= 0: no tensor (l1 = 0), never high curvature.
    verdict[i] = c2 > 0 ? (p > margin ? 1.0f : (p < -margin ? -1.0f : 0.0f)) : -1.0f;
  }
}

}  // namespace

// The invariants from the window sums, in double before they are rounded: a flat
// window's c1 and c0 are small differences of large products, which float entries
// would leave to rounding.
STIPPLE_AVX2_CLONE void TensorBatch::assign(const WindowRow& r) {
  const size_t n = r.size;
  if (u.size() < n) {  // grown rarely: a row's batch is reused for the next
    u.resize(n);
    for (auto& v : c) v.resize(n);
  }
  for (size_t i = 0; i < n; ++i) u[i] = r.u[i];
  float* __restrict i2 = c[0].data(), * __restrict i1 = c[1].data(), * __restrict i0 = c[2].data();
  const double* t = r.sums;  // channel k of pixel i at t[k * w + i]: xx xy xz yy yz zz
  const size_t w = r.stride;
  for (size_t i = 0; i < n; ++i) {
    const cv::Vec3d k = tensor_invariants(t[i], t[w + i], t[2 * w + i], t[3 * w + i], t[4 * w + i], t[5 * w + i]);
    i2[i] = static_cast<float>(k[0]), i1[i] = static_cast<float>(k[1]), i0[i] = static_cast<float>(k[2]);
  }
  n_ = n;
}

void TensorBatch::add(int pixel_u, const float* invariants) {
  if (n_ == u.size()) {
    const size_t cap = std::max<size_t>(64, 2 * n_);
    u.resize(cap);
    for (auto& v : c) v.resize(cap);
  }
  u[n_] = pixel_u;
  for (size_t k = 0; k < 3; ++k) c[k][n_] = invariants[k];
  ++n_;
}

void TensorBatch::solve() {
  for (auto* v : {&l1, &l2, &l3, &late})
    if (v->size() < n_) v->resize(u.size());
  solve(0, n_);
}

// Entries first .. first + count - 1; each entry's values do not depend on the others.
void TensorBatch::solve(size_t first, size_t count) {
  const size_t a = first, b = first + count;
  const float *c2 = c[0].data(), *c1 = c[1].data(), *c0 = c[2].data();
  eigenvalues_fixed_steps(count, c2 + a, c1 + a, c0 + a, l1.data() + a, l2.data() + a, l3.data() + a, late.data() + a);
  for (size_t i = a; i < b; ++i)
    if (late[i] > 0) {
      const cv::Vec3d l = invariant_eigenvalues(c2[i], c1[i], c0[i]);
      l1[i] = static_cast<float>(l[0]), l2[i] = static_cast<float>(l[1]), l3[i] = static_cast<float>(l[2]);
    }
}

void TensorBatch::test_curvature(double threshold) {
  for (auto* v : {&l1, &l2, &l3, &late, &verdict})
    if (v->size() < n_) v->resize(u.size());
  if (high.size() < n_) high.resize(u.size());
  if (!(threshold >= 0 && threshold < 1)) {  // outside the closed form's range: solve all
    solve(0, n_);
    for (size_t i = 0; i < n_; ++i) high[i] = high_curvature(l1[i], l2[i], l3[i], threshold);
    return;
  }
  curvature_verdicts(n_, c[0].data(), c[1].data(), c[2].data(), threshold, verdict.data());
  for (size_t i = 0; i < n_; ++i) {
    if (verdict[i] == 0) {
      solve(i, 1);  // too near to call: as the solver's eigenvalues say
      high[i] = high_curvature(l1[i], l2[i], l3[i], threshold);
    } else {
      high[i] = verdict[i] > 0;
    }
  }
}

cv::Mat eigenvalue_map(const cv::Mat& invariants) {
  CV_CheckTypeEQ(invariants.type(), CV_32FC3, "tensor invariants");
  cv::Mat e(invariants.size(), CV_32FC3);
  TensorBatch batch;
  for (int v = 0; v < invariants.rows; ++v) {
    const auto* t = invariants.ptr<float>(v);
    batch.clear();
    for (int u = 0; u < invariants.cols; ++u) batch.add(u, t + 3 * u);
    batch.solve();  // a zero tensor (outside the POI) gives 0
    auto* row = e.ptr<cv::Vec3f>(v);
    for (int u = 0; u < invariants.cols; ++u) row[u] = cv::Vec3f(batch.l1[u], batch.l2[u], batch.l3[u]);
  }
  return e;
}

cv::Vec3d invariant_eigenvalues(double c2, double c1, double c0) {
  if (c2 <= 0) return {0, 0, 0};
  // Start from c2 - c1 / c2: still an upper bound of l1 (c1 / c2 <= l2 + l3, as
  // (l2 + l3)^2 >= l2 l3), and within O((l2 + l3)^2 / c2) of it, so on the nearly flat
  // windows that make up most of a surface Newton needs one or two steps, not six.
  double l = c2 - std::max(0.0, c1) / c2;
  for (int i = 0; i < 50; ++i) {
    const double p = ((l - c2) * l + c1) * l - c0;
    const double dp = (3 * l - 2 * c2) * l + c1;
    if (dp <= 0) break;
    const double step = p / dp;
    l -= step;
    if (std::abs(step) <= 1e-9 * c2) break;  // stored as float: far below its precision
  }
  // The other two: l^2 - (c2 - l1) l + c0 / l1.
  const double b = c2 - l, q = l > 0 ? c0 / l : 0;
  const double disc = std::sqrt(std::max(0.0, b * b - 4 * q));
  const double l2 = std::max(0.0, 0.5 * (b + disc));
  const double l3 = std::max(0.0, std::min(l2, 0.5 * (b - disc)));
  return {l, l2, l3};
}

int branches(const cv::Mat& s, int u, int v) {
  static const std::array<uint8_t, 256> kCrossings = crossing_table();
  return kCrossings[neighbour_bits(s, u, v)];
}

void prune_spurs(cv::Mat& s, int length) {
  CV_CheckTypeEQ(s.type(), CV_8UC1, "skeleton");
  if (length <= 0) return;
  std::vector<cv::Point> ends;
  for_each_set(s, [&](int u, int v) {
    if (branches(s, u, v) <= 1) ends.emplace_back(u, v);
  });
  std::vector<cv::Point> path;
  cv::Mat seen = cv::Mat::zeros(s.size(), CV_8UC1);
  for (const cv::Point e : ends) {
    if (!s.at<uint8_t>(e)) continue;  // removed with an earlier spur
    path.clear();
    cv::Point cur = e;
    bool spur = false;
    for (;;) {
      path.push_back(cur);
      seen.at<uint8_t>(cur) = 1;
      if (static_cast<int>(path.size()) > length) break;  // long enough: a real branch
      if (path.size() > 1 && branches(s, cur.x, cur.y) >= 3) {
        path.pop_back();  // keep the junction itself
        spur = true;
        break;
      }
      // Next pixel: an unvisited skeleton neighbour, 4-neighbours first (staircases).
      cv::Point next(-1, -1);
      for (int pass = 0; pass < 2 && next.x < 0; ++pass)
        for (int i = pass; i < 8; i += 2) {
          const cv::Point q(cur.x + kCu[i], cur.y + kCv[i]);
          if (on(s, q.x, q.y) && !seen.at<uint8_t>(q)) {
            next = q;
            break;
          }
        }
      if (next.x < 0) {
        spur = true;  // an isolated short segment
        break;
      }
      cur = next;
    }
    for (const cv::Point p : path) seen.at<uint8_t>(p) = 0;
    if (spur)
      for (const cv::Point p : path) s.at<uint8_t>(p) = 0;
  }
}

// Cloned for AVX2 (simd.hpp) as a whole: the window sums' row loops inline here.
STIPPLE_AVX2_CLONE Classification classify_pixels(const cv::Mat& normals, const PoiGraph& g, const ClassifyOptions& o) {
  CV_CheckTypeEQ(normals.type(), CV_32FC3, "normals");
  CV_CheckEQ(normals.cols, g.width(), "");
  CV_CheckEQ(normals.rows, g.height(), "");
  const int w = g.width(), h = g.height();
  Classification c;
  c.invariants.create(h, w, CV_32FC3);  // zero outside the POI, filled row by row below
  c.high_curvature = cv::Mat::zeros(h, w, CV_8UC1);
  // A row's tensors are tested together (TensorBatch: vectorised, no branches per pixel).
  TensorBatch batch;
  for_each_tensor_row(normals, g, o.window, [&](const WindowRow& row) {
    batch.assign(row);
    batch.test_curvature(o.threshold);
    auto* t = c.invariants.ptr<cv::Vec3f>(row.v);
    std::fill(t, t + w, cv::Vec3f::all(0));
    auto* hc = c.high_curvature.ptr<uint8_t>(row.v);
    for (size_t i = 0; i < batch.size(); ++i) {
      const int u = batch.u[i];
      for (size_t k = 0; k < 3; ++k) t[u][static_cast<int>(k)] = batch.c[k][i];
      if (batch.high[i]) hc[u] = 255;
    }
  });
  c.skeleton = zhang_suen_thinning(c.high_curvature);
  prune_spurs(c.skeleton, o.spur_length);
  c.classes = cv::Mat::zeros(h, w, CV_8UC1);
  std::vector<cv::Point> junctions;
  for_each_set(c.skeleton, [&](int u, int v) {
    c.classes.at<uint8_t>(v, u) = static_cast<uint8_t>(PixelClass::Sharp);
    if (branches(c.skeleton, u, v) >= 3) junctions.emplace_back(u, v);
  });
  // Each cluster of junction pixels (within 2 px) becomes one corner, where its
  // branches meet.
  std::vector<char> done(junctions.size(), 0);
  BranchWalk walk;
  for (size_t i = 0; i < junctions.size(); ++i) {
    if (done[i]) continue;
    std::vector<cv::Point> cluster;
    for (size_t j = i; j < junctions.size() && junctions[j].y <= junctions[i].y + 2; ++j)  // raster order
      if (!done[j] && std::abs(junctions[j].x - junctions[i].x) <= 2 &&
          std::abs(junctions[j].y - junctions[i].y) <= 2) {
        done[j] = 1;
        cluster.push_back(junctions[j]);
      }
    if (const auto corner = branch_meeting_point(c.skeleton, cluster, o.corner_search, c.high_curvature, walk))
      c.classes.at<uint8_t>(*corner) = static_cast<uint8_t>(PixelClass::Corner);
  }
  return c;
}

}  // namespace stipple::pipeline
