#include "drivers/v4l2/v4l2_driver.hpp"

#include <fcntl.h>
#include <linux/videodev2.h>
#include <spdlog/spdlog.h>
#include <sys/mman.h>

#include <algorithm>
#include <atomic>
#include <cerrno>
#include <chrono>
#include <cmath>
#include <condition_variable>
#include <cstring>
#include <mutex>
#include <stdexcept>
#include <thread>

#include "common/types/error.hpp"
#include "drivers/capture_thread.hpp"
#include "drivers/v4l2/v4l2_formats.hpp"

namespace stipple::drivers {
namespace {

constexpr int64_t kMs = 1'000'000;
constexpr int kPollMs = 100;  // bounds how long stop() waits for the capture thread

std::string errno_text(int e) {
  return std::string(std::strerror(e)) + " (errno " + std::to_string(e) + ")";
}

std::string size_text(int w, int h) {
  return std::to_string(w) + "x" + std::to_string(h);
}

std::string join(const std::vector<std::string>& v) {
  std::string s;
  for (const auto& x : v) s += (s.empty() ? "" : ", ") + x;
  return s.empty() ? "none" : s;
}

std::string cstr(const __u8* s, size_t n) {
  return std::string(reinterpret_cast<const char*>(s), strnlen(reinterpret_cast<const char*>(s), n));
}

uint32_t node_caps(const v4l2_capability& cap) {
  return (cap.capabilities & V4L2_CAP_DEVICE_CAPS) ? cap.device_caps : cap.capabilities;
}

bool usable_capture(uint32_t caps) {
  return (caps & V4L2_CAP_VIDEO_CAPTURE) && (caps & V4L2_CAP_STREAMING);
}

std::vector<std::string> enum_formats(V4l2Syscalls& sys, int fd) {
  std::vector<std::string> out;
  for (uint32_t i = 0; i < 64; ++i) {
    v4l2_fmtdesc d{};
    d.index = i;
    d.type = V4L2_BUF_TYPE_VIDEO_CAPTURE;
    if (sys.ioctl(fd, VIDIOC_ENUM_FMT, &d) < 0) break;
    out.push_back(v4l2::fourcc_name(d.pixelformat));
  }
  return out;
}

struct Mapping {
  void* addr = nullptr;
  size_t length = 0;
};

// One open device: what the capture thread owns between an open and a close.
struct Connection {
  int fd = -1;
  std::string path, bus_info;
  uint32_t fourcc = 0;
  PixelLayoutInfo layout;
  int width = 0, height = 0;  // the whole V4L2 frame
  size_t stride = 0;
  std::vector<Mapping> buffers;
  bool streaming = false;
};

// One device and its capture thread, feeding one camera (the whole frame) or two
// (side by side: the halves).
class V4l2Source {
 public:
  V4l2Source(const V4l2CameraOptions& cam, const V4l2RigOptions& rig, cv::Size view_size, std::vector<Side> sides,
             std::shared_ptr<V4l2Syscalls> sys);
  ~V4l2Source();
  V4l2Source(const V4l2Source&) = delete;
  V4l2Source& operator=(const V4l2Source&) = delete;

  std::string describe(Side side) const;
  void start(Side side, CameraDriver::FrameSink sink);
  void stop();
  DriverState state() const { return capture_.state; }
  DriverCounters counters(Side side) const;

 private:
  // --- constructing thread, then the capture thread ---
  std::unique_ptr<Connection> open();
  bool try_node(const std::string& path, Connection& c, std::string* why);
  void configure(Connection& c);
  void close(std::unique_ptr<Connection>& c);

  // --- capture thread ---
  void run();
  void start_streaming(Connection& c);
  std::string pump(Connection& c);
  std::string handle(Connection& c, const v4l2_buffer& b);
  void recover_buffers(Connection& c);
  void failure(const std::string& why);

  V4l2CameraOptions cam_;
  V4l2RigOptions rig_;
  cv::Size view_size_;
  std::vector<Side> sides_;  // [Left] / [Right] for a whole-frame camera, [Left, Right] side by side
  std::shared_ptr<V4l2Syscalls> sys_;
  std::string name_;
  bool split_ = false;

