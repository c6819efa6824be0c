#pragma once
// Blue-noise quality of a sample cloud on its surface: one implementation used for
// every method (stipple analyze, the bench, the tests). Formulas: NOTES.md,
// "Blue-noise measurement" (Schlömer & Heck's PSA; Lagae & Dutré 2008).
#include <optional>
#include <vector>

#include "common/types/sample_cloud.hpp"
#include "pipeline/poi_graph.hpp"
#include "pipeline/surface.hpp"

namespace stipple::pipeline {

// 3D area (m^2) of the POI mesh: two triangles per 2x2 block of joined POI pixels.
double poi_area(const Surface& surface);

// d_max = sqrt(2 A / (sqrt(3) N)): the spacing of N points in a hexagonal packing of A.
double hexagonal_spacing(double area, size_t n);

struct Spacing {
  double d_min = 0;                             // smallest distance between two samples (m)
  double rho = 0;                               // relative radius d_min / d_max
  double nn_mean = 0;                           // nearest-neighbour distance: mean, relative to d_max
  double nn_min = 0, nn_p5 = 0, nn_median = 0;  // its distribution, relative to d_max
  double nn_cv = 0;                             // coefficient of variation of the nearest-neighbour distance
};

// Euclidean (3D) spacing of the samples.
Spacing euclidean_spacing(const std::vector<Sample>& samples, double area);

// Geodesic spacing on the POI graph, searching each sample's neighbourhood up to
// `reach` x d_max. Samples must lie on POI pixels of the graph (their u, v).
Spacing geodesic_spacing(const std::vector<Sample>& samples, const PoiGraph& graph, double area, double reach = 2.0);

struct PairRatios {
  size_t pairs = 0;  // neighbour pairs examined (geodesic distance below 2 (R_a + R_b))
  double min = 0, p5 = 0, median = 0;
  double share_at_least_0_9 = 0;  // share of pairs with d >= 0.9 (R_a + R_b)
};
// Adaptive sampling: d_ab / (R_a + R_b) over geodesic neighbour pairs, R the stored radii.
PairRatios radius_ratios(const std::vector<Sample>& samples, const PoiGraph& graph);

struct Spectrum {
  std::vector<double> frequency;    // ring centres, in units of sqrt(N) (PSA's normalisation)
  std::vector<double> raps;         // radially averaged power spectrum
  std::vector<double> anisotropy;   // dB: 10 log10(variance / mean^2) per ring
  double low_frequency_energy = 0;  // mean RAPS below half the hexagonal lattice's frequency
  size_t sets = 0;
};

// The PSA periodogram of point sets in a unit square (2D points in [0, 1)^2), each
// tapered by a Hann window (the patch is not periodic), averaged over the sets.
Spectrum power_spectrum(const std::vector<std::vector<cv::Point2d>>& sets, int max_frequency = 0);

}  // namespace stipple::pipeline
