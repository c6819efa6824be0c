#include "daemon/service.hpp"

#include <fmt/format.h>
#include <spdlog/spdlog.h>
#include <unistd.h>

#include <fstream>
#include <set>
#include <sstream>

#include "common/json/json_reader.hpp"
#include "common/log/thread_name.hpp"
#include "common/types/error.hpp"
#include "common/wire/curve_keys.hpp"
#include "daemon/endpoints.hpp"
#include "drivers/calibration.hpp"
#include "pipeline/streaming_runner.hpp"

namespace stipple::daemon {
namespace {

using Json = nlohmann::json;
using SteadyClock = std::chrono::steady_clock;

// Config keys (JSON pointers) by how a reload applies them; every other key reopens
// the rig (driver, cameras, replay, sync, calibration, match, geometry, classify, runner).
constexpr const char* kLiveKeys[] = {"/sampler",
                                     "/log",
                                     "/status",
                                     "/publish/send_hwm",
                                     "/publish/linger_ms",
                                     "/publish/curve/authorized_keys",
                                     "/control/curve/authorized_keys"};
constexpr const char* kRestartKeys[] = {"/rig", "/publish/endpoint", "/publish/allow_remote", "/publish/curve",
                                        "/control"};

// The key of `keys` that `pointer` lies under ("/sampler/budget" under "/sampler").
std::optional<std::string> under(const std::string& pointer, const auto& keys) {
  for (const std::string k : keys)
    if (pointer == k || pointer.starts_with(k + "/")) return k;
  return std::nullopt;
}

// /control/curve/authorized_keys is live although /control is not.
bool is_live(const std::string& pointer) {
  return under(pointer, kLiveKeys).has_value();
}

std::string top_key(const std::string& pointer) {
  return pointer.substr(0, pointer.find('/', 1));
}

bool same_sampler(const pipeline::SamplerOptions& a, const pipeline::SamplerOptions& b) {
  return a.mode == b.mode && a.budget == b.budget && a.seed == b.seed && a.uniform == b.uniform &&
         a.progressive == b.progressive && a.level == b.level &&
         a.radius.spatial_resolution == b.radius.spatial_resolution && a.radius.c_sharp == b.radius.c_sharp &&
         a.radius.c_smooth == b.radius.c_smooth;
}

Json sampler_json(const pipeline::SamplerOptions& s) {
  return {{"mode", pipeline::to_string(s.mode)},
          {"budget", s.budget},
          {"seed", s.seed},
          {"uniform", s.uniform},
          {"progressive", s.progressive},
          {"level", s.level},
          {"spatial_resolution_m", s.radius.spatial_resolution},
          {"c_sharp", s.radius.c_sharp},
          {"c_smooth", s.radius.c_smooth}};
}

std::map<std::string, uint64_t> driver_counters(const drivers::DriverCounters& c) {
  return {{"delivered", c.delivered},           {"failures", c.failures},
          {"underruns", c.underruns},           {"missing_packets", c.missing_packets},
          {"resent_packets", c.resent_packets}, {"timeouts", c.timeouts},
          {"sequence_gaps", c.sequence_gaps},   {"reconnects", c.reconnects}};
}

uint64_t rss_bytes() {
  std::ifstream in("/proc/self/statm");
  uint64_t size = 0, resident = 0;
  in >> size >> resident;
  return resident * static_cast<uint64_t>(::sysconf(_SC_PAGESIZE));
}

std::string read_text(const std::filesystem::path& file) {
  std::ifstream in(file, std::ios::binary);
  if (!in) throw InputError(file.string(), "cannot open config file");
  std::ostringstream ss;
  ss << in.rdbuf();
  return ss.str();
}

wire::Percentiles percentiles(const pipeline::PercentileWindow::Summary& s) {
  return {s.p50, s.p99, s.count};
}

}  // namespace

// One rig with its pipeline and runner; a reload that changes any of them replaces
// the chain whole.
struct Service::Chain {
  std::unique_ptr<drivers::Rig> rig;
  std::shared_ptr<const pipeline::Pipeline> pipeline;
  std::unique_ptr<pipeline::Runner> runner;
  std::string calibration_id;
  bool warned_clamped = false;  // sink thread
};

Json ReloadResult::to_json() const {
  Json j = {{"ok", ok}};
  if (!ok) j["error"] = error;
  j["applied"] = applied;
  j["rig_restarted"] = rig_restarted;
  j["ignored"] = ignored;
  return j;
}

std::string ReloadResult::summary() const {
  if (!ok) return "refused: " + error;
  const auto join = [](const std::vector<std::string>& v) {
    std::string s;
    for (const auto& x : v) s += (s.empty() ? "" : ", ") + x;
    return s.empty() ? std::string("nothing") : s;
  };
  return fmt::format("applied {}{}{}", join(applied), rig_restarted ? "; rig reopened" : "",
                     ignored.empty() ? "" : "; ignored until a restart: " + join(ignored));
}

Service::Service(const config::Config& config, Overrides overrides)
    : config_(config), overrides_(std::move(overrides)), start_ns_(now_ns()), context_(1) {
  if (!config_.file.empty()) config_doc_ = json::parse_file(config_.file);
  status_interval_ms_ = config_.status.interval_ms;
  stall_timeout_ms_ = config_.status.stall_timeout_ms;
  const std::string file = config_.file.empty() ? std::string("command line") : config_.file.string();
  check_exposure(file + ": /publish/endpoint", config_.publish.endpoint, config_.publish.curve.enabled(),
                 config_.publish.allow_remote);
  // The ZAP handler first: a CURVE socket without one lets in anybody with its public key.
  if (config_.publish.curve.enabled() || config_.control.curve.enabled()) zap_ = std::make_unique<ZapHandler>(context_);

  chain_ = make_chain(config_);
  rig_name_ = config_.rig.empty() ? chain_->rig->name() : config_.rig;
  publisher_ = std::make_unique<Publisher>(context_, config_.publish, rig_name_, zap_.get());
  publisher_->set_calibration(chain_->rig->calibration());
  spdlog::info("publishing stipple/samples/{} (and status/, calib/) on {}{}", rig_name_, publisher_->endpoint(),
               config_.publish.curve.enabled() ? " with CURVE" : "");
  if (config_.control.endpoint != "off") {
    control_endpoint_ =
        config_.control.endpoint.empty() ? default_control_endpoint(rig_name_) : config_.control.endpoint;
    check_exposure(file + ": /control/endpoint", control_endpoint_, config_.control.curve.enabled(),
                   config_.control.allow_remote);
    control_ = std::make_unique<ControlSocket>(context_, control_endpoint_, config_.control.curve, zap_.get());
    control_endpoint_ = control_->endpoint();
    spdlog::info("control socket on {}{}", control_endpoint_, config_.control.curve.enabled() ? " with CURVE" : "");
  }
}

Service::~Service() {
  stop();
}

std::unique_ptr<Service::Chain> Service::make_chain(const config::Config& c) {
  auto chain = std::make_unique<Chain>();
  chain->rig = std::make_unique<drivers::Rig>(c.rig_options);
  const StereoCalibration& calib = chain->rig->calibration();
  chain->calibration_id = calib.id;
  spdlog::info("rig {}: calibration {} ({}x{}, f={:.1f} px, baseline={:.4f} m, id {})",
               c.rig.empty() ? chain->rig->name() : c.rig, calib.source, calib.image_size.width,
               calib.image_size.height, calib.focal_px(), calib.baseline_m(), calib.id);
  chain->pipeline = std::make_shared<const pipeline::Pipeline>(calib, c.pipeline);
  pipeline::StreamingRunnerOptions ro = c.runner;
  const bool fast_replay =
      c.rig_options.driver == "replay" && c.rig_options.replay.pace == drivers::ReplayPace::AsFastAsPossible;
  ro.backpressure =
      c.backpressure.value_or(fast_replay ? pipeline::Backpressure::Block : pipeline::Backpressure::DropOldest);
  Chain* raw = chain.get();
  chain->runner = std::make_unique<pipeline::StreamingRunner>(
      chain->pipeline,
      [this, raw](const pipeline::CaptureInfo& info, SampleCloud&& cloud) { on_cloud(*raw, info, std::move(cloud)); },
      ro);
  return chain;
}

void Service::start_chain(Chain& chain) {
  chain.rig->start([this, &chain](FramePair&& pair) {
    last_pair_ns_ = now_ns();
    if (!stopping_) chain.runner->submit(std::move(pair));
  });
}

void Service::on_cloud(Chain& chain, const pipeline::CaptureInfo& info, SampleCloud&& cloud) {
  if (cloud.flags.budget_clamped && !std::exchange(chain.warned_clamped, true))
    spdlog::warn("capture {}: budget {} above the {} eligible POI pixels: clamped (said once)", info.capture_id,
                 cloud.budget, cloud.eligible_pixels);
  if (cloud.flags.empty_surface) spdlog::debug("capture {}: empty POI, publishing an empty cloud", info.capture_id);
  publisher_->publish(info, cloud, counters(chain));
}

std::map<std::string, uint64_t> Service::counters(const Chain& chain) const {
  const drivers::RigStatus rs = chain.rig->status();
  const pipeline::RunnerCounters rc = chain.runner->counters();
  std::map<std::string, uint64_t> c = {
      {"pairs", rs.sync.pairs},
      {"unpaired_left", rs.sync.unpaired_left},
      {"unpaired_right", rs.sync.unpaired_right},
      {"dropped", rc.dropped},
      {"failed", rc.failed},
      {"frame_failures", rs.cameras[0].counters.failures + rs.cameras[1].counters.failures}};
  for (const auto& [k, v] : retired_) c[k] += v;
  return c;
}

void Service::start() {
  {
    std::shared_lock lock(chain_mutex_);
    start_chain(*chain_);
  }
  io_thread_ = std::thread([this] {
    name_this_thread("io");  // publisher, control socket, status, sd_notify
    io_loop();
  });
}

void Service::stop() {
  stopping_ = true;
  {
    std::unique_lock lock(chain_mutex_);
    if (chain_) {
      if (rig_at_stop_.empty()) rig_at_stop_ = counters(*chain_);
      chain_->runner->stop();  // first: a rig thread blocked in submit() returns at once
      chain_->rig->stop();
    }
  }
  io_stop_ = true;
  if (io_thread_.joinable()) io_thread_.join();
}

bool Service::finished() const {
  std::shared_lock lock(chain_mutex_);
  return chain_->rig->finished() && chain_->runner->idle();
}

std::optional<std::string> Service::unresponsive(std::chrono::milliseconds limit) const {
  const int64_t now = now_ns(), limit_ns = static_cast<int64_t>(limit.count()) * 1'000'000;
  if (io_thread_.joinable() && now - io_beat_ns_ > limit_ns) return "io";
  std::shared_lock lock(chain_mutex_);
  for (const auto& t : chain_->runner->stats().threads)
    if (now - t.last_ns > limit_ns) return "runner " + t.name + (t.busy ? " (inside a stage)" : "");
  return std::nullopt;
}

std::vector<std::string> Service::allowed_keys(const config::CurveOptions& curve) const {
  return curve.enabled() ? wire::read_authorized_keys(curve.authorized_keys) : std::vector<std::string>{};
}

ReloadResult Service::reload() {
  std::lock_guard serial(reload_mutex_);
  ReloadResult result;
  const auto refuse = [&](const std::string& why) {
    result.ok = false;
    result.error = why;
    ++reloads_refused_;
    spdlog::error("reload refused: {}; the running config is unchanged", why);
    return result;
  };
  if (config_.file.empty()) return refuse("started without --config: there is no file to re-read");

  // 1. Read and check everything; nothing changes until all of it passed.
  config::Config next;
  Json doc;
  std::vector<std::string> publish_keys, control_keys;
  std::set<std::string> applied, ignored;
  bool rig_restart = false;
  std::unique_ptr<Chain> fresh;
  try {
    const std::string text = read_text(config_.file);
    doc = json::parse(text, config_.file.string());
    next = config::parse_config(text, config_.file.string(), config_.file.parent_path());
    next.file = config_.file;
    if (overrides_) overrides_(next);
    const Json old_flat = config_doc_.flatten(), new_flat = doc.flatten();
    std::set<std::string> changed;
    for (const auto& [k, v] : old_flat.items())
      if (!new_flat.contains(k) || new_flat[k] != v) changed.insert(k);
    for (const auto& [k, v] : new_flat.items())
      if (!old_flat.contains(k)) changed.insert(k);
    for (const auto& p : changed) {
      if (is_live(p))
        applied.insert(*under(p, kLiveKeys));
      else if (auto k = under(p, kRestartKeys))
        ignored.insert(*k);
      else
        rig_restart = true, applied.insert(top_key(p));
    }
    // The same calibration path may hold a new calibration.
    if (!rig_restart && !next.rig_options.calibration.empty()) {
      std::shared_lock lock(chain_mutex_);
      if (drivers::load_calibration(next.rig_options.calibration).id != chain_->calibration_id)
        rig_restart = true, applied.insert("/calibration (file contents)");
    }
    // Allow-lists are re-read at every reload (their files may have changed).
    if (config_.publish.curve.enabled()) publish_keys = allowed_keys(next.publish.curve);
    if (config_.control.curve.enabled()) control_keys = allowed_keys(next.control.curve);
    // Replay opens files only: the new rig is opened beside the running one, so a
    // bad one changes nothing. Cameras cannot be opened twice: see below.
    if (rig_restart && next.rig_options.driver == "replay" && config_.rig_options.driver == "replay")
      fresh = make_chain(next);
  } catch (const InputError& e) {
    return refuse(e.what());
  }

  // 2. Apply.
  reloading_ = true;
  if (rig_restart) {
    std::unique_ptr<Chain> old;
    {
      std::unique_lock lock(chain_mutex_);
      chain_->runner->stop();
      chain_->rig->stop();
      retired_ = counters(*chain_);  // totals go on across the new rig
      const std::string old_calibration = chain_->calibration_id;
      if (!fresh) {
        chain_.reset();  // live cameras cannot be opened twice
        try {
          fresh = make_chain(next);
        } catch (const InputError& e) {
          // Back to the rig that was running.
          spdlog::error("reload: the new rig does not open ({}); reopening the running one", e.what());
          try {
            chain_ = make_chain(config_);
          } catch (const std::exception& again) {
            // Nothing left to run: exit as failed, for systemd's Restart=on-failure.
            spdlog::critical("reload: the running rig does not reopen either ({}); exiting", again.what());
            std::_Exit(1);
          }
          start_chain(*chain_);
          reloading_ = false;
          return refuse(e.what());
        }
      }
      old = std::move(chain_);
      chain_ = std::move(fresh);
      if (chain_->calibration_id != old_calibration) publisher_->set_calibration(chain_->rig->calibration());
      start_chain(*chain_);
    }
    old.reset();  // joins nothing: stopped above
    ++rig_restarts_;
  } else {
    std::shared_lock lock(chain_mutex_);
    if (!same_sampler(next.pipeline.sampler, chain_->runner->sampler()))
      chain_->runner->set_sampler(next.pipeline.sampler);
  }
  if (next.publish.send_hwm != config_.publish.send_hwm) publisher_->set_send_hwm(next.publish.send_hwm);
  if (next.publish.linger_ms != config_.publish.linger_ms) publisher_->set_linger(next.publish.linger_ms);
  spdlog::default_logger()->set_level(spdlog::level::from_str(next.log_level));
  status_interval_ms_ = next.status.interval_ms;
  stall_timeout_ms_ = next.status.stall_timeout_ms;
  if (zap_ && config_.publish.curve.enabled()) zap_->allow("stipple-publish", publish_keys);
  if (zap_ && config_.control.curve.enabled()) zap_->allow("stipple-control", control_keys);

  // Keys that need a restart keep their running values, so the next reload reports
  // them again.
  const Json old_flat = config_doc_.flatten(), new_flat = doc.flatten();
  Json flat = Json::object();
  for (const auto& [k, v] : new_flat.items())
    if (is_live(k) || !under(k, kRestartKeys)) flat[k] = v;
  for (const auto& [k, v] : old_flat.items())
    if (!is_live(k) && under(k, kRestartKeys)) flat[k] = v;
  config_doc_ = flat.unflatten();
  next.rig = config_.rig;
  next.publish.endpoint = config_.publish.endpoint;
  next.publish.allow_remote = config_.publish.allow_remote;
  next.publish.curve.secret_key = config_.publish.curve.secret_key;
  const config::CurveOptions control_curve = next.control.curve;
  next.control = config_.control;
  next.control.curve.authorized_keys = control_curve.authorized_keys;
  config_ = next;
  reloading_ = false;

  result.ok = true;
  result.applied.assign(applied.begin(), applied.end());
  result.ignored.assign(ignored.begin(), ignored.end());
  result.rig_restarted = rig_restart;
  ++reloads_ok_;
  spdlog::info("reload of {}: {}", config_.file.string(), result.summary());
  for (const auto& k : result.ignored)
    spdlog::warn("reload: {} changed; it needs a restart of stippled (systemctl restart): ignored", k);
  return result;
}

bool Service::serve_reload_request(const std::function<ReloadResult()>& run) {
  std::optional<std::promise<ReloadResult>> request;
  {
    std::lock_guard lock(reload_request_mutex_);
    request.swap(reload_request_);
  }
  if (!request) return false;
  try {
    request->set_value(run());
  } catch (...) {
    request->set_exception(std::current_exception());
  }
  return true;
}

void Service::io_loop() {
  std::optional<std::future<ReloadResult>> pending;  // a control `reload` the main thread runs
  auto next_status = SteadyClock::now();
  last_tick_ns_ = now_ns();
  while (!io_stop_) {
    io_beat_ns_ = now_ns();
    try {
      std::vector<zmq::pollitem_t> items = {{nullptr, publisher_->fd(), ZMQ_POLLIN, 0}};
      const size_t zap_at = zap_ ? items.size() : SIZE_MAX;
      if (zap_) items.push_back({zap_->socket().handle(), 0, ZMQ_POLLIN, 0});
      const size_t control_at = control_ && !pending ? items.size() : SIZE_MAX;
      if (control_at != SIZE_MAX) items.push_back({control_->socket().handle(), 0, ZMQ_POLLIN, 0});
      const auto wait =
          std::clamp(std::chrono::duration_cast<std::chrono::milliseconds>(next_status - SteadyClock::now()),
                     std::chrono::milliseconds(0), std::chrono::milliseconds(pending ? 20 : 100));
      zmq::poll(items, wait);
      if (zap_at != SIZE_MAX && (items[zap_at].revents & ZMQ_POLLIN))
        while (zap_->socket().get(zmq::sockopt::events) & ZMQ_POLLIN) zap_->handle();
      if (control_at != SIZE_MAX && (items[control_at].revents & ZMQ_POLLIN)) {
        if (auto request = control_->receive()) {
          if ((*request)["cmd"] == "reload" && request->size() == 1) {
            std::lock_guard lock(reload_request_mutex_);
            reload_request_.emplace();
            pending = reload_request_->get_future();
          } else {
            control_->reply(handle(*request));
          }
        }
      }
      if (pending && pending->wait_for(std::chrono::seconds(0)) == std::future_status::ready) {
        try {
          control_->reply(pending->get().to_json());
        } catch (const std::exception& e) {
          control_->reply(error_reply(std::string("reload failed: ") + e.what()));
        }
        pending.reset();
      }
      publisher_->serve_subscriptions();
      if (SteadyClock::now() >= next_status) {
        publisher_->publish_status(wire::encode_status(make_status(true)));
        // On the interval's grid, but never sooner than half an interval after a late one:
        // subscribers see one report per interval, not a late one and the next in a burst.
        const std::chrono::milliseconds interval(status_interval_ms_.load());
        next_status = std::max(next_status + interval, SteadyClock::now() + interval / 2);
      }
    } catch (const std::exception& e) {
      // A socket error must not end the service: log it and go on.
      spdlog::error("io thread: {}", e.what());
      std::this_thread::sleep_for(std::chrono::milliseconds(100));
    }
  }
}

Json Service::handle(const Json& request) {
  try {
    const std::string cmd = request["cmd"].get<std::string>();
    if (cmd != "status" && cmd != "stats" && cmd != "set" && cmd != "reload")
      return error_reply("unknown command \"" + cmd + "\" (commands: status, stats, set, reload)");
    if (cmd == "set") return handle_set(request);
    json::ObjectReader r(request, "control request");
    r.required<std::string>("cmd");
    r.finish();  // `status`, `stats` and `reload` take no arguments
    if (cmd == "status") return {{"ok", true}, {"status", Json::parse(wire::encode_status(make_status(false)))}};
    return {{"ok", true}, {"stats", make_stats()}};
  } catch (const InputError& e) {
    return error_reply(e.what());
  } catch (const std::exception& e) {
    return error_reply(std::string("internal error: ") + e.what());
  }
}

Json Service::handle_set(const Json& request) {
  static const char* const kSamplerKeys[] = {
      "mode", "budget", "seed", "uniform", "progressive", "level", "spatial_resolution_m", "c_sharp", "c_smooth"};
  json::ObjectReader r(request, "control request");
  r.required<std::string>("cmd");
  Json sampler_keys = Json::object();
  for (const char* k : kSamplerKeys)
    if (r.has(k)) sampler_keys[k] = r.required<Json>(k);
  std::optional<int> hwm;
  std::optional<std::string> level;
  if (r.has("send_hwm")) hwm = r.required_in<int>("send_hwm", 1, 100000);
  if (r.has("log_level"))
    level = r.optional_choice("log_level", "info", {"trace", "debug", "info", "warn", "error", "critical", "off"});
  r.finish();
  if (sampler_keys.empty() && !hwm && !level)
    return error_reply(
        "set: nothing to set (live keys: mode, budget, seed, uniform, progressive, level, spatial_resolution_m, "
        "c_sharp, c_smooth, send_hwm, log_level)");
  std::shared_lock lock(chain_mutex_);
  pipeline::SamplerOptions sampler = chain_->runner->sampler();
  // Checked like the config file's "sampler" object; throws before anything changes.
  if (!sampler_keys.empty()) sampler = config::read_sampler_keys(sampler_keys, "control request", sampler);
  Json reply = {{"ok", true}};
  if (!sampler_keys.empty()) {
    chain_->runner->set_sampler(sampler);  // returns once older clouds are out
    spdlog::info("set: sampler {}", sampler_json(sampler).dump());
  }
  if (hwm) publisher_->set_send_hwm(*hwm), reply["send_hwm"] = *hwm;
  if (level) spdlog::default_logger()->set_level(spdlog::level::from_str(*level)), reply["log_level"] = *level;
  reply["sampler"] = sampler_json(sampler);
  reply["from_seq"] = publisher_->published();  // every samples message from this seq on uses them
  return reply;
}

wire::StatusReport Service::make_status(bool advance) {
  wire::StatusReport s;
  s.rig = rig_name_;
  s.time_ns = now_ns(CLOCK_REALTIME);
  const int64_t now = now_ns();
  s.uptime_s = static_cast<double>(now - start_ns_) / 1e9;
  std::shared_lock lock(chain_mutex_);
  const Chain& chain = *chain_;
  const drivers::RigStatus rs = chain.rig->status();
  const pipeline::RunnerStats st = chain.runner->stats();
  const bool finished = chain.rig->finished() && chain.runner->idle();
  const std::map<std::string, uint64_t> totals = counters(chain);
  const uint64_t published = publisher_->published();
  if (advance) {
    const double dt = static_cast<double>(now - last_tick_ns_) / 1e9;
    if (dt > 0.05) {
      fps_ = static_cast<double>(published - last_published_) / dt;
      input_fps_ = static_cast<double>(totals.at("pairs") - std::min(last_pairs_, totals.at("pairs"))) / dt;
      last_tick_ns_ = now;
      last_published_ = published;
      last_pairs_ = totals.at("pairs");
    }
  }
  s.seq = advance ? status_seq_++ : status_seq_;
  s.calibration_id = chain.calibration_id;
  s.fps = fps_;
  s.input_fps = input_fps_;
  s.latency_ms = percentiles(st.latency_ms);
  for (const auto& [k, v] : st.stages_ms) s.stages_ms[k] = percentiles(v);
  for (const auto& q : st.queues) s.queues.push_back({q.name, q.depth, q.bound, q.max_depth});
  s.counters = totals;
  s.counters["published"] = published;
  s.counters["cancelled"] = st.counters.cancelled;
  s.counters["rig_restarts"] = rig_restarts_;
  for (int i = 0; i < 2; ++i)
    s.cameras.push_back({i == 0 ? "left" : "right", rs.cameras[i].name, drivers::to_string(rs.cameras[i].state),
                         driver_counters(rs.cameras[i].counters)});
  const int64_t last = last_pair_ns_;
  // The capture thread may stamp a pair after `now` was read: that pair is 0 s old, not negative.
  s.since_last_pair_s = last ? static_cast<double>(std::max<int64_t>(now - last, 0)) / 1e9 : -1;
  const double quiet_s = last ? s.since_last_pair_s : s.uptime_s;
  s.stalled = !finished && quiet_s * 1000 > stall_timeout_ms_;
  s.state = reloading_ ? "reloading" : finished ? "finished" : s.stalled ? "stalled" : last ? "running" : "starting";
  const auto& sm = chain.runner->sampler();
  s.sampler = {sm.budget, std::string(pipeline::to_string(sm.mode)), sm.seed, sm.uniform};
  if (advance) {
    if (s.stalled != stalled_) {
      if (s.stalled)
        spdlog::warn("frame stall: no frame pair for {:.1f} s (left {}, right {}); the drivers reconnect", quiet_s,
                     s.cameras[0].state, s.cameras[1].state);
      else
        spdlog::info("frames flow again");
      stalled_ = s.stalled;
    }
    std::string line;
    if (s.stalled)
      line = fmt::format("{}: stalled, no frame pair for {:.1f} s (left {}, right {}); ", rig_name_, quiet_s,
                         s.cameras[0].state, s.cameras[1].state);
    else
      line = fmt::format("{}: {}, ", rig_name_, s.state);
    line += fmt::format("{:.1f} fps, latency p50 {:.0f} ms p99 {:.0f} ms, published {}, dropped {}, unpaired {}+{}",
                        s.fps, s.latency_ms.p50, s.latency_ms.p99, published, totals.at("dropped"),
                        totals.at("unpaired_left"), totals.at("unpaired_right"));
    std::lock_guard l(line_mutex_);
    status_line_ = line;
  }
  return s;
}

Json Service::make_stats() {
  Json j;
  j["rig"] = rig_name_;
  j["uptime_s"] = static_cast<double>(now_ns() - start_ns_) / 1e9;
  j["config"] = config_.file.string();
  j["endpoints"] = {{"publish", publisher_->endpoint()}, {"control", control_endpoint_}};
  j["rss_bytes"] = rss_bytes();
  j["publisher"] = {{"published", publisher_->published()},
                    {"subscriptions", publisher_->subscriptions()},
                    {"send_failures", publisher_->send_failures()}};
  if (zap_) j["zap"] = {{"accepted", zap_->accepted()}, {"refused", zap_->refused()}};
  j["reloads"] = {
      {"ok", reloads_ok_.load()}, {"refused", reloads_refused_.load()}, {"rig_restarts", rig_restarts_.load()}};
  std::shared_lock lock(chain_mutex_);
  const pipeline::RunnerStats st = chain_->runner->stats();
  const auto& c = st.counters;
  Json runner = {{"counters",
                  {{"submitted", c.submitted},
                   {"processed", c.processed},
                   {"dropped", c.dropped},
                   {"failed", c.failed},
                   {"cancelled", c.cancelled},
                   {"resampled", c.resampled}}}};
  const auto summary = [](const pipeline::PercentileWindow::Summary& s) {
    return Json{{"p50", s.p50}, {"p99", s.p99}, {"max", s.max}, {"count", s.count}};
  };
  runner["latency_ms"] = summary(st.latency_ms);
  for (const auto& [k, v] : st.stages_ms) runner["stages_ms"][k] = summary(v);
  runner["queues"] = Json::array();
  for (const auto& q : st.queues)
    runner["queues"].push_back({{"name", q.name}, {"depth", q.depth}, {"bound", q.bound}, {"max_depth", q.max_depth}});
  runner["threads"] = Json::array();
  for (const auto& t : st.threads)
    runner["threads"].push_back(
        {{"name", t.name}, {"age_ms", static_cast<double>(now_ns() - t.last_ns) / 1e6}, {"busy", t.busy}});
  j["runner"] = runner;
  j["counters"] = counters(*chain_);
  j["sampler"] = sampler_json(chain_->runner->sampler());
  const drivers::RigStatus rs = chain_->rig->status();
  j["cameras"] = Json::array();
  for (int i = 0; i < 2; ++i)
    j["cameras"].push_back({{"side", i == 0 ? "left" : "right"},
                            {"name", rs.cameras[i].name},
                            {"state", drivers::to_string(rs.cameras[i].state)},
                            {"counters", driver_counters(rs.cameras[i].counters)}});
  return j;
}

std::string Service::status_line() const {
  std::lock_guard lock(line_mutex_);
  return status_line_.empty() ? rig_name_ + ": starting" : status_line_;
}

std::string Service::summary() const {
  std::shared_lock lock(chain_mutex_);
  auto c = counters(*chain_);
  // What the rig delivered up to the stop: a fast replay goes on pairing until its
  // thread is joined, pairs the service no longer takes in.
  for (const char* k : {"pairs", "unpaired_left", "unpaired_right", "frame_failures"})
    if (rig_at_stop_.contains(k)) c[k] = rig_at_stop_.at(k);
  return fmt::format("published {} clouds; pairs {}, unpaired {}+{}, dropped {}, failed {}, frame failures {}",
                     publisher_->published(), c.at("pairs"), c.at("unpaired_left"), c.at("unpaired_right"),
                     c.at("dropped"), c.at("failed"), c.at("frame_failures"));
}

}  // namespace stipple::daemon
