#include "drivers/aravis/aravis_driver.hpp"

#include <arpa/inet.h>
#include <arv.h>
#include <netinet/in.h>
#include <spdlog/spdlog.h>
#include <sys/socket.h>

#include <algorithm>
#include <atomic>
#include <chrono>
#include <cmath>
#include <condition_variable>
#include <deque>
#include <filesystem>
#include <fstream>
#include <future>
#include <mutex>
#include <stdexcept>
#include <thread>

#include "common/types/error.hpp"
#include "drivers/aravis/aravis_frames.hpp"
#include "drivers/capture_thread.hpp"

namespace stipple::drivers {
namespace {

using aravis::BlockIdUnwrapper;
constexpr int64_t kMs = 1'000'000;

// arv_update_device_list and arv_open_device work on Aravis' process-wide interface
// list, which is not reentrant: every open goes through this lock.
std::mutex& device_list_mutex() {
  static std::mutex m;
  return m;
}

// A GError out-parameter that frees itself.
class GErr {
 public:
  GErr() = default;
  GErr(const GErr&) = delete;
  GErr& operator=(const GErr&) = delete;
  ~GErr() { clear(); }
  GError** out() {
    clear();
    return &e_;
  }
  explicit operator bool() const { return e_ != nullptr; }
  std::string message() const { return e_ ? e_->message : ""; }
  void clear() {
    if (e_) g_clear_error(&e_);
  }

 private:
  GError* e_ = nullptr;
};

int64_t read_rmem_max() {
  std::ifstream in("/proc/sys/net/core/rmem_max");
  int64_t v = 0;
  return (in >> v) ? v : 0;
}

// Aravis 0.8 applies "socket-buffer-size" in its stream thread when the first packet
// arrives, so the first frame lands in the kernel's default buffer (rmem_default,
// about 90 packets) and loses its tail when it is larger and the camera does not
// resend. Sizing the stream's UDP socket (found by its port) before acquisition
// starts avoids that; Aravis sets the same size again later. True when found.
bool presize_stream_socket(uint16_t port, int bytes) {
  std::error_code ec;
  for (const auto& entry : std::filesystem::directory_iterator("/proc/self/fd", ec)) {
    int fd = -1;
    try {
      fd = std::stoi(entry.path().filename().string());
    } catch (const std::exception&) {
      continue;
    }
    sockaddr_in addr{};
    socklen_t len = sizeof addr;
    int type = 0;
    socklen_t type_len = sizeof type;
    if (getsockname(fd, reinterpret_cast<sockaddr*>(&addr), &len) != 0 || addr.sin_family != AF_INET) continue;
    if (getsockopt(fd, SOL_SOCKET, SO_TYPE, &type, &type_len) != 0 || type != SOCK_DGRAM) continue;
    if (ntohs(addr.sin_port) != port) continue;
    return setsockopt(fd, SOL_SOCKET, SO_RCVBUF, &bytes, sizeof bytes) == 0;
  }
  return false;
}

const char* to_string(AravisAcquisition a) {
  switch (a) {
    case AravisAcquisition::FreeRunning: return "free running";
    case AravisAcquisition::SoftwareTrigger: return "software trigger";
    case AravisAcquisition::HardwareTrigger: return "hardware trigger";
  }
  return "?";
}

// Takes a list Aravis dup'ed (arv_camera_dup_available_*): `fill` gets the count.
template <class F>
std::vector<std::string> dup_strings(F&& fill) {
  guint n = 0;
  const char** list = fill(&n);
  std::vector<std::string> out;
  for (guint i = 0; list && i < n; ++i) out.emplace_back(list[i]);
  g_free(static_cast<gpointer>(list));
  return out;
}

std::string join(const std::vector<std::string>& v) {
  std::string s;
  for (const auto& x : v) s += (s.empty() ? "" : ", ") + x;
  return s;
}

const char* status_name(ArvBufferStatus s) {
  switch (s) {
    case ARV_BUFFER_STATUS_SUCCESS: return "success";
    case ARV_BUFFER_STATUS_CLEARED: return "cleared";
    case ARV_BUFFER_STATUS_TIMEOUT: return "timeout: incomplete after the frame retention";
    case ARV_BUFFER_STATUS_MISSING_PACKETS: return "missing packets";
    case ARV_BUFFER_STATUS_WRONG_PACKET_ID: return "wrong packet id";
    case ARV_BUFFER_STATUS_SIZE_MISMATCH: return "size mismatch";
    case ARV_BUFFER_STATUS_FILLING: return "filling";
    case ARV_BUFFER_STATUS_ABORTED: return "aborted";
    default: return "failed";
  }
}

// One open camera: what the capture thread owns between an open and a release.
struct Connection {
  ArvCamera* camera = nullptr;
  ArvStream* stream = nullptr;
  gulong lost_handler = 0;
  std::shared_ptr<std::atomic<bool>> lost = std::make_shared<std::atomic<bool>>(false);
  bool acquiring = false;
  std::string device_id;
};

void on_control_lost(ArvDevice*, gpointer data) {
  // Aravis' heartbeat thread: only set the flag the capture thread polls.
  static_cast<std::shared_ptr<std::atomic<bool>>*>(data)->get()->store(true);
}

void delete_lost_flag(gpointer data, GClosure*) {
  delete static_cast<std::shared_ptr<std::atomic<bool>>*>(data);
}

// Releases a connection on a thread of its own: for a camera that vanished, the
// stream and device finalizers wait for GVCP timeouts (2.5 s each). The future is
// ready once the objects are gone.
std::shared_future<void> release_in_background(std::unique_ptr<Connection> c, bool stop_acquisition) {
  if (c->lost_handler && c->camera) g_signal_handler_disconnect(arv_camera_get_device(c->camera), c->lost_handler);
  c->lost_handler = 0;
  auto done = std::make_shared<std::promise<void>>();
  std::shared_future<void> f = done->get_future().share();
  std::thread([c = std::move(c), stop_acquisition, done]() mutable {
    // From here on only this thread touches these objects.
    if (stop_acquisition && c->acquiring && c->camera) arv_camera_stop_acquisition(c->camera, nullptr);
    if (c->stream) g_object_unref(c->stream);
    if (c->camera) g_object_unref(c->camera);
    done->set_value();
  }).detach();
  return f;
}

}  // namespace

SyncOptions default_aravis_sync(const AravisRigOptions& options) {
  SyncOptions s;
  if (options.acquisition == AravisAcquisition::FreeRunning) {
    s.by = PairBy::Timestamp;
    s.tolerance_ns = static_cast<int64_t>(0.5e9 / options.frame_rate);
  } else {
    s.by = PairBy::FrameId;
    s.right_id_offset = 0;
  }
  return s;
}

// Rig-wide state shared by the two cameras.
struct AravisCamera::Shared {
  // Software trigger schedule: trigger k is due at epoch + k * period (CLOCK_MONOTONIC).
  std::atomic<int64_t> epoch_ns{0};
  // Hardware trigger: the latest frame of either camera, to anchor a (re)connected
  // camera's ids on.
  std::mutex ref_mutex;
  bool ref_valid = false;
  int64_t ref_arrival_ns = 0;
  uint64_t ref_id = 0;
};

struct AravisCamera::Impl {
  Impl(const AravisCameraOptions& c, const AravisRigOptions& r, Side s, cv::Size size, std::shared_ptr<Shared> sh)
      : cam(c), rig(r), side(s), image_size(size), shared(std::move(sh)) {
    name =
        std::string("aravis:") + (side == Side::Left ? "left" : "right") + ":" + (cam.id.empty() ? cam.serial : cam.id);
    period_ns = static_cast<int64_t>(1e9 / rig.frame_rate);
  }

