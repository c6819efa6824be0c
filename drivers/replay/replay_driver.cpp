#include "drivers/replay/replay_driver.hpp"

#include <spdlog/spdlog.h>

#include <algorithm>
#include <atomic>
#include <condition_variable>
#include <mutex>
#include <thread>

#include "common/log/thread_name.hpp"
#include "common/types/error.hpp"

namespace stipple::drivers {
namespace {

// State shared by the two streams of one capture: lockstep and pacing.
class ReplaySession {
 public:
  ReplaySession(const ReplayOptions& options, const Capture& capture) : options_(options), capture_(capture) {
    const auto& pairs = capture_.manifest.pairs;
    uint64_t lo = UINT64_MAX, hi = 0;
    for (const auto& p : pairs)
      for (const auto* f : {&p.left, &p.right}) {
        lo = std::min(lo, f->frame_id);
        hi = std::max(hi, f->frame_id);
      }
    id_span_ = pairs.empty() ? 1 : hi - lo + 1;
    uint64_t cap_lo = UINT64_MAX, cap_hi = 0;
    for (const auto& p : pairs) {
      cap_lo = std::min(cap_lo, p.capture_id);
      cap_hi = std::max(cap_hi, p.capture_id);
    }
    capture_span_ = pairs.empty() ? 1 : cap_hi - cap_lo + 1;
    const int64_t t0 = pairs.empty() ? 0 : pairs.front().left.timestamp_ns;
    const int64_t t1 = pairs.empty() ? 0 : pairs.back().left.timestamp_ns;
    const int64_t mean_period = pairs.size() > 1 ? (t1 - t0) / static_cast<int64_t>(pairs.size() - 1) : 0;
    period_ns_ = mean_period > 0 ? mean_period : options_.period_ns;
    duration_ns_ = (t1 - t0) + period_ns_;
  }

  size_t total() const {
    const size_t n = capture_.manifest.pairs.size();
    if (n == 0) return 0;
    if (!options_.loop) return options_.max_captures ? std::min<size_t>(n, options_.max_captures) : n;
    return options_.max_captures ? options_.max_captures : SIZE_MAX;
  }

  // Waits until side `s` may deliver frame k (the other side delivered k-1) and its
  // time has come. False when stopped.
  bool wait_turn(Side s, size_t k) {
    std::unique_lock lock(mutex_);
    const int other = 1 - static_cast<int>(s);
    cv_.wait(lock, [&] { return stopped_ || delivered_[other] >= k; });
    if (stopped_) return false;
    if (options_.pace == ReplayPace::RealTime) {
      if (!started_) {
        started_ = true;
        start_ = std::chrono::steady_clock::now();
      }
      const auto due = start_ + std::chrono::nanoseconds(static_cast<int64_t>(
                                    static_cast<double>(timestamp(k, s) - timestamp(0, s)) / options_.rate));
      cv_.wait_until(lock, due, [&] { return stopped_; });
    }
    return !stopped_;
  }

  void done(Side s, size_t k) {
    std::lock_guard lock(mutex_);
    delivered_[static_cast<int>(s)] = k + 1;
    cv_.notify_all();
  }

  void stop() {
    std::lock_guard lock(mutex_);
    stopped_ = true;
    cv_.notify_all();
  }
  // A stream starts; the first of the two to start resets the session.
  void begin() {
    std::lock_guard lock(mutex_);
    if (running_++ == 0) {
      stopped_ = false;
      started_ = false;
      delivered_[0] = delivered_[1] = 0;
    }
  }
  void end() {
    std::lock_guard lock(mutex_);
    --running_;
  }

  const CaptureFrame& frame(size_t k, Side s) const {
    const auto& p = capture_.manifest.pairs[k % capture_.manifest.pairs.size()];
    return s == Side::Left ? p.left : p.right;
  }
  uint64_t loop_of(size_t k) const { return k / capture_.manifest.pairs.size(); }
  int64_t timestamp(size_t k, Side s) const {
    return frame(k, s).timestamp_ns + static_cast<int64_t>(loop_of(k)) * duration_ns_;
  }
  uint64_t frame_id(size_t k, Side s) const { return frame(k, s).frame_id + loop_of(k) * id_span_; }
  // The recorded capture id, so that the sampler's seed is the live one; loops
  // continue above the recorded range.
  uint64_t capture_id(size_t k) const {
    return capture_.manifest.pairs[k % capture_.manifest.pairs.size()].capture_id + loop_of(k) * capture_span_;
  }
  const Capture& capture() const { return capture_; }
  size_t pairs() const { return capture_.manifest.pairs.size(); }
  // Room for `bytes` more of decoded frames in the loop cache (both sides share it).
  bool reserve_cache(size_t bytes) {
    if (!options_.loop) return false;
    std::lock_guard lock(mutex_);
    if (cached_bytes_ + bytes > options_.cache_mib << 20) return false;
    cached_bytes_ += bytes;
    return true;
  }

