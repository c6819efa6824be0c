#include "config/config.hpp"

#include <fstream>
#include <sstream>

#include "common/json/json_reader.hpp"
#include "common/types/error.hpp"

namespace stipple::config {
namespace fs = std::filesystem;
namespace {

using json::ObjectReader;

fs::path resolve(const fs::path& base, const std::string& p) {
  const fs::path path(p);
  return path.is_absolute() || base.empty() ? path : (base / path).lexically_normal();
}

void read_replay(ObjectReader r, drivers::ReplayOptions& o, const fs::path& base) {
  o.path = resolve(base, r.required<std::string>("path"));
  o.pace = r.optional_choice("pace", "real_time", {"real_time", "fast"}) == "fast"
               ? drivers::ReplayPace::AsFastAsPossible
               : drivers::ReplayPace::RealTime;
  o.loop = r.optional<bool>("loop", o.loop);
  o.rate = r.optional_in<double>("rate", o.rate, 0.001, 1000.0);
  o.period_ns = static_cast<int64_t>(
      r.optional_in<double>("period_ms", static_cast<double>(o.period_ns) / 1e6, 0.1, 3.6e6) * 1e6);
  o.max_captures = r.optional<uint64_t>("max_captures", o.max_captures);
  r.finish();
}

drivers::SyncOptions read_sync(ObjectReader r) {
  drivers::SyncOptions o;
  o.by = r.optional_choice("by", "timestamp", {"frame_id", "timestamp"}) == "frame_id" ? drivers::PairBy::FrameId
                                                                                       : drivers::PairBy::Timestamp;
  o.tolerance_ns = static_cast<int64_t>(
      r.optional_in<double>("tolerance_ms", static_cast<double>(o.tolerance_ns) / 1e6, 0.0, 1e4) * 1e6);
  o.right_id_offset = r.optional<int64_t>("right_id_offset", o.right_id_offset);
  o.max_pending = r.optional_in<size_t>("max_pending", o.max_pending, 1, 1024);
  r.finish();
  return o;
}

void read_match(ObjectReader r, pipeline::MatchOptions& o) {
  o.num_disparities = r.optional_in<int>("num_disparities", o.num_disparities, 0, 1024);
  o.min_disparity = r.optional_in<int>("min_disparity", o.min_disparity, -1024, 1024);
  o.block_size = r.optional_in<int>("block_size", o.block_size, 1, 31);
  if (o.block_size % 2 == 0) r.fail("block_size", "must be odd, got " + std::to_string(o.block_size));
  o.uniqueness_ratio = r.optional_in<int>("uniqueness_ratio", o.uniqueness_ratio, 0, 100);
  o.speckle_window = r.optional_in<int>("speckle_window", o.speckle_window, 0, 100000);
  o.speckle_range = r.optional_in<int>("speckle_range", o.speckle_range, 0, 64);
  o.pre_filter_cap = r.optional_in<int>("pre_filter_cap", o.pre_filter_cap, 1, 63);
  o.lr_max_diff = r.optional_in<double>("lr_max_diff", o.lr_max_diff, -1.0, 64.0);
  o.min_component_px = r.optional_in<int>("min_component_px", o.min_component_px, 0, 100000000);
  r.finish();
}

void read_sampler(ObjectReader r, pipeline::SamplerOptions& o) {
  const std::string mode = r.optional_choice("mode", std::string(pipeline::to_string(o.mode)), {"naive2d"});
  o.mode = *pipeline::sampler_mode_from_string(mode);
  o.budget = r.optional_in<uint64_t>("budget", o.budget, 1, 10'000'000);
  o.seed = r.optional<uint64_t>("seed", o.seed);
  o.uniform = r.optional<bool>("uniform", o.uniform);
  r.finish();
}

void read_publish(ObjectReader r, PublishOptions& o) {
  o.endpoint = r.optional<std::string>("endpoint", o.endpoint);
  if (!o.endpoint.starts_with("tcp://") && !o.endpoint.starts_with("ipc://") && !o.endpoint.starts_with("inproc://"))
    r.fail("endpoint", "must be tcp://HOST:PORT, ipc://PATH or inproc://NAME, got \"" + o.endpoint + "\"");
  o.send_hwm = r.optional_in<int>("send_hwm", o.send_hwm, 1, 100000);
  o.linger_ms = r.optional_in<int>("linger_ms", o.linger_ms, 0, 60000);
  r.finish();
}

}  // namespace

Config parse_config(std::string_view text, const std::string& source, const fs::path& base_dir) {
  const nlohmann::json doc = json::parse(text, source);
  ObjectReader r(doc, source);
  Config c;
  c.rig = r.optional<std::string>("rig", "");
  if (!c.rig.empty() && c.rig.find_first_of("/ \t\n") != std::string::npos)
    r.fail("rig", "must not contain '/' or spaces (it is part of the topic), got \"" + c.rig + "\"");
  std::vector<std::string> drivers = drivers::rig_driver_names();
  c.rig_options.driver = r.optional_choice("driver", "replay", drivers);
  if (c.rig_options.driver == "replay") {
    if (!r.has("replay")) r.fail("replay", "missing: driver \"replay\" needs {\"path\": ...}");
    read_replay(r.object("replay"), c.rig_options.replay, base_dir);
  }
  if (r.has("calibration")) c.rig_options.calibration = resolve(base_dir, r.required<std::string>("calibration"));
  if (r.has("sync")) c.rig_options.sync = read_sync(r.object("sync"));
  if (r.has("match")) read_match(r.object("match"), c.pipeline.match);
  if (r.has("sampler")) read_sampler(r.object("sampler"), c.pipeline.sampler);
  if (r.has("publish")) read_publish(r.object("publish"), c.publish);
  if (r.has("log")) {
    ObjectReader log = r.object("log");
    c.log_level =
        log.optional_choice("level", c.log_level, {"trace", "debug", "info", "warn", "error", "critical", "off"});
    log.finish();
  }
  r.finish();
  return c;
}

Config load_config(const fs::path& file) {
  std::ifstream in(file, std::ios::binary);
  if (!in) throw InputError(file.string(), "cannot open config file");
  std::ostringstream ss;
  ss << in.rdbuf();
  Config c = parse_config(ss.str(), file.string(), file.parent_path());
  c.file = file;
  return c;
}

Config replay_config(const fs::path& path) {
  Config c;
  c.rig_options.driver = "replay";
  c.rig_options.replay.path = path;
  return c;
}

}  // namespace stipple::config
