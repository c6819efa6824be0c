// stippled: wiring only — command line, logging, signals, sd_notify, the service loop.
#include <spdlog/spdlog.h>

#include <CLI/CLI.hpp>
#include <condition_variable>
#include <csignal>
#include <iostream>
#include <mutex>
#include <thread>

#include "common/log/logging.hpp"
#include "common/log/memory.hpp"
#include "common/types/error.hpp"
#include "common/version.hpp"
#include "config/config.hpp"
#include "daemon/notify.hpp"
#include "daemon/service.hpp"
#include "daemon/signals.hpp"
#include "pipeline/sampler.hpp"

int main(int argc, char** argv) {
  stipple::keep_freed_memory();
  using namespace stipple;
  using namespace std::chrono_literals;
  CLI::App app{
      "stippled: turns a calibrated stereo rig into a stream of budgeted blue-noise sample clouds,\n"
      "published over ZeroMQ (one multipart message per capture, see common/wire/WIRE_FORMAT.md).\n"
      "SIGHUP re-reads the config file; SIGTERM/SIGINT stop it; a control socket takes status, stats,\n"
      "set and reload commands (config/README.md)."};
  app.set_version_flag("--version", std::string("stippled ") + STIPPLE_VERSION);
  std::string config_file, replay, publish, control, mode, pace, log_level;
  uint64_t budget = 0, seed = 0;
  bool loop = false;
  auto* cfg = app.add_option("-c,--config", config_file, "config file (JSON; keys in config/README.md)");
  auto* rep = app.add_option("--replay", replay, "replay a capture directory or Middlebury scene instead of --config");
  cfg->excludes(rep);
  app.add_option("-n,--budget", budget, "samples per capture, N (overrides the config)");
  app.add_option("--publish", publish, "ZeroMQ bind endpoint, e.g. tcp://127.0.0.1:5556 or ipc:///run/stipple/samples");
  app.add_option("--control", control,
                 "control socket endpoint (default ipc://<runtime dir>/<rig>.control; off: none)");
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

  // The command line wins over the file, at start and at every reload.
  const bool has_seed = app.count("--seed") > 0;
  const daemon::Service::Overrides overrides = [=](config::Config& c) {
    if (budget) c.pipeline.sampler.budget = budget;
    if (has_seed) c.pipeline.sampler.seed = seed;
    if (!mode.empty()) c.pipeline.sampler.mode = *pipeline::sampler_mode_from_string(mode);
    if (!publish.empty()) c.publish.endpoint = publish;
    if (!control.empty()) c.control.endpoint = control;
    if (loop) c.rig_options.replay.loop = true;
    if (!pace.empty())
      c.rig_options.replay.pace =
          pace == "fast" ? drivers::ReplayPace::AsFastAsPossible : drivers::ReplayPace::RealTime;
    if (!log_level.empty()) c.log_level = log_level;
  };
  config::Config config;
  try {
    config = config_file.empty() ? config::replay_config(replay) : config::load_config(config_file);
    overrides(config);
    setup_logging(config.log_level, "stippled");
  } catch (const InputError& e) {
    std::cerr << "stippled: " << e.what() << "\n";
    return 2;
  }

  daemon::SignalWatcher signals;  // before any thread starts
  daemon::Notifier notifier;
  std::unique_ptr<daemon::Service> service;
  try {
    service = std::make_unique<daemon::Service>(config, overrides);
    service->start();
  } catch (const InputError& e) {
    spdlog::critical("{}", e.what());
    return 2;
  } catch (const std::exception& e) {
    spdlog::critical("start-up failed: {}", e.what());
    return 1;
  }
  // Sockets are bound and the rig is opening (a camera that is not there yet is retried).
  notifier.ready(service->rig_name() + ": started, publishing on " + service->endpoint());
  spdlog::info("stippled {} ready (rig {}, budget {}, mode {})", STIPPLE_VERSION, service->rig_name(),
               config.pipeline.sampler.budget, pipeline::to_string(config.pipeline.sampler.mode));

  const auto reload = [&] {
    notifier.reloading("reloading " + config.file.string());
    const daemon::ReloadResult r = service->reload();
    notifier.ready(r.ok ? "reloaded: " + r.summary() : "reload refused: " + r.error);
    return r;
  };
  // Ping at half the period while every service thread beats; a thread stuck for a whole
  // period (at least 5 s: a capture may take that long) withholds the pings.
  const auto watchdog = notifier.watchdog_period();
  const auto stuck_after = watchdog ? std::max<std::chrono::milliseconds>(
                                          std::chrono::duration_cast<std::chrono::milliseconds>(*watchdog), 5s)
                                    : 5s;
  auto next_ping = std::chrono::steady_clock::now(), next_status = next_ping + 1s;
  bool withheld = false;
  for (;;) {
    const auto sig = signals.wait(50ms);
    if (sig == SIGINT || sig == SIGTERM) {
      spdlog::info("signal {}: stopping", sig == SIGINT ? "SIGINT" : "SIGTERM");
      break;
    }
    if (sig == SIGHUP) {
      spdlog::info("SIGHUP: reloading {}", config.file.empty() ? "(no config file)" : config.file.string());
      reload();
    }
    service->serve_reload_request(reload);
    if (service->finished()) {
      spdlog::info("replay finished");
      break;
    }
    const auto now = std::chrono::steady_clock::now();
    if (watchdog && now >= next_ping) {
      next_ping = now + *watchdog / 2;
      if (const auto stuck = service->unresponsive(stuck_after)) {
        if (!std::exchange(withheld, true))
          spdlog::error("watchdog: the {} thread has not beaten for {} ms: not pinging", *stuck, stuck_after.count());
      } else {
        withheld = false;
        notifier.watchdog();
      }
    }
    if (now >= next_status) {
      next_status = now + 1s;
      notifier.status(service->status_line());
    }
  }
  notifier.stopping(service->rig_name() + ": stopping");
  // Sampling is cancelled at once, but a surface stage (matching) in flight is not
  // cancellable: past the deadline the capture is abandoned and we exit anyway, so a
  // stop takes at most ~1.5 s however loaded the machine is.
  std::mutex stop_mutex;
  std::condition_variable stop_cv;
  bool stopped = false, destroying = false;
  std::thread deadline([&] {
    std::unique_lock lock(stop_mutex);
    if (stop_cv.wait_for(lock, 1500ms, [&] { return stopped; })) return;
    spdlog::warn("stop: the capture in flight did not finish within 1.5 s: abandoned; {}exiting",
                 destroying ? "" : "published " + std::to_string(service->published()) + " clouds; ");
    spdlog::default_logger()->flush();
    std::_Exit(0);
  });
  service->stop();
  spdlog::info("{}", service->summary());
  {
    std::lock_guard lock(stop_mutex);
    destroying = true;
  }
  service.reset();
  {
    std::lock_guard lock(stop_mutex);
    stopped = true;
  }
  stop_cv.notify_all();
  deadline.join();
  return 0;
}
