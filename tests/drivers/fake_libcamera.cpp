#include "tests/drivers/fake_libcamera.hpp"

#include <gtest/gtest.h>

#include <algorithm>
#include <cerrno>
#include <stdexcept>

namespace stipple::test {
namespace {

using drivers::lc::CompletedRequest;
using drivers::lc::ConfigStatus;
using drivers::lc::StreamConfig;

unsigned row_bytes(const std::string& format, int width) {
  const auto w = static_cast<unsigned>(width);
  if (format == "R10" || format == "R12" || format == "YUYV") return 2 * w;
  if (format == "R10_CSI2P") return w * 5 / 4;
  if (format == "XRGB8888") return 4 * w;
  return w;  // R8, SRGGB8, ...
}

// Writes a gray image into plane memory in `c`'s format.
void encode(const StreamConfig& c, const cv::Mat& img, std::vector<uint8_t>& out) {
  std::fill(out.begin(), out.end(), uint8_t{0xEE});
  if (img.cols != c.width || img.rows != c.height) {
    ADD_FAILURE() << "a " << img.cols << "x" << img.rows << " image for a " << c.width << "x" << c.height << " stream";
    return;
  }
  for (int y = 0; y < c.height; ++y) {
    uint8_t* row = out.data() + static_cast<size_t>(y) * c.stride;
    if (c.pixel_format == "R10" || c.pixel_format == "R12") {
      for (int x = 0; x < c.width; ++x) {
        const uint16_t v = img.at<uint16_t>(y, x);
        row[2 * x] = static_cast<uint8_t>(v & 0xff);
        row[2 * x + 1] = static_cast<uint8_t>(v >> 8);
      }
    } else if (c.pixel_format == "R10_CSI2P") {
      for (int x = 0; x < c.width; x += 4) {
        uint8_t* p = row + x / 4 * 5;
        p[4] = 0;
        for (int i = 0; i < 4; ++i) {
          const uint16_t v = img.at<uint16_t>(y, x + i);
          p[i] = static_cast<uint8_t>(v >> 2);
          p[4] = static_cast<uint8_t>(p[4] | ((v & 3) << (2 * i)));
        }
      }
    } else if (c.pixel_format == "YUYV") {
      for (int x = 0; x < c.width; ++x) {
        row[2 * x] = img.at<uint8_t>(y, x);
        row[2 * x + 1] = static_cast<uint8_t>(0x30 + (x & 0x3f));
      }
    } else {
      std::copy_n(img.ptr<uint8_t>(y), c.width, row);
    }
  }
}

}  // namespace

// The lc::Camera the driver owns; its state lives in FakeCameraState.
class FakeCamera final : public drivers::lc::Camera {
 public:
  explicit FakeCamera(std::shared_ptr<FakeCameraState> s) : s_(std::move(s)) {}
  ~FakeCamera() override {
    bool acquired;
    {
      std::lock_guard lock(s_->mutex_);
      acquired = s_->acquired_;
    }
    if (acquired) release();
  }

  std::string id() const override { return s_->id_; }

  void acquire() override {
    std::lock_guard lock(s_->mutex_);
    if (s_->spec_.busy || s_->acquired_) throw std::runtime_error("cannot acquire \"" + s_->id_ + "\": busy");
    s_->acquired_ = true;
    ++s_->stats_.acquires;
  }

  StreamConfig generate_configuration(drivers::lc::StreamRole) override {
    std::lock_guard lock(s_->mutex_);
    StreamConfig c;
    c.pixel_format = s_->spec_.formats.at(0);
    c.width = 640;
    c.height = 480;
    c.buffer_count = 4;
    return c;
  }

  std::vector<std::string> formats() const override {
    std::lock_guard lock(s_->mutex_);
    return s_->spec_.formats;
  }

  ConfigStatus validate(StreamConfig& c) override {
    std::lock_guard lock(s_->mutex_);
    const FakeCameraSpec& spec = s_->spec_;
    s_->stats_.asked_format = c.pixel_format;
    s_->stats_.asked_buffers = c.buffer_count;
    if (spec.invalid) return ConfigStatus::Invalid;
    bool adjusted = false;
    if (std::find(spec.formats.begin(), spec.formats.end(), c.pixel_format) == spec.formats.end()) {
      c.pixel_format = spec.formats.at(0);
      adjusted = true;
    }
    if (spec.size && (c.width != spec.size->width || c.height != spec.size->height)) {
      c.width = spec.size->width;
      c.height = spec.size->height;
      adjusted = true;
    }
    if (c.buffer_count > spec.max_buffers) {
      c.buffer_count = spec.max_buffers;
      adjusted = true;
    }
    c.stride = row_bytes(c.pixel_format, c.width) + spec.row_padding;
    c.frame_size = c.stride * static_cast<unsigned>(c.height);
    s_->config_ = c;
    return adjusted ? ConfigStatus::Adjusted : ConfigStatus::Valid;
  }

  void configure() override {
    std::lock_guard lock(s_->mutex_);
    ++s_->stats_.configures;
  }

  size_t allocate_requests() override {
    std::lock_guard lock(s_->mutex_);
    s_->planes_.assign(s_->config_.buffer_count, std::vector<uint8_t>(s_->config_.frame_size));
    s_->stats_.requests = s_->planes_.size();
    return s_->planes_.size();
  }

  void set_handlers(CompletionHandler completed, std::function<void()> disconnected) override {
    std::lock_guard lock(s_->mutex_);
    s_->completed_ = std::move(completed);
    s_->disconnected_ = std::move(disconnected);
  }

