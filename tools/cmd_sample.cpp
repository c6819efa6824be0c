// stipple sample INPUT --budget N ...: the pipeline once on a capture or Middlebury scene.
#include <fmt/format.h>

#include <chrono>
#include <fstream>
#include <iostream>
#include <nlohmann/json.hpp>
#include <opencv2/imgcodecs.hpp>

#include "common/types/error.hpp"
#include "config/config.hpp"
#include "drivers/capture.hpp"
#include "pipeline/pipeline.hpp"
#include "tools/commands.hpp"
#include "tools/pictures.hpp"
#include "tools/ply.hpp"

namespace stipple::tools {
namespace {

struct SampleOptions {
  std::string input;
  std::string config;
  uint64_t budget = 2000;
  std::string mode;
  uint64_t seed = 1;
  bool uniform = false;
  bool progressive = false;
  uint64_t pair = 0;
  std::string out;
  std::string stats_json;
  std::string overlay;
  std::string classes;
};

int run_sample(const SampleOptions& o, const CLI::App& cmd) {
  pipeline::PipelineOptions options;
  if (!o.config.empty()) options = config::load_config(o.config).pipeline;
  if (cmd.count("--budget") || o.config.empty()) options.sampler.budget = o.budget;
  if (cmd.count("--seed") || o.config.empty()) options.sampler.seed = o.seed;
  if (!o.mode.empty()) options.sampler.mode = *pipeline::sampler_mode_from_string(o.mode);
  if (o.uniform) options.sampler.uniform = true;
  if (o.progressive) options.sampler.progressive = true;
  if (options.sampler.budget == 0) throw InputError("--budget", "must be at least 1");

  const drivers::Capture cap = drivers::open_capture(o.input);
  const FramePair pair = drivers::read_pair(cap, o.pair);
  const pipeline::Pipeline pl(cap.calibration, options);
  pipeline::StageTimes times;
  const pipeline::Surface surface = pl.surface(pair, &times);
  const auto t0 = std::chrono::steady_clock::now();
  SampleCloud cloud = pl.sample(surface, pair.capture_id, options.sampler);
  times["sample"] = std::chrono::duration<double, std::milli>(std::chrono::steady_clock::now() - t0).count();
  cloud.stages_ms = times;

  double total = 0;
  for (const char* stage : {"rectify", "match", "graph", "normals", "triangulate", "classify", "sample"}) {
    if (!times.contains(stage)) continue;
    std::cout << fmt::format("{:<12} {:9.1f} ms\n", stage, times.at(stage));
    total += times.at(stage);
  }
  std::cout << fmt::format("{:<12} {:9.1f} ms\n", "total", total);
  std::cout << fmt::format("{} samples of budget {} ({}{}), POI {} px of {}x{}{}\n", cloud.samples.size(), cloud.budget,
                           cloud.mode, cloud.uniform ? ", uniform" : "", cloud.poi_pixels,
                           cap.calibration.image_size.width, cap.calibration.image_size.height,
                           cloud.flags.budget_clamped ? ", budget clamped" : "");
  if (!o.out.empty()) {
    write_ply(o.out, cloud.samples,
              {fmt::format("stipple sample {} pair {} mode {} budget {} seed {}", o.input, o.pair, cloud.mode,
                           cloud.budget, options.sampler.seed),
               fmt::format("calibration {}", cap.calibration.id)});
    std::cout << "wrote " << o.out << "\n";
  }
  if (!o.overlay.empty()) {
    if (!cv::imwrite(o.overlay, draw_samples(surface.left, cloud.samples)))
      throw InputError(o.overlay, "cannot write PNG");
    std::cout << "wrote " << o.overlay << "\n";
  }
  if (!o.classes.empty()) {
    if (!cv::imwrite(o.classes, draw_classes(surface.poi, surface.classes, surface.high_curvature)))
      throw InputError(o.classes, "cannot write PNG");
    std::cout << "wrote " << o.classes << "\n";
  }
  if (!o.stats_json.empty()) {
    nlohmann::json j = {{"stages_ms", cloud.stages_ms},
                        {"count", cloud.samples.size()},
                        {"budget", cloud.budget},
                        {"poi_pixels", cloud.poi_pixels},
                        {"mode", cloud.mode},
                        {"uniform", cloud.uniform},
                        {"seed", cloud.seed},
                        {"image_size", {cap.calibration.image_size.width, cap.calibration.image_size.height}},
                        {"flags",
                         {{"budget_clamped", cloud.flags.budget_clamped},
                          {"below_budget", cloud.flags.below_budget},
                          {"empty_surface", cloud.flags.empty_surface},
                          {"no_dart_fits", cloud.flags.no_dart_fits}}}};
    std::ofstream f(o.stats_json);
    if (!f) throw InputError(o.stats_json, "cannot write stats file");
    f << j.dump(2) << "\n";
  }
  return 0;
}

}  // namespace

void add_sample_command(CLI::App& app, int& exit_code) {
  auto o = std::make_shared<SampleOptions>();
  CLI::App* cmd =
      app.add_subcommand("sample", "run the pipeline once on a capture or Middlebury scene and print stage timings");
  cmd->add_option("input", o->input, "capture directory (manifest.json) or Middlebury scene directory")->required();
  cmd->add_option("-n,--budget", o->budget, "samples, N")->capture_default_str();
  cmd->add_option("--mode", o->mode, "sampler mode")->check(CLI::IsMember({"fast", "paper", "naive2d"}));
  cmd->add_option("--seed", o->seed, "sampler seed")->capture_default_str();
  cmd->add_flag("--uniform", o->uniform, "no feature priority, one radius everywhere");
  cmd->add_flag("--progressive", o->progressive, "fast: order the samples so that every prefix is well spread");
  cmd->add_option("--pair", o->pair, "which pair of the capture")->capture_default_str();
  cmd->add_option("--config", o->config, "take matching and sampler settings from this stippled config");
  cmd->add_option("-o,--out", o->out, "write the samples to this PLY file");
  cmd->add_option("--stats-json", o->stats_json, "write stage timings and counts as JSON");
  cmd->add_option("--overlay", o->overlay, "draw the samples on the left image, coloured by class (PNG)");
  cmd->add_option("--classes", o->classes, "draw the pixel classification (PNG)");
  cmd->callback([o, cmd, &exit_code] { exit_code = run_sample(*o, *cmd); });
}

}  // namespace stipple::tools
