#include "common/wire/status_message.hpp"

#include <nlohmann/json.hpp>

#include "common/json/json_reader.hpp"
#include "common/types/error.hpp"

namespace stipple::wire {
namespace {

using Json = nlohmann::json;
using stipple::json::ObjectReader;

Json to_json(const Percentiles& p) {
  return {{"p50", p.p50}, {"p99", p.p99}, {"count", p.count}};
}

Percentiles read_percentiles(ObjectReader r) {
  Percentiles p;
  p.p50 = r.required<double>("p50");
  p.p99 = r.required<double>("p99");
  p.count = r.required<uint64_t>("count");
  return p;
}

// An object of unsigned counters under `key`.
std::map<std::string, uint64_t> read_counters(ObjectReader& parent, const char* key) {
  ObjectReader r = parent.object(key);
  std::map<std::string, uint64_t> out;
  // A named copy: items() of the temporary that required<Json> returns would dangle
  // once the range-for starts (found by fuzz_status_message).
  const Json object = parent.required<Json>(key);
  for (const auto& [k, v] : object.items()) out[k] = r.required<uint64_t>(k);
  return out;
}

}  // namespace

std::string status_topic(std::string_view rig) {
  return std::string(kStatusTopicPrefix) + std::string(rig);
}

std::string encode_status(const StatusReport& s) {
  Json stages = Json::object();
  for (const auto& [k, p] : s.stages_ms) stages[k] = to_json(p);
  Json queues = Json::array();
  for (const auto& q : s.queues)
    queues.push_back({{"name", q.name}, {"depth", q.depth}, {"bound", q.bound}, {"max_depth", q.max_depth}});
  Json cameras = Json::array();
  for (const auto& c : s.cameras)
    cameras.push_back({{"side", c.side}, {"name", c.name}, {"state", c.state}, {"counters", c.counters}});
  const Json j = {
      {"schema", kStatusSchema},
      {"schema_version", kStatusSchemaVersion},
      {"rig", s.rig},
      {"seq", s.seq},
      {"time_ns", s.time_ns},
      {"uptime_s", s.uptime_s},
      {"state", s.state},
      {"calibration_id", s.calibration_id},
      {"fps", s.fps},
      {"input_fps", s.input_fps},
      {"latency_ms", to_json(s.latency_ms)},
      {"stages_ms", stages},
      {"queues", queues},
      {"counters", s.counters},
      {"cameras", cameras},
      {"since_last_pair_s", s.since_last_pair_s},
      {"stalled", s.stalled},
      {"sampler",
       {{"budget", s.sampler.budget},
        {"mode", s.sampler.mode},
        {"seed", s.sampler.seed},
        {"uniform", s.sampler.uniform}}},
  };
  return j.dump();
}

StatusReport decode_status(std::string_view topic, std::string_view body) {
  if (!topic.starts_with(kStatusTopicPrefix))
    throw InputError("status message: topic",
                     "expected prefix " + std::string(kStatusTopicPrefix) + ", got '" + std::string(topic) + "'");
  const Json doc = stipple::json::parse(body, "status message");
  // Not finish()ed: keys added within a version are ignored.
  ObjectReader r(doc, "status message");
  if (r.required<std::string>("schema") != kStatusSchema)
    r.fail("schema", "expected " + std::string(kStatusSchema) + ", got " + doc["schema"].dump());
  if (const int v = r.required<int>("schema_version"); v != kStatusSchemaVersion)
    r.fail("schema_version", "unsupported version " + std::to_string(v));
  StatusReport s;
  s.rig = r.required<std::string>("rig");
  if (std::string(topic) != status_topic(s.rig))
    r.fail("rig", "'" + s.rig + "' does not match topic '" + std::string(topic) + "'");
  s.seq = r.required<uint64_t>("seq");
  s.time_ns = r.required<int64_t>("time_ns");
  s.uptime_s = r.required<double>("uptime_s");
  s.state = r.required<std::string>("state");
  s.calibration_id = r.required<std::string>("calibration_id");
  s.fps = r.required<double>("fps");
  s.input_fps = r.required<double>("input_fps");
  s.latency_ms = read_percentiles(r.object("latency_ms"));
  ObjectReader stages = r.object("stages_ms");
  const Json stages_json = r.required<Json>("stages_ms");  // named: see read_counters
  for (const auto& [k, v] : stages_json.items()) s.stages_ms[k] = read_percentiles(stages.object(k));
  for (ObjectReader q : r.objects("queues"))
    s.queues.push_back({q.required<std::string>("name"), q.required<uint64_t>("depth"), q.required<uint64_t>("bound"),
                        q.required<uint64_t>("max_depth")});
  s.counters = read_counters(r, "counters");
  for (ObjectReader c : r.objects("cameras")) {
    CameraReport cam;
    cam.side = c.required<std::string>("side");
    cam.name = c.required<std::string>("name");
    cam.state = c.required<std::string>("state");
    cam.counters = read_counters(c, "counters");
    s.cameras.push_back(std::move(cam));
  }
  s.since_last_pair_s = r.required<double>("since_last_pair_s");
  s.stalled = r.required<bool>("stalled");
  ObjectReader sm = r.object("sampler");
  s.sampler.budget = sm.required<uint64_t>("budget");
  s.sampler.mode = sm.required<std::string>("mode");
  s.sampler.seed = sm.required<uint64_t>("seed");
  s.sampler.uniform = sm.required<bool>("uniform");
  return s;
}

}  // namespace stipple::wire
