#include "pipeline/match.hpp"

#include <cmath>
#include <limits>
#include <opencv2/calib3d.hpp>
#include <opencv2/core.hpp>
#include <opencv2/imgproc.hpp>

namespace stipple::pipeline {

int num_disparities(const MatchOptions& options, int calibration_hint) {
  int n = options.num_disparities > 0 ? options.num_disparities : (calibration_hint > 0 ? calibration_hint : 128);
  return (n + 15) / 16 * 16;
}

MatchResult poi_mask(const cv::Mat& left, const cv::Mat& right, const MatchOptions& o, int num_disp) {
  CV_CheckTypeEQ(left.type(), CV_8UC1, "poi_mask takes rectified 8-bit gray");
  CV_CheckTypeEQ(right.type(), CV_8UC1, "poi_mask takes rectified 8-bit gray");
  CV_CheckEQ(left.cols, right.cols, "left and right widths differ");
  CV_CheckEQ(left.rows, right.rows, "left and right heights differ");
  CV_CheckEQ(num_disp % 16, 0, "num_disparities must be a multiple of 16");
  CV_CheckEQ(o.block_size % 2, 1, "block_size must be odd");

  const int bs2 = o.block_size * o.block_size;
  auto sgbm =
      cv::StereoSGBM::create(o.min_disparity, num_disp, o.block_size, 8 * bs2, 32 * bs2, -1, o.pre_filter_cap,
                             o.uniqueness_ratio, o.speckle_window, o.speckle_range, cv::StereoSGBM::MODE_SGBM_3WAY);
  cv::Mat dl16;
  sgbm->compute(left, right, dl16);
  const int16_t invalid = static_cast<int16_t>((o.min_disparity - 1) * 16);

  cv::Mat dr16;
  if (o.lr_max_diff >= 0) {
    // The right view as reference: flip both images and swap them; disparities keep their sign.
    cv::Mat lf, rf, drf;
    cv::flip(left, lf, 1);
    cv::flip(right, rf, 1);
    sgbm->compute(rf, lf, drf);
    cv::flip(drf, dr16, 1);
  }

  MatchResult r;
  r.disparity.create(left.size(), CV_32FC1);
  r.poi = cv::Mat::zeros(left.size(), CV_8UC1);
  const float nan = std::numeric_limits<float>::quiet_NaN();
  const auto max_diff16 = static_cast<float>(o.lr_max_diff * 16.0);
  for (int y = 0; y < left.rows; ++y) {
    const auto* dl = dl16.ptr<int16_t>(y);
    const int16_t* dr = dr16.empty() ? nullptr : dr16.ptr<int16_t>(y);
    auto* d = r.disparity.ptr<float>(y);
    auto* m = r.poi.ptr<uint8_t>(y);
    for (int x = 0; x < left.cols; ++x) {
      d[x] = nan;
      if (dl[x] <= invalid) continue;
      if (dr) {
        const int xr = x - static_cast<int>(std::lround(dl[x] / 16.0));
        if (xr < 0 || xr >= left.cols || dr[xr] <= invalid) continue;
        if (std::abs(static_cast<float>(dl[x] - dr[xr])) > max_diff16) continue;
      }
      d[x] = dl[x] / 16.0f;
      m[x] = 255;
    }
  }

  if (o.min_component_px > 1) {
    cv::Mat labels, stats, centroids;
    const int n = cv::connectedComponentsWithStats(r.poi, labels, stats, centroids, 8, CV_32S);
    std::vector<uint8_t> keep(static_cast<size_t>(n), 1);
    for (int i = 1; i < n; ++i) keep[static_cast<size_t>(i)] = stats.at<int>(i, cv::CC_STAT_AREA) >= o.min_component_px;
    for (int y = 0; y < left.rows; ++y) {
      const auto* l = labels.ptr<int>(y);
      auto* m = r.poi.ptr<uint8_t>(y);
      auto* d = r.disparity.ptr<float>(y);
      for (int x = 0; x < left.cols; ++x)
        if (m[x] && !keep[static_cast<size_t>(l[x])]) {
          m[x] = 0;
          d[x] = nan;
        }
    }
  }
  return r;
}

}  // namespace stipple::pipeline
