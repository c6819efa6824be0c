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

// Where spectra are measured: a synthetic scene's developable surface, unrolled into
// surface coordinates (m). WALL: the plane named "wall", coordinates
// ((P - origin) . u, (P - origin) . v). PIPE: the side of the cylinder named "pipe",
// coordinates (arc length from the line facing the camera, position along the axis) —
// where it turns away from the camera an image-domain method is most distorted (the
// paper's Fig. 11).
struct SurfaceFrame {
  enum class Kind { Plane, Cylinder } kind = Kind::Plane;
  cv::Vec3d origin, u, v;              // cylinder: a point on the axis, the axis, towards the camera
  double radius = 0, half_length = 0;  // cylinder only
  // The sample's surface coordinates, or nothing when it is not on this surface.
  std::optional<cv::Point2d> coords(const Sample& s) const;
};
// The frame of a synthetic capture's scene.json: its wall, else its pipe, else none.
std::optional<SurfaceFrame> spectrum_frame(const nlohmann::json& scene);

struct Quality {
  size_t clouds = 0, count = 0;  // count: of the first cloud
  double area = 0, d_max = 0;
  pipeline::Spacing euclidean, geodesic;       // of the first cloud
  pipeline::PairRatios ratios;                 // of the first cloud
  std::optional<pipeline::Spectrum> spectrum;  // over every cloud, in surface coordinates
};

// Every cloud comes from `surface` (different seeds). Geodesic figures need the samples
// on POI pixels of the surface.
Quality measure_quality(const pipeline::Surface& surface, const std::vector<std::vector<Sample>>& clouds,
                        const std::optional<SurfaceFrame>& frame);

// Samples in surface coordinates, as point sets in the unit square: squares as wide as
// the narrower side of the box that bounds the first cloud there, as many as fit along
// the longer side (centred), each square a set of every cloud (the spectrum averages
// them). Windows the samples fill: an empty part would show as low-frequency energy
// of the window's shape, not of the samples. PIPE's visible side, about 0.4 m round
// by 1 m long, gives two squares; WALL one.
std::vector<std::vector<cv::Point2d>> surface_sets(const std::vector<std::vector<Sample>>& clouds,
                                                   const SurfaceFrame& frame);

void print_quality(std::ostream& out, const Quality& q);
nlohmann::json to_json(const Quality& q);

}  // namespace stipple::tools
