#include "tools/bench_scenes.hpp"

#include <fmt/format.h>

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
  // The stated calibration, written as Middlebury's calib.txt would be (a rectified
  // pair: cam0, cam1, doffs, baseline) and read by the same parser.
  const double focal = kAloeFocal / scale, doffs = kAloeDoffs / scale;
  const double cx0 = (l.cols - 1) / 2.0, cy = (l.rows - 1) / 2.0;
  const StereoCalibration c = drivers::parse_middlebury_calibration(
      fmt::format("cam0=[{0} 0 {1}; 0 {0} {2}; 0 0 1]\ncam1=[{0} 0 {3}; 0 {0} {2}; 0 0 1]\ndoffs={4}\n"
                  "baseline={5}\nwidth={6}\nheight={7}\nndisp={8}\n",
                  focal, cx0, cy, cx0 + doffs, doffs, 1000 * kAloeBaseline, l.cols, l.rows, kAloeDisparities / scale),
      "the Aloe pair's stated calibration");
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
