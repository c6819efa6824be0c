#pragma once
// The libcamera driver: cameras libcamera 0.0.3 handles (CSI sensors on Raspberry Pi and
// other SoCs, UVC webcams), one LibcameraCamera per camera.
//
// Options are plain structs and the driver's logic is built in every build; it talks to
// libcamera only through lc::Manager / lc::Camera (drivers/libcamera/libcamera_api.hpp),
// whose real implementation exists only where CMake found libcamera
// (STIPPLE_HAVE_LIBCAMERA); the rig offers driver "libcamera" only then.
//
// Threads and ownership:
// - The constructor opens, acquires and configures the camera once on the calling
//   thread, so that a bad setting (a format libcamera replaces by one stipple cannot
//   convert, a size other than the calibration's, an invalid configuration) fails at
//   start-up; an absent camera is logged, naming it, and opened later.
// - start() hands the camera over to the driver's capture thread, the only thread
//   that then configures, starts, stops, releases and re-opens it, and calls the sink.
// - The request-completed handler runs on libcamera's thread and never blocks it: it
//   skips cancelled requests, copies (converts) plane 0 into a Frame, puts the frame in
//   a bounded hand-off queue — when it is full the oldest frame is dropped and counted
//   in `underruns` — and requeues the request (reuse(ReuseBuffers) + queueRequest).
//   The capture thread takes the frames out of the queue and calls the sink.
// - The disconnected signal only sets a flag the capture thread reads.
// - stop() joins the capture thread; after it returns no sink call runs.
// - state(), counters() and describe() are thread-safe.
//
// Frame ids: FrameMetadata::sequence, extended past 32 bits and continued across
// re-opens, from 1. Time stamps: controls::SensorTimestamp (start of exposure of the
// first row, ns). libcamera documents it as CLOCK_BOOTTIME, but 0.0.3's pipeline
// handlers copy the V4L2 buffer time stamp, which is CLOCK_MONOTONIC; the two differ
// only by time spent suspended, so frames say Clock::HostMonotonic. Without it, the
// buffer's time stamp (the same clock), else CLOCK_MONOTONIC at completion.
#include <array>
#include <memory>
#include <opencv2/core/types.hpp>
#include <string>
#include <vector>

#include "drivers/camera_driver.hpp"
#include "drivers/libcamera/libcamera_api.hpp"
#include "drivers/rig_sync.hpp"

namespace stipple::drivers {

struct LibcameraCameraOptions {
  std::string id;  // libcamera camera id (`stipple cameras` lists them)
};

struct LibcameraRigOptions {
  std::array<LibcameraCameraOptions, 2> cameras;  // left, right
  lc::StreamRole role = lc::StreamRole::Raw;      // generateConfiguration role
  std::string pixel_format = "auto";  // a libcamera name, or "auto": the first the stream offers that stipple converts
  double frame_rate = 30.0;           // Hz, FrameDurationLimits; 0: the camera's
  int buffers = 4;                    // frame buffers (= requests) asked for
  int queue_frames = 4;               // hand-off queue between libcamera's thread and the capture thread
  int stall_timeout_ms = 2000;        // no completed request for this long: stalled, re-open
  int reconnect_initial_ms = 100;     // reconnect backoff: doubles from this...
  int reconnect_max_ms = 5000;        // ...up to this
};

// The pixel formats the driver converts to gray (libcamera names), in "auto"'s order of
// preference: monochrome, then YUV, then colour mosaics.
const std::vector<std::string>& libcamera_pixel_formats();

// The rig synchronizer's default: by time stamp within half a frame period.
SyncOptions default_libcamera_sync(const LibcameraRigOptions& options);

class LibcameraCamera final : public CameraDriver {
 public:
  LibcameraCamera(const LibcameraCameraOptions& camera, const LibcameraRigOptions& rig, Side side, cv::Size image_size,
                  std::shared_ptr<lc::Manager> manager);
  ~LibcameraCamera() override;
  LibcameraCamera(const LibcameraCamera&) = delete;
  LibcameraCamera& operator=(const LibcameraCamera&) = delete;

  std::string describe() const override;
  void start(FrameSink sink) override;
  void stop() override;
  DriverState state() const override;
  DriverCounters counters() const override;

 private:
  struct Impl;
  std::unique_ptr<Impl> impl_;
};

// Both cameras of a rig, [left, right]. Throws InputError for bad options or a present
// camera that cannot deliver them.
std::vector<std::unique_ptr<CameraDriver>> make_libcamera_cameras(const LibcameraRigOptions& options,
                                                                  cv::Size image_size,
                                                                  std::shared_ptr<lc::Manager> manager);

}  // namespace stipple::drivers
