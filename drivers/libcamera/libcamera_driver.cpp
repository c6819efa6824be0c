#include "drivers/libcamera/libcamera_driver.hpp"

#include <spdlog/spdlog.h>

#include <algorithm>
#include <atomic>
#include <chrono>
#include <cmath>
#include <condition_variable>
#include <cstring>
#include <deque>
#include <mutex>
#include <optional>
#include <stdexcept>
#include <thread>

#include "common/types/error.hpp"
#include "drivers/capture_thread.hpp"
#include "drivers/pixel_layout.hpp"

namespace stipple::drivers {
namespace {

constexpr int64_t kMs = 1'000'000;

struct Format {
  const char* name;  // libcamera's (formats.yaml)
  PixelLayout layout;
  int bits;
  const char* tile;  // colour mosaics: top-left 2x2 tile
};

// In "auto"'s order of preference: a monochrome sensor's own data first.
const Format kFormats[] = {
    {"R8", PixelLayout::Gray8, 8, nullptr},
    {"R10", PixelLayout::Gray16, 10, nullptr},
    {"R12", PixelLayout::Gray16, 12, nullptr},
    {"R10_CSI2P", PixelLayout::Packed10, 10, nullptr},
    {"YUYV", PixelLayout::Yuyv, 8, nullptr},
    {"UYVY", PixelLayout::Uyvy, 8, nullptr},
    {"NV12", PixelLayout::PlanarY, 8, nullptr},
    {"NV21", PixelLayout::PlanarY, 8, nullptr},
    {"YUV420", PixelLayout::PlanarY, 8, nullptr},
    {"SRGGB8", PixelLayout::Gray8, 8, "RGGB"},
    {"SGRBG8", PixelLayout::Gray8, 8, "GRBG"},
    {"SGBRG8", PixelLayout::Gray8, 8, "GBRG"},
    {"SBGGR8", PixelLayout::Gray8, 8, "BGGR"},
    {"SRGGB10", PixelLayout::Gray16, 10, "RGGB"},
    {"SGRBG10", PixelLayout::Gray16, 10, "GRBG"},
    {"SGBRG10", PixelLayout::Gray16, 10, "GBRG"},
    {"SBGGR10", PixelLayout::Gray16, 10, "BGGR"},
    {"SRGGB12", PixelLayout::Gray16, 12, "RGGB"},
    {"SGRBG12", PixelLayout::Gray16, 12, "GRBG"},
    {"SGBRG12", PixelLayout::Gray16, 12, "GBRG"},
    {"SBGGR12", PixelLayout::Gray16, 12, "BGGR"},
    {"SRGGB16", PixelLayout::Gray16, 16, "RGGB"},
    {"SGRBG16", PixelLayout::Gray16, 16, "GRBG"},
    {"SGBRG16", PixelLayout::Gray16, 16, "GBRG"},
    {"SBGGR16", PixelLayout::Gray16, 16, "BGGR"},
    {"SRGGB10_CSI2P", PixelLayout::Packed10, 10, "RGGB"},
    {"SGRBG10_CSI2P", PixelLayout::Packed10, 10, "GRBG"},
    {"SGBRG10_CSI2P", PixelLayout::Packed10, 10, "GBRG"},
    {"SBGGR10_CSI2P", PixelLayout::Packed10, 10, "BGGR"},
    {"SRGGB12_CSI2P", PixelLayout::Packed12, 12, "RGGB"},
    {"SGRBG12_CSI2P", PixelLayout::Packed12, 12, "GRBG"},
    {"SGBRG12_CSI2P", PixelLayout::Packed12, 12, "GBRG"},
    {"SBGGR12_CSI2P", PixelLayout::Packed12, 12, "BGGR"},
};

std::optional<PixelLayoutInfo> layout_of(const std::string& name) {
  for (const auto& f : kFormats)
    if (name == f.name) return PixelLayoutInfo{f.layout, f.bits, f.tile ? bayer_to_gray(f.tile) : -1};
  return std::nullopt;
}

std::string join(const std::vector<std::string>& v) {
  std::string s;
  for (const auto& x : v) s += (s.empty() ? "" : ", ") + x;
  return s.empty() ? "none" : s;
}

std::string size_text(int w, int h) {
  return std::to_string(w) + "x" + std::to_string(h);
}

std::string config_text(const lc::StreamConfig& c) {
  return c.pixel_format + " " + size_text(c.width, c.height) + ", " + std::to_string(c.buffer_count) + " buffers";
}

const char* role_name(lc::StreamRole r) {
  return r == lc::StreamRole::Raw ? "raw" : "viewfinder";
}

}  // namespace

const std::vector<std::string>& libcamera_pixel_formats() {
  static const std::vector<std::string> names = [] {
    std::vector<std::string> v;
    for (const auto& f : kFormats) v.emplace_back(f.name);
    return v;
  }();
  return names;
}

SyncOptions default_libcamera_sync(const LibcameraRigOptions& options) {
  SyncOptions s;
  s.by = PairBy::Timestamp;
  const double rate = options.frame_rate > 0 ? options.frame_rate : 30.0;
  s.tolerance_ns = static_cast<int64_t>(0.5e9 / rate);
  return s;
}

struct LibcameraCamera::Impl {
  Impl(const LibcameraCameraOptions& c, const LibcameraRigOptions& r, Side s, cv::Size size,
       std::shared_ptr<lc::Manager> m)
      : cam(c), rig(r), side(s), image_size(size), manager(std::move(m)) {
    name = std::string("libcamera:") + (side == Side::Left ? "left" : "right") + ":" + cam.id;
  }

