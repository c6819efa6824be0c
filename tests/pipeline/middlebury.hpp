#pragma once
// Running the pipeline's surface stages on a Middlebury scene, with its ground truth.
#include <string>

#include "drivers/capture.hpp"
#include "pipeline/pipeline.hpp"

namespace stipple::test {

struct Scene {
  drivers::Capture capture;
  FramePair pair;
  cv::Mat gt_disparity;  // CV_32FC1, inf unknown
  cv::Mat nonoccluded;   // CV_8UC1, 255 visible in both images
};

Scene load_scene(const std::string& name);
// Ground-truth depth (m) at a pixel, or NaN if unknown.
double gt_depth(const Scene& s, int u, int v);

}  // namespace stipple::test
