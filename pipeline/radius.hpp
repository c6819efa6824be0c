#pragma once
// Sample radii (paper eq. 2 and 3, as DESIGN.md reading 5 fixes them), in metres.
//
// Eq. (2): the budget N spread over the POI gives a cell of sqrt(#POI / N) pixels, so
//   R_base = (1/3) * sqrt(#POI / N) * S_r,
// S_r being metres per pixel (measured: the median 3D length of horizontal POI edges).
// Eq. (3): R = R_base * (1 + e^{C l2} + e^{C l3}) with the unnormalised eigenvalues of
// eq. (1), C = -8 on sharp and -6 on smooth pixels; corners keep R_base.
#include <cstddef>
#include <cstdint>
#include <opencv2/core/mat.hpp>

#include "common/types/sample_cloud.hpp"

namespace stipple::pipeline {

struct RadiusOptions {
  double spatial_resolution = 0;  // S_r, m per pixel; 0: measured from the POI graph
  double c_sharp = -8.0;          // C of eq. (3) on sharp pixels
  double c_smooth = -6.0;         // C of eq. (3) on smooth pixels
};

double base_radius(size_t poi_pixels, uint64_t budget, double spatial_resolution);

// The factor of eq. (3) at a pixel of class cls whose tensor has eigenvalues
// l1 >= l2 >= l3 (1 on corners).
float relative_radius(PixelClass cls, float l2, float l3, const RadiusOptions& options);

// The factor of eq. (3) per pixel (CV_32FC1; 1 on corners; 0 outside the POI). With
// `uniform` (or no classification: empty classes) every POI pixel gets 1.
// classes: CV_8UC1 PixelClass; eigen: CV_32FC3 (l1, l2, l3); poi: CV_8UC1.
cv::Mat relative_radius(const cv::Mat& poi, const cv::Mat& classes, const cv::Mat& eigen, const RadiusOptions& options,
                        bool uniform);

}  // namespace stipple::pipeline