  std::unique_ptr<Connection> conn_;  // constructing thread until start(), then the capture thread
  std::mutex control_mutex_;          // start() / stop() of the views
  std::array<CameraDriver::FrameSink, 2> sinks_;
  std::array<bool, 2> started_{false, false};
  CaptureThread capture_;

  mutable std::mutex counters_mutex_;
  DriverCounters counters_;              // device-wide (delivered unused)
  std::array<uint64_t, 2> delivered_{};  // per view

  // Capture-thread state.
  std::string first_bus_info_;  // of the first device opened: a different one on re-open is warned about
  bool have_seq_ = false;       // per connection
  uint32_t last_seq_ = 0;
  uint64_t seq_ext_ = 0;    // sequence extended past 32 bits, from 0 at the connection's first frame
  uint64_t id_offset_ = 0;  // frame id = seq_ext_ + id_offset_
  uint64_t last_id_ = 0;    // of the latest frame seen (delivered or not), across connections
  bool logged_timestamps_ = false;
  uint64_t warned_failures_ = 0;
};

V4l2Source::V4l2Source(const V4l2CameraOptions& cam, const V4l2RigOptions& rig, cv::Size view_size,
                       std::vector<Side> sides, std::shared_ptr<V4l2Syscalls> sys)
    : cam_(cam), rig_(rig), view_size_(view_size), sides_(std::move(sides)), sys_(std::move(sys)) {
  split_ = sides_.size() == 2;
  const std::string id = cam_.device.empty() ? cam_.bus_info : cam_.device;
  name_ = split_ ? "v4l2:" + id : std::string("v4l2:") + (sides_[0] == Side::Left ? "left" : "right") + ":" + id;
  if (cam_.device.empty() && cam_.bus_info.empty()) throw InputError(name_, "give \"device\", \"bus_info\" or both");
  if (!v4l2::pixel_format_code(rig_.pixel_format))
    throw InputError(name_, "unsupported pixel format \"" + rig_.pixel_format +
                                "\" (supported: " + join(v4l2::supported_pixel_formats()) + ")");
  if (rig_.buffers < 2) throw InputError(name_, "needs at least 2 buffers, got " + std::to_string(rig_.buffers));
  if (!(rig_.frame_rate >= 0)) throw InputError(name_, "frame rate must not be negative");
  if ((rig_.width > 0 || rig_.height > 0) && (rig_.width / (split_ ? 2 : 1) != view_size_.width ||
                                              rig_.height != view_size_.height || (split_ && rig_.width % 2 != 0)))
    throw InputError(name_, "width x height " + size_text(rig_.width, rig_.height) + (split_ ? " (side by side)" : "") +
                                " does not give the calibration's " + size_text(view_size_.width, view_size_.height) +
                                " views");
  try {
    conn_ = open();
  } catch (const InputError&) {
    throw;
  } catch (const std::exception& e) {
    // A camera absent at start-up is retried, not a failed start (DESIGN.md).
    spdlog::warn("{}: {}; will keep trying once started", name_, e.what());
  }
}

V4l2Source::~V4l2Source() {
  stop();
  if (conn_) close(conn_);  // opened but never started
}

std::string V4l2Source::describe(Side side) const {
  if (!split_) return name_;
  return std::string("v4l2:") + (side == Side::Left ? "left" : "right") + ":" + name_.substr(5) +
         (side == Side::Left ? " (left half)" : " (right half)");
}

bool V4l2Source::try_node(const std::string& path, Connection& c, std::string* why) {
  const int fd = sys_->open(path, O_RDWR | O_NONBLOCK | O_CLOEXEC);
  if (fd < 0) {
    *why = "cannot open " + path + ": " + errno_text(errno);
    return false;
  }
  v4l2_capability cap{};
  if (sys_->ioctl(fd, VIDIOC_QUERYCAP, &cap) < 0) {
    const int e = errno;
    sys_->close(fd);
    if (e == ENOTTY || e == EINVAL) {
      *why = path + " is not a V4L2 device (VIDIOC_QUERYCAP: " + errno_text(e) + ")";
      if (cam_.bus_info.empty()) throw InputError(name_, *why);
    } else {
      *why = path + ": VIDIOC_QUERYCAP failed: " + errno_text(e);
    }
    return false;
  }
  const std::string bus = cstr(cap.bus_info, sizeof cap.bus_info);
  const uint32_t caps = node_caps(cap);
  if (!cam_.bus_info.empty() && bus != cam_.bus_info) {
    sys_->close(fd);
    *why = path + " has bus_info \"" + bus + "\", not \"" + cam_.bus_info + "\"";
    return false;
  }
  if (!usable_capture(caps)) {
    sys_->close(fd);
    *why = path + " (" + cstr(cap.card, sizeof cap.card) + ") is not a video capture device with streaming I/O";
    if (caps & V4L2_CAP_VIDEO_CAPTURE_MPLANE) *why += " (multi-planar capture is not supported)";
    // Named explicitly: a configuration error (often the camera's metadata node).
    if (cam_.bus_info.empty()) throw InputError(name_, *why);
    return false;
  }
  c.fd = fd;
  c.path = path;
  c.bus_info = bus;
  spdlog::info("{}: opened {} ({}, driver {}, bus {})", name_, path, cstr(cap.card, sizeof cap.card),
               cstr(cap.driver, sizeof cap.driver), bus);
  return true;
}

std::unique_ptr<Connection> V4l2Source::open() {
  auto c = std::make_unique<Connection>();
  std::vector<std::string> candidates;
  if (!cam_.device.empty()) candidates.push_back(cam_.device);
  if (!cam_.bus_info.empty())
    for (const auto& n : sys_->video_nodes())
      if (n != cam_.device) candidates.push_back(n);
  std::string why, first_why;
  bool found = false;
  for (const auto& path : candidates) {
    if (try_node(path, *c, &why)) {
      found = true;
      break;
    }
    if (first_why.empty()) first_why = why;
  }
  if (!found) {
    if (cam_.bus_info.empty()) throw std::runtime_error(first_why);
    throw std::runtime_error("no V4L2 capture device with bus_info \"" + cam_.bus_info + "\" among " +
                             std::to_string(candidates.size()) + " node(s)" +
                             (first_why.empty() ? std::string() : " (" + first_why + ")"));
  }
  if (first_bus_info_.empty()) {
    first_bus_info_ = c->bus_info;
  } else if (c->bus_info != first_bus_info_) {
    spdlog::warn("{}: {} is now bus \"{}\", was \"{}\": another camera on the same node? (set \"bus_info\")", name_,
                 c->path, c->bus_info, first_bus_info_);
  }
  try {
    configure(*c);
  } catch (...) {
    close(c);
    throw;
  }
  return c;
}

void V4l2Source::configure(Connection& c) {
  auto fail = [&](const std::string& what) { throw InputError(name_, c.path + ": " + what); };
  const uint32_t want = *v4l2::pixel_format_code(rig_.pixel_format);
  const int want_w = rig_.width > 0 ? rig_.width : view_size_.width * (split_ ? 2 : 1);
  const int want_h = rig_.height > 0 ? rig_.height : view_size_.height;

  v4l2_format fmt{};
  fmt.type = V4L2_BUF_TYPE_VIDEO_CAPTURE;
  fmt.fmt.pix.width = static_cast<__u32>(want_w);
  fmt.fmt.pix.height = static_cast<__u32>(want_h);
  fmt.fmt.pix.pixelformat = want;
  fmt.fmt.pix.field = V4L2_FIELD_NONE;
  if (sys_->ioctl(c.fd, VIDIOC_S_FMT, &fmt) < 0) {
    const int e = errno;
    // Busy: another program streams from it; worth retrying. Anything else: the setting.
    if (e == EBUSY) throw std::runtime_error(c.path + " is busy (streaming to another program?)");
    fail("VIDIOC_S_FMT " + rig_.pixel_format + " " + size_text(want_w, want_h) + " failed: " + errno_text(e));
  }
  const v4l2_pix_format& p = fmt.fmt.pix;
  c.fourcc = p.pixelformat;
  c.width = static_cast<int>(p.width);
  c.height = static_cast<int>(p.height);
  const auto layout = v4l2::pixel_layout(p.pixelformat);
  if (!layout)
    fail("asked for " + rig_.pixel_format + ", the device answers " + v4l2::fourcc_name(p.pixelformat) +
         ", which stipple cannot convert (the device offers: " + join(enum_formats(*sys_, c.fd)) +
         "; stipple converts: " + join(v4l2::supported_pixel_formats()) + ")");
  if (p.pixelformat != want)
    spdlog::warn("{}: pixel format {} adjusted by the device to {}: converting that to gray", name_, rig_.pixel_format,
                 v4l2::fourcc_name(p.pixelformat));
  c.layout = *layout;
  if (c.width != want_w || c.height != want_h)
    fail("asked for " + size_text(want_w, want_h) + ", the device answers " + size_text(c.width, c.height) + " (" +
         v4l2::fourcc_name(p.pixelformat) + "); the calibration is for " +
         size_text(view_size_.width, view_size_.height) + (split_ ? " views side by side" : "") +
         " (set a size the device offers, or use the matching calibration)");
  if (p.field != V4L2_FIELD_NONE && p.field != V4L2_FIELD_ANY)
    fail("interlaced frames (field " + std::to_string(p.field) + ") are not supported");
  // Drivers report bytesperline 0 for compressed formats; rows are packed then.
  const size_t row = row_bytes(c.layout, c.width);
  c.stride = p.bytesperline > 0 ? p.bytesperline : row;
  if (c.layout.layout != PixelLayout::Jpeg && c.stride < row)
    fail("bytesperline " + std::to_string(c.stride) + " below a row's " + std::to_string(row) + " bytes");
  if (c.layout.layout != PixelLayout::Jpeg && p.sizeimage < image_bytes(c.layout, c.width, c.height, c.stride))
    fail("sizeimage " + std::to_string(p.sizeimage) + " below the image's " +
         std::to_string(image_bytes(c.layout, c.width, c.height, c.stride)) + " bytes");

  if (rig_.frame_rate > 0) {
    v4l2_streamparm parm{};
    parm.type = V4L2_BUF_TYPE_VIDEO_CAPTURE;
    parm.parm.capture.timeperframe.numerator = 1000;
    parm.parm.capture.timeperframe.denominator = static_cast<__u32>(std::lround(rig_.frame_rate * 1000));
    if (sys_->ioctl(c.fd, VIDIOC_S_PARM, &parm) < 0) {
      spdlog::warn("{}: cannot set {} Hz (VIDIOC_S_PARM: {}): the device's own rate", name_, rig_.frame_rate,
                   errno_text(errno));
    } else if (!(parm.parm.capture.capability & V4L2_CAP_TIMEPERFRAME)) {
      spdlog::warn("{}: no frame rate control: the device's own rate", name_);
    } else {
      const auto& t = parm.parm.capture.timeperframe;
      const double got = t.numerator > 0 ? static_cast<double>(t.denominator) / t.numerator : 0.0;
      if (std::abs(got - rig_.frame_rate) > 0.01 * rig_.frame_rate)
        spdlog::warn("{}: frame rate {} Hz adjusted by the device to {} Hz", name_, rig_.frame_rate, got);
    }
  }

  v4l2_requestbuffers req{};
  req.count = static_cast<__u32>(rig_.buffers);
  req.type = V4L2_BUF_TYPE_VIDEO_CAPTURE;
  req.memory = V4L2_MEMORY_MMAP;
  if (sys_->ioctl(c.fd, VIDIOC_REQBUFS, &req) < 0) {
    const int e = errno;
    if (e == EBUSY) throw std::runtime_error(c.path + " is busy (VIDIOC_REQBUFS: " + errno_text(e) + ")");
    fail("no mmap streaming (VIDIOC_REQBUFS: " + errno_text(e) + ")");
  }
  if (req.count < 2) throw std::runtime_error(c.path + ": the device gave " + std::to_string(req.count) + " buffers");
  if (static_cast<int>(req.count) != rig_.buffers)
    spdlog::info("{}: {} buffers asked for, the device gave {}", name_, rig_.buffers, req.count);
  for (uint32_t i = 0; i < req.count; ++i) {
    v4l2_buffer b{};
    b.type = V4L2_BUF_TYPE_VIDEO_CAPTURE;
    b.memory = V4L2_MEMORY_MMAP;
    b.index = i;
    if (sys_->ioctl(c.fd, VIDIOC_QUERYBUF, &b) < 0)
      throw std::runtime_error(c.path + ": VIDIOC_QUERYBUF " + std::to_string(i) + ": " + errno_text(errno));
    void* addr = sys_->mmap(b.length, PROT_READ | PROT_WRITE, MAP_SHARED, c.fd, static_cast<off_t>(b.m.offset));
    if (addr == MAP_FAILED)
      throw std::runtime_error(c.path + ": mmap of buffer " + std::to_string(i) + ": " + errno_text(errno));
    c.buffers.push_back({addr, b.length});
    if (sys_->ioctl(c.fd, VIDIOC_QBUF, &b) < 0)
      throw std::runtime_error(c.path + ": VIDIOC_QBUF " + std::to_string(i) + ": " + errno_text(errno));
  }
  spdlog::info("{}: {} {} (bytesperline {}), {} buffers of {} bytes{}", name_, v4l2::fourcc_name(c.fourcc),
               size_text(c.width, c.height), c.stride, c.buffers.size(), p.sizeimage,
               split_ ? ", split side by side" : "");
}

void V4l2Source::close(std::unique_ptr<Connection>& c) {
  if (!c) return;
  // Errors are expected here (the device may be gone): the resources go regardless.
  if (c->streaming) {
    int type = V4L2_BUF_TYPE_VIDEO_CAPTURE;
    sys_->ioctl(c->fd, VIDIOC_STREAMOFF, &type);
  }
  for (const auto& m : c->buffers) sys_->munmap(m.addr, m.length);
  if (c->fd >= 0) {
    v4l2_requestbuffers req{};
    req.type = V4L2_BUF_TYPE_VIDEO_CAPTURE;
    req.memory = V4L2_MEMORY_MMAP;
    sys_->ioctl(c->fd, VIDIOC_REQBUFS, &req);  // count 0 frees the buffers
    sys_->close(c->fd);
  }
  c.reset();
}

void V4l2Source::start(Side side, CameraDriver::FrameSink sink) {
  std::lock_guard lock(control_mutex_);
  if (capture_.running()) return;
  const auto i = static_cast<size_t>(side);
  sinks_[i] = std::move(sink);
  started_[i] = true;
  for (Side s : sides_)
    if (!started_[static_cast<size_t>(s)]) return;  // side by side: the other half starts the thread
  capture_.start([this] { run(); });
}

void V4l2Source::stop() {
  std::lock_guard lock(control_mutex_);
  started_ = {false, false};
  capture_.stop();
  sinks_ = {};
}

DriverCounters V4l2Source::counters(Side side) const {
  std::lock_guard lock(counters_mutex_);
  DriverCounters c = counters_;
  c.delivered = delivered_[static_cast<size_t>(side)];
  return c;
}

void V4l2Source::failure(const std::string& why) {
  uint64_t n;
  {
    std::lock_guard lock(counters_mutex_);
    n = ++counters_.failures;
  }
  // Bad frames come in bursts: the first ones, then every hundredth.
  if (warned_failures_++ < 5 || n % 100 == 0) spdlog::warn("{}: frame dropped ({}), {} so far", name_, why, n);
}

void V4l2Source::start_streaming(Connection& c) {
  have_seq_ = false;
  logged_timestamps_ = false;
  int type = V4L2_BUF_TYPE_VIDEO_CAPTURE;
  if (sys_->ioctl(c.fd, VIDIOC_STREAMON, &type) < 0)
    throw std::runtime_error(c.path + ": VIDIOC_STREAMON: " + errno_text(errno));
  c.streaming = true;
}

void V4l2Source::run() {
  run_with_reconnects(capture_, name_, rig_.reconnect_initial_ms, rig_.reconnect_max_ms,
                      {.connected = [&] { return conn_ != nullptr; },
                       .open = [&] { conn_ = open(); },
                       .start = [&] { start_streaming(*conn_); },
                       .pump = [&] { return pump(*conn_); },
                       .drop = [&] { close(conn_); },
                       .count_reconnect =
                           [&] {
                             std::lock_guard lock(counters_mutex_);
                             ++counters_.reconnects;
                           }});
  close(conn_);
}

std::string V4l2Source::pump(Connection& c) {
  const int64_t stall_ns = rig_.stall_timeout_ms * kMs;
  int64_t last_frame = now_ns();
  while (!capture_.stopping()) {
    pollfd p{c.fd, POLLIN, 0};
    const int r = sys_->poll(&p, 1, kPollMs);
    if (r < 0 && errno != EINTR) return "poll: " + errno_text(errno);
    const int64_t now = now_ns();
    if (r > 0 && (p.revents & (POLLERR | POLLHUP | POLLNVAL)))
      return std::string("poll: ") +
             ((p.revents & POLLNVAL)  ? "POLLNVAL"
              : (p.revents & POLLHUP) ? "POLLHUP"
                                      : "POLLERR") +
             " (device unplugged?)";
    if (r > 0 && (p.revents & POLLIN)) {
      for (;;) {  // every buffer that is ready
        v4l2_buffer b{};
        b.type = V4L2_BUF_TYPE_VIDEO_CAPTURE;
        b.memory = V4L2_MEMORY_MMAP;
        if (sys_->ioctl(c.fd, VIDIOC_DQBUF, &b) < 0) {
          const int e = errno;
          if (e == EAGAIN) break;
          if (e == EIO) {
            // A transient error: the driver may or may not have dequeued a buffer.
            failure("VIDIOC_DQBUF: " + errno_text(e));
            recover_buffers(c);
            break;
          }
          return "VIDIOC_DQBUF: " + errno_text(e) + (e == ENODEV ? " (device unplugged)" : "");
        }
        last_frame = now_ns();
        std::string why = handle(c, b);
        if (!why.empty()) return why;
      }
    }
    if (now - last_frame > stall_ns) return "no frame for " + std::to_string((now - last_frame) / kMs) + " ms";
  }
  return "";
}

void V4l2Source::recover_buffers(Connection& c) {
  // Requeues every buffer that is neither queued nor done, i.e. ours.
  for (uint32_t i = 0; i < c.buffers.size(); ++i) {
    v4l2_buffer b{};
    b.type = V4L2_BUF_TYPE_VIDEO_CAPTURE;
    b.memory = V4L2_MEMORY_MMAP;
    b.index = i;
    if (sys_->ioctl(c.fd, VIDIOC_QUERYBUF, &b) < 0) continue;
    if (!(b.flags & (V4L2_BUF_FLAG_QUEUED | V4L2_BUF_FLAG_DONE))) sys_->ioctl(c.fd, VIDIOC_QBUF, &b);
  }
}

std::string V4l2Source::handle(Connection& c, const v4l2_buffer& b) {
  const int64_t host = now_ns();
  if (b.index >= c.buffers.size()) {
    failure("buffer index " + std::to_string(b.index) + " out of range");
    return "";
  }
  auto requeue = [&]() -> std::string {
    v4l2_buffer q{};
    q.type = V4L2_BUF_TYPE_VIDEO_CAPTURE;
    q.memory = V4L2_MEMORY_MMAP;
    q.index = b.index;
    if (sys_->ioctl(c.fd, VIDIOC_QBUF, &q) < 0) return "VIDIOC_QBUF: " + errno_text(errno);
    return "";
  };

  // Sequence first: error frames advance it too, so they are failures, not gaps.
  if (!have_seq_) {
    have_seq_ = true;
    seq_ext_ = 0;
    id_offset_ = last_id_ + 1;
  } else {
    const uint32_t step = b.sequence - last_seq_;  // modulo 2^32
    if (step == 0 || step > 0x80000000u) {
      failure("sequence " + std::to_string(b.sequence) + " after " + std::to_string(last_seq_) +
              ": repeated or out of order");
      return requeue();
    }
    if (step > 1) {
      std::lock_guard lock(counters_mutex_);
      counters_.sequence_gaps += step - 1;
    }
    seq_ext_ += step;
  }
  last_seq_ = b.sequence;
  const uint64_t id = seq_ext_ + id_offset_;
  last_id_ = id;

  if (b.flags & V4L2_BUF_FLAG_ERROR) {
    failure("V4L2_BUF_FLAG_ERROR, sequence " + std::to_string(b.sequence));
    return requeue();
  }
  const Mapping& m = c.buffers[b.index];
  // bytesused 0 would be an empty buffer; a JPEG needs its exact length.
  const size_t size = std::min<size_t>(b.bytesused, m.length);
  cv::Mat gray;
  try {
    gray = to_gray(static_cast<const uint8_t*>(m.addr), size, c.width, c.height, c.stride, c.layout);
  } catch (const std::exception& e) {
    failure(e.what());
    return requeue();
  }
  const std::string why = requeue();  // back to the device before the sinks run

  const bool kernel_ts = (b.flags & V4L2_BUF_FLAG_TIMESTAMP_MASK) == V4L2_BUF_FLAG_TIMESTAMP_MONOTONIC;
  const int64_t ts = kernel_ts ? static_cast<int64_t>(b.timestamp.tv_sec) * 1'000'000'000 +
                                     static_cast<int64_t>(b.timestamp.tv_usec) * 1000
                               : host;
  if (!logged_timestamps_) {
    logged_timestamps_ = true;
    if (kernel_ts)
      spdlog::info("{}: time stamps from the kernel (CLOCK_MONOTONIC, {})", name_,
                   (b.flags & V4L2_BUF_FLAG_TSTAMP_SRC_MASK) == V4L2_BUF_FLAG_TSTAMP_SRC_SOE ? "start of exposure"
                                                                                             : "end of frame");
    else
      spdlog::info("{}: the device's time stamps are not monotonic (flags 0x{:x}): CLOCK_MONOTONIC at dequeue", name_,
                   b.flags & V4L2_BUF_FLAG_TIMESTAMP_MASK);
  }

  auto make = [&](cv::Mat image, Side side) {
    Frame f;
    f.image = std::move(image);
    f.bit_depth = c.layout.bits;
    f.frame_id = id;
    f.timestamp_ns = ts;
    f.clock = Clock::HostMonotonic;
    f.host_arrival_ns = host;
    f.side = side;
    return f;
  };
  if (!split_) {
    {
      std::lock_guard lock(counters_mutex_);
      ++delivered_[static_cast<size_t>(sides_[0])];
    }
    sinks_[static_cast<size_t>(sides_[0])](make(std::move(gray), sides_[0]));
  } else {
    const int w = c.width / 2;
    Frame left = make(gray(cv::Rect(0, 0, w, c.height)).clone(), Side::Left);
    Frame right = make(gray(cv::Rect(w, 0, w, c.height)).clone(), Side::Right);
    {
      std::lock_guard lock(counters_mutex_);
      ++delivered_[0];
      ++delivered_[1];
    }
    sinks_[0](std::move(left));
    sinks_[1](std::move(right));
  }
  return why;
}

// One camera of the rig: a whole device, or one half of a side-by-side device.
class V4l2Camera final : public CameraDriver {
 public:
  V4l2Camera(std::shared_ptr<V4l2Source> source, Side side) : source_(std::move(source)), side_(side) {}
  ~V4l2Camera() override { source_->stop(); }
  std::string describe() const override { return source_->describe(side_); }
  void start(FrameSink sink) override { source_->start(side_, std::move(sink)); }
  void stop() override { source_->stop(); }
  DriverState state() const override { return source_->state(); }
  DriverCounters counters() const override { return source_->counters(side_); }

