#include "pipeline/classify.hpp"

#include <Eigen/Eigenvalues>
#include <map>
#include <opencv2/core.hpp>
#include <optional>

#include "common/types/sample_cloud.hpp"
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

// T = sum N N^T over the cut-aware window: 6 channels xx xy xz yy yz zz. The column
// pass runs on transposed data (see window_sum.hpp); the result stays transposed.
cv::Mat tensor_sums_transposed(const cv::Mat& normals, const PoiGraph& g, int n) {
  const int w = g.width(), h = g.height();
  constexpr int kC = 6;
  cv::Mat hs(h, w, CV_32FC(kC), cv::Scalar::all(0));
  cv::Mat down(h, w, CV_8UC1), poi(h, w, CV_8UC1);
  LinePrefix pre(w, kC);
  for (int v = 0; v < h; ++v) {
    const auto* nv = normals.ptr<cv::Vec3f>(v);
    pre.reset();
    for (int u = 0; u < w; ++u) {
      const double x = nv[u][0], y = nv[u][1], z = nv[u][2];
      const double t[kC] = {x * x, x * y, x * z, y * y, y * z, z * z};
      pre.set(u, t);
      poi.at<uint8_t>(v, u) = g.in_poi(v * w + u);
      down.at<uint8_t>(v, u) = g.joined(v * w + u, 2);
    }
    float* out = hs.ptr<float>(v);
    for_each_window_run(
        w, n, [&](int u) { return g.joined(v * w + u, 0); }, [&](int u) { return g.in_poi(v * w + u); },
        [&](int u, int lo, int hi) {
          for (int c = 0; c < kC; ++c) out[static_cast<size_t>(u) * kC + c] = static_cast<float>(pre.sum(lo, hi, c));
        });
  }
  cv::Mat hsT, downT, poiT;
  cv::transpose(hs, hsT);
  cv::transpose(down, downT);
  cv::transpose(poi, poiT);
  cv::Mat T(w, h, CV_32FC(kC), cv::Scalar::all(0));
  LinePrefix col(h, kC);
  for (int u = 0; u < w; ++u) {
    const float* in = hsT.ptr<float>(u);
    const uint8_t* jv = downT.ptr<uint8_t>(u);
    const uint8_t* mv = poiT.ptr<uint8_t>(u);
    col.reset();
    for (int v = 0; v < h; ++v) {
      double t[kC];
      for (int c = 0; c < kC; ++c) t[c] = in[static_cast<size_t>(v) * kC + c];
      col.set(v, t);
    }
    float* out = T.ptr<float>(u);
    for_each_window_run(
        h, n, [&](int v) { return jv[v] != 0; }, [&](int v) { return mv[v] != 0; },
        [&](int v, int lo, int hi) {
          for (int c = 0; c < kC; ++c) out[static_cast<size_t>(v) * kC + c] = static_cast<float>(col.sum(lo, hi, c));
        });
  }
  return T;
}

