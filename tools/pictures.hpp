#pragma once
// Pictures like the paper's figures, drawn on the rectified left image.
#include <opencv2/core/mat.hpp>
#include <vector>

#include "common/types/sample_cloud.hpp"

namespace stipple::tools {

// Fig. 9/10: samples on the (gray) left image, coloured by class: smooth yellow,
// sharp red, corner blue. Returns CV_8UC3.
cv::Mat draw_samples(const cv::Mat& left, const std::vector<Sample>& samples);

// Fig. 4: the classification — smooth white, sharp red, corner blue, high curvature
// (before thinning) light blue, outside the POI black. Returns CV_8UC3.
cv::Mat draw_classes(const cv::Mat& poi, const cv::Mat& classes, const cv::Mat& high_curvature);

}  // namespace stipple::tools
