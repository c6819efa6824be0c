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
  EXPECT_EQ(c.rig_options.replay.cache_mib, 256u);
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
  std::string drivers = "replay, aravis, v4l2";
#else
  std::string drivers = "replay, v4l2";
#endif
#ifdef STIPPLE_HAVE_LIBCAMERA
  drivers += ", libcamera";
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
#ifdef STIPPLE_HAVE_LIBCAMERA
  EXPECT_EQ(error_of(R"({"driver": "aravis"})"),
            "rig.json: /driver: must be one of replay, v4l2, libcamera, got \"aravis\"");
#else
  EXPECT_EQ(error_of(R"({"driver": "aravis"})"), "rig.json: /driver: must be one of replay, v4l2, got \"aravis\"");
#endif
  EXPECT_THROW(load_config(examples / "aravis.json"), InputError);
#endif
}

TEST(Config, V4l2Keys) {
  const auto examples = test::data_dir().parent_path().parent_path() / "config" / "examples";
  const Config ex = load_config(examples / "v4l2.json");
  EXPECT_EQ(ex.rig_options.driver, "v4l2");
  const auto& v = ex.rig_options.v4l2;
  EXPECT_EQ(v.split, drivers::V4l2Split::None);
  EXPECT_EQ(v.cameras[0].device, "/dev/video0");
  EXPECT_EQ(v.cameras[0].bus_info, "usb-0000:00:14.0-1");
  EXPECT_EQ(v.cameras[1].device, "/dev/video2");
  EXPECT_EQ(ex.rig_options.calibration, "/etc/stipple/usb-pair-calibration.yml");

  // Defaults are the documented values.
  const std::string head = R"({"driver": "v4l2", "calibration": "c.yml", )";
  const std::string two = R"("v4l2": {"left": {"device": "/dev/video0"}, "right": {"bus_info": "usb-3"})";
  const Config d = parse_config(head + two + "}}", "rig.json", "/etc/stipple");
  EXPECT_EQ(d.rig_options.calibration, "/etc/stipple/c.yml");
  EXPECT_EQ(d.rig_options.v4l2.cameras[1].bus_info, "usb-3");
  EXPECT_TRUE(d.rig_options.v4l2.cameras[1].device.empty());
  EXPECT_EQ(d.rig_options.v4l2.pixel_format, "GREY");
  EXPECT_EQ(d.rig_options.v4l2.width, 0);
  EXPECT_EQ(d.rig_options.v4l2.height, 0);
  EXPECT_EQ(d.rig_options.v4l2.frame_rate, 30.0);
  EXPECT_EQ(d.rig_options.v4l2.buffers, 4);
  EXPECT_EQ(d.rig_options.v4l2.stall_timeout_ms, 2000);
  EXPECT_EQ(d.rig_options.v4l2.reconnect_initial_ms, 100);
  EXPECT_EQ(d.rig_options.v4l2.reconnect_max_ms, 5000);
  EXPECT_FALSE(d.rig_options.sync.has_value());  // the driver's default (by time stamp)

  // Side by side: one "camera" for both views.
  const Config sbs = parse_config(
      head + R"("v4l2": {"split": "side_by_side", "camera": {"device": "/dev/video1"}, "width": 1280, "height": 480,
                "pixel_format": "YUYV"}})",
      "rig.json", "/etc/stipple");
  EXPECT_EQ(sbs.rig_options.v4l2.split, drivers::V4l2Split::SideBySide);
  EXPECT_EQ(sbs.rig_options.v4l2.cameras[0].device, "/dev/video1");
  EXPECT_EQ(sbs.rig_options.v4l2.width, 1280);
  EXPECT_EQ(sbs.rig_options.v4l2.pixel_format, "YUYV");

  EXPECT_EQ(error_of(R"({"driver": "v4l2", "calibration": "c.yml"})"),
            "rig.json: /v4l2: missing: driver \"v4l2\" needs {\"left\": {...}, \"right\": {...}, ...}");
  EXPECT_EQ(error_of(R"({"driver": "v4l2", )" + two + "}}"),
            "rig.json: /calibration: missing: driver \"v4l2\" needs the rig's calibration file");
  EXPECT_EQ(error_of(head + R"("v4l2": {"left": {"device": "/dev/video0"}}})"),
            "rig.json: /v4l2/right: missing: give the camera's \"device\" or \"bus_info\"");
  EXPECT_EQ(error_of(head + R"("v4l2": {"left": {}, "right": {"device": "/dev/video2"}}})"),
            "rig.json: /v4l2/left: give \"device\" (a /dev/video* node), \"bus_info\" (as `stipple cameras` shows it), "
            "or both");
  EXPECT_EQ(error_of(head + R"("v4l2": {"left": {"device": "video0"}, "right": {"device": "/dev/video2"}}})"),
            "rig.json: /v4l2/left/device: must be an absolute device path such as /dev/video0, got \"video0\"");
  EXPECT_EQ(
      error_of(head + R"("v4l2": {"left": {"device": "/dev/video0", "businfo": "x"}, "right": {"device": "/d"}}})"),
      "rig.json: /v4l2/left/businfo: unknown key");
  EXPECT_EQ(error_of(head + two + R"(, "pixel_format": "RGB3"}})"),
            "rig.json: /v4l2/pixel_format: must be one of GREY, Y10, Y12, Y16, Y10P, YUYV, UYVY, MJPG, BA81, GBRG, "
            "GRBG, RGGB, got \"RGB3\"");
  EXPECT_EQ(error_of(head + two + R"(, "buffers": 1}})"), "rig.json: /v4l2/buffers: must be in [2, 32], got 1");
  EXPECT_EQ(error_of(head + two + R"(, "width": 640}})"),
            "rig.json: /v4l2/height: give both width and height, or neither (the calibration's size)");
  EXPECT_EQ(error_of(head + two + R"(, "frame_rate": 2, "stall_timeout_ms": 500}})"),
            "rig.json: /v4l2/stall_timeout_ms: must be at least two frame periods (1000.000000 ms at frame_rate "
            "2.000000 Hz), got 500");
  EXPECT_EQ(error_of(head + two + R"(, "split": "top_bottom"}})"),
            "rig.json: /v4l2/split: must be one of none, side_by_side, got \"top_bottom\"");
  EXPECT_EQ(error_of(head + two + R"(, "split": "side_by_side"}})"),
            "rig.json: /v4l2/left: with \"split\": \"side_by_side\" one device holds both views: give \"camera\" "
            "instead");
  EXPECT_EQ(error_of(head + R"("v4l2": {"split": "side_by_side"}})"),
            "rig.json: /v4l2/camera: missing: the side-by-side device's \"device\" or \"bus_info\"");
  EXPECT_EQ(error_of(head + R"("v4l2": {"split": "side_by_side", "camera": {"device": "/dev/v"}, "width": 641,
                    "height": 480}})"),
            "rig.json: /v4l2/width: must be even side by side (two views), got 641");
  EXPECT_EQ(error_of(head + two + R"(, "camera": {"device": "/dev/video1"}}})"),
            "rig.json: /v4l2/camera: only with \"split\": \"side_by_side\" (else give \"left\" and \"right\")");
  EXPECT_EQ(error_of(head + two + R"(, "fps": 30}})"), "rig.json: /v4l2/fps: unknown key");
  // The section belongs to its driver, in every build.
  EXPECT_EQ(error_of(R"({"replay": {"path": "c"}, )" + two + "}}"),
            "rig.json: /v4l2: only valid with \"driver\": \"v4l2\"");
}

