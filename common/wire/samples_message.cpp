#include "common/wire/samples_message.hpp"

#include <bit>
#include <cstring>
#include <limits>
#include <nlohmann/json.hpp>
#include <type_traits>

#include "common/types/error.hpp"

namespace stipple::wire {
namespace {

using nlohmann::json;
static_assert(std::endian::native == std::endian::little,
              "the payload is memcpy'd: add byte swapping for big-endian hosts");

struct FlagName {
  bool CloudFlags::*member;
  const char* name;
};
constexpr FlagName kFlagNames[] = {
    {&CloudFlags::budget_clamped, "budget_clamped"}, {&CloudFlags::below_budget, "below_budget"},
    {&CloudFlags::empty_surface, "empty_surface"},   {&CloudFlags::no_dart_fits, "no_dart_fits"},
    {&CloudFlags::cancelled, "cancelled"},
};

// Whether `v` is an integer that T holds. nlohmann's get<integer>() static_casts any
// number, which is undefined behaviour for a float out of range ("seq": 1e300, found
// by fuzz_samples_message), so integer fields are checked here first.
template <class T>
bool holds_integer(const json& v) {
  if (!v.is_number_integer()) return false;
  if (v.is_number_unsigned()) return v.get<uint64_t>() <= static_cast<uint64_t>(std::numeric_limits<T>::max());
  const int64_t i = v.get<int64_t>();
  if constexpr (std::is_unsigned_v<T>)
    return i >= 0;
  else
    return i >= static_cast<int64_t>(std::numeric_limits<T>::min()) &&
           i <= static_cast<int64_t>(std::numeric_limits<T>::max());
}

template <class T>
T field(const json& j, const char* key) {
  auto it = j.find(key);
  const std::string where = std::string("samples header: /") + key;
  if (it == j.end()) throw InputError(where, "missing");
  if constexpr (std::is_integral_v<T> && !std::is_same_v<T, bool>) {
    if (!holds_integer<T>(*it)) throw InputError(where, "wrong type: " + it->dump());
  } else if constexpr (std::is_same_v<T, std::map<std::string, uint64_t>>) {
    if (!it->is_object()) throw InputError(where, "wrong type: " + it->dump());
    for (const auto& item : *it)
      if (!holds_integer<uint64_t>(item)) throw InputError(where, "wrong type: " + it->dump());
  }
  try {
    return it->get<T>();
  } catch (const json::exception&) {
    throw InputError(where, "wrong type: " + it->dump());
  }
}

}  // namespace

std::string samples_topic(std::string_view rig) {
  return std::string(kSamplesTopicPrefix) + std::string(rig);
}

std::vector<std::pair<std::string, std::string>> sample_fields() {
  return {{"x", "<f4"},  {"y", "<f4"},      {"z", "<f4"}, {"nx", "<f4"}, {"ny", "<f4"},
          {"nz", "<f4"}, {"radius", "<f4"}, {"u", "<f4"}, {"v", "<f4"},  {"class", "|u1"}};
}

SamplesHeader header_for(const SampleCloud& cloud) {
  SamplesHeader h;
  h.budget = cloud.budget;
  h.count = cloud.samples.size();
  h.poi_pixels = cloud.poi_pixels;
  h.mode = cloud.mode;
  h.uniform = cloud.uniform;
  h.seed = cloud.seed;
  h.stages_ms = cloud.stages_ms;
  h.flags = cloud.flags;
  return h;
}

SamplesMessage encode_samples(const SamplesHeader& header, const std::vector<Sample>& samples) {
  json flags = json::array();
  for (const auto& f : kFlagNames)
    if (header.flags.*f.member) flags.push_back(f.name);
  json fields = json::array();
  for (const auto& [name, type] : sample_fields()) fields.push_back({name, type});
  const json j = {
      {"schema", kSamplesSchema},
      {"schema_version", kSamplesSchemaVersion},
      {"rig", header.rig},
      {"seq", header.seq},
      {"capture_id", header.capture_id},
      {"timestamp_ns", header.timestamp_ns},
      {"clock", to_string(header.clock)},
      {"publish_time_ns", header.publish_time_ns},
      {"budget", header.budget},
      {"count", samples.size()},
      {"poi_pixels", header.poi_pixels},
      {"mode", header.mode},
      {"uniform", header.uniform},
      {"seed", header.seed},
      {"calibration_id", header.calibration_id},
      {"stages_ms", header.stages_ms},
      {"counters", header.counters},
      {"flags", flags},
      {"fields", fields},
      {"stride", sizeof(Sample)},
  };
  SamplesMessage m;
  m.topic = samples_topic(header.rig);
  m.header = j.dump();
  m.payload.resize(samples.size() * sizeof(Sample));
  if (!samples.empty()) std::memcpy(m.payload.data(), samples.data(), m.payload.size());
  return m;
}

DecodedSamples decode_samples(std::string_view topic, std::string_view header, std::string_view payload) {
  if (!topic.starts_with(kSamplesTopicPrefix))
    throw InputError("samples message: topic",
                     "expected prefix " + std::string(kSamplesTopicPrefix) + ", got '" + std::string(topic) + "'");
  json j;
  try {
    j = json::parse(header);
  } catch (const json::exception& e) {
    throw InputError("samples header", std::string("not JSON: ") + e.what());
  }
  if (!j.is_object()) throw InputError("samples header", "not a JSON object");
  if (field<std::string>(j, "schema") != kSamplesSchema)
    throw InputError("samples header: /schema",
                     "expected " + std::string(kSamplesSchema) + ", got " + j["schema"].dump());
  if (const int v = field<int>(j, "schema_version"); v != kSamplesSchemaVersion)
    throw InputError("samples header: /schema_version", "unsupported version " + std::to_string(v));

  DecodedSamples d;
  SamplesHeader& h = d.header;
  h.rig = field<std::string>(j, "rig");
  if (std::string(topic) != samples_topic(h.rig))
    throw InputError("samples header: /rig", "'" + h.rig + "' does not match topic '" + std::string(topic) + "'");
  h.seq = field<uint64_t>(j, "seq");
  h.capture_id = field<uint64_t>(j, "capture_id");
  h.timestamp_ns = field<int64_t>(j, "timestamp_ns");
  const auto clock = clock_from_string(field<std::string>(j, "clock"));
  if (!clock) throw InputError("samples header: /clock", "unknown clock " + j["clock"].dump());
  h.clock = *clock;
  h.publish_time_ns = field<int64_t>(j, "publish_time_ns");
  h.budget = field<uint64_t>(j, "budget");
  h.count = field<uint64_t>(j, "count");
  h.poi_pixels = field<uint64_t>(j, "poi_pixels");
  h.mode = field<std::string>(j, "mode");
  h.uniform = field<bool>(j, "uniform");
  h.seed = field<uint64_t>(j, "seed");
  h.calibration_id = field<std::string>(j, "calibration_id");
  h.stages_ms = field<std::map<std::string, double>>(j, "stages_ms");
  h.counters = field<std::map<std::string, uint64_t>>(j, "counters");
  for (const auto& name : field<std::vector<std::string>>(j, "flags")) {
    bool known = false;
    for (const auto& f : kFlagNames)
      if (name == f.name) h.flags.*f.member = known = true;
    if (!known) throw InputError("samples header: /flags", "unknown flag '" + name + "'");
  }
  const auto stride = field<uint64_t>(j, "stride");
  if (stride != sizeof(Sample))
    throw InputError("samples header: /stride",
                     "expected " + std::to_string(sizeof(Sample)) + ", got " + std::to_string(stride));
  std::vector<std::pair<std::string, std::string>> fields;
  for (const auto& f : field<std::vector<std::vector<std::string>>>(j, "fields")) {
    if (f.size() != 2) throw InputError("samples header: /fields", "each field must be [name, type]");
    fields.emplace_back(f[0], f[1]);
  }
  if (fields != sample_fields())
    throw InputError("samples header: /fields", "unexpected record layout " + j["fields"].dump());
  if (h.count > payload.size() / stride || payload.size() != h.count * stride)
    throw InputError("samples payload", "size " + std::to_string(payload.size()) + " bytes does not hold count " +
                                            std::to_string(h.count) + " x stride " + std::to_string(stride));
  d.samples.resize(h.count);
  if (h.count) std::memcpy(d.samples.data(), payload.data(), payload.size());
  return d;
}

}  // namespace stipple::wire
