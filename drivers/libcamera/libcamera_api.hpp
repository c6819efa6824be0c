#pragma once
// The part of libcamera the driver uses, behind a small interface: a manager that lists
// and hands out cameras, and a camera that is configured, given requests (one per
// buffer) and reports completed requests. The real implementation
// (libcamera_system.cpp, built only with libcamera: STIPPLE_HAVE_LIBCAMERA) maps it
// onto libcamera 0.0.3; tests drive the driver's request loop through a fake
// (tests/drivers/fake_libcamera.hpp). This header does not need libcamera.
//
// Threads (as in libcamera):
// - Manager: thread-safe.
// - Camera: thread-bound to its owner (the driver's constructing thread, then its
//   capture thread) except queue_request(), which is thread-safe and is called from
//   the completion handler.
// - The completion handler runs on libcamera's own thread, one call at a time; it
//   must never block that thread. stop() returns after every pending request has
//   completed (cancelled) and no handler call is running; the handler sees those
//   cancelled requests.
#include <cstdint>
#include <functional>
#include <memory>
#include <optional>
#include <string>
#include <vector>

namespace stipple::drivers::lc {

enum class StreamRole { Raw, Viewfinder };
enum class ConfigStatus { Valid, Adjusted, Invalid };  // CameraConfiguration::Status

// The one stream of a camera configuration (StreamConfiguration).
struct StreamConfig {
  std::string pixel_format;  // libcamera's name: "R8", "YUYV", "SRGGB10_CSI2P"
  int width = 0, height = 0;
  unsigned stride = 0;      // bytes per row, set by validate()
  unsigned frame_size = 0;  // bytes per frame, set by validate()
  unsigned buffer_count = 0;
};

// A completed request as the handler sees it; pointers are valid during the call only.
struct CompletedRequest {
  uint64_t cookie = 0;                         // the request's index, 0 .. allocate_requests() - 1
  bool cancelled = false;                      // Request::RequestCancelled (camera stopping): nothing else is set
  bool frame_error = false;                    // the buffer's FrameMetadata status is not FrameSuccess
  uint32_t sequence = 0;                       // FrameMetadata::sequence
  std::optional<int64_t> sensor_timestamp_ns;  // metadata controls::SensorTimestamp
  uint64_t buffer_timestamp_ns = 0;            // FrameMetadata::timestamp
  const uint8_t* data = nullptr;               // plane 0, mapped
  size_t bytes_used = 0;                       // FrameMetadata plane 0 bytesused
};

struct StartControls {
  std::optional<int64_t> frame_duration_us;  // controls::FrameDurationLimits {d, d}
};

class Camera {
 public:
  using CompletionHandler = std::function<void(const CompletedRequest&)>;
  virtual ~Camera() = default;
  virtual std::string id() const = 0;
  // Each throws std::runtime_error saying what failed.
  virtual void acquire() = 0;
  // generateConfiguration({role}): the stream's defaults; formats() the pixel formats
  // that stream offers.
  virtual StreamConfig generate_configuration(StreamRole role) = 0;
  virtual std::vector<std::string> formats() const = 0;
  // Puts `config` into the generated configuration and validates it; `config` gets
  // what libcamera made of it.
  virtual ConfigStatus validate(StreamConfig& config) = 0;
  virtual void configure() = 0;
  // FrameBufferAllocator for the stream, each buffer's plane 0 mapped, one request per
  // buffer (cookie = index). Returns how many.
  virtual size_t allocate_requests() = 0;
  // Before start(): requestCompleted and disconnected.
  virtual void set_handlers(CompletionHandler completed, std::function<void()> disconnected) = 0;
  virtual void start(const StartControls& controls) = 0;
  // reuse(ReuseBuffers) and queueRequest. Thread-safe. 0 or a negative errno.
  virtual int queue_request(uint64_t cookie) = 0;
  virtual void stop() = 0;
  // Frees requests, mappings and buffers and releases the camera (also after a failure).
  virtual void release() = 0;
};

struct CameraInfo {
  std::string id;
  std::string model;  // properties::Model, "" when unknown
};

class Manager {
 public:
  virtual ~Manager() = default;
  virtual std::string version() const = 0;
  virtual std::vector<CameraInfo> cameras() = 0;
  // The camera with this id, or nullptr when libcamera does not see it.
  virtual std::unique_ptr<Camera> camera(const std::string& id) = 0;
};

// The process' libcamera CameraManager, started on first use and stopped when the
// last user lets go (libcamera allows one per process). Throws std::runtime_error when
// it does not start. Defined only in builds with libcamera (STIPPLE_HAVE_LIBCAMERA).
std::shared_ptr<Manager> system_manager();

}  // namespace stipple::drivers::lc
