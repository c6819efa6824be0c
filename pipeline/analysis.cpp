#include "pipeline/analysis.hpp"

#include <algorithm>
#include <cmath>
#include <complex>
#include <opencv2/core.hpp>
#include <unordered_map>

namespace stipple::pipeline {
namespace {

Spacing spacing_from(std::vector<double> nn, double area, size_t n) {
  Spacing s;
  if (nn.empty()) return s;
  const double dmax = hexagonal_spacing(area, n);
  std::sort(nn.begin(), nn.end());
  s.d_min = nn.front();
  s.rho = s.d_min / dmax;
  double sum = 0, sum2 = 0;
  for (double d : nn) {
    sum += d;
    sum2 += d * d;
  }
  const double mean = sum / static_cast<double>(nn.size());
  s.nn_mean = mean / dmax;
  s.nn_min = nn.front() / dmax;
  s.nn_p5 = nn[nn.size() * 5 / 100] / dmax;
  s.nn_median = nn[nn.size() / 2] / dmax;
  s.nn_cv = std::sqrt(std::max(0.0, sum2 / static_cast<double>(nn.size()) - mean * mean)) / mean;
  return s;
}

}  // namespace

double poi_area(const Surface& s) {
  const PoiGraph& g = s.graph;
  const int w = g.width(), h = g.height();
  double a = 0;
  for (int v = 0; v + 1 < h; ++v)
    for (int u = 0; u + 1 < w; ++u) {
      const int p = v * w + u;
      // Triangles (p, right, down) and (right, down-right, down) where all edges are joined.
      const cv::Vec3d o = s.points.at<cv::Vec3f>(v, u), r = s.points.at<cv::Vec3f>(v, u + 1);
      const cv::Vec3d d = s.points.at<cv::Vec3f>(v + 1, u), rd = s.points.at<cv::Vec3f>(v + 1, u + 1);
      if (g.joined(p, 0) && g.joined(p, 2) && g.joined(p + 1, 1)) a += 0.5 * cv::norm((r - o).cross(d - o));
      if (g.joined(p + 1, 2) && g.joined(p + w, 0) && g.joined(p + 1, 1)) a += 0.5 * cv::norm((rd - r).cross(d - r));
    }
  return a;
}

double hexagonal_spacing(double area, size_t n) {
  return n ? std::sqrt(2.0 * area / (std::sqrt(3.0) * static_cast<double>(n))) : 0.0;
}

Spacing euclidean_spacing(const std::vector<Sample>& samples, double area) {
  const size_t n = samples.size();
  if (n < 2) return {};
  // A hash grid with cells of d_max: the nearest neighbour is almost always in the 27
  // cells around; if not, widen the search.
  const double cell = hexagonal_spacing(area, n);
  auto key = [&](int x, int y, int z) {
    return (static_cast<int64_t>(x) * 73856093) ^ (static_cast<int64_t>(y) * 19349663) ^
           (static_cast<int64_t>(z) * 83492791);
  };
  std::unordered_multimap<int64_t, size_t> grid;
  grid.reserve(n * 2);
  auto c = [&](float x) { return static_cast<int>(std::floor(x / cell)); };
  for (size_t i = 0; i < n; ++i) grid.emplace(key(c(samples[i].x), c(samples[i].y), c(samples[i].z)), i);
  std::vector<double> nn(n, INFINITY);
  for (size_t i = 0; i < n; ++i) {
    const Sample& a = samples[i];
    // Widen the search until the nearest found is nearer than the searched reach; an
    // isolated sample (alone on its piece of surface) gives up at 8 cells.
    for (int reach = 1; reach <= 8; reach *= 2) {
      for (int dx = -reach; dx <= reach; ++dx)
        for (int dy = -reach; dy <= reach; ++dy)
          for (int dz = -reach; dz <= reach; ++dz) {
            auto range = grid.equal_range(key(c(a.x) + dx, c(a.y) + dy, c(a.z) + dz));
            for (auto it = range.first; it != range.second; ++it) {
              if (it->second == i) continue;
              const Sample& b = samples[it->second];
              const double d = std::sqrt(double(a.x - b.x) * (a.x - b.x) + double(a.y - b.y) * (a.y - b.y) +
                                         double(a.z - b.z) * (a.z - b.z));
              nn[i] = std::min(nn[i], d);
            }
          }
      if (nn[i] <= reach * cell) break;
    }
  }
  nn.erase(std::remove_if(nn.begin(), nn.end(), [](double d) { return !std::isfinite(d); }), nn.end());
  return spacing_from(nn, area, n);
}

Spacing geodesic_spacing(const std::vector<Sample>& samples, const PoiGraph& g, double area, double reach) {
  const size_t n = samples.size();
  if (n < 2) return {};
  const int w = g.width();
  auto pixel = [&](size_t i) { return static_cast<int>(samples[i].v) * w + static_cast<int>(samples[i].u); };
  // Samples by pixel (a list per pixel: a method that does not sample pixels, such as
  // Open3D's, can put two in one).
  std::vector<int> head(static_cast<size_t>(w) * g.height(), -1), next(n, -1);
  for (size_t i = 0; i < n; ++i) {
    auto& h = head[static_cast<size_t>(pixel(i))];
    next[i] = h;
    h = static_cast<int>(i);
  }
  auto euclidean = [&](size_t i, size_t j) {
    const Sample &a = samples[i], &b = samples[j];
    return std::sqrt(double(a.x - b.x) * (a.x - b.x) + double(a.y - b.y) * (a.y - b.y) +
                     double(a.z - b.z) * (a.z - b.z));
  };
  const auto limit = static_cast<float>(reach * hexagonal_spacing(area, n));
  GeodesicSearch search(g);
  std::vector<double> nn;
  nn.reserve(n);
  for (size_t i = 0; i < n; ++i) {
    double best = INFINITY;
    // The distance of two samples: the graph's between their pixels, but never less
    // than the straight line between their points (a geodesic cannot be shorter). For
    // samples on their pixels' points the graph's is the larger anyway; for samples
    // snapped to pixels it keeps two in one pixel from measuring 0. Dijkstra order:
    // once the graph distance passes the best, nothing nearer is left.
    search.run(pixel(i), limit, [&](int q, float d) {
      if (d >= best) return false;
      for (int j = head[static_cast<size_t>(q)]; j >= 0; j = next[static_cast<size_t>(j)])
        if (static_cast<size_t>(j) != i)
          best = std::min(best, std::max<double>(d, euclidean(i, static_cast<size_t>(j))));
      return true;
    });
    if (std::isfinite(best)) nn.push_back(best);  // isolated samples (alone on their piece) have no neighbour
  }
  return spacing_from(nn, area, n);
}

PairRatios radius_ratios(const std::vector<Sample>& samples, const PoiGraph& g) {
  PairRatios r;
  const int w = g.width();
  std::vector<int> at(static_cast<size_t>(w) * g.height(), -1);
  float r_max = 0;
  for (size_t i = 0; i < samples.size(); ++i) {
    at[static_cast<size_t>(static_cast<int>(samples[i].v) * w + static_cast<int>(samples[i].u))] = static_cast<int>(i);
    r_max = std::max(r_max, +samples[i].radius);  // + copies: Sample is packed, no references to members
  }
  GeodesicSearch search(g);
  std::vector<double> ratios;
  for (size_t i = 0; i < samples.size(); ++i) {
    const int p = static_cast<int>(samples[i].v) * w + static_cast<int>(samples[i].u);
    search.run(p, 2 * (samples[i].radius + r_max), [&](int q, float d) {
      const int j = at[static_cast<size_t>(q)];
      if (j > static_cast<int>(i)) {
        const double sum = samples[i].radius + samples[static_cast<size_t>(j)].radius;
        if (d < 2 * sum) ratios.push_back(d / sum);
      }
      return true;
    });
  }
  r.pairs = ratios.size();
  if (ratios.empty()) return r;
  std::sort(ratios.begin(), ratios.end());
  r.min = ratios.front();
  r.p5 = ratios[ratios.size() * 5 / 100];
  r.median = ratios[ratios.size() / 2];
  r.share_at_least_0_9 = static_cast<double>(ratios.end() - std::lower_bound(ratios.begin(), ratios.end(), 0.9)) /
                         static_cast<double>(ratios.size());
  return r;
}

Spectrum power_spectrum(const std::vector<std::vector<cv::Point2d>>& sets, int max_frequency) {
  Spectrum sp;
  if (sets.empty()) return sp;
  size_t n_mean = 0;
  for (const auto& s : sets) n_mean += s.size();
  n_mean /= sets.size();
  if (n_mean < 2) return sp;
  const double root_n = std::sqrt(static_cast<double>(n_mean));
  const int K = max_frequency > 0 ? max_frequency : static_cast<int>(std::ceil(3 * root_n));
  const int side = 2 * K + 1;
  std::vector<double> P(static_cast<size_t>(side) * side, 0.0);
  for (const auto& set : sets) {
    // Hann taper: w = sin^2(pi x) sin^2(pi y); normalised so that white noise has P = 1.
    std::vector<double> wt(set.size());
    double w2 = 0;
    for (size_t j = 0; j < set.size(); ++j) {
      wt[j] = std::pow(std::sin(M_PI * set[j].x), 2) * std::pow(std::sin(M_PI * set[j].y), 2);
      w2 += wt[j] * wt[j];
    }
    if (w2 <= 0) continue;
    // exp(-2 pi i (kx x + ky y)): for each ky, start every point at kx = -K and step
    // kx by multiplying with exp(-2 pi i x).
    std::vector<std::complex<double>> c(set.size()), step(set.size());
    for (size_t j = 0; j < set.size(); ++j) step[j] = std::polar(1.0, -2 * M_PI * set[j].x);
    for (int ky = -K; ky <= K; ++ky) {
      for (size_t j = 0; j < set.size(); ++j)
        c[j] = wt[j] * std::polar(1.0, -2 * M_PI * (ky * set[j].y - K * set[j].x));
      for (int kx = -K; kx <= K; ++kx) {
        std::complex<double> sum = 0;
        for (size_t j = 0; j < set.size(); ++j) {
          sum += c[j];
          c[j] *= step[j];
        }
        P[static_cast<size_t>((ky + K) * side + (kx + K))] += std::norm(sum) / w2;
      }
    }
  }
  for (double& p : P) p /= static_cast<double>(sets.size());
  // Rings of width 1 in |k|, plotted against |k| / sqrt(N). Ring 1 is left out: the
  // taper sin^2(pi x) sin^2(pi y) has Fourier components only at k in {-1, 0, 1}^2, so
  // the mean density (P(0) = N) leaks into |k| <= sqrt(2), ring 1, whatever the points'
  // arrangement; from ring 2 on the estimate is free of it.
  const int rings = K;
  std::vector<double> sum(static_cast<size_t>(rings), 0), sum2(static_cast<size_t>(rings), 0);
  std::vector<int> count(static_cast<size_t>(rings), 0);
  for (int ky = -K; ky <= K; ++ky)
    for (int kx = -K; kx <= K; ++kx) {
      const auto ring = static_cast<int>(std::lround(std::hypot(kx, ky)));
      if (ring < 2 || ring >= rings) continue;
      const double p = P[static_cast<size_t>((ky + K) * side + (kx + K))];
      sum[static_cast<size_t>(ring)] += p;
      sum2[static_cast<size_t>(ring)] += p * p;
      ++count[static_cast<size_t>(ring)];
    }
  // The hexagonal lattice of N points on the unit square: first peak at
  // |k| = sqrt(2 N / sqrt(3)).
  const double k_hex = std::sqrt(2.0 * static_cast<double>(n_mean) / std::sqrt(3.0));
  double low = 0;
  int low_rings = 0;
  for (int ring = 2; ring < rings; ++ring) {
    if (!count[static_cast<size_t>(ring)]) continue;
    const double mean = sum[static_cast<size_t>(ring)] / count[static_cast<size_t>(ring)];
    const double var = sum2[static_cast<size_t>(ring)] / count[static_cast<size_t>(ring)] - mean * mean;
    sp.frequency.push_back(ring / root_n);
    sp.raps.push_back(mean);
    sp.anisotropy.push_back(10 * std::log10(std::max(1e-12, var) / (mean * mean)));
    if (ring < k_hex / 2) {
      low += mean;
      ++low_rings;
    }
  }
  sp.low_frequency_energy = low_rings ? low / low_rings : 0;
  sp.sets = sets.size();
  return sp;
}

}  // namespace stipple::pipeline
