#include "drivers/ground_truth.hpp"

#include <fstream>
#include <opencv2/imgcodecs.hpp>
#include <string>

#include "common/json/json_reader.hpp"
#include "common/types/error.hpp"
#include "drivers/pfm.hpp"

namespace stipple::drivers {
namespace fs = std::filesystem;
namespace {

struct Layer {
  const char* file;
  cv::Mat GroundTruth::*mat;
  int type;
  const char* type_name;
};

constexpr Layer kLayers[] = {
    {"depth.pfm", &GroundTruth::depth, CV_32FC1, "CV_32FC1"},
    {"disparity.pfm", &GroundTruth::disparity, CV_32FC1, "CV_32FC1"},
    {"normals.pfm", &GroundTruth::normals, CV_32FC3, "CV_32FC3"},
    {"faces.png", &GroundTruth::faces, CV_16UC1, "CV_16UC1"},
    {"edges.png", &GroundTruth::edges, CV_8UC1, "CV_8UC1"},
    {"corners.png", &GroundTruth::corners, CV_8UC1, "CV_8UC1"},
};
constexpr const char* kSceneFile = "scene.json";

std::string size_str(cv::Size s) {
  return std::to_string(s.width) + "x" + std::to_string(s.height);
}

// Every layer of its type and of the depth's size; `where` names the file at fault.
void check_layers(const GroundTruth& gt, const fs::path& dir) {
  const cv::Size size = gt.depth.size();
  for (const Layer& l : kLayers) {
    const cv::Mat& m = gt.*l.mat;
    const std::string where = (dir / l.file).string();
    if (m.empty()) throw InputError(where, "ground truth layer is empty");
    if (m.type() != l.type)
      throw InputError(where, std::string("expected ") + l.type_name + ", got type " + std::to_string(m.type()));
    if (m.size() != size) throw InputError(where, "is " + size_str(m.size()) + " but depth.pfm is " + size_str(size));
  }
}

}  // namespace

void write_ground_truth(const fs::path& capture_dir, const GroundTruth& gt) {
  const fs::path dir = capture_dir / kGroundTruthDir;
  check_layers(gt, dir);
  std::error_code ec;
  fs::create_directories(dir, ec);
  if (!ec) fs::remove(dir / kSceneFile, ec);  // rewriting: not "complete" until the end
  if (ec) throw InputError(dir.string(), "cannot create ground truth directory: " + ec.message());
  for (const Layer& l : kLayers) {
    const fs::path file = dir / l.file;
    const cv::Mat& m = gt.*l.mat;
    if (file.extension() == ".pfm") {
      write_pfm(file, m);
      continue;
    }
    bool ok = false;
    try {
      ok = cv::imwrite(file.string(), m);
    } catch (const cv::Exception& e) {
      throw InputError(file.string(), "cannot write PNG: " + e.err);
    }
    if (!ok) throw InputError(file.string(), "cannot write PNG");
  }
  // scene.json last: has_ground_truth() is true only once every layer is in place.
  const fs::path scene = dir / kSceneFile;
  std::ofstream out(scene, std::ios::binary | std::ios::trunc);
  out << gt.scene.dump(1) << "\n";
  out.flush();
  if (!out) throw InputError(scene.string(), "cannot write");
}

GroundTruth read_ground_truth(const fs::path& capture_dir) {
  const fs::path dir = capture_dir / kGroundTruthDir;
  if (!fs::is_directory(dir)) throw InputError(dir.string(), "no ground truth directory (not a synthetic capture?)");
  GroundTruth gt;
  for (const Layer& l : kLayers) {
    const fs::path file = dir / l.file;
    cv::Mat& m = gt.*l.mat;
    if (file.extension() == ".pfm") {
      m = read_pfm(file);
      continue;
    }
    if (!fs::exists(file)) throw InputError(file.string(), "file missing");
    try {
      m = cv::imread(file.string(), cv::IMREAD_UNCHANGED);
    } catch (const cv::Exception& e) {
      throw InputError(file.string(), "cannot decode image (" + e.err + ")");
    }
    if (m.empty()) throw InputError(file.string(), "cannot decode image");
  }
  check_layers(gt, dir);
  gt.scene = json::parse_file(dir / kSceneFile);
  if (!gt.scene.is_object()) throw InputError((dir / kSceneFile).string(), "expected a JSON object");
  return gt;
}

bool has_ground_truth(const fs::path& capture_dir) {
  std::error_code ec;
  return fs::is_regular_file(capture_dir / kGroundTruthDir / kSceneFile, ec);
}

}  // namespace stipple::drivers