  // --- configuration (constructing thread, then capture thread) ---
  std::unique_ptr<Connection> open();
  void configure(Connection& c);
  void start_acquisition(Connection& c);

  // --- capture thread ---
  void run(const FrameSink& sink);
  std::string pump(Connection& c, const FrameSink& sink);
  void handle(Connection& c, ArvBuffer* buffer, const FrameSink& sink);
  std::optional<uint64_t> frame_id_for(uint64_t raw_id, int64_t arrival_ns);
  bool send_trigger(Connection& c);
  void sample_stream(Connection& c);
  void end_connection();  // folds the stream's statistics into the totals

  AravisCameraOptions cam;
  AravisRigOptions rig;
  Side side;
  cv::Size image_size;
  std::shared_ptr<Shared> shared;
  std::string name;
  int64_t period_ns = 0;

  std::unique_ptr<Connection> conn;  // constructing thread until start(), then the capture thread
  CaptureThread capture;
  std::shared_future<void> last_release;

  mutable std::mutex counters_mutex;                    // guards the three below
  DriverCounters counters;                              // ours: delivered, failures, sequence_gaps, reconnects
  std::map<std::string, uint64_t> info_done, info_now;  // Aravis stream statistics

  // Capture-thread state of the current connection.
  BlockIdUnwrapper unwrapper;
  bool anchored = false;
  int64_t id_offset = 0;  // frame id = unwrapped block id + offset
  bool have_last_id = false;
  uint64_t last_id = 0;
  std::deque<std::pair<uint64_t, int64_t>> sent;  // software triggers: (k, monotonic send time)
  int64_t next_k = -1;
  uint64_t warned_failures = 0;
  bool warned_latency = false;
};

std::unique_ptr<Connection> AravisCamera::Impl::open() {
  auto c = std::make_unique<Connection>();
  GErr err;
  {
    std::lock_guard lock(device_list_mutex());
    std::string id = cam.id;
    if (id.empty()) {
      arv_update_device_list();
      for (unsigned i = 0; i < arv_get_n_devices(); ++i) {
        const char* serial = arv_get_device_serial_nbr(i);
        if (serial && cam.serial == serial) id = arv_get_device_id(i);
      }
      if (id.empty()) throw std::runtime_error("no camera with serial number \"" + cam.serial + "\" found");
    }
    c->camera = arv_camera_new(id.c_str(), err.out());
    c->device_id = id;
  }
  if (!c->camera) throw std::runtime_error("cannot open \"" + c->device_id + "\": " + err.message());
  try {
    configure(*c);
  } catch (...) {
    // The camera answered up to here: releasing it is quick, and done before the
    // error can end the process.
    if (c->lost_handler) g_signal_handler_disconnect(arv_camera_get_device(c->camera), c->lost_handler);
    if (c->stream) g_object_unref(c->stream);
    g_object_unref(c->camera);
    throw;
  }
  return c;
}

void AravisCamera::Impl::configure(Connection& c) {
  ArvCamera* camera = c.camera;
  GErr err;
  auto fail = [&](const std::string& what) {
    throw InputError(name, what + (err ? ": " + err.message() : std::string()));
  };
  {
    const char* vendor = arv_camera_get_vendor_name(camera, nullptr);
    const char* model = arv_camera_get_model_name(camera, nullptr);
    const char* serial = arv_camera_get_device_serial_number(camera, nullptr);
    spdlog::info("{}: opened {} {} serial {} ({})", name, vendor ? vendor : "?", model ? model : "?",
                 serial ? serial : "?", arv_camera_is_gv_device(camera) ? "GigE Vision" : "USB3 Vision");
  }
  auto* flag = new std::shared_ptr<std::atomic<bool>>(c.lost);
  c.lost_handler = g_signal_connect_data(arv_camera_get_device(camera), "control-lost", G_CALLBACK(on_control_lost),
                                         flag, delete_lost_flag, GConnectFlags{});

  const bool gv = arv_camera_is_gv_device(camera);
  if (gv) {
    // Packet sockets need CAP_NET_RAW and lose frames on loopback (NOTES.md): off by default.
    arv_camera_gv_set_stream_options(
        camera, rig.packet_socket ? ARV_GV_STREAM_OPTION_NONE : ARV_GV_STREAM_OPTION_PACKET_SOCKET_DISABLED);
    if (rig.packet_size == 0) {
      const guint ps = arv_camera_gv_auto_packet_size(camera, err.out());
      if (err) fail("packet size negotiation failed");
      spdlog::info("{}: negotiated packet size {} bytes", name, ps);
    } else {
      arv_camera_gv_set_packet_size(camera, rig.packet_size, err.out());
      if (err) fail("cannot set packet size " + std::to_string(rig.packet_size));
      const guint ps = arv_camera_gv_get_packet_size(camera, nullptr);
      if (static_cast<int>(ps) != rig.packet_size)
        spdlog::warn("{}: packet size {} adjusted by the camera to {}", name, rig.packet_size, ps);
    }
    if (rig.packet_delay_ns > 0) {
      arv_camera_gv_set_packet_delay(camera, rig.packet_delay_ns, err.out());
      if (err) fail("cannot set packet delay " + std::to_string(rig.packet_delay_ns) + " ns");
      const gint64 pd = arv_camera_gv_get_packet_delay(camera, nullptr);
      if (pd != rig.packet_delay_ns)
        spdlog::warn("{}: packet delay {} ns adjusted by the camera to {} ns", name, rig.packet_delay_ns, pd);
    }
  }

  arv_camera_set_acquisition_mode(camera, ARV_ACQUISITION_MODE_CONTINUOUS, err.out());
  if (err) fail("cannot set continuous acquisition");

  // Pixel format: one of ours and one of the camera's.
  const auto formats =
      dup_strings([&](guint* n) { return arv_camera_dup_available_pixel_formats_as_strings(camera, n, nullptr); });
  if (std::find(formats.begin(), formats.end(), cam.pixel_format) == formats.end())
    fail("pixel format \"" + cam.pixel_format + "\" not offered by the camera (it has: " + join(formats) + ")");
  arv_camera_set_pixel_format_from_string(camera, cam.pixel_format.c_str(), err.out());
  if (err) fail("cannot set pixel format " + cam.pixel_format);
  const ArvPixelFormat pf = arv_camera_get_pixel_format(camera, err.out());
  if (err || aravis::pixel_format_name(pf) != cam.pixel_format)
    fail("pixel format reads back as " + aravis::pixel_format_name(pf) + ", not " + cam.pixel_format);

  if (cam.roi) {
    const AravisRoi& r = *cam.roi;
    arv_camera_set_region(camera, r.x, r.y, r.width, r.height, err.out());
    if (err) fail("cannot set region " + std::to_string(r.width) + "x" + std::to_string(r.height));
  }
  gint x = 0, y = 0, w = 0, h = 0;
  arv_camera_get_region(camera, &x, &y, &w, &h, err.out());
  if (err) fail("cannot read the region");
  if (cam.roi && (x != cam.roi->x || y != cam.roi->y || w != cam.roi->width || h != cam.roi->height))
    spdlog::warn("{}: region [{}, {}, {}, {}] adjusted by the camera to [{}, {}, {}, {}]", name, cam.roi->x, cam.roi->y,
                 cam.roi->width, cam.roi->height, x, y, w, h);
  if (w != image_size.width || h != image_size.height)
    fail("the camera delivers " + std::to_string(w) + "x" + std::to_string(h) + " images, the calibration is for " +
         std::to_string(image_size.width) + "x" + std::to_string(image_size.height) +
         " (set \"roi\" or use the matching calibration)");

  if (cam.exposure_us) {
    if (arv_camera_is_feature_available(camera, "ExposureAuto", nullptr))
      arv_camera_set_exposure_time_auto(camera, ARV_AUTO_OFF, nullptr);
    arv_camera_set_exposure_time(camera, *cam.exposure_us, err.out());
    if (err) fail("cannot set exposure time " + std::to_string(*cam.exposure_us) + " us");
    const double e = arv_camera_get_exposure_time(camera, nullptr);
    if (std::abs(e - *cam.exposure_us) > 1e-3 * *cam.exposure_us + 0.5)
      spdlog::warn("{}: exposure {} us adjusted by the camera to {} us", name, *cam.exposure_us, e);
  }
  if (cam.gain_db) {
    if (arv_camera_is_feature_available(camera, "GainAuto", nullptr))
      arv_camera_set_gain_auto(camera, ARV_AUTO_OFF, nullptr);
    arv_camera_set_gain(camera, *cam.gain_db, err.out());
    if (err) fail("cannot set gain " + std::to_string(*cam.gain_db) + " dB");
    const double g = arv_camera_get_gain(camera, nullptr);
    if (std::abs(g - *cam.gain_db) > 0.01)
      spdlog::warn("{}: gain {} dB adjusted by the camera to {}", name, *cam.gain_db, g);
  }

  switch (rig.acquisition) {
    case AravisAcquisition::FreeRunning:
      arv_camera_clear_triggers(camera, nullptr);
      if (!arv_camera_is_frame_rate_available(camera, nullptr)) {
        spdlog::warn("{}: no frame rate control; free running at the camera's own rate", name);
      } else {
        arv_camera_set_frame_rate(camera, rig.frame_rate, err.out());
        if (err) fail("cannot set frame rate " + std::to_string(rig.frame_rate) + " Hz");
        const double fr = arv_camera_get_frame_rate(camera, nullptr);
        if (std::abs(fr - rig.frame_rate) > 1e-3 * rig.frame_rate)
          spdlog::warn("{}: frame rate {} Hz adjusted by the camera to {} Hz", name, rig.frame_rate, fr);
      }
      break;
    case AravisAcquisition::SoftwareTrigger:
      arv_camera_set_trigger(camera, "Software", err.out());
      if (err) fail("cannot set software trigger");
      break;
    case AravisAcquisition::HardwareTrigger: {
      const auto sources =
          dup_strings([&](guint* n) { return arv_camera_dup_available_trigger_sources(camera, n, nullptr); });
      if (std::find(sources.begin(), sources.end(), rig.trigger_source) == sources.end())
        fail("trigger source \"" + rig.trigger_source + "\" not offered by the camera (it has: " + join(sources) + ")");
      arv_camera_set_trigger(camera, rig.trigger_source.c_str(), err.out());
      if (err) fail("cannot set trigger source " + rig.trigger_source);
      break;
    }
  }

  if (rig.timestamps == AravisTimestamps::Ptp) {
    const char* feature = arv_camera_is_feature_available(camera, "PtpEnable", nullptr)     ? "PtpEnable"
                          : arv_camera_is_feature_available(camera, "GevIEEE1588", nullptr) ? "GevIEEE1588"
                                                                                            : nullptr;
    if (!feature) {
      spdlog::warn("{}: no PTP feature (PtpEnable, GevIEEE1588): its time stamps are its own clock", name);
    } else {
      arv_camera_set_boolean(camera, feature, TRUE, err.out());
      if (err) fail(std::string("cannot enable ") + feature);
    }
  }

  const guint payload = arv_camera_get_payload(camera, err.out());
  if (err || payload == 0) fail("cannot read the payload size");
  c.stream = arv_camera_create_stream(camera, nullptr, nullptr, err.out());
  if (!c.stream) fail("cannot create the stream");
  if (gv && ARV_IS_GV_STREAM(c.stream)) {
    if (rig.socket_buffer_bytes > 0) {
      g_object_set(c.stream, "socket-buffer", ARV_GV_STREAM_SOCKET_BUFFER_FIXED, "socket-buffer-size",
                   rig.socket_buffer_bytes, nullptr);
      if (!presize_stream_socket(arv_gv_stream_get_port(ARV_GV_STREAM(c.stream)), rig.socket_buffer_bytes))
        spdlog::debug("{}: stream socket not found: its buffer is sized with the first frame", name);
      static std::atomic<bool> warned{false};
      const int64_t rmem_max = read_rmem_max();
      if (rmem_max > 0 && rig.socket_buffer_bytes > rmem_max && !warned.exchange(true))
        spdlog::warn(
            "{}: socket buffer {} bytes: the kernel caps it at net.core.rmem_max = {} (raise it: sysctl -w "
            "net.core.rmem_max={})",
            name, rig.socket_buffer_bytes, rmem_max, rig.socket_buffer_bytes);
    } else {
      g_object_set(c.stream, "socket-buffer", ARV_GV_STREAM_SOCKET_BUFFER_AUTO, nullptr);
    }
    g_object_set(c.stream, "packet-resend",
                 rig.packet_resend ? ARV_GV_STREAM_PACKET_RESEND_ALWAYS : ARV_GV_STREAM_PACKET_RESEND_NEVER,
                 "packet-timeout", static_cast<guint>(rig.packet_timeout_ms) * 1000u, "frame-retention",
                 static_cast<guint>(rig.frame_retention_ms) * 1000u, nullptr);
  }
  for (int i = 0; i < cam.buffers; ++i) arv_stream_push_buffer(c.stream, arv_buffer_new(payload, nullptr));
  spdlog::info("{}: {} {}x{}+{}+{}, {}, {} buffers of {} bytes", name, cam.pixel_format, w, h, x, y,
               to_string(rig.acquisition), cam.buffers, payload);
}

void AravisCamera::Impl::start_acquisition(Connection& c) {
  if (c.acquiring) return;
  GErr err;
  arv_camera_start_acquisition(c.camera, err.out());
  if (err) throw std::runtime_error("cannot start acquisition: " + err.message());
  c.acquiring = true;
}

void AravisCamera::Impl::run(const FrameSink& sink) {
  run_with_reconnects(capture, name, rig.reconnect_initial_ms, rig.reconnect_max_ms,
                      {.connected = [&] { return conn != nullptr; },
                       .open = [&] { conn = open(); },
                       .start = [&] { start_acquisition(*conn); },
                       .pump = [&] { return pump(*conn, sink); },
                       .drop =
                           [&] {
                             end_connection();
                             last_release = release_in_background(std::move(conn), false);
                           },
                       .count_reconnect =
                           [&] {
                             std::lock_guard lock(counters_mutex);
                             ++counters.reconnects;
                           }});
  if (conn) {
    end_connection();
    last_release = release_in_background(std::move(conn), true);
  }
}

std::string AravisCamera::Impl::pump(Connection& c, const FrameSink& sink) {
  const bool software = rig.acquisition == AravisAcquisition::SoftwareTrigger;
  const int64_t stall_ns = rig.stall_timeout_ms * kMs;
  int64_t last_activity = now_ns();
  int64_t last_sample = 0;
  next_k = -1;
  while (!capture.stopping()) {
    int64_t timeout_ns = 100 * kMs;
    if (software) {
      const int64_t epoch = shared->epoch_ns.load();
      if (next_k < 0) next_k = std::max<int64_t>(1, (now_ns() - epoch + period_ns - 1) / period_ns);
      if (now_ns() >= epoch + next_k * period_ns && !send_trigger(c)) return "trigger not acknowledged";
      timeout_ns = std::clamp<int64_t>(epoch + next_k * period_ns - now_ns(), kMs, 100 * kMs);
    }
    ArvBuffer* buffer = arv_stream_timeout_pop_buffer(c.stream, static_cast<guint64>(timeout_ns / 1000));
    const int64_t now = now_ns();
    if (buffer) {
      last_activity = now;
      handle(c, buffer, sink);
    }
    if (now - last_sample > 200 * kMs) {
      sample_stream(c);
      last_sample = now;
    }
    if (c.lost->load()) return "control channel lost";
    if (now - last_activity > stall_ns) {
      // Hardware triggers may pause: a camera that still answers is alive.
      if (rig.acquisition == AravisAcquisition::HardwareTrigger) {
        GErr err;
        arv_camera_get_payload(c.camera, err.out());
        if (!err) {
          spdlog::debug("{}: no hardware trigger for {} ms", name, (now - last_activity) / kMs);
          last_activity = now;
          continue;
        }
      }
      return "no frame for " + std::to_string((now - last_activity) / kMs) + " ms";
    }
  }
  sample_stream(c);
  return "";
}

bool AravisCamera::Impl::send_trigger(Connection& c) {
  const int64_t epoch = shared->epoch_ns.load();
  GErr err;
  const int64_t t = now_ns();
  arv_camera_software_trigger(c.camera, err.out());
  if (err) {
    // Aravis already retried the GVCP write: the camera does not answer.
    spdlog::warn("{}: software trigger {} failed: {}", name, next_k, err.message());
    return false;
  }
  sent.emplace_back(static_cast<uint64_t>(next_k), t);
  while (sent.size() > 64) sent.pop_front();
  // A late thread skips the triggers it missed rather than bursting them.
  next_k = std::max<int64_t>(next_k + 1, (now_ns() - epoch) / period_ns + 1);
  return true;
}

std::optional<uint64_t> AravisCamera::Impl::frame_id_for(uint64_t raw_id, int64_t arrival_ns) {
  if (rig.acquisition == AravisAcquisition::SoftwareTrigger) {
    // The frame's trigger: the latest one sent before its first packet arrived.
    auto it = std::find_if(sent.rbegin(), sent.rend(), [&](const auto& s) { return s.second <= arrival_ns; });
    if (it == sent.rend()) return std::nullopt;  // older than this connection's first trigger
    const uint64_t k = it->first;
    // Beyond one period the latest trigger may not be this frame's: say so once.
    if (arrival_ns - it->second > period_ns * 8 / 10 && !warned_latency) {
      warned_latency = true;
      spdlog::warn(
          "{}: frame arrived {} ms after its trigger, close to the {} ms frame period: lower frame_rate, or "
          "frames may be paired with the wrong trigger",
          name, (arrival_ns - it->second) / kMs, period_ns / kMs);
    }
    sent.erase(sent.begin(), it.base() - 1);
    return k;
  }
  const uint64_t ext = unwrapper.unwrap(raw_id);
  if (ext == 0) return std::nullopt;
  if (!anchored) {
    int64_t first = have_last_id ? static_cast<int64_t>(last_id) + 1 : 1;
    if (rig.acquisition == AravisAcquisition::HardwareTrigger) {
      // Both cameras see the same triggers: continue the other camera's numbering.
      std::lock_guard lock(shared->ref_mutex);
      if (shared->ref_valid) {
        const double periods =
            static_cast<double>(arrival_ns - shared->ref_arrival_ns) / static_cast<double>(period_ns);
        first = std::max<int64_t>(first, static_cast<int64_t>(shared->ref_id) + std::llround(periods));
      }
    } else if (!have_last_id) {
      first = static_cast<int64_t>(ext);
    }
    id_offset = first - static_cast<int64_t>(ext);
    anchored = true;
  }
  const int64_t id = static_cast<int64_t>(ext) + id_offset;
  if (id <= 0) return std::nullopt;
  if (rig.acquisition == AravisAcquisition::HardwareTrigger) {
    std::lock_guard lock(shared->ref_mutex);
    if (!shared->ref_valid || static_cast<uint64_t>(id) >= shared->ref_id) {
      shared->ref_valid = true;
      shared->ref_id = static_cast<uint64_t>(id);
      shared->ref_arrival_ns = arrival_ns;
    }
  }
  return static_cast<uint64_t>(id);
}

void AravisCamera::Impl::handle(Connection& c, ArvBuffer* buffer, const FrameSink& sink) {
  const ArvBufferStatus status = arv_buffer_get_status(buffer);
  auto drop = [&](const std::string& why) {
    arv_stream_push_buffer(c.stream, buffer);
    uint64_t failures;
    {
      std::lock_guard lock(counters_mutex);
      failures = ++counters.failures;
    }
    // Loss comes in bursts: log the first ones and then every hundredth.
    if (warned_failures < 5 || failures % 100 == 0)
      spdlog::warn("{}: frame dropped ({}), {} so far", name, why, failures);
    ++warned_failures;
  };
  if (status != ARV_BUFFER_STATUS_SUCCESS) return drop(status_name(status));
  const ArvBufferPayloadType type = arv_buffer_get_payload_type(buffer);
  if (type != ARV_BUFFER_PAYLOAD_TYPE_IMAGE && type != ARV_BUFFER_PAYLOAD_TYPE_EXTENDED_CHUNK_DATA)
    return drop("payload type " + std::to_string(type) + " is not an image");
  const int w = arv_buffer_get_image_width(buffer), h = arv_buffer_get_image_height(buffer);
  if (w != image_size.width || h != image_size.height)
    return drop("image " + std::to_string(w) + "x" + std::to_string(h) + " instead of the calibration's " +
                std::to_string(image_size.width) + "x" + std::to_string(image_size.height));
  Frame f;
  size_t size = 0;
  const void* data = arv_buffer_get_image_data(buffer, &size);
  gint x_padding = 0, y_padding = 0;
  arv_buffer_get_image_padding(buffer, &x_padding, &y_padding);
  const ArvPixelFormat format = arv_buffer_get_image_pixel_format(buffer);
  const size_t stride =
      static_cast<size_t>(w) * ARV_PIXEL_FORMAT_BIT_PER_PIXEL(format) / 8 + static_cast<size_t>(x_padding);
  try {
    f.image = aravis::to_gray(data, size, w, h, format, &f.bit_depth, stride);
  } catch (const std::exception& e) {
    return drop(e.what());
  }
  const uint64_t raw_id = arv_buffer_get_frame_id(buffer);
  const int64_t camera_ts = static_cast<int64_t>(arv_buffer_get_timestamp(buffer));
  const int64_t system_ts = static_cast<int64_t>(arv_buffer_get_system_timestamp(buffer));
  arv_stream_push_buffer(c.stream, buffer);  // back to the stream before the sink runs

  f.side = side;
  f.host_arrival_ns = aravis::realtime_to_monotonic_ns(system_ts);
  const std::optional<uint64_t> id = frame_id_for(raw_id, f.host_arrival_ns);
  if (!id) {
    spdlog::debug("{}: frame {} from before the first trigger of this connection: skipped", name, raw_id);
    return;
  }
  if (have_last_id && *id <= last_id) {
    std::lock_guard lock(counters_mutex);
    ++counters.failures;
    spdlog::warn("{}: frame id {} after {} (two frames for one trigger? frame period below the latency?): dropped",
                 name, *id, last_id);
    return;
  }
  f.frame_id = *id;
  switch (rig.timestamps) {
    case AravisTimestamps::Host:
      f.timestamp_ns = f.host_arrival_ns;
      f.clock = Clock::HostMonotonic;
      break;
    case AravisTimestamps::Camera:
      f.timestamp_ns = camera_ts;
      f.clock = Clock::Camera;
      break;
    case AravisTimestamps::Ptp:
      f.timestamp_ns = camera_ts;
      f.clock = Clock::Ptp;
      break;
  }
  {
    std::lock_guard lock(counters_mutex);
    if (have_last_id && *id > last_id + 1) counters.sequence_gaps += *id - last_id - 1;
    ++counters.delivered;
  }
  have_last_id = true;
  last_id = *id;
  sink(std::move(f));
}

void AravisCamera::Impl::sample_stream(Connection& c) {
  std::map<std::string, uint64_t> info;
  const guint n = arv_stream_get_n_infos(c.stream);
  for (guint i = 0; i < n; ++i)
    if (arv_stream_get_info_type(c.stream, i) == G_TYPE_UINT64)
      info[arv_stream_get_info_name(c.stream, i)] = arv_stream_get_info_uint64(c.stream, i);
  std::lock_guard lock(counters_mutex);
  info_now = std::move(info);
}

void AravisCamera::Impl::end_connection() {
  if (conn && conn->stream) sample_stream(*conn);
  {
    std::lock_guard lock(counters_mutex);
    for (const auto& [k, v] : info_now) info_done[k] += v;
    info_now.clear();
  }
  unwrapper.reset();
  anchored = false;
  sent.clear();
}

AravisCamera::AravisCamera(const AravisCameraOptions& camera, const AravisRigOptions& rig, Side side,
                           cv::Size image_size, std::shared_ptr<Shared> shared)
    : impl_(std::make_unique<Impl>(camera, rig, side, image_size, shared ? shared : std::make_shared<Shared>())) {
  if (camera.id.empty() == camera.serial.empty())
    throw InputError(impl_->name, "give exactly one of \"id\" and \"serial\"");
  if (!aravis::pixel_format_code(camera.pixel_format))
    throw InputError(impl_->name, "unsupported pixel format \"" + camera.pixel_format +
                                      "\" (supported: " + join(aravis::supported_pixel_formats()) + ")");
  if (!(rig.frame_rate > 0)) throw InputError(impl_->name, "frame rate must be positive");
  if (camera.buffers < 1) throw InputError(impl_->name, "needs at least one stream buffer");
  if (rig.acquisition == AravisAcquisition::FreeRunning && rig.timestamps == AravisTimestamps::Camera)
    spdlog::warn(
        "{}: free running with camera time stamps: two cameras' clocks are unrelated, pairing by time "
        "stamp needs host or ptp time stamps",
        impl_->name);
  try {
    impl_->conn = impl_->open();
  } catch (const InputError&) {
    throw;
  } catch (const std::exception& e) {
    // A camera absent at start-up is retried, not a failed start (DESIGN.md).
    spdlog::warn("{}: {}; will keep trying once started", impl_->name, e.what());
  }
}

AravisCamera::~AravisCamera() {
  stop();
  if (impl_->conn) {  // opened but never started (e.g. the other camera's options were bad)
    impl_->last_release = release_in_background(std::move(impl_->conn), false);
    impl_->last_release.wait_for(std::chrono::milliseconds(500));
  }
}

std::string AravisCamera::describe() const {
  return impl_->name;
}

void AravisCamera::start(FrameSink sink) {
  if (impl_->capture.running()) return;
  // The first camera to start fixes the rig's trigger schedule, a little ahead so
  // that both are streaming for the first trigger.
  int64_t none = 0;
  impl_->shared->epoch_ns.compare_exchange_strong(none, now_ns() + 100 * kMs);
  impl_->capture.start([this, sink = std::move(sink)] { impl_->run(sink); });
}

void AravisCamera::stop() {
  if (!impl_->capture.running()) return;
  impl_->capture.stop();
  // A live camera is released at once; a vanished one may take GVCP timeouts, which
  // must not hold up a SIGTERM.
  if (impl_->last_release.valid()) impl_->last_release.wait_for(std::chrono::milliseconds(500));
}

DriverState AravisCamera::state() const {
  return impl_->capture.state;
}

DriverCounters AravisCamera::counters() const {
  std::lock_guard lock(impl_->counters_mutex);
  DriverCounters c = impl_->counters;
  auto total = [&](const char* key) {
    uint64_t v = 0;
    if (auto it = impl_->info_done.find(key); it != impl_->info_done.end()) v += it->second;
    if (auto it = impl_->info_now.find(key); it != impl_->info_now.end()) v += it->second;
    return v;
  };
  c.underruns = total("n_underruns");
  c.missing_packets = total("n_missing_packets");
  c.resent_packets = total("n_resent_packets");
  c.timeouts = total("n_timeouts");
  return c;
}

std::map<std::string, uint64_t> AravisCamera::stream_info() const {
  std::lock_guard lock(impl_->counters_mutex);
  std::map<std::string, uint64_t> out = impl_->info_done;
  for (const auto& [k, v] : impl_->info_now) out[k] += v;
  return out;
}

std::vector<std::unique_ptr<CameraDriver>> make_aravis_cameras(const AravisRigOptions& options, cv::Size image_size) {
  auto shared = std::make_shared<AravisCamera::Shared>();
  std::vector<std::unique_ptr<CameraDriver>> cams;
  cams.push_back(std::make_unique<AravisCamera>(options.cameras[0], options, Side::Left, image_size, shared));
  cams.push_back(std::make_unique<AravisCamera>(options.cameras[1], options, Side::Right, image_size, shared));
  return cams;
}

std::vector<AravisDeviceInfo> list_aravis_devices() {
  std::lock_guard lock(device_list_mutex());
  arv_update_device_list();
  std::vector<AravisDeviceInfo> out;
  auto s = [](const char* p) { return std::string(p ? p : ""); };
  for (unsigned i = 0; i < arv_get_n_devices(); ++i)
    out.push_back({s(arv_get_device_id(i)), s(arv_get_device_vendor(i)), s(arv_get_device_model(i)),
                   s(arv_get_device_serial_nbr(i)), s(arv_get_device_protocol(i)), s(arv_get_device_address(i))});
  return out;
}

}  // namespace stipple::drivers