 private:
  std::shared_ptr<V4l2Source> source_;
  Side side_;
};

}  // namespace

const std::vector<std::string>& v4l2_pixel_formats() {
  return v4l2::supported_pixel_formats();
}

SyncOptions default_v4l2_sync(const V4l2RigOptions& options) {
  SyncOptions s;
  if (options.split == V4l2Split::SideBySide) {
    s.by = PairBy::FrameId;
    s.right_id_offset = 0;
  } else {
    s.by = PairBy::Timestamp;
    // Unsynchronized devices: the nearest frame within half a period (30 Hz when unset).
    const double rate = options.frame_rate > 0 ? options.frame_rate : 30.0;
    s.tolerance_ns = static_cast<int64_t>(0.5e9 / rate);
  }
  return s;
}

std::vector<std::unique_ptr<CameraDriver>> make_v4l2_cameras(const V4l2RigOptions& options, cv::Size image_size,
                                                             std::shared_ptr<V4l2Syscalls> sys) {
  std::vector<std::unique_ptr<CameraDriver>> cams;
  if (options.split == V4l2Split::SideBySide) {
    auto source = std::make_shared<V4l2Source>(options.cameras[0], options, image_size,
                                               std::vector<Side>{Side::Left, Side::Right}, sys);
    cams.push_back(std::make_unique<V4l2Camera>(source, Side::Left));
    cams.push_back(std::make_unique<V4l2Camera>(source, Side::Right));
    return cams;
  }
  for (Side side : {Side::Left, Side::Right}) {
    auto source = std::make_shared<V4l2Source>(options.cameras[static_cast<size_t>(side)], options, image_size,
                                               std::vector<Side>{side}, sys);
    cams.push_back(std::make_unique<V4l2Camera>(std::move(source), side));
  }
  return cams;
}

std::vector<V4l2DeviceInfo> list_v4l2_devices(V4l2Syscalls& sys) {
  std::vector<V4l2DeviceInfo> out;
  for (const auto& path : sys.video_nodes()) {
    V4l2DeviceInfo info;
    info.path = path;
    const int fd = sys.open(path, O_RDWR | O_NONBLOCK | O_CLOEXEC);
    if (fd < 0) {
      info.error = "cannot open: " + errno_text(errno);
      out.push_back(std::move(info));
      continue;
    }
    v4l2_capability cap{};
    if (sys.ioctl(fd, VIDIOC_QUERYCAP, &cap) < 0) {
      info.error = "VIDIOC_QUERYCAP: " + errno_text(errno);
    } else {
      info.driver = cstr(cap.driver, sizeof cap.driver);
      info.card = cstr(cap.card, sizeof cap.card);
      info.bus_info = cstr(cap.bus_info, sizeof cap.bus_info);
      info.capabilities = node_caps(cap);
      const std::pair<uint32_t, const char*> names[] = {
          {V4L2_CAP_VIDEO_CAPTURE, "capture"}, {V4L2_CAP_VIDEO_CAPTURE_MPLANE, "capture-mplane"},
          {V4L2_CAP_META_CAPTURE, "metadata"}, {V4L2_CAP_VIDEO_OUTPUT, "output"},
          {V4L2_CAP_VIDEO_M2M, "m2m"},         {V4L2_CAP_STREAMING, "streaming"},
          {V4L2_CAP_READWRITE, "readwrite"},
      };
      for (const auto& [bit, name] : names)
        if (info.capabilities & bit) info.capabilities_names.emplace_back(name);
      info.capture = usable_capture(info.capabilities);
      if (info.capabilities & V4L2_CAP_VIDEO_CAPTURE) info.pixel_formats = enum_formats(sys, fd);
    }
    sys.close(fd);
    out.push_back(std::move(info));
  }
  return out;
}

}  // namespace stipple::drivers
