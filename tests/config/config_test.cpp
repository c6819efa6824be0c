#include "config/config.hpp"

#include <gtest/gtest.h>

#include "common/types/error.hpp"
#include "tests/support/test_support.hpp"

namespace stipple::config {
namespace {

std::string error_of(const std::string& text) {
  try {
    parse_config(text, "rig.json", "/etc/stipple");
  } catch (const InputError& e) {
    return e.what();
  }
  return "(no error)";
}

TEST(Config, ExamplesLoad) {
  const auto dir = test::data_dir().parent_path().parent_path() / "config";
  const Config def = load_config(dir / "default.json");
  EXPECT_EQ(def.rig, "demo");
  EXPECT_EQ(def.rig_options.driver, "replay");
  EXPECT_TRUE(def.rig_options.replay.loop);
  EXPECT_TRUE(std::filesystem::exists(def.rig_options.replay.path / "manifest.json")) << def.rig_options.replay.path;
  const Config ex = load_config(dir / "examples" / "replay.json");
  EXPECT_EQ(ex.pipeline.sampler.budget, 5000u);
  EXPECT_EQ(ex.rig_options.sync->by, drivers::PairBy::FrameId);
}

TEST(Config, DefaultsAreDocumentedValues) {
  const Config c = parse_config(R"({"replay": {"path": "cap"}})", "rig.json", "/etc/stipple");
  EXPECT_EQ(c.rig_options.replay.path, "/etc/stipple/cap");  // relative to the config file
  EXPECT_EQ(c.rig_options.replay.pace, drivers::ReplayPace::RealTime);
  EXPECT_FALSE(c.rig_options.sync.has_value());
  EXPECT_EQ(c.pipeline.sampler.budget, 2000u);
  EXPECT_EQ(c.pipeline.match.block_size, 5);
  EXPECT_EQ(c.publish.endpoint, "tcp://127.0.0.1:5556");
  EXPECT_EQ(c.publish.linger_ms, 500);
  EXPECT_EQ(c.log_level, "info");
}

TEST(Config, ErrorsNameFilePathAndValue) {
  EXPECT_EQ(error_of(R"({"replay": {"path": "c"}, "sampler": {"budget": 0}})"),
            "rig.json: /sampler/budget: must be in [1, 10000000], got 0");
  EXPECT_EQ(error_of(R"({"replay": {"path": "c"}, "sampler": {"mode": "magic"}})"),
            "rig.json: /sampler/mode: must be one of naive2d, got \"magic\"");
  EXPECT_EQ(error_of(R"({"replay": {"path": "c"}, "match": {"block_size": 4}})"),
            "rig.json: /match/block_size: must be odd, got 4");
  EXPECT_EQ(error_of(R"({"replay": {"path": "c"}, "publish": {"endpoint": "http://x"}})"),
            "rig.json: /publish/endpoint: must be tcp://HOST:PORT, ipc://PATH or inproc://NAME, got \"http://x\"");
  EXPECT_EQ(error_of(R"({"driver": "replay"})"), "rig.json: /replay: missing: driver \"replay\" needs {\"path\": ...}");
  EXPECT_EQ(error_of(R"({"driver": "firewire", "replay": {"path": "c"}})"),
            "rig.json: /driver: must be one of replay, got \"firewire\"");
  EXPECT_EQ(error_of(R"({"replay": {"path": "c"}, "rig": "a/b"})"),
            "rig.json: /rig: must not contain '/' or spaces (it is part of the topic), got \"a/b\"");
}

TEST(Config, UnknownKeysAreErrorsAtEveryLevel) {
  EXPECT_EQ(error_of(R"({"replay": {"path": "c"}, "samplr": {}})"), "rig.json: /samplr: unknown key");
  EXPECT_EQ(error_of(R"({"replay": {"path": "c", "lopp": true}})"), "rig.json: /replay/lopp: unknown key");
  EXPECT_EQ(error_of(R"({"replay": {"path": "c"}, "match": {"blocksize": 5}})"), "rig.json: /match/blocksize: unknown key");
}

TEST(Config, MissingFileAndBadJson) {
  try {
    load_config("/nonexistent/stipple.json");
    FAIL();
  } catch (const InputError& e) {
    EXPECT_STREQ(e.what(), "/nonexistent/stipple.json: cannot open config file");
  }
  EXPECT_NE(error_of("{\"replay\": ").find("rig.json:1:"), std::string::npos);
}

}  // namespace
}  // namespace stipple::config
