#pragma once
// Stage 1a: frames to 8-bit gray, rectified with the calibration (paper: stereo
// matching, "Overview" stage 1).
//
// 16-bit frames become 8-bit by v8 = min(255, v >> (bit_depth - 8)): the top eight
// significant bits, so a 12-bit camera keeps its full range.
#include <opencv2/core/mat.hpp>

#include "common/types/calibration.hpp"

namespace stipple::pipeline {

// Precomputed cv::initUndistortRectifyMap maps (CV_16SC2 + CV_16UC1, fixed point).
struct RectifyMaps {
  cv::Size size;
  bool identity = false;  // pre-rectified input: no remap
  cv::Mat left1, left2, right1, right2;
};

RectifyMaps rectify_maps(const StereoCalibration& calib);

// image: CV_8UC1 or CV_16UC1 with `bit_depth` significant bits. Returns CV_8UC1.
cv::Mat to_gray8(const cv::Mat& image, int bit_depth);

struct RectifiedPair {
  cv::Mat left, right;  // CV_8UC1, rectified, calibration image size
};

// Checks that both images have the calibration's size (cv::Exception otherwise).
RectifiedPair rectify(const RectifyMaps& maps, const cv::Mat& left8, const cv::Mat& right8);

}  // namespace stipple::pipeline
