#include "tests/drivers/fake_v4l2.hpp"

#include <gtest/gtest.h>
#include <sys/mman.h>

#include <algorithm>
#include <cerrno>
#include <cstring>
#include <opencv2/imgcodecs.hpp>

#include "common/types/clock.hpp"

namespace stipple::test {
namespace {

constexpr uint32_t kOffsetStep = 1u << 20;  // mmap offset of buffer i: i * step

void copy_name(__u8* dst, size_t n, const std::string& s) {
  std::memset(dst, 0, n);
  std::memcpy(dst, s.data(), std::min(n - 1, s.size()));
}

uint32_t bytes_per_pixel(uint32_t fourcc) {
  switch (fourcc) {
    case V4L2_PIX_FMT_Y10:
    case V4L2_PIX_FMT_Y12:
    case V4L2_PIX_FMT_Y16:
    case V4L2_PIX_FMT_YUYV:
    case V4L2_PIX_FMT_UYVY: return 2;
    default: return 1;
  }
}

int fail(int e) {
  errno = e;
  return -1;
}

}  // namespace

void FakeV4l2::plug(const std::string& path, FakeV4l2Node node) {
  std::lock_guard lock(mutex_);
  auto d = std::make_shared<Device>();
  d->path = path;
  d->node = std::move(node);
  nodes_[path] = d;
  stats_of(path);
  cv_.notify_all();
}

void FakeV4l2::unplug(const std::string& path) {
  std::lock_guard lock(mutex_);
  auto it = nodes_.find(path);
  if (it == nodes_.end()) return;
  it->second->present = false;
  it->second->streaming = false;
  stats_of(path).streaming = false;
  nodes_.erase(it);
  cv_.notify_all();
}

void FakeV4l2::push(const std::string& path, FakeV4l2Frame frame) {
  std::lock_guard lock(mutex_);
  auto it = nodes_.find(path);
  if (it == nodes_.end()) {
    ADD_FAILURE() << "push to absent " << path;
    return;
  }
  it->second->pending.push_back(std::move(frame));
  refresh(*it->second);
  cv_.notify_all();
}

void FakeV4l2::fail_next_dqbuf(const std::string& path, int err, bool swallow) {
  std::lock_guard lock(mutex_);
  auto it = nodes_.find(path);
  if (it == nodes_.end()) return;
  it->second->fail_errno = err;
  it->second->fail_swallow = swallow;
  cv_.notify_all();
}

FakeV4l2Stats FakeV4l2::stats(const std::string& path) const {
  std::lock_guard lock(mutex_);
  auto it = stats_.find(path);
  return it == stats_.end() ? FakeV4l2Stats{} : it->second;
}

bool FakeV4l2::wait_for(const std::string& path, const std::function<bool(const FakeV4l2Stats&)>& pred,
                        std::chrono::milliseconds timeout) const {
  std::unique_lock lock(mutex_);
  return cv_.wait_for(lock, timeout, [&] {
    auto it = stats_.find(path);
    return pred(it == stats_.end() ? FakeV4l2Stats{} : it->second);
  });
}

void FakeV4l2::refresh(const Device& d) {
  FakeV4l2Stats& s = stats_of(d.path);
  s.queued = static_cast<int>(d.queue.size());
  s.buffers = static_cast<int>(d.buffers.size());
  s.held = 0;
  for (const auto& b : d.buffers)
    if (b.state == BufState::User && d.streaming) ++s.held;
  s.pending = static_cast<int>(d.pending.size());
  s.streaming = d.streaming;
  s.mapped = 0;
  for (const auto& [addr, owner] : maps_)
    if (owner.first->path == d.path) ++s.mapped;
}

int FakeV4l2::open(const std::string& path, int /*flags*/) {
  std::lock_guard lock(mutex_);
  auto it = nodes_.find(path);
  if (it == nodes_.end()) return fail(ENOENT);
  const int fd = next_fd_++;
  fds_[fd] = it->second;
  auto& s = stats_of(path);
  ++s.opens;
  ++s.open_fds;
  cv_.notify_all();
  return fd;
}

int FakeV4l2::close(int fd) {
  std::lock_guard lock(mutex_);
  auto it = fds_.find(fd);
  if (it == fds_.end()) return fail(EBADF);
  auto& s = stats_of(it->second->path);
  ++s.closes;
  --s.open_fds;
  fds_.erase(it);
  cv_.notify_all();
  return 0;
}

void* FakeV4l2::mmap(size_t length, int /*prot*/, int flags, int fd, off_t offset) {
  std::lock_guard lock(mutex_);
  auto it = fds_.find(fd);
  if (it == fds_.end()) {
    errno = EBADF;
    return MAP_FAILED;
  }
  Device& d = *it->second;
  const auto index = static_cast<uint32_t>(offset / kOffsetStep);
  if (!d.present || !(flags & MAP_SHARED) || offset % kOffsetStep != 0 || index >= d.buffers.size() ||
      length > d.buffers[index].mem->size()) {
    errno = EINVAL;
    return MAP_FAILED;
  }
  d.buffers[index].mapped = true;
  void* addr = d.buffers[index].mem->data();
  maps_[addr] = {it->second, index};
  ++stats_of(d.path).mmaps;
  refresh(d);
  return addr;
}

int FakeV4l2::munmap(void* addr, size_t /*length*/) {
  std::lock_guard lock(mutex_);
  auto it = maps_.find(addr);
  if (it == maps_.end()) return fail(EINVAL);
  auto device = it->second.first;
  device->buffers[it->second.second].mapped = false;
  maps_.erase(it);
  ++stats_of(device->path).munmaps;
  refresh(*device);
  cv_.notify_all();
  return 0;
}

int FakeV4l2::poll(pollfd* fds, nfds_t count, int timeout_ms) {
  if (count != 1) return fail(EINVAL);
  std::unique_lock lock(mutex_);
  auto it = fds_.find(fds[0].fd);
  if (it == fds_.end()) {
    fds[0].revents = POLLNVAL;
    return 1;
  }
  const std::shared_ptr<Device> d = it->second;
  auto ready = [&]() -> short {
    if (!d->present) return POLLERR | POLLHUP;
    if (!d->streaming) return POLLERR;
    if (d->fail_errno != 0 || (!d->pending.empty() && !d->queue.empty())) return POLLIN;
    return 0;
  };
  cv_.wait_for(lock, std::chrono::milliseconds(timeout_ms), [&] { return ready() != 0; });
  fds[0].revents = ready();
  return fds[0].revents ? 1 : 0;
}

std::vector<std::string> FakeV4l2::video_nodes() {
  std::lock_guard lock(mutex_);
  std::vector<std::string> out;
  for (const auto& [path, d] : nodes_) out.push_back(path);
  return out;
}

int FakeV4l2::ioctl(int fd, unsigned long request, void* arg) {
  std::lock_guard lock(mutex_);
  auto it = fds_.find(fd);
  if (it == fds_.end()) return fail(EBADF);
  const std::shared_ptr<Device> d = it->second;
  if (!d->present) return fail(ENODEV);
  const int r = do_ioctl(*d, request, arg);
  const int e = errno;
  refresh(*d);
  cv_.notify_all();
  errno = e;
  return r;
}

int FakeV4l2::do_ioctl(Device& d, unsigned long request, void* arg) {
  FakeV4l2Stats& s = stats_of(d.path);
  switch (request) {
    case VIDIOC_QUERYCAP: {
      auto* cap = static_cast<v4l2_capability*>(arg);
      std::memset(cap, 0, sizeof *cap);
      copy_name(cap->driver, sizeof cap->driver, d.node.driver);
      copy_name(cap->card, sizeof cap->card, d.node.card);
      copy_name(cap->bus_info, sizeof cap->bus_info, d.node.bus_info);
      cap->version = 0x060100;
      cap->device_caps = d.node.device_caps;
      cap->capabilities = d.node.device_caps | V4L2_CAP_DEVICE_CAPS;
      return 0;
    }
    case VIDIOC_ENUM_FMT: {
      auto* f = static_cast<v4l2_fmtdesc*>(arg);
      if (f->type != V4L2_BUF_TYPE_VIDEO_CAPTURE || f->index >= d.node.formats.size()) return fail(EINVAL);
      f->pixelformat = d.node.formats[f->index];
      return 0;
    }
    case VIDIOC_S_FMT: {
      auto* f = static_cast<v4l2_format*>(arg);
      if (f->type != V4L2_BUF_TYPE_VIDEO_CAPTURE) return fail(EINVAL);
      if (d.streaming || !d.buffers.empty()) return fail(EBUSY);
      v4l2_pix_format& p = f->fmt.pix;
      s.asked_format = p.pixelformat;
      const auto& formats = d.node.formats;
      if (std::find(formats.begin(), formats.end(), p.pixelformat) == formats.end()) p.pixelformat = formats.at(0);
      if (d.node.size) {
        p.width = static_cast<__u32>(d.node.size->width);
        p.height = static_cast<__u32>(d.node.size->height);
      }
      p.field = V4L2_FIELD_NONE;
      if (p.pixelformat == V4L2_PIX_FMT_MJPEG) {
        p.bytesperline = 0;
        p.sizeimage = p.width * p.height * 2;
      } else {
        p.bytesperline = p.width * bytes_per_pixel(p.pixelformat) + d.node.row_padding;
        p.sizeimage = p.bytesperline * p.height;
      }
      d.fourcc = p.pixelformat;
      d.width = static_cast<int>(p.width);
      d.height = static_cast<int>(p.height);
      d.bytesperline = p.bytesperline;
      d.sizeimage = p.sizeimage;
      return 0;
    }
    case VIDIOC_S_PARM: {
      auto* p = static_cast<v4l2_streamparm*>(arg);
      if (!d.node.frame_rate_control) return fail(ENOTTY);
      const auto& t = p->parm.capture.timeperframe;
      s.asked_fps = t.numerator ? static_cast<double>(t.denominator) / t.numerator : 0.0;
      p->parm.capture.capability = V4L2_CAP_TIMEPERFRAME;
      return 0;
    }
    case VIDIOC_REQBUFS: {
      auto* r = static_cast<v4l2_requestbuffers*>(arg);
      if (r->type != V4L2_BUF_TYPE_VIDEO_CAPTURE || r->memory != V4L2_MEMORY_MMAP) return fail(EINVAL);
      if (d.streaming) return fail(EBUSY);
      s.asked_buffers = r->count;
      d.buffers.clear();
      d.queue.clear();
      r->count = std::min(r->count, d.node.max_buffers);
      for (uint32_t i = 0; i < r->count; ++i)
        d.buffers.push_back({std::make_shared<std::vector<uint8_t>>(d.sizeimage), BufState::User, false});
      return 0;
    }
    case VIDIOC_QUERYBUF: {
      auto* b = static_cast<v4l2_buffer*>(arg);
      if (b->index >= d.buffers.size()) return fail(EINVAL);
      b->length = static_cast<__u32>(d.buffers[b->index].mem->size());
      b->m.offset = b->index * kOffsetStep;
      b->flags = d.node.timestamp_flags | (d.buffers[b->index].state == BufState::Queued ? V4L2_BUF_FLAG_QUEUED : 0);
      return 0;
    }
    case VIDIOC_QBUF: {
      auto* b = static_cast<v4l2_buffer*>(arg);
      if (b->index >= d.buffers.size() || b->memory != V4L2_MEMORY_MMAP) return fail(EINVAL);
      Buffer& buf = d.buffers[b->index];
      if (buf.state == BufState::Queued) return fail(EINVAL);
      buf.state = BufState::Queued;
      d.queue.push_back(b->index);
      ++s.qbufs;
      return 0;
    }
    case VIDIOC_DQBUF: {
      auto* b = static_cast<v4l2_buffer*>(arg);
      if (!d.streaming) return fail(EINVAL);
      if (d.fail_errno != 0) {
        const int e = d.fail_errno;
        d.fail_errno = 0;
        if (d.fail_swallow && !d.queue.empty()) {
          d.buffers[d.queue.front()].state = BufState::User;
          d.queue.pop_front();
        }
        d.fail_swallow = false;
        return fail(e);
      }
      if (d.pending.empty() || d.queue.empty()) return fail(EAGAIN);
      const FakeV4l2Frame f = std::move(d.pending.front());
      d.pending.pop_front();
      const uint32_t index = d.queue.front();
      d.queue.pop_front();
      Buffer& buf = d.buffers[index];
      buf.state = BufState::User;
      uint32_t used = 0;
      encode(d, f, *buf.mem, &used);
      const uint32_t seq = f.sequence ? *f.sequence : d.next_seq;
      d.next_seq = seq + 1;
      const int64_t ts = f.timestamp_ns ? f.timestamp_ns : now_ns();
      std::memset(b, 0, sizeof *b);
      b->type = V4L2_BUF_TYPE_VIDEO_CAPTURE;
      b->memory = V4L2_MEMORY_MMAP;
      b->index = index;
      b->bytesused = f.bytesused ? *f.bytesused : used;
      b->length = static_cast<__u32>(buf.mem->size());
      b->flags = d.node.timestamp_flags | (f.error ? V4L2_BUF_FLAG_ERROR : 0);
      b->field = V4L2_FIELD_NONE;
      b->sequence = seq;
      b->timestamp.tv_sec = ts / 1'000'000'000;
      b->timestamp.tv_usec = (ts % 1'000'000'000) / 1000;
      ++s.dqbufs;
      return 0;
    }
    case VIDIOC_STREAMON: {
      if (d.buffers.empty()) return fail(EINVAL);
      d.streaming = true;
      d.next_seq = 0;
      ++s.streamons;
      return 0;
    }
    case VIDIOC_STREAMOFF: {
      d.streaming = false;
      for (auto& b : d.buffers) b.state = BufState::User;
      d.queue.clear();
      ++s.streamoffs;
      return 0;
    }
    default: return fail(ENOTTY);
  }
}

void FakeV4l2::encode(const Device& d, const FakeV4l2Frame& f, std::vector<uint8_t>& out, uint32_t* bytesused) const {
  const cv::Mat& img = f.image;
  if (img.cols != d.width || img.rows != d.height) {
    ADD_FAILURE() << "pushed a " << img.cols << "x" << img.rows << " frame to a " << d.width << "x" << d.height
                  << " format";
    *bytesused = 0;
    return;
  }
  if (d.fourcc == V4L2_PIX_FMT_MJPEG) {
    std::vector<uint8_t> jpg;
    cv::imencode(".jpg", img, jpg, {cv::IMWRITE_JPEG_QUALITY, 100});
    if (jpg.size() > out.size()) ADD_FAILURE() << "JPEG larger than the buffer";
    std::copy_n(jpg.begin(), std::min(jpg.size(), out.size()), out.begin());
    *bytesused = static_cast<uint32_t>(jpg.size());
    return;
  }
  std::fill(out.begin(), out.end(), uint8_t{0xEE});  // padding a driver must skip
  const bool wide = d.fourcc == V4L2_PIX_FMT_Y10 || d.fourcc == V4L2_PIX_FMT_Y12 || d.fourcc == V4L2_PIX_FMT_Y16;
  if (wide != (img.type() == CV_16UC1)) ADD_FAILURE() << "image type does not fit the fake's format";
  for (int y = 0; y < d.height; ++y) {
    uint8_t* row = out.data() + static_cast<size_t>(y) * d.bytesperline;
    for (int x = 0; x < d.width; ++x) {
      switch (d.fourcc) {
        case V4L2_PIX_FMT_Y10:
        case V4L2_PIX_FMT_Y12:
        case V4L2_PIX_FMT_Y16: {
          const uint16_t v = img.at<uint16_t>(y, x);
          row[2 * x] = static_cast<uint8_t>(v & 0xff);
          row[2 * x + 1] = static_cast<uint8_t>(v >> 8);
          break;
        }
        case V4L2_PIX_FMT_YUYV:
          row[2 * x] = img.at<uint8_t>(y, x);
          row[2 * x + 1] = static_cast<uint8_t>(0x40 + ((x * 37 + y) & 0x7f));  // chroma: anything but Y
          break;
        case V4L2_PIX_FMT_UYVY:
          row[2 * x] = static_cast<uint8_t>(0x40 + ((x * 37 + y) & 0x7f));
          row[2 * x + 1] = img.at<uint8_t>(y, x);
          break;
        default: row[x] = img.at<uint8_t>(y, x); break;
      }
    }
  }
  *bytesused = d.sizeimage;
}

}  // namespace stipple::test