// The least-squares meeting point of the straight lines through a junction's branches.
// Falls back to the cluster's first pixel.
// Branch pixels between these distances (along the skeleton) from the junction are
// fitted: nearer ones bend into the rounded-off junction. Measured on BOX: fitting
// 4-20 px leaves the corners 2-3.6 px off, 8-40 px puts both on their true pixel.
constexpr int kBranchNear = 8, kBranchFar = 40;
std::optional<cv::Point> branch_meeting_point(const cv::Mat& skel, const std::vector<cv::Point>& cluster, int max_move,
                                              const cv::Mat& allowed) {
  const cv::Point start = cluster.front();
  if (max_move <= 0) return start;
  const int w = skel.cols, h = skel.rows;
  // Breadth-first from the cluster along the skeleton, labelling pixels by branch.
  std::map<int, int> dist, branch;
  std::vector<cv::Point> queue(cluster.begin(), cluster.end());
  for (const cv::Point p : cluster) dist[p.y * w + p.x] = 0, branch[p.y * w + p.x] = -1;
  int branches_found = 0;
  for (size_t qi = 0; qi < queue.size(); ++qi) {
    const cv::Point p = queue[qi];
    const int dp = dist[p.y * w + p.x];
    if (dp >= kBranchFar) continue;
    for (int i = 0; i < 8; ++i) {
      const cv::Point q(p.x + kCu[i], p.y + kCv[i]);
      if (!on(skel, q.x, q.y) || dist.count(q.y * w + q.x)) continue;
      dist[q.y * w + q.x] = dp + 1;
      const int b = branch[p.y * w + p.x];
      branch[q.y * w + q.x] = b >= 0 ? b : branches_found++;
      queue.push_back(q);
    }
  }
  std::vector<std::vector<cv::Point2d>> pts(static_cast<size_t>(branches_found));
  for (const auto& [key, d] : dist)
    if (d >= kBranchNear && branch[key] >= 0) pts[static_cast<size_t>(branch[key])].emplace_back(key % w, key / w);
  // Sum over lines of (I - n n^T) x = sum (I - n n^T) p, n the line's direction.
  cv::Matx22d A(0, 0, 0, 0);
  cv::Vec2d b(0, 0);
  int lines = 0;
  for (const auto& line : pts) {
    if (line.size() < 5) continue;
    cv::Point2d mean(0, 0);
    for (const auto& p : line) mean += p;
    mean /= static_cast<double>(line.size());
    double sxx = 0, sxy = 0, syy = 0;
    for (const auto& p : line) {
      const cv::Point2d d = p - mean;
      sxx += d.x * d.x, sxy += d.x * d.y, syy += d.y * d.y;
    }
    const double angle = 0.5 * std::atan2(2 * sxy, sxx - syy);
    const cv::Vec2d n(std::cos(angle), std::sin(angle));
    const cv::Matx22d P(1 - n[0] * n[0], -n[0] * n[1], -n[0] * n[1], 1 - n[1] * n[1]);
    A += P;
    b += P * cv::Vec2d(mean.x, mean.y);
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

}  // namespace

int branches(const cv::Mat& s, int u, int v) {
  int transitions = 0;
  for (int i = 0; i < 8; ++i) {
    const bool a = on(s, u + kCu[i], v + kCv[i]);
    const bool b = on(s, u + kCu[(i + 1) % 8], v + kCv[(i + 1) % 8]);
    transitions += !a && b;
  }
  return transitions;
}

void prune_spurs(cv::Mat& s, int length) {
  CV_CheckTypeEQ(s.type(), CV_8UC1, "skeleton");
  if (length <= 0) return;
  std::vector<cv::Point> ends;
  for (int v = 0; v < s.rows; ++v)
    for (int u = 0; u < s.cols; ++u)
      if (s.at<uint8_t>(v, u) && branches(s, u, v) <= 1) ends.emplace_back(u, v);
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

Classification classify_pixels(const cv::Mat& normals, const PoiGraph& g, const ClassifyOptions& o) {
  CV_CheckTypeEQ(normals.type(), CV_32FC3, "normals");
  CV_CheckEQ(normals.cols, g.width(), "");
  CV_CheckEQ(normals.rows, g.height(), "");
  const int w = g.width(), h = g.height();
  const cv::Mat T = tensor_sums_transposed(normals, g, o.window);
  Classification c;
  // Eigenvalues in the transposed layout, then back.
  cv::Mat eigenT(w, h, CV_32FC3, cv::Scalar::all(0));
  cv::Mat hcT = cv::Mat::zeros(w, h, CV_8UC1);
  for (int u = 0; u < w; ++u) {
    const float* t = T.ptr<float>(u);
    auto* e = eigenT.ptr<cv::Vec3f>(u);
    auto* hc = hcT.ptr<uint8_t>(u);
    for (int v = 0; v < h; ++v, t += 6) {
      if (!g.in_poi(v * w + u)) continue;
      Eigen::Matrix3d m;
      m << t[0], t[1], t[2], t[1], t[3], t[4], t[2], t[4], t[5];
      Eigen::SelfAdjointEigenSolver<Eigen::Matrix3d> es;
      es.computeDirect(m, Eigen::EigenvaluesOnly);
      const Eigen::Vector3d l = es.eigenvalues();  // increasing
      const double l1 = l[2], l2 = std::max(0.0, l[1]), l3 = std::max(0.0, l[0]);
      e[v] = cv::Vec3f(static_cast<float>(l1), static_cast<float>(l2), static_cast<float>(l3));
      if (l1 > 0 && (l2 + l3) / l1 >= o.threshold) hc[v] = 255;
    }
  }
  cv::transpose(eigenT, c.eigen);
  cv::transpose(hcT, c.high_curvature);
  c.skeleton = zhang_suen_thinning(c.high_curvature);
  prune_spurs(c.skeleton, o.spur_length);
  c.classes = cv::Mat::zeros(h, w, CV_8UC1);
  std::vector<cv::Point> junctions;
  for (int v = 0; v < h; ++v)
    for (int u = 0; u < w; ++u)
      if (c.skeleton.at<uint8_t>(v, u)) {
        c.classes.at<uint8_t>(v, u) = static_cast<uint8_t>(PixelClass::Sharp);
        if (branches(c.skeleton, u, v) >= 3) junctions.emplace_back(u, v);
      }
  // Each cluster of junction pixels (within 2 px) becomes one corner, where its
  // branches meet.
  std::vector<char> done(junctions.size(), 0);
  for (size_t i = 0; i < junctions.size(); ++i) {
    if (done[i]) continue;
    std::vector<cv::Point> cluster;
    for (size_t j = i; j < junctions.size(); ++j)
      if (!done[j] && std::abs(junctions[j].x - junctions[i].x) <= 2 &&
          std::abs(junctions[j].y - junctions[i].y) <= 2) {
        done[j] = 1;
        cluster.push_back(junctions[j]);
      }
    if (const auto corner = branch_meeting_point(c.skeleton, cluster, o.corner_search, c.high_curvature))
      c.classes.at<uint8_t>(*corner) = static_cast<uint8_t>(PixelClass::Corner);
  }
  return c;
}

}  // namespace stipple::pipeline
