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
            "rig.json: /sampler/mode: must be one of fast, paper, naive2d, got \"magic\"");
  EXPECT_EQ(error_of(R"({"replay": {"path": "c"}, "match": {"block_size": 4}})"),
            "rig.json: /match/block_size: must be odd, got 4");
  EXPECT_EQ(error_of(R"({"replay": {"path": "c"}, "publish": {"endpoint": "http://x"}})"),
            "rig.json: /publish/endpoint: must be tcp://HOST:PORT, ipc://PATH or inproc://NAME, got \"http://x\"");
  EXPECT_EQ(error_of(R"({"driver": "replay"})"), "rig.json: /replay: missing: driver \"replay\" needs {\"path\": ...}");
#ifdef STIPPLE_HAVE_ARAVIS
  const std::string drivers = "replay, aravis";
#else
  const std::string drivers = "replay";
#endif
  EXPECT_EQ(error_of(R"({"driver": "firewire", "replay": {"path": "c"}})"),
            "rig.json: /driver: must be one of " + drivers + ", got \"firewire\"");
  EXPECT_EQ(error_of(R"({"replay": {"path": "c"}, "rig": "a/b"})"),
            "rig.json: /rig: must not contain '/' or spaces (it is part of the topic), got \"a/b\"");
}

TEST(Config, UnknownKeysAreErrorsAtEveryLevel) {
  EXPECT_EQ(error_of(R"({"replay": {"path": "c"}, "samplr": {}})"), "rig.json: /samplr: unknown key");
  EXPECT_EQ(error_of(R"({"replay": {"path": "c", "lopp": true}})"), "rig.json: /replay/lopp: unknown key");
  EXPECT_EQ(error_of(R"({"replay": {"path": "c"}, "match": {"blocksize": 5}})"),
            "rig.json: /match/blocksize: unknown key");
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

TEST(Config, AravisKeys) {
  const auto examples = test::data_dir().parent_path().parent_path() / "config" / "examples";
  const std::string cams = R"("cameras": {"left": {"id": "Aravis-Fake-LEFT01"}, "right": {"serial": "RIGHT01"}})";
  // Keys of the aravis driver are errors for any other driver, in every build.
  EXPECT_EQ(error_of(R"({"replay": {"path": "c"}, "aravis": {}})"),
            "rig.json: /aravis: only valid with \"driver\": \"aravis\"");
  EXPECT_EQ(error_of(R"({"replay": {"path": "c"}, )" + cams + "}"),
            "rig.json: /cameras: only valid with \"driver\": \"aravis\"");
#ifdef STIPPLE_HAVE_ARAVIS
  const Config ex = load_config(examples / "aravis.json");
  EXPECT_EQ(ex.rig_options.driver, "aravis");
  const auto& a = ex.rig_options.aravis;
  EXPECT_EQ(a.cameras[0].id, "Aravis-Fake-LEFT01");
  EXPECT_EQ(a.cameras[1].serial, "RIGHT01");
  ASSERT_TRUE(a.cameras[0].roi.has_value());
  EXPECT_EQ(a.cameras[0].roi->width, 347);
  EXPECT_EQ(a.acquisition, drivers::AravisAcquisition::SoftwareTrigger);
  EXPECT_FALSE(a.packet_socket);
  EXPECT_EQ(a.socket_buffer_bytes, 8 << 20);

  // Defaults are the documented values.
  const Config d =
      parse_config(R"({"driver": "aravis", "calibration": "calib.yml", )" + cams + "}", "rig.json", "/etc/stipple");
  EXPECT_EQ(d.rig_options.calibration, "/etc/stipple/calib.yml");
  EXPECT_EQ(d.rig_options.aravis.cameras[0].pixel_format, "Mono8");
  EXPECT_EQ(d.rig_options.aravis.cameras[0].buffers, 8);
  EXPECT_FALSE(d.rig_options.aravis.cameras[0].exposure_us.has_value());
  EXPECT_EQ(d.rig_options.aravis.acquisition, drivers::AravisAcquisition::SoftwareTrigger);
  EXPECT_EQ(d.rig_options.aravis.frame_rate, 10.0);
  EXPECT_EQ(d.rig_options.aravis.packet_size, 0);
  EXPECT_TRUE(d.rig_options.aravis.packet_resend);
  EXPECT_EQ(d.rig_options.aravis.packet_timeout_ms, 20);
  EXPECT_EQ(d.rig_options.aravis.frame_retention_ms, 100);
  EXPECT_EQ(d.rig_options.aravis.timestamps, drivers::AravisTimestamps::Host);
  EXPECT_EQ(d.rig_options.aravis.stall_timeout_ms, 2000);
  EXPECT_FALSE(d.rig_options.sync.has_value());  // the driver's default (by trigger index)

  const std::string head = R"({"driver": "aravis", "calibration": "c.yml", )";
  EXPECT_EQ(error_of(R"({"driver": "aravis", "calibration": "c.yml"})"),
            "rig.json: /cameras: missing: driver \"aravis\" needs {\"left\": {...}, \"right\": {...}}");
  EXPECT_EQ(error_of(R"({"driver": "aravis", )" + cams + "}"),
            "rig.json: /calibration: missing: driver \"aravis\" needs the rig's calibration file");
  EXPECT_EQ(error_of(head + R"("cameras": {"left": {"id": "a"}}})"),
            "rig.json: /cameras/right: missing: give the camera's \"id\" or \"serial\"");
  EXPECT_EQ(error_of(head + R"("cameras": {"left": {"id": "a", "serial": "b"}, "right": {"id": "c"}}})"),
            "rig.json: /cameras/left: give exactly one of \"id\" (Aravis device id or IP address) and \"serial\"");
  EXPECT_EQ(error_of(head + R"("cameras": {"left": {"id": "a", "pixel_format": "RGB8"}, "right": {"id": "c"}}})"),
            "rig.json: /cameras/left/pixel_format: must be one of Mono8, Mono10, Mono12, Mono16, BayerRG8, BayerBG8, "
            "BayerGR8, BayerGB8, got \"RGB8\"");
  EXPECT_EQ(error_of(head + R"("cameras": {"left": {"id": "a"}, "right": {"id": "c", "roi": [0, 0, 100]}}})"),
            "rig.json: /cameras/right/roi: must be [x, y, width, height] in px, width and height > 0, got [0,0,100]");
  EXPECT_EQ(error_of(head + R"("cameras": {"left": {"id": "a", "exposur_us": 5}, "right": {"id": "c"}}})"),
            "rig.json: /cameras/left/exposur_us: unknown key");
  EXPECT_EQ(error_of(head + cams + R"(, "aravis": {"acquisition": "sometimes"}})"),
            "rig.json: /aravis/acquisition: must be one of free_running, software_trigger, hardware_trigger, got "
            "\"sometimes\"");
  EXPECT_EQ(error_of(head + cams + R"(, "aravis": {"packet_size": 100}})"),
            "rig.json: /aravis/packet_size: must be 0 (negotiate) or in [576, 65535], got 100");
  EXPECT_EQ(error_of(head + cams + R"(, "aravis": {"frame_rate": 1, "stall_timeout_ms": 1500}})"),
            "rig.json: /aravis/stall_timeout_ms: must be at least two frame periods (2000.000000 ms at frame_rate "
            "1.000000 Hz), got 1500");
  EXPECT_EQ(error_of(head + cams + R"(, "aravis": {"socket_buffer": 1}})"),
            "rig.json: /aravis/socket_buffer: unknown key");
#else
  EXPECT_EQ(error_of(R"({"driver": "aravis"})"), "rig.json: /driver: must be one of replay, got \"aravis\"");
  EXPECT_THROW(load_config(examples / "aravis.json"), InputError);
#endif
}

}  // namespace
}  // namespace stipple::config
