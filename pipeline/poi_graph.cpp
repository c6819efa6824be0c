#include "pipeline/poi_graph.hpp"

#include <cmath>
#include <opencv2/core.hpp>

namespace stipple::pipeline {

PoiGraph::PoiGraph(const cv::Mat& poi, const cv::Mat& disparity, const PoiGraphOptions& o)
    : w_(poi.cols), h_(poi.rows), options_(o) {
  CV_CheckTypeEQ(poi.type(), CV_8UC1, "POI mask");
  CV_CheckTypeEQ(disparity.type(), CV_32FC1, "disparity px");
  CV_Assert(poi.size() == disparity.size());
  const size_t n = static_cast<size_t>(w_) * static_cast<size_t>(h_);
  poi_.resize(n);
  for (int v = 0; v < h_; ++v)
    for (int u = 0; u < w_; ++u) poi_[static_cast<size_t>(v * w_ + u)] = poi.at<uint8_t>(v, u) ? 1 : 0;
  const auto cut = static_cast<float>(o.cut_disparity);
  len_.assign(n, {-1.0f, -1.0f, -1.0f, -1.0f});
  for (size_t dir = 0; dir < 4; ++dir) {
    const int du = kDu[dir], dv = kDv[dir];
    for (int v = 0; v + dv < h_; ++v) {
      const auto* m0 = poi.ptr<uint8_t>(v);
      const auto* m1 = poi.ptr<uint8_t>(v + dv);
      const auto* d0 = disparity.ptr<float>(v);
      const auto* d1 = disparity.ptr<float>(v + dv);
      for (int u = std::max(0, -du); u < w_ && u + du < w_; ++u) {
        if (!m0[u] || !m1[u + du]) continue;
        if (!(std::abs(d0[u] - d1[u + du]) <= cut)) {
          ++cut_;
          continue;
        }
        len_[static_cast<size_t>(v * w_ + u)][dir] = 0.0f;
      }
    }
  }
}

PoiGraph::PoiGraph(const cv::Mat& poi, const std::array<std::vector<float>, 4>& length, const PoiGraphOptions& o)
    : w_(poi.cols), h_(poi.rows), options_(o) {
  CV_CheckTypeEQ(poi.type(), CV_8UC1, "POI mask");
  const size_t n = static_cast<size_t>(w_) * static_cast<size_t>(h_);
  poi_.resize(n);
  for (int v = 0; v < h_; ++v)
    for (int u = 0; u < w_; ++u) poi_[static_cast<size_t>(v * w_ + u)] = poi.at<uint8_t>(v, u) ? 1 : 0;
  for (const auto& l : length) CV_CheckEQ(l.size(), n, "one length per node");
  len_.resize(n);
  for (size_t dir = 0; dir < 4; ++dir)
    for (int v = 0; v < h_; ++v)
      for (int u = 0; u < w_; ++u) {
        const auto p = static_cast<size_t>(v * w_ + u);
        const bool inside = u + kDu[dir] >= 0 && u + kDu[dir] < w_ && v + kDv[dir] < h_;
        len_[p][dir] = inside ? length[dir][p] : -1.0f;
      }
}

void PoiGraph::measure(const cv::Mat& points) {
  CV_CheckTypeEQ(points.type(), CV_32FC3, "points m");
  CV_CheckEQ(points.cols, w_, "");
  CV_CheckEQ(points.rows, h_, "");
  for (int v = 0; v < h_; ++v)
    for (int u = 0; u < w_; ++u) {
      const cv::Vec3f p = points.at<cv::Vec3f>(v, u);
      if (poi_[static_cast<size_t>(v * w_ + u)] && !(std::isfinite(p[0]) && std::isfinite(p[1]) && std::isfinite(p[2])))
        poi_[static_cast<size_t>(v * w_ + u)] = 0;
    }
  for (size_t dir = 0; dir < 4; ++dir) {
    const int du = kDu[dir], dv = kDv[dir];
    for (int v = 0; v + dv < h_; ++v) {
      const auto* p0 = points.ptr<cv::Vec3f>(v);
      const auto* p1 = points.ptr<cv::Vec3f>(v + dv);
      for (int u = std::max(0, -du); u < w_ && u + du < w_; ++u) {
        const auto i = static_cast<size_t>(v * w_ + u);
        float& len = len_[i][dir];
        if (len < 0) continue;
        if (!poi_[i] || !poi_[static_cast<size_t>((v + dv) * w_ + u + du)]) {
          len = -1.0f;
          continue;
        }
        const cv::Vec3f e = p1[u + du] - p0[u];
        len = std::sqrt(e.dot(e));
      }
    }
  }
}

double PoiGraph::median_horizontal_edge() const {
  std::vector<float> l;
  l.reserve(len_.size() / 2);
  for (const auto& x : len_)
    if (x[0] > 0) l.push_back(x[0]);
  if (l.empty()) return 0;
  std::nth_element(l.begin(), l.begin() + static_cast<long>(l.size() / 2), l.end());
  return l[l.size() / 2];
}

GeodesicSearch::GeodesicSearch(const PoiGraph& graph)
    : g_(graph),
      dist_(std::make_unique_for_overwrite<float[]>(static_cast<size_t>(graph.width()) *
                                                    static_cast<size_t>(graph.height()))),
      stamp_(static_cast<size_t>(graph.width()) * static_cast<size_t>(graph.height()), 0) {}

bool GeodesicSearch::within(int source, int target, float limit, const cv::Mat& points) {
  const auto* pts = points.ptr<cv::Vec3f>(0);
  const cv::Vec3f goal = pts[target];
  auto h = [&](int node) {
    const cv::Vec3f d = pts[node] - goal;
    return std::sqrt(d.dot(d));
  };
  ++now_;
  heap_.clear();
  auto relax = [&](int node, float d) {
    const auto n = static_cast<size_t>(node);
    if (stamp_[n] == now_ && dist_[n] <= d) return;
    const float key = d + h(node);
    if (key >= limit) return;
    stamp_[n] = now_;
    dist_[n] = d;
    heap_.push_back({key, node});
    std::push_heap(heap_.begin(), heap_.end(), std::greater<>{});
  };
  relax(source, 0.0f);
  while (!heap_.empty()) {
    std::pop_heap(heap_.begin(), heap_.end(), std::greater<>{});
    const Item it = heap_.back();
    heap_.pop_back();
    const float d = dist_[static_cast<size_t>(it.node)];
    if (it.d > d + h(it.node) + 1e-7f) continue;  // stale entry
    if (it.node == target) return true;
    g_.for_each_neighbour(it.node, [&](int q, float l) { relax(q, d + l); });
  }
  return false;
}

}  // namespace stipple::pipeline
