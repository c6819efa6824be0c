// stippled: wiring only — command line, logging, signals, the service loop.
#include <spdlog/spdlog.h>

#include <CLI/CLI.hpp>
#include <csignal>
#include <iostream>

#include "common/log/logging.hpp"
#include "common/log/memory.hpp"
#include "common/types/error.hpp"
#include "common/version.hpp"
#include "config/config.hpp"
#include "daemon/service.hpp"
#include "daemon/signals.hpp"
#include "pipeline/sampler.hpp"

int main(int argc, char** argv) {
  stipple::keep_freed_memory();
  using namespace stipple;
  CLI::App app{
      "stippled: turns a calibrated stereo rig into a stream of budgeted blue-noise sample clouds,\n"
      "published over ZeroMQ (one multipart message per capture, see common/wire/WIRE_FORMAT.md)."};
  app.set_version_flag("--version", std::string("stippled ") + STIPPLE_VERSION);
  std::string config_file, replay, publish, mode, pace, log_level;
  uint64_t budget = 0, seed = 0;
  bool loop = false;
  auto* cfg = app.add_option("-c,--config", config_file, "config file (JSON; keys in config/README.md)");
  auto* rep = app.add_option("--replay", replay, "replay a capture directory or Middlebury scene instead of --config");
  cfg->excludes(rep);
  app.add_option("-n,--budget", budget, "samples per capture, N (overrides the config)");
  app.add_option("--publish", publish, "ZeroMQ bind endpoint, e.g. tcp://127.0.0.1:5556 or ipc:///run/stipple/samples");
  app.add_option("--mode", mode, "sampler mode (overrides the config)")
      ->check(CLI::IsMember({"fast", "paper", "naive2d"}));
  app.add_option("--seed", seed, "sampler seed (overrides the config)");
  app.add_flag("--loop", loop, "replay: start again after the last pair");
  app.add_option("--pace", pace, "replay: real_time (recorded time stamps) or fast (as fast as possible)")
      ->check(CLI::IsMember({"real_time", "fast"}));
  app.add_option("--log-level", log_level, "trace, debug, info, warn, error (overrides the config)");
  try {
    app.parse(argc, argv);
    if (config_file.empty() && replay.empty()) throw CLI::RequiredError("--config or --replay");
  } catch (const CLI::CallForHelp& e) {
    return app.exit(e);
  } catch (const CLI::CallForVersion& e) {
    return app.exit(e);
  } catch (const CLI::ParseError& e) {
    std::cerr << "stippled: " << e.what() << " (see --help)\n";
    return 2;
  }

  config::Config config;
  try {
    config = config_file.empty() ? config::replay_config(replay) : config::load_config(config_file);
    if (budget) config.pipeline.sampler.budget = budget;
    if (app.count("--seed")) config.pipeline.sampler.seed = seed;
    if (!mode.empty()) config.pipeline.sampler.mode = *pipeline::sampler_mode_from_string(mode);
    if (!publish.empty()) config.publish.endpoint = publish;
    if (loop) config.rig_options.replay.loop = true;
    if (!pace.empty())
      config.rig_options.replay.pace =
          pace == "fast" ? drivers::ReplayPace::AsFastAsPossible : drivers::ReplayPace::RealTime;
    if (!log_level.empty()) config.log_level = log_level;
    setup_logging(config.log_level, "stippled");
  } catch (const InputError& e) {
    std::cerr << "stippled: " << e.what() << "\n";
    return 2;
  }

  daemon::SignalWatcher signals;  // before any thread starts
  std::unique_ptr<daemon::Service> service;
  try {
    service = std::make_unique<daemon::Service>(config);
  } catch (const InputError& e) {
    spdlog::critical("{}", e.what());
    return 2;
  } catch (const std::exception& e) {
    spdlog::critical("start-up failed: {}", e.what());
    return 1;
  }
  service->start();
  spdlog::info("stippled {} running (rig {}, budget {}, mode {})", STIPPLE_VERSION, service->rig_name(),
               config.pipeline.sampler.budget, pipeline::to_string(config.pipeline.sampler.mode));
  for (;;) {
    const auto sig = signals.wait(std::chrono::milliseconds(100));
    if (sig == SIGINT || sig == SIGTERM) {
      spdlog::info("signal {}: stopping", sig == SIGINT ? "SIGINT" : "SIGTERM");
      break;
    }
    if (sig == SIGHUP) spdlog::info("SIGHUP: reload is not supported yet; ignoring");
    if (service->finished()) {
      spdlog::info("replay finished");
      break;
    }
  }
  service->stop();
  spdlog::info("{}", service->summary());
  service.reset();
  return 0;
}
