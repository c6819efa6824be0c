#include "common/wire/samples_message.hpp"

#include <gtest/gtest.h>

#include <cstring>
#include <nlohmann/json.hpp>

#include "common/types/error.hpp"
#include "common/wire/status_message.hpp"

namespace stipple::wire {
namespace {

std::vector<Sample> two_samples() {
  return {Sample{0.5f, -0.25f, 2.0f, 0, 0, -1, 0.01f, 100, 50, 0},
          Sample{0.1f, 0.2f, 1.5f, 0.6f, 0, -0.8f, 0.005f, 320, 240, 2}};
}

SamplesHeader header() {
  SamplesHeader h;
  h.rig = "lab1";
  h.seq = 7;
  h.capture_id = 42;
  h.timestamp_ns = 123456789;
  h.clock = Clock::Camera;
  h.publish_time_ns = 987654321;
  h.budget = 3;
  h.poi_pixels = 1000;
  h.mode = "naive2d";
  h.seed = 99;
  h.calibration_id = "00ff00ff00ff00ff";
  h.stages_ms = {{"match", 12.5}};
  h.counters = {{"dropped", 1}};
  h.flags.below_budget = true;
  return h;
}

TEST(SamplesMessage, RoundTrip) {
  const auto m = encode_samples(header(), two_samples());
  EXPECT_EQ(m.topic, "stipple/samples/lab1");
  EXPECT_EQ(m.payload.size(), 2 * 37u);
  const auto d = decode_samples(m.topic, m.header, m.payload);
  EXPECT_EQ(d.header.rig, "lab1");
  EXPECT_EQ(d.header.seq, 7u);
  EXPECT_EQ(d.header.capture_id, 42u);
  EXPECT_EQ(d.header.clock, Clock::Camera);
  EXPECT_EQ(d.header.count, 2u);
  EXPECT_TRUE(d.header.flags.below_budget);
  EXPECT_FALSE(d.header.flags.budget_clamped);
  EXPECT_DOUBLE_EQ(d.header.stages_ms.at("match"), 12.5);
  ASSERT_EQ(d.samples.size(), 2u);
  EXPECT_EQ(std::memcmp(d.samples.data(), two_samples().data(), 2 * sizeof(Sample)), 0);
}

// The byte-level example of common/wire/WIRE_FORMAT.md.
TEST(SamplesMessage, PayloadBytesAreThePackedLittleEndianRecord) {
  const std::vector<Sample> one = {Sample{1.0f, -2.0f, 0.5f, 0, 0, -1.0f, 0.25f, 3.0f, 4.0f, 1}};
  const auto m = encode_samples(header(), one);
  const std::string hex = [&] {
    std::string s;
    char buf[3];
    for (unsigned char c : m.payload) {
      std::snprintf(buf, sizeof buf, "%02x", c);
      s += buf;
    }
    return s;
  }();
  EXPECT_EQ(hex,
            "0000803f"  // x = 1.0
            "000000c0"  // y = -2.0
            "0000003f"  // z = 0.5
            "00000000"  // nx = 0
            "00000000"  // ny = 0
            "000080bf"  // nz = -1
            "0000803e"  // radius = 0.25
            "00004040"  // u = 3
            "00008040"  // v = 4
            "01");      // class = 1 (sharp)
}

TEST(SamplesMessage, HeaderIsSelfDescribing) {
  const auto m = encode_samples(header(), two_samples());
  const auto j = nlohmann::json::parse(m.header);
  EXPECT_EQ(j["schema"], "stipple.samples");
  EXPECT_EQ(j["schema_version"], 1);
  EXPECT_EQ(j["stride"], 37);
  EXPECT_EQ(j["fields"].size(), 10u);
  EXPECT_EQ(j["fields"][9][0], "class");
  EXPECT_EQ(j["flags"], nlohmann::json::array({"below_budget"}));
}

std::string error_of(const std::string& topic, const std::string& head, const std::string& body) {
  try {
    decode_samples(topic, head, body);
  } catch (const InputError& e) {
    return e.what();
  }
  return "(no error)";
}

TEST(SamplesMessage, BadMessagesNameTheField) {
  const auto m = encode_samples(header(), two_samples());
  EXPECT_EQ(error_of("other/topic", m.header, m.payload),
            "samples message: topic: expected prefix stipple/samples/, got 'other/topic'");
  EXPECT_EQ(error_of(m.topic, m.header, m.payload.substr(1)),
            "samples payload: size 73 bytes does not hold count 2 x stride 37");
  auto j = nlohmann::json::parse(m.header);
  j["schema_version"] = 2;
  EXPECT_EQ(error_of(m.topic, j.dump(), m.payload), "samples header: /schema_version: unsupported version 2");
  j = nlohmann::json::parse(m.header);
  j.erase("count");
  EXPECT_EQ(error_of(m.topic, j.dump(), m.payload), "samples header: /count: missing");
  j = nlohmann::json::parse(m.header);
  j["count"] = 1u << 31;
  EXPECT_NE(error_of(m.topic, j.dump(), m.payload).find("does not hold count"), std::string::npos);
  EXPECT_NE(error_of(m.topic, "{not json", m.payload).find("samples header: not JSON"), std::string::npos);
}

// Found by fuzzing: a float in an integer field was cast (undefined behaviour).
TEST(SamplesMessage, FloatsInIntegerFieldsAreInputErrors) {
  const auto m = encode_samples(header(), two_samples());
  for (const char* key : {"schema_version", "seq", "count"}) {
    auto j = nlohmann::json::parse(m.header);
    j[key] = -1.5e300;
    EXPECT_EQ(error_of(m.topic, j.dump(), m.payload),
              std::string("samples header: /") + key + ": wrong type: -1.5e+300");
  }
  auto j = nlohmann::json::parse(m.header);
  j["counters"] = {{"dropped", 1e300}};
  EXPECT_EQ(error_of(m.topic, j.dump(), m.payload), "samples header: /counters: wrong type: {\"dropped\":1e+300}");
}

// Found by fuzz_status_message: the counters and stages loops iterated items() of a
// temporary (use after scope under ASan). A status with both round-trips.
TEST(StatusMessage, RoundTripWithCountersAndStages) {
  StatusReport s;
  s.rig = "lab1";
  s.state = "running";
  s.stages_ms = {{"match", {30, 45, 40}}, {"sample", {5, 9, 40}}};
  s.counters = {{"published", 50}, {"dropped", 2}};
  s.cameras = {{"left", "replay:left", "streaming", {{"delivered", 52}}}};
  EXPECT_EQ(decode_status(status_topic(s.rig), encode_status(s)), s);
}

}  // namespace
}  // namespace stipple::wire
