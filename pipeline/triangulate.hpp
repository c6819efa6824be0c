#pragma once
// Stage 3: 3D positions of the POI pixels by triangulation (paper: "3D position
// computation"), [X Y Z W]^T = Q [u v d 1]^T, point = (X, Y, Z) / W, in metres in the
// rectified left camera frame (x right, y down, z forward). Pixels with W <= 0
// (Middlebury: d + doffs <= 0) leave the POI.
#include <opencv2/core/mat.hpp>

namespace stipple::pipeline {

struct Triangulation {
  cv::Mat points;  // CV_32FC3, m; NaN outside the POI
  cv::Mat poi;     // CV_8UC1, the POI without pixels that had no valid depth
};

// disparity: CV_32FC1 px, NaN outside poi. poi: CV_8UC1. Q: 4x4 CV_64F.
Triangulation triangulate(const cv::Mat& disparity, const cv::Mat& poi, const cv::Mat& Q);

}  // namespace stipple::pipeline