 private:
  ReplayOptions options_;
  const Capture& capture_;
  uint64_t id_span_ = 1, capture_span_ = 1;
  int64_t period_ns_ = 0, duration_ns_ = 0;
  std::mutex mutex_;
  std::condition_variable cv_;
  bool stopped_ = false, started_ = false;
  int running_ = 0;
  std::chrono::steady_clock::time_point start_;
  size_t delivered_[2] = {0, 0};
  size_t cached_bytes_ = 0;
};

class ReplayCamera final : public CameraDriver {
 public:
  ReplayCamera(std::shared_ptr<ReplaySession> session, Side side) : session_(std::move(session)), side_(side) {}
  ~ReplayCamera() override { ReplayCamera::stop(); }

  std::string describe() const override {
    const auto& cam = session_->capture().manifest.cameras[static_cast<int>(side_)];
    return std::string("replay:") + (side_ == Side::Left ? "left" : "right") + ":" + cam.serial;
  }

  void start(FrameSink sink) override {
    if (thread_.joinable()) return;
    session_->begin();
    state_ = DriverState::Streaming;
    thread_ = std::thread([this, sink = std::move(sink)] {
      name_this_thread("replay");
      run(sink);
    });
  }

  void stop() override {
    if (!thread_.joinable()) return;
    session_->stop();  // the rig stops both streams together
    thread_.join();
    session_->end();
    if (state_ != DriverState::Finished) state_ = DriverState::Stopped;
  }

  DriverState state() const override { return state_; }
  DriverCounters counters() const override {
    std::lock_guard lock(counters_mutex_);
    return counters_;
  }

 private:
  void run(const FrameSink& sink) {
    const Capture& cap = session_->capture();
    const int bits = cap.manifest.cameras[static_cast<int>(side_)].bit_depth;
    const size_t total = session_->total();
    for (size_t k = 0; k < total; ++k) {
      if (!session_->wait_turn(side_, k)) return;
      Frame f;
      f.side = side_;
      f.bit_depth = bits;
      f.clock = cap.manifest.clock;
      f.frame_id = session_->frame_id(k, side_);
      f.timestamp_ns = session_->timestamp(k, side_);
      f.capture_id = session_->capture_id(k);
      bool ok = true;
      try {
        f.image = image(k);
      } catch (const InputError& e) {
        // A corrupt frame skips this capture; the stream goes on.
        spdlog::warn("replay: skipping frame {}: {}", k, e.what());
        ok = false;
        std::lock_guard lock(counters_mutex_);
        ++counters_.failures;
      }
      if (ok) {
        f.host_arrival_ns = now_ns();
        {
          std::lock_guard lock(counters_mutex_);
          ++counters_.delivered;
        }
        sink(std::move(f));
      }
      session_->done(side_, k);
    }
    state_ = DriverState::Finished;
  }

  // Frame k's image: decoded, or a copy of its decoding in an earlier pass (a copy, so
  // that no consumer can alter what the next pass delivers).
  cv::Mat image(size_t k) {
    const size_t i = k % session_->pairs();
    if (cache_.size() <= i) cache_.resize(session_->pairs());
    if (!cache_[i].empty()) return cache_[i].clone();
    const Capture& cap = session_->capture();
    cv::Mat m = read_capture_image(cap.image_path(session_->frame(k, side_).image), cap.calibration.image_size);
    if (session_->reserve_cache(m.total() * m.elemSize())) {
      cache_[i] = m;
      return m.clone();
    }
    return m;
  }

  std::shared_ptr<ReplaySession> session_;
  Side side_;
  std::vector<cv::Mat> cache_;  // by pair index: decoded images kept for later passes
  std::thread thread_;
  std::atomic<DriverState> state_{DriverState::Stopped};
  mutable std::mutex counters_mutex_;
  DriverCounters counters_;
};

}  // namespace

std::vector<std::unique_ptr<CameraDriver>> make_replay_cameras(const ReplayOptions& options, const Capture& capture) {
  if (!(options.rate > 0)) throw InputError("replay rate", "must be positive, got " + std::to_string(options.rate));
  auto session = std::make_shared<ReplaySession>(options, capture);
  std::vector<std::unique_ptr<CameraDriver>> cams;
  cams.push_back(std::make_unique<ReplayCamera>(session, Side::Left));
  cams.push_back(std::make_unique<ReplayCamera>(session, Side::Right));
  return cams;
}

}  // namespace stipple::drivers
