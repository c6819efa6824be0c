#pragma once
// What the pipeline knows per pixel of the rectified left image after stages 1-4:
// the input of every sampler. All maps have the rectified image size; u is the
// column, v the row.
#include <opencv2/core/mat.hpp>

#include "pipeline/poi_graph.hpp"

namespace stipple::pipeline {

struct Surface {
  cv::Mat left;            // CV_8UC1 rectified left image (pictures only)
  cv::Mat poi;             // CV_8UC1, 255 on POI pixels
  cv::Mat disparity;       // CV_32FC1 px, NaN outside the POI
  cv::Mat points;          // CV_32FC3 m, rectified left camera frame; NaN outside the POI
  cv::Mat normals;         // CV_32FC3 unit normals towards the camera; empty until computed
  cv::Mat classes;         // CV_8UC1 PixelClass; empty means every pixel smooth
  cv::Mat invariants;      // CV_32FC3 invariants of T of eq. (1) (classify.hpp); empty until classified
  cv::Mat high_curvature;  // CV_8UC1 255 where (l2 + l3) / l1 >= threshold (pictures only)
  PoiGraph graph;          // the geodesic graph over the POI (edge lengths from `points`)
  double focal_px = 0;     // rectified focal length: pixel footprint at depth z is z / focal_px metres
};

}  // namespace stipple::pipeline
