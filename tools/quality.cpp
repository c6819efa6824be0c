#include "tools/quality.hpp"

#include <fmt/format.h>

#include <ostream>

namespace stipple::tools {

std::optional<PlaneFrame> wall_plane(const nlohmann::json& scene) {
  if (!scene.contains("primitives")) return std::nullopt;
  for (const auto& p : scene["primitives"])
    if (p.value("type", "") == "plane" && p.value("name", "") == "wall") {
      auto vec = [&](const char* k) {
        const auto& a = p.at(k);
        return cv::Vec3d(a.at(0).get<double>(), a.at(1).get<double>(), a.at(2).get<double>());
      };
      return PlaneFrame{vec("origin"), vec("u_axis"), vec("v_axis")};
    }
  return std::nullopt;
}

std::vector<std::vector<cv::Point2d>> plane_sets(const std::vector<std::vector<Sample>>& clouds, const PlaneFrame& pl) {
  std::vector<std::vector<cv::Point2d>> sets;
  if (clouds.empty()) return sets;
  auto coords = [&](const Sample& s) {
    const cv::Vec3d d = cv::Vec3d(s.x, s.y, s.z) - pl.origin;
    return cv::Point2d(d.dot(pl.u), d.dot(pl.v));
  };
  double u0 = INFINITY, v0 = INFINITY, u1 = -INFINITY, v1 = -INFINITY;
  for (const Sample& s : clouds.front()) {
    const cv::Point2d c = coords(s);
    u0 = std::min(u0, c.x), v0 = std::min(v0, c.y), u1 = std::max(u1, c.x), v1 = std::max(v1, c.y);
  }
  const double side = std::max(u1 - u0, v1 - v0) * (1 + 1e-6);
  for (const auto& cloud : clouds) {
    std::vector<cv::Point2d> set;
    for (const Sample& s : cloud) {
      const cv::Point2d c = coords(s);
      const cv::Point2d x((c.x - u0) / side, (c.y - v0) / side);
      if (x.x >= 0 && x.x < 1 && x.y >= 0 && x.y < 1) set.push_back(x);
    }
    sets.push_back(std::move(set));
  }
  return sets;
}

Quality measure_quality(const pipeline::Surface& surface, const std::vector<std::vector<Sample>>& clouds,
                        const std::optional<PlaneFrame>& plane) {
  Quality q;
  q.clouds = clouds.size();
  if (clouds.empty()) return q;
  const auto& first = clouds.front();
  q.count = first.size();
  q.area = pipeline::poi_area(surface);
  q.d_max = pipeline::hexagonal_spacing(q.area, first.size());
  q.euclidean = pipeline::euclidean_spacing(first, q.area);
  q.geodesic = pipeline::geodesic_spacing(first, surface.graph, q.area);
  q.ratios = pipeline::radius_ratios(first, surface.graph);
  if (plane) q.spectrum = pipeline::power_spectrum(plane_sets(clouds, *plane));
  return q;
}

void print_quality(std::ostream& out, const Quality& q) {
  out << fmt::format("{} samples on {:.4f} m^2 of surface, hexagonal spacing d_max {:.2f} mm\n", q.count, q.area,
                     1000 * q.d_max);
  for (const auto& [name, s] : {std::pair{"euclidean", q.euclidean}, std::pair{"geodesic", q.geodesic}})
    out << fmt::format(
        "{:<10} rho {:.3f} (d_min {:.2f} mm); nearest neighbour / d_max: mean {:.3f}, p5 {:.3f}, "
        "median {:.3f}, cv {:.3f}\n",
        name, s.rho, 1000 * s.d_min, s.nn_mean, s.nn_p5, s.nn_median, s.nn_cv);
  out << fmt::format(
      "d / (R_a + R_b) over {} neighbour pairs: min {:.3f}, p5 {:.3f}, median {:.3f}; share >= 0.9: {:.1f} %\n",
      q.ratios.pairs, q.ratios.min, q.ratios.p5, q.ratios.median, 100 * q.ratios.share_at_least_0_9);
  if (q.spectrum)
    out << fmt::format("spectrum over {} clouds in wall-plane coordinates: low-frequency energy {:.3f}\n",
                       q.spectrum->sets, q.spectrum->low_frequency_energy);
}

nlohmann::json to_json(const Quality& q) {
  auto sp = [](const pipeline::Spacing& s) {
    return nlohmann::json{{"rho", s.rho},     {"d_min_m", s.d_min},       {"nn_mean", s.nn_mean},
                          {"nn_p5", s.nn_p5}, {"nn_median", s.nn_median}, {"nn_cv", s.nn_cv}};
  };
  nlohmann::json j = {{"clouds", q.clouds},
                      {"count", q.count},
                      {"area_m2", q.area},
                      {"d_max_m", q.d_max},
                      {"euclidean", sp(q.euclidean)},
                      {"geodesic", sp(q.geodesic)},
                      {"radius_ratios",
                       {{"pairs", q.ratios.pairs},
                        {"min", q.ratios.min},
                        {"p5", q.ratios.p5},
                        {"median", q.ratios.median},
                        {"share_at_least_0_9", q.ratios.share_at_least_0_9}}}};
  if (q.spectrum)
    j["spectrum"] = {{"sets", q.spectrum->sets},
                     {"low_frequency_energy", q.spectrum->low_frequency_energy},
                     {"frequency", q.spectrum->frequency},
                     {"raps", q.spectrum->raps},
                     {"anisotropy_db", q.spectrum->anisotropy}};
  return j;
}

}  // namespace stipple::tools
