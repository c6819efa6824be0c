#include "pipeline/radius.hpp"

#include <cmath>
#include <opencv2/core.hpp>

#include "common/types/sample_cloud.hpp"

namespace stipple::pipeline {

double base_radius(size_t poi_pixels, uint64_t budget, double spatial_resolution) {
  if (budget == 0) return 0;
  return std::sqrt(static_cast<double>(poi_pixels) / static_cast<double>(budget)) * spatial_resolution / 3.0;
}

float relative_radius(PixelClass cls, float l2, float l3, const RadiusOptions& o) {
  if (cls == PixelClass::Corner) return 1.0f;
  const double C = cls == PixelClass::Sharp ? o.c_sharp : o.c_smooth;
  return static_cast<float>(1.0 + std::exp(C * l2) + std::exp(C * l3));
}

cv::Mat relative_radius(const cv::Mat& poi, const cv::Mat& classes, const cv::Mat& eigen, const RadiusOptions& o,
                        bool uniform) {
  CV_CheckTypeEQ(poi.type(), CV_8UC1, "POI mask");
  cv::Mat f(poi.size(), CV_32FC1, cv::Scalar(0));
  const bool flat = uniform || classes.empty() || eigen.empty();
  for (int v = 0; v < poi.rows; ++v)
    for (int u = 0; u < poi.cols; ++u) {
      if (!poi.at<uint8_t>(v, u)) continue;
      if (flat) {
        f.at<float>(v, u) = 1.0f;
        continue;
      }
      const cv::Vec3f l = eigen.at<cv::Vec3f>(v, u);
      f.at<float>(v, u) = relative_radius(static_cast<PixelClass>(classes.at<uint8_t>(v, u)), l[1], l[2], o);
    }
  return f;
}

}  // namespace stipple::pipeline
