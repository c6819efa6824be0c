#pragma once
// A fake libcamera for the libcamera driver's tests (drivers/libcamera/libcamera_api.hpp):
// a manager whose cameras come and go, and cameras that validate a configuration the
// way the test says (adjusting format, size or buffer count, or refusing it), keep the
// queued requests in order, and complete them when the test says so — on the test's
// thread, which plays libcamera's — filling plane 0 with the test's image in the
// configured format. stop() completes the queued requests as cancelled before it
// returns, as libcamera does.
//
// Thread-safe: the driver's capture thread, the test thread (completing requests) and
// the handler's requeues run concurrently. Handler calls and stop() are serialized,
// like libcamera's own thread.
#include <chrono>
#include <condition_variable>
#include <deque>
#include <map>
#include <memory>
#include <mutex>
#include <opencv2/core/mat.hpp>
#include <optional>
#include <string>
#include <vector>

#include "drivers/libcamera/libcamera_api.hpp"

namespace stipple::test {

struct FakeCameraSpec {
  std::vector<std::string> formats = {"R8", "YUYV"};  // validate() replaces others by formats[0]
  std::optional<cv::Size> size;                       // validate() adjusts every size to this
  unsigned max_buffers = 8;                           // validate() clamps the buffer count
  bool invalid = false;                               // validate() answers Invalid
  unsigned row_padding = 0;                           // stride = packed row + this
  bool busy = false;                                  // acquire() fails
};

struct FakeRequestSpec {
  FakeRequestSpec(cv::Mat img = {}) : image(std::move(img)) {}  // NOLINT: {image} reads best in tests
  cv::Mat image;                                                // gray: CV_8UC1, or CV_16UC1 for R10/R12
  std::optional<uint32_t> sequence;                             // default: one after the previous
  bool frame_error = false;
  std::optional<int64_t> sensor_timestamp_ns;
  uint64_t buffer_timestamp_ns = 0;
};

struct FakeCameraStats {
  int acquires = 0, releases = 0, configures = 0, starts = 0, stops = 0;
  int queued_now = 0;        // requests queued in the camera
  int queue_calls = 0;       // successful queue_request calls
  int cancelled = 0;         // requests completed as cancelled
  int completed = 0;         // requests completed with a frame (or a frame error)
  size_t requests = 0;       // allocated
  std::string asked_format;  // of the latest validate()
  unsigned asked_buffers = 0;
  std::optional<int64_t> frame_duration_us;  // of the latest start()
  bool running = false;
};

// The state of one fake camera, shared by the manager, the lc::Camera objects the
// driver opens and the test.
class FakeCameraState {
 public:
  FakeCameraState(std::string id, FakeCameraSpec spec) : id_(std::move(id)), spec_(std::move(spec)) {}

  // Completes the oldest queued request; false when none is queued. `took` gets how
  // long the driver's handler ran.
  bool complete(const FakeRequestSpec& spec, std::chrono::nanoseconds* took = nullptr);
  // Completes the oldest queued request as cancelled (the handler must not requeue it).
  bool cancel_one();
  void disconnect();
  FakeCameraStats stats() const;
  bool wait_for_queued(int n, std::chrono::milliseconds timeout) const;
  const std::string& id() const { return id_; }

 private:
  friend class FakeCamera;
  mutable std::mutex mutex_;  // the fields below
  mutable std::condition_variable cv_;
  std::mutex call_mutex_;  // serializes handler calls and stop(), like libcamera's thread
  std::string id_;
  FakeCameraSpec spec_;
  drivers::lc::StreamConfig config_;
  bool acquired_ = false, running_ = false;
  std::vector<std::vector<uint8_t>> planes_;
  std::deque<uint64_t> queued_;
  drivers::lc::Camera::CompletionHandler completed_;
  std::function<void()> disconnected_;
  uint32_t next_seq_ = 0;
  FakeCameraStats stats_;
};

class FakeManager final : public drivers::lc::Manager {
 public:
  std::shared_ptr<FakeCameraState> add(const std::string& id, FakeCameraSpec spec = {});
  void add(const std::shared_ptr<FakeCameraState>& camera);  // plugged in again
  void remove(const std::string& id);
  std::string version() const override { return "fake"; }
  std::vector<drivers::lc::CameraInfo> cameras() override;
  std::unique_ptr<drivers::lc::Camera> camera(const std::string& id) override;

 private:
  std::mutex mutex_;
  std::map<std::string, std::shared_ptr<FakeCameraState>> cameras_;
};

}  // namespace stipple::test