  void start(const drivers::lc::StartControls& controls) override {
    std::lock_guard lock(s_->mutex_);
    s_->running_ = true;
    s_->next_seq_ = 0;
    s_->stats_.running = true;
    s_->stats_.frame_duration_us = controls.frame_duration_us;
    ++s_->stats_.starts;
  }

  int queue_request(uint64_t cookie) override {
    std::lock_guard lock(s_->mutex_);
    if (!s_->running_) return -EACCES;
    if (cookie >= s_->planes_.size()) return -EINVAL;
    if (std::find(s_->queued_.begin(), s_->queued_.end(), cookie) != s_->queued_.end()) return -EBUSY;
    s_->queued_.push_back(cookie);
    ++s_->stats_.queue_calls;
    s_->stats_.queued_now = static_cast<int>(s_->queued_.size());
    s_->cv_.notify_all();
    return 0;
  }

  void stop() override {
    std::lock_guard calls(s_->call_mutex_);
    std::deque<uint64_t> cancelled;
    CompletionHandler handler;
    {
      std::lock_guard lock(s_->mutex_);
      if (!s_->running_) return;
      s_->running_ = false;
      s_->stats_.running = false;
      cancelled.swap(s_->queued_);
      s_->stats_.queued_now = 0;
      handler = s_->completed_;
      ++s_->stats_.stops;
    }
    for (uint64_t cookie : cancelled) {
      CompletedRequest r;
      r.cookie = cookie;
      r.cancelled = true;
      if (handler) handler(r);
      std::lock_guard lock(s_->mutex_);
      ++s_->stats_.cancelled;
    }
  }

  void release() override {
    stop();
    std::lock_guard lock(s_->mutex_);
    if (!s_->acquired_) return;
    s_->acquired_ = false;
    s_->completed_ = nullptr;
    s_->disconnected_ = nullptr;
    s_->planes_.clear();
    s_->stats_.requests = 0;
    ++s_->stats_.releases;
  }

 private:
  std::shared_ptr<FakeCameraState> s_;
};

bool FakeCameraState::complete(const FakeRequestSpec& spec, std::chrono::nanoseconds* took) {
  std::lock_guard calls(call_mutex_);
  CompletedRequest r;
  drivers::lc::Camera::CompletionHandler handler;
  {
    std::lock_guard lock(mutex_);
    if (!running_ || queued_.empty() || !completed_) return false;
    r.cookie = queued_.front();
    queued_.pop_front();
    stats_.queued_now = static_cast<int>(queued_.size());
    std::vector<uint8_t>& plane = planes_.at(r.cookie);
    if (!spec.image.empty()) encode(config_, spec.image, plane);
    r.frame_error = spec.frame_error;
    r.sequence = spec.sequence ? *spec.sequence : next_seq_;
    next_seq_ = r.sequence + 1;
    r.sensor_timestamp_ns = spec.sensor_timestamp_ns;
    r.buffer_timestamp_ns = spec.buffer_timestamp_ns;
    r.data = plane.data();
    r.bytes_used = plane.size();
    handler = completed_;
  }
  const auto t0 = std::chrono::steady_clock::now();
  handler(r);  // outside mutex_: the handler requeues
  if (took) *took = std::chrono::steady_clock::now() - t0;
  std::lock_guard lock(mutex_);
  ++stats_.completed;
  cv_.notify_all();
  return true;
}

bool FakeCameraState::cancel_one() {
  std::lock_guard calls(call_mutex_);
  CompletedRequest r;
  drivers::lc::Camera::CompletionHandler handler;
  {
    std::lock_guard lock(mutex_);
    if (!running_ || queued_.empty() || !completed_) return false;
    r.cookie = queued_.front();
    queued_.pop_front();
    stats_.queued_now = static_cast<int>(queued_.size());
    r.cancelled = true;
    handler = completed_;
  }
  handler(r);
  std::lock_guard lock(mutex_);
  ++stats_.cancelled;
  return true;
}

void FakeCameraState::disconnect() {
  std::function<void()> d;
  {
    std::lock_guard lock(mutex_);
    d = disconnected_;
  }
  if (d) d();
}

FakeCameraStats FakeCameraState::stats() const {
  std::lock_guard lock(mutex_);
  return stats_;
}

bool FakeCameraState::wait_for_queued(int n, std::chrono::milliseconds timeout) const {
  std::unique_lock lock(mutex_);
  return cv_.wait_for(lock, timeout, [&] { return running_ && static_cast<int>(queued_.size()) >= n; });
}

std::shared_ptr<FakeCameraState> FakeManager::add(const std::string& id, FakeCameraSpec spec) {
  std::lock_guard lock(mutex_);
  auto it = cameras_.find(id);
  if (it != cameras_.end()) return it->second;
  auto s = std::make_shared<FakeCameraState>(id, std::move(spec));
  cameras_[id] = s;
  return s;
}

void FakeManager::add(const std::shared_ptr<FakeCameraState>& camera) {
  std::lock_guard lock(mutex_);
  cameras_[camera->id()] = camera;
}

void FakeManager::remove(const std::string& id) {
  std::lock_guard lock(mutex_);
  cameras_.erase(id);
}

std::vector<drivers::lc::CameraInfo> FakeManager::cameras() {
  std::lock_guard lock(mutex_);
  std::vector<drivers::lc::CameraInfo> out;
  for (const auto& [id, s] : cameras_) out.push_back({id, "Fake sensor"});
  return out;
}

std::unique_ptr<drivers::lc::Camera> FakeManager::camera(const std::string& id) {
  std::lock_guard lock(mutex_);
  auto it = cameras_.find(id);
  if (it == cameras_.end()) return nullptr;
  return std::make_unique<FakeCamera>(it->second);
}

}  // namespace stipple::test
