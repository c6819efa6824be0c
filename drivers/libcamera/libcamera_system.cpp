// lc::Manager and lc::Camera over libcamera 0.0.3 (Debian 12). Only what that version
// declares: StreamRole (not StreamRoles as an argument type of later versions),
// CameraConfiguration::transform, ControlList::get returning std::optional.
#include <libcamera/libcamera.h>
#include <spdlog/spdlog.h>
#include <sys/mman.h>

#include <cerrno>
#include <cstring>
#include <mutex>
#include <stdexcept>

#include "drivers/libcamera/libcamera_api.hpp"

namespace stipple::drivers::lc {
namespace {

std::string errno_text(int negative_errno) {
  return std::strerror(-negative_errno);
}

StreamConfig from_libcamera(const libcamera::StreamConfiguration& s) {
  StreamConfig c;
  c.pixel_format = s.pixelFormat.toString();
  c.width = static_cast<int>(s.size.width);
  c.height = static_cast<int>(s.size.height);
  c.stride = s.stride;
  c.frame_size = s.frameSize;
  c.buffer_count = s.bufferCount;
  return c;
}

class SystemManager;

class SystemCamera final : public Camera {
 public:
  SystemCamera(std::shared_ptr<libcamera::Camera> camera, std::shared_ptr<SystemManager> manager)
      : camera_(std::move(camera)), manager_(std::move(manager)) {}
  ~SystemCamera() override { release(); }

  std::string id() const override { return camera_->id(); }

  void acquire() override {
    const int r = camera_->acquire();
    if (r < 0) throw std::runtime_error("cannot acquire \"" + id() + "\": " + errno_text(r) + " (in use elsewhere?)");
    acquired_ = true;
  }

  StreamConfig generate_configuration(StreamRole role) override {
    const auto r = role == StreamRole::Raw ? libcamera::StreamRole::Raw : libcamera::StreamRole::Viewfinder;
    config_ = camera_->generateConfiguration({r});
    if (!config_ || config_->empty())
      throw std::runtime_error("\"" + id() + "\" has no " + (role == StreamRole::Raw ? "raw" : "viewfinder") +
                               " stream");
    return from_libcamera(config_->at(0));
  }

  std::vector<std::string> formats() const override {
    std::vector<std::string> out;
    if (config_ && !config_->empty())
      for (const auto& f : config_->at(0).formats().pixelformats()) out.push_back(f.toString());
    return out;
  }

  ConfigStatus validate(StreamConfig& c) override {
    libcamera::StreamConfiguration& s = config_->at(0);
    s.pixelFormat = libcamera::PixelFormat::fromString(c.pixel_format);
    s.size = libcamera::Size(static_cast<unsigned>(c.width), static_cast<unsigned>(c.height));
    s.bufferCount = c.buffer_count;
    const auto status = config_->validate();
    c = from_libcamera(s);
    switch (status) {
      case libcamera::CameraConfiguration::Valid: return ConfigStatus::Valid;
      case libcamera::CameraConfiguration::Adjusted: return ConfigStatus::Adjusted;
      case libcamera::CameraConfiguration::Invalid: return ConfigStatus::Invalid;
    }
    return ConfigStatus::Invalid;
  }

  void configure() override {
    const int r = camera_->configure(config_.get());
    if (r < 0) throw std::runtime_error("Camera::configure: " + errno_text(r));
    stream_ = config_->at(0).stream();
  }

  size_t allocate_requests() override {
    allocator_ = std::make_unique<libcamera::FrameBufferAllocator>(camera_);
    if (const int r = allocator_->allocate(stream_); r < 0)
      throw std::runtime_error("FrameBufferAllocator::allocate: " + errno_text(r));
    for (const auto& buffer : allocator_->buffers(stream_)) {
      // Plane 0 is the image (or the Y plane); map its dmabuf from the start.
      const libcamera::FrameBuffer::Plane& plane = buffer->planes().at(0);
      Mapping m;
      m.length = static_cast<size_t>(plane.offset) + plane.length;
      m.offset = plane.offset;
      m.addr = ::mmap(nullptr, m.length, PROT_READ, MAP_SHARED, plane.fd.get(), 0);
      if (m.addr == MAP_FAILED) throw std::runtime_error("mmap of a frame buffer: " + errno_text(-errno));
      maps_.push_back(m);
      std::unique_ptr<libcamera::Request> request = camera_->createRequest(requests_.size());
      if (!request) throw std::runtime_error("Camera::createRequest failed");
      if (const int r = request->addBuffer(stream_, buffer.get()); r < 0)
        throw std::runtime_error("Request::addBuffer: " + errno_text(r));
      requests_.push_back(std::move(request));
    }
    return requests_.size();
  }

  void set_handlers(CompletionHandler completed, std::function<void()> disconnected) override {
    completed_ = std::move(completed);
    disconnected_ = std::move(disconnected);
    camera_->requestCompleted.connect(this, &SystemCamera::request_completed);
    camera_->disconnected.connect(this, &SystemCamera::camera_disconnected);
    connected_ = true;
  }

