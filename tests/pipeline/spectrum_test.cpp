// The PSA power spectrum of analysis.hpp on point sets whose spectra are known: white
// noise has RAPS 1 at every frequency; a jittered hexagonal lattice has almost no
// energy below its first peak.
#include <gtest/gtest.h>

#include <cmath>
#include <random>

#include "pipeline/analysis.hpp"

namespace stipple::pipeline {
namespace {

std::vector<std::vector<cv::Point2d>> white_noise(int n, int sets) {
  std::mt19937 rng(7);
  std::uniform_real_distribution<double> u(0, 1);
  std::vector<std::vector<cv::Point2d>> out(static_cast<size_t>(sets));
  for (auto& s : out)
    for (int i = 0; i < n; ++i) s.emplace_back(u(rng), u(rng));
  return out;
}

// A hexagonal lattice of about n points in the unit square, each point moved by up to
// `jitter` of the spacing.
std::vector<std::vector<cv::Point2d>> jittered_hexagons(int n, int sets, double jitter) {
  std::mt19937 rng(11);
  std::uniform_real_distribution<double> u(-0.5, 0.5);
  const double d = std::sqrt(2.0 / (std::sqrt(3.0) * n)), h = d * std::sqrt(3.0) / 2;
  std::vector<std::vector<cv::Point2d>> out(static_cast<size_t>(sets));
  for (auto& s : out)
    for (int row = 0; row * h < 1; ++row)
      for (double x = (row % 2) * d / 2; x < 1; x += d) {
        const cv::Point2d p(x + jitter * d * u(rng), row * h + jitter * d * u(rng));
        if (p.x >= 0 && p.x < 1 && p.y >= 0 && p.y < 1) s.push_back(p);
      }
  return out;
}

TEST(Spectrum, WhiteNoiseIsFlatAtOneAndFreeOfTheTapersLeak) {
  const Spectrum sp = power_spectrum(white_noise(1000, 8));
  ASSERT_FALSE(sp.raps.empty());
  // The first ring reported is free of the mean density's leakage through the taper
  // (which would put about N there).
  EXPECT_LT(sp.raps.front(), 3.0);
  double mean = 0;
  for (double p : sp.raps) mean += p;
  mean /= static_cast<double>(sp.raps.size());
  EXPECT_NEAR(mean, 1.0, 0.1);
  EXPECT_NEAR(sp.low_frequency_energy, 1.0, 0.25);
}

TEST(Spectrum, JitteredLatticeHasLittleLowFrequencyEnergy) {
  const Spectrum blue = power_spectrum(jittered_hexagons(1000, 8, 0.3));
  const Spectrum white = power_spectrum(white_noise(1000, 8));
  EXPECT_LT(blue.low_frequency_energy, 0.3);
  EXPECT_LT(blue.low_frequency_energy, white.low_frequency_energy / 3);
}

}  // namespace
}  // namespace stipple::pipeline
