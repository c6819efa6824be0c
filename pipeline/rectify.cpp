#include "pipeline/rectify.hpp"

#include <opencv2/calib3d.hpp>
#include <opencv2/core.hpp>
#include <opencv2/imgproc.hpp>

namespace stipple::pipeline {

RectifyMaps rectify_maps(const StereoCalibration& calib) {
  RectifyMaps m;
  m.size = calib.image_size;
  m.identity = calib.prerectified;
  if (m.identity) return m;
  cv::initUndistortRectifyMap(calib.M1, calib.D1, calib.R1, calib.P1, m.size, CV_16SC2, m.left1, m.left2);
  cv::initUndistortRectifyMap(calib.M2, calib.D2, calib.R2, calib.P2, m.size, CV_16SC2, m.right1, m.right2);
  return m;
}

cv::Mat to_gray8(const cv::Mat& image, int bit_depth) {
  CV_CheckChannelsEQ(image.channels(), 1, "frames are single-channel gray");
  if (image.depth() == CV_8U) return image;
  CV_CheckDepthEQ(image.depth(), CV_16U, "frames are 8 or 16 bit");
  CV_CheckGE(bit_depth, 8, "");
  CV_CheckLE(bit_depth, 16, "");
  cv::Mat out;
  // convertTo rounds; a shift truncates, which is the documented rule.
  cv::Mat shifted = image.clone();
  const int shift = bit_depth - 8;
  shifted.forEach<uint16_t>([shift](uint16_t& v, const int*) { v = static_cast<uint16_t>(std::min(255, v >> shift)); });
  shifted.convertTo(out, CV_8U);
  return out;
}

RectifiedPair rectify(const RectifyMaps& maps, const cv::Mat& left8, const cv::Mat& right8) {
  CV_CheckTypeEQ(left8.type(), CV_8UC1, "rectify takes 8-bit gray");
  CV_CheckTypeEQ(right8.type(), CV_8UC1, "rectify takes 8-bit gray");
  CV_CheckEQ(left8.cols, maps.size.width, "left image width differs from the calibration");
  CV_CheckEQ(left8.rows, maps.size.height, "left image height differs from the calibration");
  CV_CheckEQ(right8.cols, maps.size.width, "right image width differs from the calibration");
  CV_CheckEQ(right8.rows, maps.size.height, "right image height differs from the calibration");
  if (maps.identity) return {left8, right8};
  RectifiedPair out;
  cv::remap(left8, out.left, maps.left1, maps.left2, cv::INTER_LINEAR, cv::BORDER_CONSTANT);
  cv::remap(right8, out.right, maps.right1, maps.right2, cv::INTER_LINEAR, cv::BORDER_CONSTANT);
  return out;
}

}  // namespace stipple::pipeline