  void start(const StartControls& sc) override {
    libcamera::ControlList controls(camera_->controls());
    if (sc.frame_duration_us) {
      if (camera_->controls().count(&libcamera::controls::FrameDurationLimits)) {
        const int64_t d = *sc.frame_duration_us;
        controls.set(libcamera::controls::FrameDurationLimits, {d, d});
      } else {
        spdlog::warn("libcamera:{}: no FrameDurationLimits control: the camera's own frame rate", id());
      }
    }
    const int r = camera_->start(&controls);
    if (r < 0) throw std::runtime_error("Camera::start: " + errno_text(r));
    started_ = true;
  }

  int queue_request(uint64_t cookie) override {
    if (cookie >= requests_.size()) return -EINVAL;
    libcamera::Request* request = requests_[cookie].get();
    request->reuse(libcamera::Request::ReuseBuffers);
    return camera_->queueRequest(request);
  }

  void stop() override {
    if (!started_) return;
    started_ = false;
    camera_->stop();
  }

  void release() override {
    stop();
    if (connected_) {
      camera_->requestCompleted.disconnect(this);
      camera_->disconnected.disconnect(this);
      connected_ = false;
    }
    requests_.clear();
    for (const auto& m : maps_) ::munmap(m.addr, m.length);
    maps_.clear();
    if (allocator_) {
      if (stream_) allocator_->free(stream_);
      allocator_.reset();
    }
    stream_ = nullptr;
    config_.reset();
    if (acquired_) {
      camera_->release();
      acquired_ = false;
    }
  }

 private:
  struct Mapping {
    void* addr = nullptr;
    size_t length = 0;
    size_t offset = 0;
  };

  // libcamera's thread.
  void request_completed(libcamera::Request* request) {
    CompletedRequest c;
    c.cookie = request->cookie();
    if (request->status() == libcamera::Request::RequestCancelled) {
      c.cancelled = true;
      completed_(c);
      return;
    }
    libcamera::FrameBuffer* buffer = request->findBuffer(stream_);
    if (!buffer || c.cookie >= maps_.size()) {
      c.frame_error = true;
      completed_(c);
      return;
    }
    const libcamera::FrameMetadata& md = buffer->metadata();
    c.frame_error = md.status != libcamera::FrameMetadata::FrameSuccess;
    c.sequence = md.sequence;
    c.buffer_timestamp_ns = md.timestamp;
    if (const auto ts = request->metadata().get(libcamera::controls::SensorTimestamp)) c.sensor_timestamp_ns = *ts;
    const Mapping& m = maps_[c.cookie];
    c.data = static_cast<const uint8_t*>(m.addr) + m.offset;
    c.bytes_used = md.planes().empty() ? 0 : md.planes()[0].bytesused;
    completed_(c);
  }
  void camera_disconnected() {
    if (disconnected_) disconnected_();
  }

  std::shared_ptr<libcamera::Camera> camera_;
  std::shared_ptr<SystemManager> manager_;  // the CameraManager outlives its cameras
  std::unique_ptr<libcamera::CameraConfiguration> config_;
  libcamera::Stream* stream_ = nullptr;
  std::unique_ptr<libcamera::FrameBufferAllocator> allocator_;
  std::vector<std::unique_ptr<libcamera::Request>> requests_;
  std::vector<Mapping> maps_;
  CompletionHandler completed_;
  std::function<void()> disconnected_;
  bool acquired_ = false, started_ = false, connected_ = false;
};

class SystemManager final : public Manager, public std::enable_shared_from_this<SystemManager> {
 public:
  SystemManager() : manager_(std::make_unique<libcamera::CameraManager>()) {
    const int r = manager_->start();
    if (r < 0) throw std::runtime_error("libcamera CameraManager::start: " + errno_text(r));
  }
  ~SystemManager() override { manager_->stop(); }

  std::string version() const override { return libcamera::CameraManager::version(); }

  std::vector<CameraInfo> cameras() override {
    std::vector<CameraInfo> out;
    for (const auto& c : manager_->cameras()) {
      CameraInfo info{c->id(), ""};
      if (const auto model = c->properties().get(libcamera::properties::Model)) info.model = *model;
      out.push_back(std::move(info));
    }
    return out;
  }

  std::unique_ptr<Camera> camera(const std::string& id) override {
    std::shared_ptr<libcamera::Camera> c = manager_->get(id);
    if (!c) return nullptr;
    return std::make_unique<SystemCamera>(std::move(c), shared_from_this());
  }

 private:
  std::unique_ptr<libcamera::CameraManager> manager_;
};

}  // namespace

std::shared_ptr<Manager> system_manager() {
  // libcamera allows one CameraManager per process: every user shares this one.
  static std::mutex mutex;
  static std::weak_ptr<SystemManager> current;
  std::lock_guard lock(mutex);
  if (auto m = current.lock()) return m;
  auto m = std::make_shared<SystemManager>();
  current = m;
  return m;
}

}  // namespace stipple::drivers::lc
