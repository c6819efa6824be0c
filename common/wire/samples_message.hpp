#pragma once
// The samples message: one ZeroMQ multipart message [topic, header, payload] per
// capture. Specification with a byte-level example: common/wire/WIRE_FORMAT.md.
#include <cstdint>
#include <map>
#include <string>
#include <string_view>
#include <vector>

#include "common/types/clock.hpp"
#include "common/types/sample_cloud.hpp"

namespace stipple::wire {

inline constexpr std::string_view kSamplesSchema = "stipple.samples";
inline constexpr int kSamplesSchemaVersion = 1;
inline constexpr std::string_view kSamplesTopicPrefix = "stipple/samples/";

// Everything in the header frame. `count` and the record layout are derived from the
// payload when encoding, and checked against it when decoding.
struct SamplesHeader {
  std::string rig;
  uint64_t seq = 0;          // per-publisher message counter, from 0; gaps mean drops on the way
  uint64_t capture_id = 0;   // rig-level capture counter (replay: the pair index, plus loops)
  int64_t timestamp_ns = 0;  // capture time stamp in `clock`
  Clock clock = Clock::HostMonotonic;
  int64_t publish_time_ns = 0;  // CLOCK_REALTIME at publish
  uint64_t budget = 0;
  uint64_t count = 0;
  uint64_t poi_pixels = 0;
  std::string mode;
  bool uniform = false;
  uint64_t seed = 0;
  std::string calibration_id;
  std::map<std::string, double> stages_ms;
  std::map<std::string, uint64_t> counters;  // dropped, unpaired_left, unpaired_right, ...
  CloudFlags flags;
};

struct SamplesMessage {
  std::string topic;
  std::string header;   // UTF-8 JSON
  std::string payload;  // count packed little-endian records
};

std::string samples_topic(std::string_view rig);

// Header fields from a cloud (count, flags, stages, mode, seed, budget, POI size).
SamplesHeader header_for(const SampleCloud& cloud);

SamplesMessage encode_samples(const SamplesHeader& header, const std::vector<Sample>& samples);

struct DecodedSamples {
  SamplesHeader header;
  std::vector<Sample> samples;
};

// Parses and checks a received message; throws stipple::InputError naming the frame
// and field at fault (a subscriber skips such a message and goes on).
DecodedSamples decode_samples(std::string_view topic, std::string_view header, std::string_view payload);

// The record layout as numpy-compatible [name, type] pairs, in payload order.
std::vector<std::pair<std::string, std::string>> sample_fields();

}  // namespace stipple::wire
