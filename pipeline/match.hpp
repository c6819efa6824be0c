#pragma once
// Stage 1b: the POI mask (paper: "Stereo matching"; DESIGN.md reading 1).
// OpenCV StereoSGBM in 3-way mode on the rectified pair, a left-right consistency
// check against a second SGBM run with the right image as reference, SGBM's
// uniqueness and speckle filtering, and POI components below a pixel count dropped.
#include <opencv2/core/mat.hpp>

namespace stipple::pipeline {

struct MatchOptions {
  int num_disparities = 0;    // search range, px; 0: the calibration's hint, else 128. Rounded up to 16.
  int min_disparity = 0;      // px
  int block_size = 5;         // SGBM window, odd, px
  int uniqueness_ratio = 10;  // %: best cost must beat the second best by this margin
  int speckle_window = 100;   // px: disparity blobs smaller than this are invalid (0: off)
  int speckle_range = 2;      // px: disparity variation allowed inside a blob
  int pre_filter_cap = 63;
  double lr_max_diff = 1.0;    // px: left-right consistency tolerance (< 0: no check)
  int min_component_px = 200;  // POI components (8-connected) smaller than this are dropped
};

// The effective search range: options, else the calibration's hint, else 128, rounded up to 16.
int num_disparities(const MatchOptions& options, int calibration_hint);

struct MatchResult {
  cv::Mat disparity;  // CV_32FC1, px (d = x_left - x_right); NaN outside the POI
  cv::Mat poi;        // CV_8UC1, 255 on POI pixels
};

// left, right: CV_8UC1 rectified, same size. num_disp: from num_disparities().
MatchResult poi_mask(const cv::Mat& left, const cv::Mat& right, const MatchOptions& options, int num_disp);

}  // namespace stipple::pipeline
