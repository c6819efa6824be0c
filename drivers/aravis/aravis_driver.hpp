#pragma once
// The Aravis driver: GigE Vision and USB3 Vision cameras through Aravis 0.8.
//
// One AravisCamera per camera. Options are plain structs (this header does not need
// Aravis; the implementation is built only when CMake finds it, STIPPLE_HAVE_ARAVIS).
//
// Threads and ownership (Aravis objects are not thread-safe):
// - The constructor opens and configures the camera once on the calling thread, so
//   that a bad setting (pixel format, region, image size against the calibration)
//   fails at start-up; an absent camera is only logged and opened later.
// - start() hands the ArvCamera/ArvStream over to the camera's own capture thread,
//   which from then on is the only thread touching them: it pops buffers, copies
//   them into frames, pushes them back, calls the sink, sends the software triggers
//   (on the rig's shared schedule, so both cameras fire together without sharing an
//   Aravis object), reads the stream statistics, and tears down and re-opens the
//   camera when it goes away. stop() joins that thread: after it returns no sink
//   call runs.
// - Opening a device goes through Aravis' process-wide device list, so opens are
//   serialized by one process-wide mutex (arv_update_device_list is not reentrant).
// - The "control-lost" signal comes from Aravis' heartbeat thread; its handler only
//   sets a flag the capture thread reads.
// - A camera that vanished is released on a background thread: releasing it waits
//   for GVCP timeouts (2.5 s), which must not delay the reconnect or stop().
// - counters(), state() and describe() are thread-safe.
// arv_shutdown() is never called: it would tear down Aravis under other users.
//
// Frame ids: software trigger: the index k of the rig's trigger schedule
// (epoch + k / frame_rate), the same on both cameras; the trigger of a frame is the
// latest one sent before its first packet arrived, which assumes trigger-to-arrival
// latency (exposure + readout) below one frame period. Hardware trigger: the camera's
// block id, unwrapped and re-anchored after a reconnect on the other camera's latest
// frame (arrival time x frame_rate). Free running: the unwrapped block id.
// Time stamps: `host` is the arrival of the frame's first packet in CLOCK_MONOTONIC;
// `camera` and `ptp` are the camera's time stamps (Clock::Camera / Clock::Ptp).
#include <array>
#include <cstdint>
#include <map>
#include <memory>
#include <opencv2/core/types.hpp>
#include <optional>
#include <string>
#include <vector>

#include "drivers/camera_driver.hpp"
#include "drivers/rig_sync.hpp"

namespace stipple::drivers {

struct AravisRoi {
  int x = 0, y = 0;           // px, offset on the sensor
  int width = 0, height = 0;  // px
};

struct AravisCameraOptions {
  std::string id;                      // Aravis device id ("Aravis-Fake-LEFT01") or an IP address
  std::string serial;                  // or the serial number (exactly one of id, serial)
  std::string pixel_format = "Mono8";  // Mono8, Mono10, Mono12, Mono16, BayerRG8, BayerBG8, BayerGR8, BayerGB8
  std::optional<double> exposure_us;   // unset: leave the camera's (auto exposure is switched off when set)
  std::optional<double> gain_db;       // unset: leave the camera's
  std::optional<AravisRoi> roi;        // unset: the camera's current region
  int buffers = 8;                     // stream buffers
};

// The pixel formats the driver converts (to gray): what "pixel_format" may be.
inline const std::vector<std::string>& aravis_pixel_formats() {
  static const std::vector<std::string> names = {"Mono8",    "Mono10",   "Mono12",   "Mono16",
                                                 "BayerRG8", "BayerBG8", "BayerGR8", "BayerGB8"};
  return names;
}

enum class AravisAcquisition {
  FreeRunning,      // the camera's own frame rate; pairs by time stamp
  SoftwareTrigger,  // TriggerSoftware to both cameras at frame_rate; pairs by trigger index
  HardwareTrigger,  // TriggerSource = trigger_source (Line1...); pairs by frame id
};

enum class AravisTimestamps { Host, Camera, Ptp };

struct AravisRigOptions {
  std::array<AravisCameraOptions, 2> cameras;  // left, right
  AravisAcquisition acquisition = AravisAcquisition::SoftwareTrigger;
  std::string trigger_source = "Line1";  // HardwareTrigger: the camera's TriggerSource
  double frame_rate = 10.0;              // Hz: free-running rate, software trigger rate, expected hardware rate
  // GigE Vision stream (ignored for USB3 Vision).
  int packet_size = 0;                // bytes; 0: negotiate (GevSCPSPacketSize)
  int64_t packet_delay_ns = 0;        // inter-packet delay (GevSCPD); 0: leave the camera's
  bool packet_socket = false;         // Aravis' packet socket (CAP_NET_RAW); off: plain UDP socket
  int socket_buffer_bytes = 8 << 20;  // fixed receive buffer; 0: Aravis' automatic size
  bool packet_resend = true;          // ask the camera to resend missing packets
  int packet_timeout_ms = 20;         // wait before a resend request
  int frame_retention_ms = 100;       // an incomplete frame is given up after this long
  AravisTimestamps timestamps = AravisTimestamps::Host;
  int stall_timeout_ms = 2000;     // no buffer for this long: stalled, reconnect
  int reconnect_initial_ms = 100;  // reconnect backoff: doubles from this...
  int reconnect_max_ms = 5000;     // ...up to this
};

// The rig synchronizer's default for these options: by frame id when triggered, by
// time stamp within half a frame period when free running.
SyncOptions default_aravis_sync(const AravisRigOptions& options);

// One camera. `image_size` is the calibration's: the camera's region must match it.
class AravisCamera final : public CameraDriver {
 public:
  struct Shared;  // rig-wide state: trigger schedule, frame id reference
  AravisCamera(const AravisCameraOptions& camera, const AravisRigOptions& rig, Side side, cv::Size image_size,
               std::shared_ptr<Shared> shared = nullptr);
  ~AravisCamera() override;
  AravisCamera(const AravisCamera&) = delete;
  AravisCamera& operator=(const AravisCamera&) = delete;

  std::string describe() const override;
  void start(FrameSink sink) override;
  void stop() override;
  DriverState state() const override;
  DriverCounters counters() const override;

  // Every uint64 statistic of Aravis' stream (n_resend_requests, n_missing_frames...),
  // summed over the connections so far. Thread-safe.
  std::map<std::string, uint64_t> stream_info() const;

 private:
  struct Impl;
  std::unique_ptr<Impl> impl_;
};

// Both cameras of a rig, [left, right], sharing one trigger schedule.
std::vector<std::unique_ptr<CameraDriver>> make_aravis_cameras(const AravisRigOptions& options, cv::Size image_size);

// What Aravis sees (arv_update_device_list): every GigE Vision / USB3 Vision device.
struct AravisDeviceInfo {
  std::string id, vendor, model, serial, protocol, address;
};
std::vector<AravisDeviceInfo> list_aravis_devices();

}  // namespace stipple::drivers