  // --- constructing thread, then the capture thread ---
  std::unique_ptr<lc::Camera> open();
  void configure(lc::Camera& c);
  void teardown();

  // --- capture thread ---
  void run(const FrameSink& sink);
  void start_camera();
  std::string pump(const FrameSink& sink);

  // --- libcamera's thread ---
  void on_completed(const lc::CompletedRequest& r);
  void failure(const std::string& why);

  LibcameraCameraOptions cam;
  LibcameraRigOptions rig;
  Side side;
  cv::Size image_size;
  std::shared_ptr<lc::Manager> manager;
  std::string name;

  // The open camera: constructing thread until start(), then the capture thread.
  std::unique_ptr<lc::Camera> conn;
  size_t requests = 0;
  bool started = false;
  lc::StreamConfig config;  // as validated
  PixelLayoutInfo layout;

  CaptureThread capture;

  // Between libcamera's thread and the capture thread.
  std::atomic<lc::Camera*> running{nullptr};  // the camera requests are requeued to; null: do not
  std::atomic<bool> lost{false};              // disconnected
  std::atomic<int> requeue_error{0};          // negative errno of a failed queueRequest
  std::atomic<int64_t> last_completion_ns{0};
  std::mutex queue_mutex;  // guards queue; held only to move a frame in or out
  std::condition_variable queue_cv;
  std::deque<Frame> queue;

  mutable std::mutex counters_mutex;
  DriverCounters counters;

