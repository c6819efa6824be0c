#pragma once
// Ground truth of a synthetic capture (`stipple synth`), stored in the capture's
// `ground_truth/` subdirectory (drivers/replay/CAPTURE_FORMAT.md, "Ground truth").
//
// Every image has the left camera's image size and describes the left view at pixel
// centres. Frame: the rectified left camera (x right, y down, z forward), metres.
#include <filesystem>
#include <string_view>

#include <nlohmann/json.hpp>
#include <opencv2/core/mat.hpp>

namespace stipple::drivers {

inline constexpr std::string_view kGroundTruthDir = "ground_truth";

struct GroundTruth {
  cv::Mat depth;         // CV_32FC1, m: Z of the surface point seen through the pixel centre; +inf where no surface
  cv::Mat disparity;     // CV_32FC1, px: f * B / Z; +inf where no surface
  cv::Mat normals;       // CV_32FC3: unit surface normal (x y z) oriented towards the camera; 0 where no surface
  cv::Mat faces;         // CV_16UC1: id of the face seen (scene.json names them); 0 where no surface
  cv::Mat edges;         // CV_8UC1: 255 on pixels a visible sharp edge (crease, not silhouette) passes through
  cv::Mat corners;       // CV_8UC1: 255 on the pixel of each visible corner (3 or more creases meet)
  nlohmann::json scene;  // the analytic description: camera, primitives, creases, vertices (metres, left frame)
};

// Writes `gt` into DIR/ground_truth/ (created): depth.pfm, disparity.pfm, normals.pfm,
// faces.png (16 bit), edges.png, corners.png, scene.json. Checks types and sizes first.
// Throws InputError naming the file.
void write_ground_truth(const std::filesystem::path& capture_dir, const GroundTruth& gt);

// Reads DIR/ground_truth/ back; checks every file is present, of its type and of one
// size. Throws InputError naming the file.
GroundTruth read_ground_truth(const std::filesystem::path& capture_dir);

// Whether DIR has a ground_truth/ subdirectory with its scene.json.
bool has_ground_truth(const std::filesystem::path& capture_dir);

}  // namespace stipple::drivers
