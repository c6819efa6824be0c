#pragma once
// Stage 3b: normals per POI pixel (DESIGN.md reading 3), and the smoothed disparity
// that triangulation uses for geodesics (reading 6).
//
// A rectified stereo pair sees a 3D plane as a plane in disparity space,
// d(u, v) = a u + b v + c, so each pixel fits such a plane by least squares to the
// disparities of its (2n+1)^2 window (pixels reachable without crossing a cut edge,
// pipeline/window_sum.hpp) and takes the 3D plane's normal from (a, b, c) and Q:
//   n ∝ (a, b, (C + Q33/Q32 - a Q03 - b Q13) / Q23), C = d(0, 0), oriented towards the camera.
// The fitted value at the pixel is the smoothed disparity. Cost per pixel does not
// grow with n.
#include <opencv2/core/mat.hpp>

#include "pipeline/poi_graph.hpp"

namespace stipple::pipeline {

struct NormalsOptions {
  int window = 5;      // n: the fit uses a (2n+1)^2 window
  bool smooth = true;  // replace the POI's disparity by the fitted plane's value at each pixel
};

struct Normals {
  cv::Mat normals;        // CV_32FC3, unit, towards the camera; (0,0,0) outside the POI
  cv::Mat disparity;      // CV_32FC1 px: fitted (smooth) or the input; NaN outside the POI
  size_t degenerate = 0;  // POI pixels whose window had too few points for a plane (fronto-parallel normal)
};

// disparity: CV_32FC1 px (NaN outside the POI); graph: cuts; Q: 4x4 CV_64F as from
// cv::stereoRectify ([1 0 0 Q03; 0 1 0 Q13; 0 0 0 Q23; 0 0 Q32 Q33]).
Normals estimate_normals(const cv::Mat& disparity, const PoiGraph& graph, const cv::Mat& Q,
                         const NormalsOptions& options);

}  // namespace stipple::pipeline
