#pragma once
// A fake V4L2 kernel for the V4L2 driver's tests: device nodes that can be plugged and
// unplugged, the ioctls of the mmap streaming loop (QUERYCAP, ENUM_FMT, S_FMT, S_PARM,
// REQBUFS, QUERYBUF, QBUF, DQBUF, STREAMON, STREAMOFF), mmap/munmap over buffers it
// owns, and poll. Frames are pushed by the test and written, in the negotiated format
// and with the negotiated bytesperline, into the next queued buffer when the driver
// dequeues it; a frame waits while no buffer is queued (so a driver that forgets to
// requeue stops receiving frames).
//
// Thread-safe: the driver's capture thread makes the calls while the test thread
// pushes frames, unplugs devices and reads the counts.
#include <linux/videodev2.h>

#include <chrono>
#include <condition_variable>
#include <cstdint>
#include <deque>
#include <functional>
#include <map>
#include <memory>
#include <mutex>
#include <opencv2/core/mat.hpp>
#include <optional>
#include <string>
#include <vector>

#include "drivers/v4l2/v4l2_syscalls.hpp"

namespace stipple::test {

struct FakeV4l2Node {
  std::string driver = "fakecam", card = "Fake Camera", bus_info = "usb-fake-1";
  uint32_t device_caps = V4L2_CAP_VIDEO_CAPTURE | V4L2_CAP_STREAMING;
  // S_FMT keeps an asked format that is listed here and answers formats[0] otherwise.
  std::vector<uint32_t> formats = {V4L2_PIX_FMT_GREY, V4L2_PIX_FMT_Y16, V4L2_PIX_FMT_YUYV};
  std::optional<cv::Size> size;  // S_FMT answers this size whatever is asked (unset: the asked size)
  uint32_t row_padding = 0;      // bytesperline = packed row + this
  uint32_t timestamp_flags = V4L2_BUF_FLAG_TIMESTAMP_MONOTONIC | V4L2_BUF_FLAG_TSTAMP_SRC_SOE;
  bool frame_rate_control = true;  // S_PARM works (else ENOTTY)
  uint32_t max_buffers = 8;        // REQBUFS gives at most this many
};

struct FakeV4l2Frame {
  FakeV4l2Frame(cv::Mat img = {}) : image(std::move(img)) {}  // NOLINT: {image} reads best in tests
  cv::Mat image;                      // the whole frame, gray: CV_8UC1, or CV_16UC1 for Y10/Y12/Y16
  std::optional<uint32_t> sequence;   // default: one after the previous frame's (0 after STREAMON)
  bool error = false;                 // V4L2_BUF_FLAG_ERROR
  int64_t timestamp_ns = 0;           // the buffer's time stamp; 0: CLOCK_MONOTONIC at dequeue
  std::optional<uint32_t> bytesused;  // default: the encoded frame's size
};

// Counts per device path, over every plug-in of that path.
struct FakeV4l2Stats {
  int opens = 0, closes = 0, open_fds = 0;
  int streamons = 0, streamoffs = 0;
  int qbufs = 0, dqbufs = 0;  // successful ones
  int mmaps = 0, munmaps = 0, mapped = 0;
  int queued = 0;              // buffers in the device's queue now
  int held = 0;                // buffers dequeued and not queued again
  int buffers = 0;             // allocated now
  uint32_t asked_format = 0;   // pixelformat of the latest S_FMT
  uint32_t asked_buffers = 0;  // count of the latest REQBUFS
  double asked_fps = 0;        // of the latest S_PARM
  int pending = 0;             // pushed frames not yet dequeued
  bool streaming = false;
};

class FakeV4l2 final : public drivers::V4l2Syscalls {
 public:
  void plug(const std::string& path, FakeV4l2Node node = {});
  // The device goes away: open() fails with ENOENT, its open fds answer ENODEV and
  // POLLERR | POLLHUP (as a UVC camera pulled out); munmap and close still work.
  void unplug(const std::string& path);
  void push(const std::string& path, FakeV4l2Frame frame);
  // The next DQBUF fails with `err`; `swallow` takes a queued buffer away silently
  // first (the V4L2 spec allows this with EIO).
  void fail_next_dqbuf(const std::string& path, int err, bool swallow = false);
  FakeV4l2Stats stats(const std::string& path) const;
  bool wait_for(const std::string& path, const std::function<bool(const FakeV4l2Stats&)>& pred,
                std::chrono::milliseconds timeout) const;

  int open(const std::string& path, int flags) override;
  int close(int fd) override;
  int ioctl(int fd, unsigned long request, void* arg) override;
  void* mmap(size_t length, int prot, int flags, int fd, off_t offset) override;
  int munmap(void* addr, size_t length) override;
  int poll(pollfd* fds, nfds_t count, int timeout_ms) override;
  std::vector<std::string> video_nodes() override;

 private:
  enum class BufState { User, Queued };
  struct Buffer {
    std::shared_ptr<std::vector<uint8_t>> mem;
    BufState state = BufState::User;
    bool mapped = false;
  };
  struct Device {
    std::string path;
    FakeV4l2Node node;
    bool present = true;
    uint32_t fourcc = V4L2_PIX_FMT_GREY;
    int width = 640, height = 480;
    uint32_t bytesperline = 640, sizeimage = 640 * 480;
    std::vector<Buffer> buffers;
    std::deque<uint32_t> queue;
    bool streaming = false;
    uint32_t next_seq = 0;
    std::deque<FakeV4l2Frame> pending;
    int fail_errno = 0;
    bool fail_swallow = false;
  };

  int do_ioctl(Device& d, unsigned long request, void* arg);
  void encode(const Device& d, const FakeV4l2Frame& f, std::vector<uint8_t>& out, uint32_t* bytesused) const;
  void refresh(const Device& d);  // copies the live counts into stats_
  FakeV4l2Stats& stats_of(const std::string& path) { return stats_[path]; }

  mutable std::mutex mutex_;
  mutable std::condition_variable cv_;
  std::map<std::string, std::shared_ptr<Device>> nodes_;  // plugged in
  std::map<int, std::shared_ptr<Device>> fds_;
  std::map<void*, std::pair<std::shared_ptr<Device>, uint32_t>> maps_;
  std::map<std::string, FakeV4l2Stats> stats_;
  int next_fd_ = 100;
};

}  // namespace stipple::test
