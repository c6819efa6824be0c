#pragma once
// Synthetic stereo captures with exact ground truth: the paper's test objects, ray
// cast through a rectified pinhole stereo pair.
//   PIPE  a cylinder in front of a background wall: smooth everywhere (no creases).
//   BOX   a box resting on a ground plane seen from above: creases and two corners.
//   WALL  a wall with a raised and a recessed rectangle: creases, convex and concave,
//         and four corners.
//
// Frames and units: metres, the left camera at the origin looking +z (x right, y
// down), the right camera at (B, 0, 0) with the same intrinsics, so the calibration
// is already rectified. Pixel centres are at integer (u, v); a pixel's ray has the
// direction ((u - cx) / f, (v - cy) / f, 1).
//
// Images: a multi-octave value-noise texture in each face's own coordinates (metres),
// so both views see the same surface texture, times Lambertian shading (faces differ
// in brightness); n x n supersampling; Gaussian sensor noise seeded per frame and view.
#include <cstdint>
#include <filesystem>
#include <functional>
#include <memory>
#include <optional>
#include <string_view>

#include <opencv2/core/mat.hpp>

#include "common/types/calibration.hpp"
#include "common/types/frame.hpp"
#include "drivers/ground_truth.hpp"

namespace stipple::tools {

enum class SynthScene { Box, Pipe, Wall };
std::string_view to_string(SynthScene s);
std::optional<SynthScene> synth_scene_from_string(std::string_view name);

struct SynthCamera {
  int width = 1024, height = 768;  // px
  double f = 1000;                 // px, focal length of both cameras
  double cx = 511.5, cy = 383.5;   // px, principal point (image centre)
  double baseline = 0.12;          // m: the right camera is at (B, 0, 0)

  // The default view at another image size: f scales with the width, the principal
  // point stays at the centre, so the scene is framed the same.
  static SynthCamera with_size(int width, int height);
};

// The calibration of the pair, already rectified: M1 = M2 = K, D = 0, R = I,
// T = (-B, 0, 0), R1 = R2 = I, P1 = [K | 0], P2 = [K | (-f B, 0, 0)],
// Q = [1 0 0 -cx; 0 1 0 -cy; 0 0 0 f; 0 0 1/B 0].
StereoCalibration synth_calibration(const SynthCamera& camera);

struct SynthOptions {
  SynthScene scene = SynthScene::Box;
  SynthCamera camera;
  uint64_t seed = 1;         // the texture; pair k's sensor noise is seeded by mix_seed(seed, k)
  double noise_sigma = 1.5;  // gray levels, Gaussian sensor noise (0: none)
  int supersampling = 3;     // n x n rays per image pixel (the ground truth uses pixel centres only)
};

// One scene, built once: its ground truth and any number of noisy frame pairs.
// Thread-safe after construction (render is const and pure).
class SynthRenderer {
 public:
  explicit SynthRenderer(const SynthOptions& options);
  ~SynthRenderer();
  SynthRenderer(SynthRenderer&&) noexcept;
  SynthRenderer& operator=(SynthRenderer&&) noexcept;

  const SynthOptions& options() const { return options_; }
  const StereoCalibration& calibration() const { return calibration_; }
  // Computed at construction: left-view depth, disparity, normals, faces, edges,
  // corners and the analytic scene (drivers/ground_truth.hpp).
  const drivers::GroundTruth& ground_truth() const { return truth_; }
  // A disparity search range that covers the scene: the largest ground-truth
  // disparity plus a margin, rounded up to a multiple of 16.
  int num_disparities() const { return num_disparities_; }

  // The 8-bit gray image (CV_8UC1, width x height) of one camera for pair `pair`.
  cv::Mat render(Side side, uint64_t pair) const;

  struct World;  // the scene's primitives, creases and vertices (opaque: synth.cpp)

 private:
  SynthOptions options_;
  std::unique_ptr<const World> world_;
  StereoCalibration calibration_;
  drivers::GroundTruth truth_;
  int num_disparities_ = 0;
};

// Writes a whole capture into `dir` (which must not exist or be empty): calibration.yml,
// ground_truth/, then `pairs` frame pairs of the static scene (left/, right/ and
// manifest.json, through drivers::CaptureWriter: 30 fps time stamps, host_monotonic
// clock, frame ids from 1). `on_pair(k)` is called after pair k is written.
void write_synth_capture(const std::filesystem::path& dir, const SynthRenderer& renderer, int pairs,
                         const std::function<void(int)>& on_pair = {});

}  // namespace stipple::tools