  // libcamera's thread while the camera runs, the capture thread in between.
  bool have_seq = false;
  uint32_t last_seq = 0;
  uint64_t seq_ext = 0, id_offset = 0, last_id = 0;
  bool logged_timestamps = false;
  uint64_t warned_failures = 0;
};

std::unique_ptr<lc::Camera> LibcameraCamera::Impl::open() {
  auto c = manager->camera(cam.id);
  if (!c) {
    std::vector<std::string> ids;
    for (const auto& i : manager->cameras()) ids.push_back("\"" + i.id + "\"");
    throw std::runtime_error("libcamera has no camera \"" + cam.id + "\" (it sees: " + join(ids) + ")");
  }
  c->acquire();
  try {
    configure(*c);
  } catch (...) {
    c->release();
    throw;
  }
  return c;
}

void LibcameraCamera::Impl::configure(lc::Camera& c) {
  const lc::StreamConfig generated = c.generate_configuration(rig.role);
  const std::vector<std::string> offered = c.formats();
  std::string format = rig.pixel_format;
  if (format == "auto") {
    format.clear();
    for (const auto& f : libcamera_pixel_formats())
      if (std::find(offered.begin(), offered.end(), f) != offered.end()) {
        format = f;
        break;
      }
    if (format.empty())
      throw InputError(name, std::string("the ") + role_name(rig.role) + " stream offers " + join(offered) +
                                 ", none of which stipple converts (" + join(libcamera_pixel_formats()) + ")");
  }
  lc::StreamConfig asked = generated;
  asked.pixel_format = format;
  asked.width = image_size.width;
  asked.height = image_size.height;
  asked.buffer_count = static_cast<unsigned>(rig.buffers);
  lc::StreamConfig got = asked;
  switch (c.validate(got)) {
    case lc::ConfigStatus::Valid:
      spdlog::info("{}: configuration valid: {} ({} stream), stride {}", name, config_text(got), role_name(rig.role),
                   got.stride);
      break;
    case lc::ConfigStatus::Adjusted:
      // Every field libcamera changed, so the log says what will really happen.
      if (got.pixel_format != asked.pixel_format)
        spdlog::warn("{}: libcamera adjusted the pixel format {} to {}", name, asked.pixel_format, got.pixel_format);
      if (got.width != asked.width || got.height != asked.height)
        spdlog::warn("{}: libcamera adjusted the size {} to {}", name, size_text(asked.width, asked.height),
                     size_text(got.width, got.height));
      if (got.buffer_count != asked.buffer_count)
        spdlog::warn("{}: libcamera adjusted the buffer count {} to {}", name, asked.buffer_count, got.buffer_count);
      spdlog::warn("{}: configuration adjusted: {}, stride {}", name, config_text(got), got.stride);
      break;
    case lc::ConfigStatus::Invalid:
      throw InputError(name, "libcamera rejects the configuration " + config_text(asked) + " (" + role_name(rig.role) +
                                 " stream; it offers " + join(offered) + ")");
  }
  const auto l = layout_of(got.pixel_format);
  if (!l)
    throw InputError(
        name, "pixel format " + got.pixel_format +
                  (got.pixel_format != asked.pixel_format ? " (libcamera's adjustment of " + asked.pixel_format + ")"
                                                          : std::string()) +
                  " is not one stipple converts (" + join(libcamera_pixel_formats()) + ")");
  if (got.width != image_size.width || got.height != image_size.height)
    throw InputError(name, "libcamera gives " + size_text(got.width, got.height) + " frames, the calibration is for " +
                               size_text(image_size.width, image_size.height) +
                               " (use a calibration made at a size the camera offers)");
  if (got.buffer_count < 1) throw std::runtime_error("libcamera configured no buffers");
  c.configure();
  requests = c.allocate_requests();
  if (requests == 0) throw std::runtime_error("no frame buffers allocated");
  c.set_handlers([this](const lc::CompletedRequest& r) { on_completed(r); },
                 [this] {
                   lost = true;
                   std::lock_guard lock(queue_mutex);
                   queue_cv.notify_all();
                 });
  config = got;
  layout = *l;
}

void LibcameraCamera::Impl::teardown() {
  running = nullptr;  // no requeue from here on
  if (conn) {
    // stop() returns once every request is back (cancelled) and no handler call runs.
    if (started) conn->stop();
    conn->release();
    conn.reset();
  }
  started = false;
  {
    std::lock_guard lock(queue_mutex);
    queue.clear();
  }
  lost = false;
  requeue_error = 0;
}

void LibcameraCamera::Impl::start_camera() {
  have_seq = false;
  logged_timestamps = false;
  lc::StartControls controls;
  if (rig.frame_rate > 0) controls.frame_duration_us = std::llround(1e6 / rig.frame_rate);
  running = conn.get();
  conn->start(controls);
  started = true;
  for (size_t i = 0; i < requests; ++i) {
    const int e = conn->queue_request(i);
    if (e < 0) throw std::runtime_error("queueRequest: " + std::string(std::strerror(-e)));
  }
}

void LibcameraCamera::Impl::failure(const std::string& why) {
  uint64_t n;
  {
    std::lock_guard lock(counters_mutex);
    n = ++counters.failures;
  }
  if (warned_failures++ < 5 || n % 100 == 0) spdlog::warn("{}: frame dropped ({}), {} so far", name, why, n);
}

void LibcameraCamera::Impl::on_completed(const lc::CompletedRequest& r) {
  // A cancelled request comes back while the camera stops: nothing to copy or requeue.
  if (r.cancelled) return;
  lc::Camera* camera = running.load();
  if (!camera) return;
  const int64_t host = now_ns();
  last_completion_ns = host;
  auto requeue = [&] {
    const int e = camera->queue_request(r.cookie);
    if (e < 0 && running.load()) {
      requeue_error = e;
      std::lock_guard lock(queue_mutex);
      queue_cv.notify_all();
    }
  };

  if (!have_seq) {
    have_seq = true;
    seq_ext = 0;
    id_offset = last_id + 1;
  } else {
    const uint32_t step = r.sequence - last_seq;  // modulo 2^32
    if (step == 0 || step > 0x80000000u) {
      failure("sequence " + std::to_string(r.sequence) + " after " + std::to_string(last_seq) +
              ": repeated or out of order");
      return requeue();
    }
    if (step > 1) {
      std::lock_guard lock(counters_mutex);
      counters.sequence_gaps += step - 1;
    }
    seq_ext += step;
  }
  last_seq = r.sequence;
  last_id = seq_ext + id_offset;

  if (r.frame_error) {
    failure("frame error, sequence " + std::to_string(r.sequence));
    return requeue();
  }
  Frame f;
  try {
    f.image = to_gray(r.data, r.bytes_used, config.width, config.height, config.stride, layout);
  } catch (const std::exception& e) {
    failure(e.what());
    return requeue();
  }
  f.bit_depth = layout.bits;
  f.frame_id = last_id;
  f.clock = Clock::HostMonotonic;
  f.host_arrival_ns = host;
  f.side = side;
  const char* source;
  if (r.sensor_timestamp_ns && *r.sensor_timestamp_ns > 0) {
    f.timestamp_ns = *r.sensor_timestamp_ns;
    source = "controls::SensorTimestamp";
  } else if (r.buffer_timestamp_ns > 0) {
    f.timestamp_ns = static_cast<int64_t>(r.buffer_timestamp_ns);
    source = "the buffer's time stamp (no SensorTimestamp)";
  } else {
    f.timestamp_ns = host;
    source = "CLOCK_MONOTONIC at completion (no SensorTimestamp, no buffer time stamp)";
  }
  if (!logged_timestamps) {
    logged_timestamps = true;
    spdlog::info("{}: time stamps from {}", name, source);
  }
  bool dropped = false;
  {
    // Never waits for the consumer: a full queue loses its oldest frame.
    std::lock_guard lock(queue_mutex);
    if (queue.size() >= static_cast<size_t>(rig.queue_frames)) {
      queue.pop_front();
      dropped = true;
    }
    queue.push_back(std::move(f));
  }
  queue_cv.notify_one();
  if (dropped) {
    std::lock_guard lock(counters_mutex);
    ++counters.underruns;
  }
  requeue();
}

void LibcameraCamera::Impl::run(const FrameSink& sink) {
  run_with_reconnects(capture, name, rig.reconnect_initial_ms, rig.reconnect_max_ms,
                      {.connected = [&] { return conn != nullptr; },
                       .open = [&] { conn = open(); },
                       .start = [&] { start_camera(); },
                       .pump = [&] { return pump(sink); },
                       .drop = [&] { teardown(); },
                       .count_reconnect =
                           [&] {
                             std::lock_guard lock(counters_mutex);
                             ++counters.reconnects;
                           }});
  teardown();
}

std::string LibcameraCamera::Impl::pump(const FrameSink& sink) {
  const int64_t stall_ns = rig.stall_timeout_ms * kMs;
  last_completion_ns = now_ns();
  while (!capture.stopping()) {
    std::deque<Frame> batch;
    {
      std::unique_lock lock(queue_mutex);
      queue_cv.wait_for(lock, std::chrono::milliseconds(100),
                        [&] { return !queue.empty() || capture.stopping() || lost || requeue_error != 0; });
      batch.swap(queue);
    }
    for (auto& f : batch) {
      {
        std::lock_guard lock(counters_mutex);
        ++counters.delivered;
      }
      sink(std::move(f));
    }
    if (lost) return "camera disconnected";
    if (const int e = requeue_error; e != 0) return "queueRequest: " + std::string(std::strerror(-e));
    const int64_t idle = now_ns() - last_completion_ns.load();
    if (idle > stall_ns) return "no frame for " + std::to_string(idle / kMs) + " ms";
  }
  return "";
}

LibcameraCamera::LibcameraCamera(const LibcameraCameraOptions& camera, const LibcameraRigOptions& rig, Side side,
                                 cv::Size image_size, std::shared_ptr<lc::Manager> manager)
    : impl_(std::make_unique<Impl>(camera, rig, side, image_size, std::move(manager))) {
  const std::string& name = impl_->name;
  if (camera.id.empty()) throw InputError(name, "\"id\" must name a libcamera camera");
  if (rig.pixel_format != "auto" && !layout_of(rig.pixel_format))
    throw InputError(name, "unsupported pixel format \"" + rig.pixel_format + "\" (supported: auto, " +
                               join(libcamera_pixel_formats()) + ")");
  if (rig.buffers < 1) throw InputError(name, "needs at least one buffer");
  if (rig.queue_frames < 1) throw InputError(name, "queue_frames must be at least 1");
  if (!(rig.frame_rate >= 0)) throw InputError(name, "frame rate must not be negative");
  if (!impl_->manager) throw InputError(name, "no libcamera in this build");
  try {
    impl_->conn = impl_->open();
  } catch (const InputError&) {
    throw;
  } catch (const std::exception& e) {
    // A camera absent at start-up is retried, not a failed start (DESIGN.md).
    spdlog::warn("{}: {}; will keep trying once started", name, e.what());
  }
}

LibcameraCamera::~LibcameraCamera() {
  stop();
  impl_->teardown();  // opened but never started
}

std::string LibcameraCamera::describe() const {
  return impl_->name;
}

void LibcameraCamera::start(FrameSink sink) {
  impl_->capture.start([this, sink = std::move(sink)] { impl_->run(sink); });
}

void LibcameraCamera::stop() {
  impl_->capture.stop([this] {  // the loop may wait for frames, too
    std::lock_guard lock(impl_->queue_mutex);
    impl_->queue_cv.notify_all();
  });
}

DriverState LibcameraCamera::state() const {
  return impl_->capture.state;
}

DriverCounters LibcameraCamera::counters() const {
  std::lock_guard lock(impl_->counters_mutex);
  return impl_->counters;
}

std::vector<std::unique_ptr<CameraDriver>> make_libcamera_cameras(const LibcameraRigOptions& options,
                                                                  cv::Size image_size,
                                                                  std::shared_ptr<lc::Manager> manager) {
  std::vector<std::unique_ptr<CameraDriver>> cams;
  cams.push_back(std::make_unique<LibcameraCamera>(options.cameras[0], options, Side::Left, image_size, manager));
  cams.push_back(std::make_unique<LibcameraCamera>(options.cameras[1], options, Side::Right, image_size, manager));
  return cams;
}

}  // namespace stipple::drivers
