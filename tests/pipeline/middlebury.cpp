#include "tests/pipeline/middlebury.hpp"

#include <cmath>
#include <opencv2/imgcodecs.hpp>

#include "tests/support/test_support.hpp"

namespace stipple::test {

Scene load_scene(const std::string& name) {
  Scene s{drivers::open_capture(middlebury_dir(name)), {}, {}, {}};
  const auto& p = s.capture.manifest.pairs[0];
  s.pair.left.image = drivers::read_capture_image(s.capture.image_path(p.left.image), s.capture.calibration.image_size);
  s.pair.right.image =
      drivers::read_capture_image(s.capture.image_path(p.right.image), s.capture.calibration.image_size);
  s.pair.left.side = Side::Left;
  s.pair.right.side = Side::Right;
  s.gt_disparity = read_pfm(middlebury_dir(name) / "disp0GT.pfm");
  s.nonoccluded = cv::imread((middlebury_dir(name) / "mask0nocc.png").string(), cv::IMREAD_GRAYSCALE);
  return s;
}

double gt_depth(const Scene& s, int u, int v) {
  const float d = s.gt_disparity.at<float>(v, u);
  if (!std::isfinite(d)) return std::nan("");
  const cv::Mat& Q = s.capture.calibration.Q;
  const double w = Q.at<double>(3, 2) * d + Q.at<double>(3, 3);
  return w > 0 ? Q.at<double>(2, 3) / w : std::nan("");
}

}  // namespace stipple::test
