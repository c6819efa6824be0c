#include "tools/bench_scenes.hpp"

#include <opencv2/imgcodecs.hpp>
#include <opencv2/imgproc.hpp>

#include "common/types/error.hpp"
#include "drivers/calibration.hpp"
#include "drivers/capture.hpp"
#include "tools/synth.hpp"

namespace stipple::tools {
namespace fs = std::filesystem;
namespace {

// Aloe at 1/scale resolution (scale 1, 2, 4): the same scene with 1/scale^2 the
// pixels, for the cost-versus-pixel-count rows of the bench.
void write_aloe(const fs::path& dir, int scale) {
  cv::Mat l = cv::imread(std::string(kAloeDir) + "/aloeL.jpg", cv::IMREAD_GRAYSCALE);
  cv::Mat r = cv::imread(std::string(kAloeDir) + "/aloeR.jpg", cv::IMREAD_GRAYSCALE);
  if (l.empty() || r.empty()) throw InputError(kAloeDir, "aloeL.jpg / aloeR.jpg missing (Debian package opencv-doc)");
  if (scale > 1) {
    cv::resize(l, l, cv::Size(l.cols / scale, l.rows / scale), 0, 0, cv::INTER_AREA);
    cv::resize(r, r, cv::Size(r.cols / scale, r.rows / scale), 0, 0, cv::INTER_AREA);
  }
  const double focal = kAloeFocal / scale, doffs = kAloeDoffs / scale;
  StereoCalibration c;
  c.image_size = l.size();
  const double cx0 = (l.cols - 1) / 2.0, cy = (l.rows - 1) / 2.0, cx1 = cx0 + doffs;
  c.M1 = (cv::Mat_<double>(3, 3) << focal, 0, cx0, 0, focal, cy, 0, 0, 1);
  c.M2 = (cv::Mat_<double>(3, 3) << focal, 0, cx1, 0, focal, cy, 0, 0, 1);
  c.D1 = cv::Mat::zeros(1, 5, CV_64F);
  c.D2 = cv::Mat::zeros(1, 5, CV_64F);
  c.R = cv::Mat::eye(3, 3, CV_64F);
  c.T = (cv::Mat_<double>(3, 1) << -kAloeBaseline, 0, 0);
  c.R1 = cv::Mat::eye(3, 3, CV_64F);
  c.R2 = cv::Mat::eye(3, 3, CV_64F);
  c.P1 = cv::Mat::zeros(3, 4, CV_64F);
  c.M1.copyTo(c.P1(cv::Rect(0, 0, 3, 3)));
  c.P2 = cv::Mat::zeros(3, 4, CV_64F);
  c.M2.copyTo(c.P2(cv::Rect(0, 0, 3, 3)));
  c.P2.at<double>(0, 3) = -focal * kAloeBaseline;
  c.Q = (cv::Mat_<double>(4, 4) << 1, 0, 0, -cx0, 0, 1, 0, -cy, 0, 0, 0, focal, 0, 0, 1 / kAloeBaseline,
         doffs / kAloeBaseline);
  drivers::CaptureManifest m;
  m.rig = "aloe";
  m.num_disparities = (kAloeDisparities / scale + 15) / 16 * 16;
  m.cameras[0] = {"aloeL", "RGB8", 8};
  m.cameras[1] = {"aloeR", "RGB8", 8};
  drivers::CaptureWriter w(dir, m, c);
  FramePair p;
  p.left.image = l;
  p.right.image = r;
  w.append(p);
}

}  // namespace

fs::path prepare_scene(const std::string& name, const fs::path& work, const fs::path& middlebury_dir) {
  if (fs::exists(middlebury_dir / name / "calib.txt")) return middlebury_dir / name;
  const fs::path dir = work / name;
  if (fs::exists(dir / drivers::kManifestName)) return dir;
  if (fs::exists(dir)) fs::remove_all(dir);  // an interrupted earlier preparation
  fs::create_directories(work);
  if (name == "aloe" || name == "aloe-half" || name == "aloe-quarter") {
    write_aloe(dir, name == "aloe" ? 1 : name == "aloe-half" ? 2 : 4);
  } else if (const auto scene = synth_scene_from_string(name)) {
    SynthOptions o;
    o.scene = *scene;
    write_synth_capture(dir, SynthRenderer(o), 1);
  } else {
    throw InputError("scene \"" + name + "\"",
                     "unknown: a Middlebury scene under " + middlebury_dir.string() +
                         ", aloe (aloe-half, aloe-quarter: 1/2, 1/4 resolution), box, pipe or wall");
  }
  return dir;
}

}  // namespace stipple::tools
