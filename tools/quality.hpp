#pragma once
// The quality figures of `stipple analyze` and `stipple bench`, from pipeline/analysis.
#include <iosfwd>
#include <nlohmann/json.hpp>
#include <optional>
#include <vector>

#include "common/types/sample_cloud.hpp"
#include "pipeline/analysis.hpp"
#include "pipeline/surface.hpp"

namespace stipple::tools {

// A plane's frame: plane coordinates of P are ((P - origin) . u, (P - origin) . v).
struct PlaneFrame {
  cv::Vec3d origin, u, v;
};
// The plane named "wall" in a synthetic capture's scene.json, if there is one.
std::optional<PlaneFrame> wall_plane(const nlohmann::json& scene);

struct Quality {
  size_t clouds = 0, count = 0;  // count: of the first cloud
  double area = 0, d_max = 0;
  pipeline::Spacing euclidean, geodesic;       // of the first cloud
  pipeline::PairRatios ratios;                 // of the first cloud
  std::optional<pipeline::Spectrum> spectrum;  // over every cloud, in plane coordinates
};

// Every cloud comes from `surface` (different seeds). Geodesic figures need the samples
// on POI pixels of the surface.
Quality measure_quality(const pipeline::Surface& surface, const std::vector<std::vector<Sample>>& clouds,
                        const std::optional<PlaneFrame>& plane);

// Samples in plane coordinates, scaled into the unit square by the square that bounds
// the first cloud (the same square for every cloud).
std::vector<std::vector<cv::Point2d>> plane_sets(const std::vector<std::vector<Sample>>& clouds,
                                                 const PlaneFrame& plane);

void print_quality(std::ostream& out, const Quality& q);
nlohmann::json to_json(const Quality& q);

}  // namespace stipple::tools
