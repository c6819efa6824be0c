// stipple synth {box|pipe|wall} -o DIR ...: a synthetic capture with exact ground truth.
#include <fmt/format.h>

#include <chrono>
#include <iostream>
#include <opencv2/core.hpp>

#include "common/types/error.hpp"
#include "drivers/capture.hpp"
#include "tools/commands.hpp"
#include "tools/synth.hpp"

namespace stipple::tools {
namespace {

struct SynthCommandOptions {
  std::string scene;
  std::string out;
  int width = 1024;
  int height = 0;  // 0: 3/4 of the width
  int pairs = 1;
  uint64_t seed = 1;
  double noise = 1.5;
};

int run_synth(const SynthCommandOptions& o) {
  const auto start = std::chrono::steady_clock::now();
  SynthOptions so;
  so.scene = *synth_scene_from_string(o.scene);
  so.camera = SynthCamera::with_size(o.width, o.height > 0 ? o.height : o.width * 3 / 4);
  so.seed = o.seed;
  so.noise_sigma = o.noise;
  const SynthRenderer renderer(so);
  const auto& cam = so.camera;
  const auto& gt = renderer.ground_truth();

  if (o.pairs > 1) std::cout << fmt::format("rendering {} pairs:", o.pairs) << std::flush;
  const auto render_start = std::chrono::steady_clock::now();
  write_synth_capture(o.out, renderer, o.pairs, [&](int k) {
    if (o.pairs > 1) std::cout << " " << k + 1 << std::flush;
  });
  const double render_s = std::chrono::duration<double>(std::chrono::steady_clock::now() - render_start).count();
  if (o.pairs > 1) std::cout << fmt::format(" ({:.2f} s per pair)\n", render_s / o.pairs);

  // Read back what was written: the capture must open as any recorded one.
  const drivers::Capture cap = drivers::open_capture(o.out);
  const std::filesystem::path dir = cap.dir;
  std::cout << fmt::format("wrote {} (rectified pair: f {:.1f} px, B {:.3f} m, {}x{})\n",
                           (dir / cap.manifest.calibration).string(), cap.calibration.focal_px(),
                           cap.calibration.baseline_m(), cam.width, cam.height);
  std::cout << fmt::format("wrote {}/ and {}/ ({} pair{}, 8-bit gray PNG, noise sigma {} gray levels, seed {})\n",
                           (dir / "left").string(), (dir / "right").string(), o.pairs, o.pairs == 1 ? "" : "s", o.noise,
                           o.seed);
  std::cout << fmt::format("wrote {}/ (depth, disparity, normals, faces, {} edge px, {} corner{}, scene.json)\n",
                           (dir / drivers::kGroundTruthDir).string(), cv::countNonZero(gt.edges),
                           cv::countNonZero(gt.corners), cv::countNonZero(gt.corners) == 1 ? "" : "s");
  std::cout << fmt::format("wrote {} ({}, num_disparities {}) in {:.1f} s\n", (dir / drivers::kManifestName).string(),
                           cap.manifest.rig, cap.manifest.num_disparities,
                           std::chrono::duration<double>(std::chrono::steady_clock::now() - start).count());
  return 0;
}

}  // namespace

void add_synth_command(CLI::App& app, int& exit_code) {
  auto o = std::make_shared<SynthCommandOptions>();
  CLI::App* cmd = app.add_subcommand(
      "synth",
      "render a synthetic stereo capture of one of the paper's test objects, with exact ground truth\n"
      "  box   a box resting on a ground plane, seen from above (creases, 2 corners)\n"
      "  pipe  a cylinder in front of a background wall (smooth, no creases)\n"
      "  wall  a turned wall with a raised and a recessed rectangle (creases, 4 corners)\n"
      "Writes manifest.json, calibration.yml, left/, right/ and ground_truth/ (drivers/replay/CAPTURE_FORMAT.md).");
  cmd->add_option("scene", o->scene, "box, pipe or wall")->required()->check(CLI::IsMember({"box", "pipe", "wall"}));
  cmd->add_option("-o,--out", o->out, "capture directory to create (new or empty)")->required();
  cmd->add_option("--width", o->width, "image width, px; the focal length is 1000 px at 1024")
      ->capture_default_str()
      ->check(CLI::Range(64, 8192));
  cmd->add_option("--height", o->height, "image height, px (default: 3/4 of the width)")->check(CLI::Range(48, 8192));
  cmd->add_option("--pairs", o->pairs, "frame pairs of the static scene, each with its own sensor noise")
      ->capture_default_str()
      ->check(CLI::Range(1, 100000));
  cmd->add_option("--seed", o->seed, "texture seed; pair k's noise uses mix(seed, k)")->capture_default_str();
  cmd->add_option("--noise", o->noise, "Gaussian sensor noise sigma, gray levels (0: none)")
      ->capture_default_str()
      ->check(CLI::Range(0.0, 64.0));
  cmd->callback([o, &exit_code] { exit_code = run_synth(*o); });
}

}  // namespace stipple::tools
