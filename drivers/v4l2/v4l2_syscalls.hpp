#pragma once
// The V4L2 driver's only way to the kernel: the six system calls it makes, plus the
// list of device nodes, behind one small interface. The kernel implementation is a
// pass-through; tests substitute a fake device (tests/drivers/fake_v4l2.hpp) and so
// drive the whole streaming loop, unplug included, without /dev/video*.
//
// Every function keeps its system call's contract: the same arguments, the same
// result, -1 (MAP_FAILED for mmap) with errno set on failure.
//
// Threads: the kernel implementation is stateless and thread-safe. A driver calls it
// from its constructing thread until start(), then only from its capture thread;
// `stipple cameras` may call it from another thread at the same time, so fakes must
// be thread-safe too.
#include <poll.h>
#include <sys/types.h>

#include <memory>
#include <string>
#include <vector>

namespace stipple::drivers {

class V4l2Syscalls {
 public:
  virtual ~V4l2Syscalls() = default;
  virtual int open(const std::string& path, int flags) = 0;
  virtual int close(int fd) = 0;
  virtual int ioctl(int fd, unsigned long request, void* arg) = 0;
  virtual void* mmap(size_t length, int prot, int flags, int fd, off_t offset) = 0;
  virtual int munmap(void* addr, size_t length) = 0;
  virtual int poll(pollfd* fds, nfds_t count, int timeout_ms) = 0;
  // Device nodes to search by bus_info and to list: /dev/video* in name order.
  virtual std::vector<std::string> video_nodes() = 0;
};

// The kernel: ::open, ::close, ::ioctl (repeated on EINTR), ::mmap, ::munmap, ::poll.
std::shared_ptr<V4l2Syscalls> kernel_v4l2();

}  // namespace stipple::drivers
