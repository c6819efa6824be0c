#include "tools/quality.hpp"

#include <fmt/format.h>

#include <cmath>
#include <ostream>

namespace stipple::tools {

std::optional<cv::Point2d> SurfaceFrame::coords(const Sample& s) const {
  const cv::Vec3d d = cv::Vec3d(s.x, s.y, s.z) - origin;
  if (kind == Kind::Plane) return cv::Point2d(d.dot(u), d.dot(v));
  const double t = d.dot(u);
  const cv::Vec3d r = d - t * u;
  // On the side: near the radius (stereo noise is well under a quarter of it), off the caps.
  if (std::abs(cv::norm(r) - radius) > 0.25 * radius || std::abs(t) > half_length) return std::nullopt;
  return cv::Point2d(radius * std::atan2(r.dot(u.cross(v)), r.dot(v)), t);
}

std::optional<SurfaceFrame> spectrum_frame(const nlohmann::json& scene) {
  if (!scene.contains("primitives")) return std::nullopt;
  auto vec = [](const nlohmann::json& p, const char* k) {
    const auto& a = p.at(k);
    return cv::Vec3d(a.at(0).get<double>(), a.at(1).get<double>(), a.at(2).get<double>());
  };
  for (const auto& p : scene["primitives"])
    if (p.value("type", "") == "plane" && p.value("name", "") == "wall")
      return SurfaceFrame{SurfaceFrame::Kind::Plane, vec(p, "origin"), vec(p, "u_axis"), vec(p, "v_axis")};
  for (const auto& p : scene["primitives"])
    if (p.value("type", "") == "cylinder" && p.value("name", "") == "pipe") {
      SurfaceFrame f{SurfaceFrame::Kind::Cylinder, vec(p, "point"), cv::normalize(vec(p, "direction")), {}};
      // Angle 0: the side's line nearest the camera (at the origin of the camera frame).
      const cv::Vec3d to_camera = -f.origin;
      f.v = cv::normalize(to_camera - to_camera.dot(f.u) * f.u);
      f.radius = p.at("radius").get<double>();
      f.half_length = p.at("length").get<double>() / 2;
      return f;
    }
  return std::nullopt;
}

std::vector<std::vector<cv::Point2d>> surface_sets(const std::vector<std::vector<Sample>>& clouds,
                                                   const SurfaceFrame& frame) {
  std::vector<std::vector<cv::Point2d>> sets;
  if (clouds.empty()) return sets;
  cv::Point2d lo(INFINITY, INFINITY), hi(-INFINITY, -INFINITY);
  for (const Sample& s : clouds.front())
    if (const auto c = frame.coords(s)) {
      lo = {std::min(lo.x, c->x), std::min(lo.y, c->y)};
      hi = {std::max(hi.x, c->x), std::max(hi.y, c->y)};
    }
  const double side = std::min(hi.x - lo.x, hi.y - lo.y);
  if (!(side > 0)) return sets;
  // Squares of that side along the longer extent, as many as fit, centred.
  const bool along_x = hi.x - lo.x >= hi.y - lo.y;
  const double length = along_x ? hi.x - lo.x : hi.y - lo.y;
  const int squares = std::max(1, static_cast<int>(length / side));
  const double start = (length - squares * side) / 2;
  for (int k = 0; k < squares; ++k) {
    const cv::Point2d origin =
        along_x ? cv::Point2d(lo.x + start + k * side, lo.y) : cv::Point2d(lo.x, lo.y + start + k * side);
    for (const auto& cloud : clouds) {
      std::vector<cv::Point2d> set;
      for (const Sample& s : cloud)
        if (const auto c = frame.coords(s)) {
          const cv::Point2d x((c->x - origin.x) / side, (c->y - origin.y) / side);
          if (x.x >= 0 && x.x < 1 && x.y >= 0 && x.y < 1) set.push_back(x);
        }
      sets.push_back(std::move(set));
    }
  }
  return sets;
}

Quality measure_quality(const pipeline::Surface& surface, const std::vector<std::vector<Sample>>& clouds,
                        const std::optional<SurfaceFrame>& frame) {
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
  if (frame) q.spectrum = pipeline::power_spectrum(surface_sets(clouds, *frame));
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
    out << fmt::format("spectrum over {} clouds in surface coordinates: low-frequency energy {:.3f}\n",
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
