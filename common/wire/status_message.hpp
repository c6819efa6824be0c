#pragma once
// The status message: [topic, body] on `stipple/status/<rig>`, once a second and to
// every new subscriber at once. Specification: common/wire/WIRE_FORMAT.md. The same
// body answers the control socket's `status` command.
#include <cstdint>
#include <map>
#include <string>
#include <string_view>
#include <vector>

namespace stipple::wire {

inline constexpr std::string_view kStatusSchema = "stipple.status";
inline constexpr int kStatusSchemaVersion = 1;
inline constexpr std::string_view kStatusTopicPrefix = "stipple/status/";

struct Percentiles {
  double p50 = 0, p99 = 0;  // ms
  uint64_t count = 0;       // values in the window
  bool operator==(const Percentiles&) const = default;
};

struct QueueReport {
  std::string name;
  uint64_t depth = 0, bound = 0, max_depth = 0;
  bool operator==(const QueueReport&) const = default;
};

struct CameraReport {
  std::string side;                          // left, right
  std::string name;                          // the driver's description ("replay:left:MB2014-im0")
  std::string state;                         // opening, streaming, stalled, reconnecting, finished, stopped, failed
  std::map<std::string, uint64_t> counters;  // delivered, failures, underruns, ...
  bool operator==(const CameraReport&) const = default;
};

struct SamplerReport {
  uint64_t budget = 0;
  std::string mode;
  uint64_t seed = 0;
  bool uniform = false;
  bool operator==(const SamplerReport&) const = default;
};

struct StatusReport {
  std::string rig;
  uint64_t seq = 0;     // status message counter, from 0
  int64_t time_ns = 0;  // CLOCK_REALTIME when sent
  double uptime_s = 0;
  std::string state;  // starting, running, stalled, finished, reloading
  std::string calibration_id;
  double fps = 0;          // clouds published per second over the last interval
  double input_fps = 0;    // frame pairs per second from the rig over the last interval
  Percentiles latency_ms;  // host arrival of the later frame -> published
  std::map<std::string, Percentiles> stages_ms;
  std::vector<QueueReport> queues;
  std::map<std::string, uint64_t> counters;  // published, pairs, dropped, failed, ...
  std::vector<CameraReport> cameras;
  double since_last_pair_s = -1;  // -1: no pair yet
  bool stalled = false;           // no pair for longer than the stall timeout
  SamplerReport sampler;
  bool operator==(const StatusReport&) const = default;
};

std::string status_topic(std::string_view rig);
// The body frame: UTF-8 JSON.
std::string encode_status(const StatusReport& status);
// Checks schema, version and every key; throws stipple::InputError naming the key.
StatusReport decode_status(std::string_view topic, std::string_view body);

}  // namespace stipple::wire
