// stipple sample INPUT --budget N ...: the pipeline once on a capture or Middlebury scene.
#include <fmt/format.h>

#include <fstream>
#include <iostream>
#include <nlohmann/json.hpp>

#include "common/types/error.hpp"
#include "config/config.hpp"
#include "drivers/capture.hpp"
#include "pipeline/pipeline.hpp"
#include "tools/commands.hpp"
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
  uint64_t pair = 0;
  std::string out;
  std::string stats_json;
};

FramePair load_pair(const drivers::Capture& cap, uint64_t index) {
  if (index >= cap.manifest.pairs.size())
    throw InputError(cap.dir.string(), fmt::format("has {} pairs, no pair {}", cap.manifest.pairs.size(), index));
  const auto& p = cap.manifest.pairs[index];
  FramePair pair;
  pair.capture_id = p.capture_id;
  pair.left.image = drivers::read_capture_image(cap.image_path(p.left.image), cap.calibration.image_size);
  pair.right.image = drivers::read_capture_image(cap.image_path(p.right.image), cap.calibration.image_size);
  pair.left.bit_depth = cap.manifest.cameras[0].bit_depth;
  pair.right.bit_depth = cap.manifest.cameras[1].bit_depth;
  pair.left.side = Side::Left;
  pair.right.side = Side::Right;
  pair.timestamp_ns = p.left.timestamp_ns;
  pair.clock = cap.manifest.clock;
  return pair;
}

int run_sample(const SampleOptions& o, const CLI::App& cmd) {
  pipeline::PipelineOptions options;
  if (!o.config.empty()) options = config::load_config(o.config).pipeline;
  if (cmd.count("--budget") || o.config.empty()) options.sampler.budget = o.budget;
  if (cmd.count("--seed") || o.config.empty()) options.sampler.seed = o.seed;
  if (!o.mode.empty()) options.sampler.mode = *pipeline::sampler_mode_from_string(o.mode);
  if (o.uniform) options.sampler.uniform = true;
  if (options.sampler.budget == 0) throw InputError("--budget", "must be at least 1");

  const drivers::Capture cap = drivers::open_capture(o.input);
  const FramePair pair = load_pair(cap, o.pair);
  const pipeline::Pipeline pl(cap.calibration, options);
  const SampleCloud cloud = pl.process(pair);

  double total = 0;
  for (const auto& [stage, ms] : cloud.stages_ms) {
    std::cout << fmt::format("{:<12} {:9.1f} ms\n", stage, ms);
    total += ms;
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
               "normals are zero: not computed by this stipple version"});
    std::cout << "wrote " << o.out << "\n";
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
                          {"empty_surface", cloud.flags.empty_surface}}}};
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
  cmd->add_option("--mode", o->mode, "sampler mode")->check(CLI::IsMember({"naive2d"}));
  cmd->add_option("--seed", o->seed, "sampler seed")->capture_default_str();
  cmd->add_flag("--uniform", o->uniform, "no feature priority, one radius everywhere");
  cmd->add_option("--pair", o->pair, "which pair of the capture")->capture_default_str();
  cmd->add_option("--config", o->config, "take matching and sampler settings from this stippled config");
  cmd->add_option("-o,--out", o->out, "write the samples to this PLY file");
  cmd->add_option("--stats-json", o->stats_json, "write stage timings and counts as JSON");
  cmd->callback([o, cmd, &exit_code] { exit_code = run_sample(*o, *cmd); });
}

}  // namespace stipple::tools
