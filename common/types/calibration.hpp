#pragma once
// A stereo calibration and its rectification.
//
// Raw (as cv::stereoCalibrate writes it): M1 D1 M2 D2 (intrinsics, distortion),
// R T (right camera from left camera: x_right = R x_left + T, T in metres here),
// image_size. Rectification (cv::stereoRectify): R1 R2 (3x3 rotations), P1 P2 (3x4
// projections, pixels), Q (4x4, disparity-to-depth: [u v d 1] -> [X Y Z W], metres).
// All matrices CV_64F. Points are in the rectified left camera frame: x right,
// y down, z forward.
#include <cmath>
#include <opencv2/core/mat.hpp>
#include <string>

namespace stipple {

struct StereoCalibration {
  cv::Size image_size;
  cv::Mat M1, D1, M2, D2, R, T;
  cv::Mat R1, R2, P1, P2, Q;
  bool prerectified = false;  // input images are already rectified (Middlebury): no remap
  int disparity_hint = 0;     // expected disparity range (Middlebury ndisp), 0 unknown
  std::string source;         // file it came from
  std::string id;             // content hash of the matrices: names the calibration on the wire

  double focal_px() const { return P1.empty() ? 0.0 : P1.at<double>(0, 0); }
  // Baseline in metres, from Q(3,2) = -1/Tx.
  double baseline_m() const { return Q.empty() ? 0.0 : 1.0 / std::abs(Q.at<double>(3, 2)); }
};

}  // namespace stipple
