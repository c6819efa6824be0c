// stipple analyze CAPTURE PLY...: blue-noise quality of sample clouds on their surface.
#include <fmt/format.h>

#include <fstream>
#include <iostream>
#include <nlohmann/json.hpp>

#include "common/types/error.hpp"
#include "config/config.hpp"
#include "drivers/capture.hpp"
#include "drivers/ground_truth.hpp"
#include "pipeline/analysis.hpp"
#include "pipeline/pipeline.hpp"
#include "tools/commands.hpp"
#include "tools/plot.hpp"
#include "tools/ply.hpp"
#include "tools/quality.hpp"

namespace stipple::tools {
namespace {

struct AnalyzeOptions {
  std::string capture;
  std::vector<std::string> plys;
  std::string config;
  uint64_t pair = 0;
  std::string json;
  std::string raps_png;
  std::string anisotropy_png;
};

int run_analyze(const AnalyzeOptions& o) {
  pipeline::PipelineOptions options;
  if (!o.config.empty()) options = config::load_config(o.config).pipeline;
  const drivers::Capture cap = drivers::open_capture(o.capture);
  const pipeline::Pipeline pl(cap.calibration, options);
  const pipeline::Surface surface = pl.surface(drivers::read_pair(cap, o.pair));
  std::optional<SurfaceFrame> frame;
  if (drivers::has_ground_truth(cap.dir)) frame = spectrum_frame(drivers::read_ground_truth(cap.dir).scene);

  std::vector<std::vector<Sample>> clouds;
  for (const auto& f : o.plys) clouds.push_back(read_ply(f).samples);
  const Quality q = measure_quality(surface, clouds, frame);
  print_quality(std::cout, q);
  if (!o.json.empty()) {
    std::ofstream f(o.json);
    if (!f) throw InputError(o.json, "cannot write");
    f << to_json(q).dump(2) << "\n";
  }
  if (q.spectrum && !o.raps_png.empty())
    write_plot(o.raps_png, "RAPS", {{"samples", q.spectrum->frequency, q.spectrum->raps}}, false);
  if (q.spectrum && !o.anisotropy_png.empty())
    write_plot(o.anisotropy_png, "anisotropy (dB)", {{"samples", q.spectrum->frequency, q.spectrum->anisotropy}},
               false);
  return 0;
}

}  // namespace

void add_analyze_command(CLI::App& app, int& exit_code) {
  auto o = std::make_shared<AnalyzeOptions>();
  CLI::App* cmd = app.add_subcommand(
      "analyze", "blue-noise quality of sample clouds (PLY) on the surface of the capture they came from");
  cmd->add_option("capture", o->capture, "the capture (or Middlebury scene) the clouds were sampled from")->required();
  cmd->add_option("ply", o->plys, "one or more clouds of that capture (several seeds: the spectrum is averaged)")
      ->required();
  cmd->add_option("--config", o->config,
                  "matching settings of a stippled config (must match how the clouds were made)");
  cmd->add_option("--pair", o->pair, "which pair of the capture")->capture_default_str();
  cmd->add_option("--json", o->json, "write the figures as JSON");
  cmd->add_option("--raps-png", o->raps_png,
                  "plot the radially averaged power spectrum (needs a synthetic wall or pipe: stipple synth)");
  cmd->add_option("--anisotropy-png", o->anisotropy_png, "plot the anisotropy");
  cmd->callback([o, &exit_code] { exit_code = run_analyze(*o); });
}

}  // namespace stipple::tools
