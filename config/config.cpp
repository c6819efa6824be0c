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
  o.cache_mib = r.optional_in<uint64_t>("cache_mib", o.cache_mib, 0, 1 << 20);
  r.finish();
}

// `driver_rate`: the driver's frame rate (Hz, 0 unknown), the default of sync.frame_rate.
drivers::SyncOptions read_sync(ObjectReader r, double driver_rate) {
  drivers::SyncOptions o;
  const std::string by = r.optional_choice("by", "timestamp", {"frame_id", "timestamp", "capture_id"});
  o.by = by == "frame_id"     ? drivers::PairBy::FrameId
         : by == "capture_id" ? drivers::PairBy::CaptureId
                              : drivers::PairBy::Timestamp;
  const double rate = r.optional_in<double>("frame_rate", driver_rate, 0.0, 1000.0);
  if (rate > 0) o.frame_period_ns = static_cast<int64_t>(1e9 / rate);
  // Half a period: the widest tolerance that cannot reach a neighbouring capture.
  const double tolerance_ms = rate > 0 ? 500.0 / rate : static_cast<double>(o.tolerance_ns) / 1e6;
  o.tolerance_ns = static_cast<int64_t>(r.optional_in<double>("tolerance_ms", tolerance_ms, 0.0, 1e4) * 1e6);
  // A configured offset is kept; without one it is learned from the first frames.
  o.learn_id_offset = !r.has("right_id_offset");
  o.right_id_offset = r.optional<int64_t>("right_id_offset", o.right_id_offset);
  const std::string wrap = r.optional_choice("id_wrap", "none", {"none", "gige16", "u16", "u32"});
  o.id_wrap = wrap == "gige16" ? drivers::IdWrap::GigE16
              : wrap == "u16"  ? drivers::IdWrap::U16
              : wrap == "u32"  ? drivers::IdWrap::U32
                               : drivers::IdWrap::None;
  o.estimate_clock_offset = r.optional<bool>("estimate_clock_offset", o.estimate_clock_offset);
  o.offset_window = r.optional_in<size_t>("offset_window", o.offset_window, 1, 1024);
  o.reorder_window = r.optional_in<int>("reorder_window", o.reorder_window, 0, 64);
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

void read_geometry(ObjectReader r, pipeline::PipelineOptions& o) {
  o.graph.cut_disparity = r.optional_in<double>("cut_disparity", o.graph.cut_disparity, 0.0, 1000.0);
  o.normals.window = r.optional_in<int>("normals_window", o.normals.window, 1, 50);
  o.normals.smooth = r.optional<bool>("smooth", o.normals.smooth);
  r.finish();
}

void read_classify(ObjectReader r, pipeline::PipelineOptions& o) {
  o.classification = r.optional<bool>("enabled", o.classification);
  o.classify.window = r.optional_in<int>("window", o.classify.window, 1, 50);
  o.classify.threshold = r.optional_in<double>("threshold", o.classify.threshold, 0.0, 2.0);
  o.classify.spur_length = r.optional_in<int>("spur_length", o.classify.spur_length, 0, 1000);
  o.classify.corner_search = r.optional_in<int>("corner_search", o.classify.corner_search, 0, 100);
  r.finish();
}

void read_sampler(ObjectReader r, pipeline::SamplerOptions& o) {
  const std::string mode =
      r.optional_choice("mode", std::string(pipeline::to_string(o.mode)), {"fast", "paper", "naive2d"});
  o.mode = *pipeline::sampler_mode_from_string(mode);
  o.budget = r.optional_in<uint64_t>("budget", o.budget, 1, 10'000'000);
  o.seed = r.optional<uint64_t>("seed", o.seed);
  o.uniform = r.optional<bool>("uniform", o.uniform);
  o.progressive = r.optional<bool>("progressive", o.progressive);
  o.level = r.optional_in<int>("level", o.level, 0, 16);
  o.radius.spatial_resolution = r.optional_in<double>("spatial_resolution_m", o.radius.spatial_resolution, 0.0, 1.0);
  o.radius.c_sharp = r.optional_in<double>("c_sharp", o.radius.c_sharp, -1000.0, 0.0);
  o.radius.c_smooth = r.optional_in<double>("c_smooth", o.radius.c_smooth, -1000.0, 0.0);
  r.finish();
}

void check_endpoint(ObjectReader& r, const std::string& endpoint) {
  if (!endpoint.starts_with("tcp://") && !endpoint.starts_with("ipc://") && !endpoint.starts_with("inproc://"))
    r.fail("endpoint", "must be tcp://HOST:PORT, ipc://PATH or inproc://NAME, got \"" + endpoint + "\"");
}

void read_curve(ObjectReader r, CurveOptions& o, const fs::path& base) {
  o.secret_key = resolve(base, r.required<std::string>("secret_key"));
  o.authorized_keys = resolve(base, r.required<std::string>("authorized_keys"));
  r.finish();
}

void read_publish(ObjectReader r, PublishOptions& o, const fs::path& base) {
  o.endpoint = r.optional<std::string>("endpoint", o.endpoint);
  check_endpoint(r, o.endpoint);
  o.send_hwm = r.optional_in<int>("send_hwm", o.send_hwm, 1, 100000);
  o.linger_ms = r.optional_in<int>("linger_ms", o.linger_ms, 0, 60000);
  o.allow_remote = r.optional<bool>("allow_remote", o.allow_remote);
  if (r.has("curve")) read_curve(r.object("curve"), o.curve, base);
  r.finish();
}

void read_control(ObjectReader r, ControlOptions& o, const fs::path& base) {
  o.endpoint = r.optional<std::string>("endpoint", o.endpoint);
  if (!o.endpoint.empty() && o.endpoint != "off") check_endpoint(r, o.endpoint);
  o.allow_remote = r.optional<bool>("allow_remote", o.allow_remote);
  if (r.has("curve")) read_curve(r.object("curve"), o.curve, base);
  r.finish();
}

void read_status(ObjectReader r, StatusOptions& o) {
  o.interval_ms = r.optional_in<int>("interval_ms", o.interval_ms, 100, 60'000);
  o.stall_timeout_ms = r.optional_in<int>("stall_timeout_ms", o.stall_timeout_ms, 100, 3'600'000);
  r.finish();
}

void read_runner(ObjectReader r, Config& c) {
  pipeline::StreamingRunnerOptions& o = c.runner;
  o.queue_depth = r.optional_in<size_t>("queue_depth", o.queue_depth, 1, 64);
  const std::string bp = r.optional_choice("backpressure", "auto", {"auto", "drop_oldest", "block"});
  if (bp != "auto") c.backpressure = bp == "block" ? pipeline::Backpressure::Block : pipeline::Backpressure::DropOldest;
  o.surface_workers = r.optional_in<int>("surface_workers", o.surface_workers, 0, 16);
  o.surface_queue_depth = r.optional_in<size_t>("surface_queue_depth", o.surface_queue_depth, 1, 64);
  o.cloud_queue_depth = r.optional_in<size_t>("cloud_queue_depth", o.cloud_queue_depth, 1, 64);
  r.finish();
}

// cameras.left / cameras.right of driver "aravis".
void read_aravis_camera(ObjectReader r, drivers::AravisCameraOptions& o) {
  o.id = r.optional<std::string>("id", "");
  o.serial = r.optional<std::string>("serial", "");
  if (o.id.empty() == o.serial.empty())
    r.fail("", "give exactly one of \"id\" (Aravis device id or IP address) and \"serial\"");
  o.pixel_format = r.optional_choice("pixel_format", o.pixel_format, drivers::aravis_pixel_formats());
  if (r.has("exposure_us")) o.exposure_us = r.required_in<double>("exposure_us", 1.0, 1e8);
  if (r.has("gain_db")) o.gain_db = r.required_in<double>("gain_db", -100.0, 100.0);
  if (r.has("roi")) {
    const nlohmann::json v = r.required<nlohmann::json>("roi");
    const auto bad = [&] {
      r.fail("roi", "must be [x, y, width, height] in px, width and height > 0, got " + v.dump());
    };
    if (!v.is_array() || v.size() != 4) bad();
    int roi[4];
    for (int i = 0; i < 4; ++i) {
      if (!v[i].is_number_integer() || v[i].get<int64_t>() < 0 || v[i].get<int64_t>() > 1'000'000) bad();
      roi[i] = v[i].get<int>();
    }
    if (roi[2] == 0 || roi[3] == 0) bad();
    o.roi = drivers::AravisRoi{roi[0], roi[1], roi[2], roi[3]};
  }
  o.buffers = r.optional_in<int>("buffers", o.buffers, 1, 256);
  r.finish();
}

void read_aravis(ObjectReader r, drivers::AravisRigOptions& o) {
  using drivers::AravisAcquisition;
  const std::string acq =
      r.optional_choice("acquisition", "software_trigger", {"free_running", "software_trigger", "hardware_trigger"});
  o.acquisition = acq == "free_running"       ? AravisAcquisition::FreeRunning
                  : acq == "hardware_trigger" ? AravisAcquisition::HardwareTrigger
                                              : AravisAcquisition::SoftwareTrigger;
  o.trigger_source = r.optional<std::string>("trigger_source", o.trigger_source);
  if (o.trigger_source.empty()) r.fail("trigger_source", "must name the camera's TriggerSource (Line1...)");
  o.frame_rate = r.optional_in<double>("frame_rate", o.frame_rate, 0.01, 1000.0);
  o.packet_size = r.optional_in<int>("packet_size", o.packet_size, 0, 65535);
  if (o.packet_size != 0 && o.packet_size < 576)
    r.fail("packet_size", "must be 0 (negotiate) or in [576, 65535], got " + std::to_string(o.packet_size));
  o.packet_delay_ns = r.optional_in<int64_t>("packet_delay_ns", o.packet_delay_ns, 0, 1'000'000'000);
  o.packet_socket = r.optional<bool>("packet_socket", o.packet_socket);
  o.socket_buffer_bytes = r.optional_in<int>("socket_buffer_bytes", o.socket_buffer_bytes, 0, 1 << 30);
  o.packet_resend = r.optional<bool>("packet_resend", o.packet_resend);
  o.packet_timeout_ms = r.optional_in<int>("packet_timeout_ms", o.packet_timeout_ms, 1, 10'000);
  o.frame_retention_ms = r.optional_in<int>("frame_retention_ms", o.frame_retention_ms, 1, 60'000);
  const std::string ts = r.optional_choice("timestamps", "host", {"host", "camera", "ptp"});
  o.timestamps = ts == "camera" ? drivers::AravisTimestamps::Camera
                 : ts == "ptp"  ? drivers::AravisTimestamps::Ptp
                                : drivers::AravisTimestamps::Host;
  o.stall_timeout_ms = r.optional_in<int>("stall_timeout_ms", o.stall_timeout_ms, 100, 600'000);
  const double period_ms = 1000.0 / o.frame_rate;
  if (o.stall_timeout_ms < 2 * period_ms)
    r.fail("stall_timeout_ms", "must be at least two frame periods (" + std::to_string(2 * period_ms) +
                                   " ms at frame_rate " + std::to_string(o.frame_rate) + " Hz), got " +
                                   std::to_string(o.stall_timeout_ms));
  o.reconnect_initial_ms = r.optional_in<int>("reconnect_initial_ms", o.reconnect_initial_ms, 1, 60'000);
  o.reconnect_max_ms = r.optional_in<int>("reconnect_max_ms", o.reconnect_max_ms, o.reconnect_initial_ms, 600'000);
  r.finish();
}

// The "left" / "right" (or, side by side, "camera") device of driver "v4l2".
void read_v4l2_camera(ObjectReader r, drivers::V4l2CameraOptions& o) {
  o.device = r.optional<std::string>("device", "");
  o.bus_info = r.optional<std::string>("bus_info", "");
  if (o.device.empty() && o.bus_info.empty())
    r.fail("", "give \"device\" (a /dev/video* node), \"bus_info\" (as `stipple cameras` shows it), or both");
  if (!o.device.empty() && !o.device.starts_with("/"))
    r.fail("device", "must be an absolute device path such as /dev/video0, got \"" + o.device + "\"");
  r.finish();
}

void read_v4l2(ObjectReader r, drivers::V4l2RigOptions& o) {
  const std::string split = r.optional_choice("split", "none", {"none", "side_by_side"});
  o.split = split == "side_by_side" ? drivers::V4l2Split::SideBySide : drivers::V4l2Split::None;
  if (o.split == drivers::V4l2Split::None) {
    if (r.has("camera")) r.fail("camera", "only with \"split\": \"side_by_side\" (else give \"left\" and \"right\")");
    for (int i = 0; i < 2; ++i) {
      const char* side = i == 0 ? "left" : "right";
      if (!r.has(side)) r.fail(side, "missing: give the camera's \"device\" or \"bus_info\"");
      read_v4l2_camera(r.object(side), o.cameras[static_cast<size_t>(i)]);
    }
  } else {
    for (const char* side : {"left", "right"})
      if (r.has(side))
        r.fail(side, "with \"split\": \"side_by_side\" one device holds both views: give \"camera\" instead");
    if (!r.has("camera")) r.fail("camera", "missing: the side-by-side device's \"device\" or \"bus_info\"");
    read_v4l2_camera(r.object("camera"), o.cameras[0]);
  }
  o.pixel_format = r.optional_choice("pixel_format", o.pixel_format, drivers::v4l2_pixel_formats());
  o.width = r.optional_in<int>("width", o.width, 0, 65535);
  o.height = r.optional_in<int>("height", o.height, 0, 65535);
  if ((o.width == 0) != (o.height == 0))
    r.fail(o.width == 0 ? "width" : "height", "give both width and height, or neither (the calibration's size)");
  if (o.split == drivers::V4l2Split::SideBySide && o.width % 2 != 0)
    r.fail("width", "must be even side by side (two views), got " + std::to_string(o.width));
  o.frame_rate = r.optional_in<double>("frame_rate", o.frame_rate, 0.0, 1000.0);
  o.buffers = r.optional_in<int>("buffers", o.buffers, 2, 32);
  o.stall_timeout_ms = r.optional_in<int>("stall_timeout_ms", o.stall_timeout_ms, 100, 600'000);
  if (o.frame_rate > 0 && o.stall_timeout_ms < 2 * 1000.0 / o.frame_rate)
    r.fail("stall_timeout_ms", "must be at least two frame periods (" + std::to_string(2 * 1000.0 / o.frame_rate) +
                                   " ms at frame_rate " + std::to_string(o.frame_rate) + " Hz), got " +
                                   std::to_string(o.stall_timeout_ms));
  o.reconnect_initial_ms = r.optional_in<int>("reconnect_initial_ms", o.reconnect_initial_ms, 1, 60'000);
  o.reconnect_max_ms = r.optional_in<int>("reconnect_max_ms", o.reconnect_max_ms, o.reconnect_initial_ms, 600'000);
  r.finish();
}

void read_libcamera(ObjectReader r, drivers::LibcameraRigOptions& o) {
  for (int i = 0; i < 2; ++i) {
    const char* side = i == 0 ? "left" : "right";
    if (!r.has(side)) r.fail(side, "missing: give the camera's libcamera \"id\" (`stipple cameras` lists them)");
    ObjectReader cam = r.object(side);
    const std::string id = cam.required<std::string>("id");
    if (id.empty()) cam.fail("id", "must name a libcamera camera, got \"\"");
    o.cameras[static_cast<size_t>(i)].id = id;
    cam.finish();
  }
  if (o.cameras[0].id == o.cameras[1].id) r.fail("right", "is the same camera as left (\"" + o.cameras[0].id + "\")");
  o.role = r.optional_choice("role", "raw", {"raw", "viewfinder"}) == "viewfinder" ? drivers::lc::StreamRole::Viewfinder
                                                                                   : drivers::lc::StreamRole::Raw;
  std::vector<std::string> formats = {"auto"};
  for (const auto& f : drivers::libcamera_pixel_formats()) formats.push_back(f);
  o.pixel_format = r.optional_choice("pixel_format", o.pixel_format, formats);
  o.frame_rate = r.optional_in<double>("frame_rate", o.frame_rate, 0.0, 1000.0);
  o.buffers = r.optional_in<int>("buffers", o.buffers, 1, 32);
  o.queue_frames = r.optional_in<int>("queue_frames", o.queue_frames, 1, 64);
  o.stall_timeout_ms = r.optional_in<int>("stall_timeout_ms", o.stall_timeout_ms, 100, 600'000);
  if (o.frame_rate > 0 && o.stall_timeout_ms < 2 * 1000.0 / o.frame_rate)
    r.fail("stall_timeout_ms", "must be at least two frame periods (" + std::to_string(2 * 1000.0 / o.frame_rate) +
                                   " ms at frame_rate " + std::to_string(o.frame_rate) + " Hz), got " +
                                   std::to_string(o.stall_timeout_ms));
  o.reconnect_initial_ms = r.optional_in<int>("reconnect_initial_ms", o.reconnect_initial_ms, 1, 60'000);
  o.reconnect_max_ms = r.optional_in<int>("reconnect_max_ms", o.reconnect_max_ms, o.reconnect_initial_ms, 600'000);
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
  if (c.rig_options.driver == "aravis") {
    if (!r.has("cameras")) r.fail("cameras", "missing: driver \"aravis\" needs {\"left\": {...}, \"right\": {...}}");
    ObjectReader cams = r.object("cameras");
    for (int i = 0; i < 2; ++i) {
      const char* side = i == 0 ? "left" : "right";
      if (!cams.has(side)) cams.fail(side, "missing: give the camera's \"id\" or \"serial\"");
      read_aravis_camera(cams.object(side), c.rig_options.aravis.cameras[static_cast<size_t>(i)]);
    }
    cams.finish();
    if (r.has("aravis")) read_aravis(r.object("aravis"), c.rig_options.aravis);
    if (!r.has("calibration")) r.fail("calibration", "missing: driver \"aravis\" needs the rig's calibration file");
  } else {
    for (const char* key : {"cameras", "aravis"})
      if (r.has(key)) r.fail(key, "only valid with \"driver\": \"aravis\"");
  }
  // Live drivers with their own section: the section and the calibration are required.
  for (const char* live : {"v4l2", "libcamera"}) {
    if (c.rig_options.driver != live) {
      if (r.has(live)) r.fail(live, std::string("only valid with \"driver\": \"") + live + "\"");
      continue;
    }
    if (!r.has(live))
      r.fail(live, std::string("missing: driver \"") + live + "\" needs {\"left\": {...}, \"right\": {...}, ...}");
    if (c.rig_options.driver == "v4l2") read_v4l2(r.object(live), c.rig_options.v4l2);
    if (c.rig_options.driver == "libcamera") read_libcamera(r.object(live), c.rig_options.libcamera);
    if (!r.has("calibration"))
      r.fail("calibration", std::string("missing: driver \"") + live + "\" needs the rig's calibration file");
  }
  if (r.has("calibration")) c.rig_options.calibration = resolve(base_dir, r.required<std::string>("calibration"));
  if (r.has("sync"))
    c.rig_options.sync =
        read_sync(r.object("sync"), c.rig_options.driver == "aravis" ? c.rig_options.aravis.frame_rate : 0.0);
  if (r.has("match")) read_match(r.object("match"), c.pipeline.match);
  if (r.has("geometry")) read_geometry(r.object("geometry"), c.pipeline);
  if (r.has("classify")) read_classify(r.object("classify"), c.pipeline);
  if (r.has("sampler")) read_sampler(r.object("sampler"), c.pipeline.sampler);
  if (r.has("publish")) read_publish(r.object("publish"), c.publish, base_dir);
  if (r.has("control")) read_control(r.object("control"), c.control, base_dir);
  if (r.has("status")) read_status(r.object("status"), c.status);
  if (r.has("runner")) read_runner(r.object("runner"), c);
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

pipeline::SamplerOptions read_sampler_keys(const nlohmann::json& object, const std::string& source,
                                           pipeline::SamplerOptions current) {
  read_sampler(ObjectReader(object, source), current);
  return current;
}

Config replay_config(const fs::path& path) {
  Config c;
  c.rig_options.driver = "replay";
  c.rig_options.replay.path = path;
  return c;
}

}  // namespace stipple::config
