#pragma once
// The V4L2 driver: USB (UVC) and other Video4Linux2 capture devices, mmap streaming.
//
// Two layouts of a rig:
// - split None: two devices, one per camera; each has its own capture thread.
// - split SideBySide: one device whose frames hold the left view in their left half
//   and the right view in their right half (the common USB stereo camera). The rig
//   still gets two CameraDriver objects, one per half, sharing one device and one
//   capture thread: both halves of a V4L2 frame carry the same frame id and time
//   stamp, so the synchronizer pairs them by frame id without ever mixing frames.
//
// Threads and ownership:
// - The constructor (make_v4l2_cameras) opens and configures each device once on the
//   calling thread, so that a bad setting (a node that is not a capture device, a
//   format the device replaces by one stipple cannot convert, a size other than the
//   calibration's) fails at start-up; an absent device is only logged and opened later.
// - start() hands the open device (fd and mapped buffers) to its capture thread, from
//   then on the only thread making system calls on it: poll, DQBUF, copy or convert
//   into a Frame, QBUF the buffer back, then call the sink(s); it also closes and
//   re-opens the device when it goes away. A side-by-side device's thread starts once
//   both halves have started; stop() of either half joins it, and after that no sink
//   call runs for either half.
// - All system calls go through V4l2Syscalls (kernel_v4l2() in production).
// - state(), counters() and describe() are thread-safe.
//
// Frame ids: the V4L2 buffer sequence number, extended past 32 bits and continued
// across re-opens (the first frame after a reconnect gets the next id), from 1.
// Time stamps: the buffer's own time stamp when its flags say
// V4L2_BUF_FLAG_TIMESTAMP_MONOTONIC (the kernel's CLOCK_MONOTONIC, taken at start of
// exposure or end of frame as V4L2_BUF_FLAG_TSTAMP_SRC_* says), else CLOCK_MONOTONIC
// at dequeue; Frame::clock is HostMonotonic either way (both are this host's
// CLOCK_MONOTONIC), and which of the two is logged once per connection.
#include <array>
#include <memory>
#include <opencv2/core/types.hpp>
#include <string>
#include <vector>

#include "drivers/camera_driver.hpp"
#include "drivers/rig_sync.hpp"
#include "drivers/v4l2/v4l2_syscalls.hpp"

namespace stipple::drivers {

struct V4l2CameraOptions {
  std::string device;    // device node ("/dev/video0")
  std::string bus_info;  // and/or the capture node whose VIDIOC_QUERYCAP bus_info is this
                         // ("usb-0000:00:14.0-2"): found among /dev/video*, also after a
                         // re-plug that gave the camera another node number
};

enum class V4l2Split {
  None,        // two devices: cameras[0] left, cameras[1] right
  SideBySide,  // one device (cameras[0]), left half left view, right half right view
};

struct V4l2RigOptions {
  std::array<V4l2CameraOptions, 2> cameras;  // left, right (SideBySide: [0] only)
  V4l2Split split = V4l2Split::None;
  std::string pixel_format = "GREY";  // asked for; a device that answers with another supported one is accepted
  int width = 0, height = 0;          // px asked for; 0: the calibration's (SideBySide: twice its width)
  double frame_rate = 30.0;           // Hz, VIDIOC_S_PARM; 0: leave the device's
  int buffers = 4;                    // mmap buffers asked for (VIDIOC_REQBUFS)
  int stall_timeout_ms = 2000;        // no frame for this long: stalled, re-open
  int reconnect_initial_ms = 100;     // reconnect backoff: doubles from this...
  int reconnect_max_ms = 5000;        // ...up to this
};

// The pixel formats the driver converts (to gray): what "pixel_format" may be.
const std::vector<std::string>& v4l2_pixel_formats();

// The rig synchronizer's default: side by side by frame id (the halves share it); two
// devices by time stamp within half a frame period.
SyncOptions default_v4l2_sync(const V4l2RigOptions& options);

// Both cameras of a rig, [left, right]. `image_size` is the calibration's: each view
// must have that size. Throws InputError for bad options or a present device that
// cannot deliver them.
std::vector<std::unique_ptr<CameraDriver>> make_v4l2_cameras(const V4l2RigOptions& options, cv::Size image_size,
                                                             std::shared_ptr<V4l2Syscalls> sys = kernel_v4l2());

// What VIDIOC_QUERYCAP (and VIDIOC_ENUM_FMT, for capture nodes) says of each /dev/video*.
struct V4l2DeviceInfo {
  std::string path, driver, card, bus_info;
  uint32_t capabilities = 0;                    // the node's (device_caps when the driver reports them)
  std::vector<std::string> capabilities_names;  // "capture", "streaming", "metadata", ...
  std::vector<std::string> pixel_formats;       // fourcc names, capture nodes only
  bool capture = false;                         // single-planar video capture with streaming: usable here
  std::string error;                            // set when the node could not be opened or queried
};
std::vector<V4l2DeviceInfo> list_v4l2_devices(V4l2Syscalls& sys = *kernel_v4l2());

}  // namespace stipple::drivers