TEST(Config, LibcameraKeys) {
  const auto examples = test::data_dir().parent_path().parent_path() / "config" / "examples";
  const std::string two = R"("libcamera": {"left": {"id": "/base/cam0"}, "right": {"id": "/base/cam1"})";
  EXPECT_EQ(error_of(R"({"replay": {"path": "c"}, )" + two + "}}"),
            "rig.json: /libcamera: only valid with \"driver\": \"libcamera\"");
#ifdef STIPPLE_HAVE_LIBCAMERA
  const Config ex = load_config(examples / "libcamera.json");
  EXPECT_EQ(ex.rig_options.driver, "libcamera");
  EXPECT_EQ(ex.rig_options.libcamera.cameras[0].id, "/base/soc/i2c0mux/i2c@0/ov9281@60");
  EXPECT_EQ(ex.rig_options.libcamera.cameras[1].id, "/base/soc/i2c0mux/i2c@1/ov9281@60");

  const std::string head = R"({"driver": "libcamera", "calibration": "c.yml", )";
  const Config d = parse_config(head + two + "}}", "rig.json", "/etc/stipple");
  const auto& o = d.rig_options.libcamera;
  EXPECT_EQ(o.role, drivers::lc::StreamRole::Raw);
  EXPECT_EQ(o.pixel_format, "auto");
  EXPECT_EQ(o.frame_rate, 30.0);
  EXPECT_EQ(o.buffers, 4);
  EXPECT_EQ(o.queue_frames, 4);
  EXPECT_EQ(o.stall_timeout_ms, 2000);
  EXPECT_EQ(o.reconnect_initial_ms, 100);
  EXPECT_EQ(o.reconnect_max_ms, 5000);
  const Config v = parse_config(head + two + R"(, "role": "viewfinder", "pixel_format": "YUYV"}})", "rig.json", "/");
  EXPECT_EQ(v.rig_options.libcamera.role, drivers::lc::StreamRole::Viewfinder);
  EXPECT_EQ(v.rig_options.libcamera.pixel_format, "YUYV");

  EXPECT_EQ(error_of(R"({"driver": "libcamera", "calibration": "c.yml"})"),
            "rig.json: /libcamera: missing: driver \"libcamera\" needs {\"left\": {...}, \"right\": {...}, ...}");
  EXPECT_EQ(error_of(R"({"driver": "libcamera", )" + two + "}}"),
            "rig.json: /calibration: missing: driver \"libcamera\" needs the rig's calibration file");
  EXPECT_EQ(error_of(head + R"("libcamera": {"left": {"id": "a"}}})"),
            "rig.json: /libcamera/right: missing: give the camera's libcamera \"id\" (`stipple cameras` lists them)");
  EXPECT_EQ(error_of(head + R"("libcamera": {"left": {}, "right": {"id": "b"}}})"),
            "rig.json: /libcamera/left/id: missing required field");
  EXPECT_EQ(error_of(head + R"("libcamera": {"left": {"id": ""}, "right": {"id": "b"}}})"),
            "rig.json: /libcamera/left/id: must name a libcamera camera, got \"\"");
  EXPECT_EQ(error_of(head + R"("libcamera": {"left": {"id": "a"}, "right": {"id": "a"}}})"),
            "rig.json: /libcamera/right: is the same camera as left (\"a\")");
  EXPECT_EQ(error_of(head + two + R"(, "role": "still"}})"),
            "rig.json: /libcamera/role: must be one of raw, viewfinder, got \"still\"");
  EXPECT_NE(error_of(head + two + R"(, "pixel_format": "MJPEG"}})")
                .find("rig.json: /libcamera/pixel_format: must be one of auto, R8, R10, "),
            std::string::npos);
  EXPECT_EQ(error_of(head + two + R"(, "queue_frames": 0}})"),
            "rig.json: /libcamera/queue_frames: must be in [1, 64], got 0");
  EXPECT_EQ(error_of(head + R"("libcamera": {"left": {"id": "a", "index": 0}, "right": {"id": "b"}}})"),
            "rig.json: /libcamera/left/index: unknown key");
  EXPECT_EQ(error_of(head + two + R"(, "exposure_us": 5}})"), "rig.json: /libcamera/exposure_us: unknown key");
#else
  EXPECT_NE(error_of(R"({"driver": "libcamera"})").find("rig.json: /driver: must be one of "), std::string::npos);
  EXPECT_THROW(load_config(examples / "libcamera.json"), InputError);
#endif
}

}  // namespace
}  // namespace stipple::config
