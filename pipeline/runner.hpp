#pragma once
// The runner: what turns a stream of frame pairs into a stream of clouds. It owns the
// threads, queues and drop policy around the pipeline; stages never see them.
// Implementations: SerialRunner (here: the caller's thread) and, later, a streaming
// runner with concurrent stages.
#include <atomic>
#include <functional>
#include <memory>
#include <mutex>

#include "common/types/frame.hpp"
#include "common/types/sample_cloud.hpp"
#include "pipeline/pipeline.hpp"

namespace stipple::pipeline {

// Metadata of the capture a cloud belongs to (the pair without its images).
struct CaptureInfo {
  uint64_t capture_id = 0;
  int64_t timestamp_ns = 0;
  Clock clock = Clock::HostMonotonic;
  int64_t host_arrival_ns = 0;
};

struct RunnerCounters {
  uint64_t submitted = 0;
  uint64_t processed = 0;
  uint64_t dropped = 0;  // captures dropped because work backed up
  uint64_t failed = 0;   // captures whose processing threw
};

class Runner {
 public:
  // Receives each cloud; runs on a runner thread (SerialRunner: the submitter's).
  using CloudSink = std::function<void(const CaptureInfo&, SampleCloud&&)>;
  virtual ~Runner() = default;

  // Thread-safe. May block (SerialRunner) or queue and drop (streaming runner).
  virtual void submit(FramePair&& pair) = 0;
  // Replaces the sampler settings for captures submitted from now on.
  virtual void set_sampler(const SamplerOptions& sampler) = 0;
  // Finishes or abandons work in flight; no sink call runs after it returns.
  virtual void stop() = 0;
  // Lock-free: safe to call from the cloud sink.
  virtual RunnerCounters counters() const = 0;
};

// Processes each pair on the thread that submits it, one at a time.
class SerialRunner final : public Runner {
 public:
  SerialRunner(std::shared_ptr<const Pipeline> pipeline, CloudSink sink);
  void submit(FramePair&& pair) override;
  void set_sampler(const SamplerOptions& sampler) override;
  void stop() override;
  RunnerCounters counters() const override;

 private:
  std::shared_ptr<const Pipeline> pipeline_;
  CloudSink sink_;
  std::mutex mutex_;  // one capture at a time
  std::mutex sampler_mutex_;
  SamplerOptions sampler_;
  std::atomic<uint64_t> submitted_{0}, processed_{0}, dropped_{0}, failed_{0};
  std::atomic<bool> stopped_{false};
  CancelToken cancel_;
};

}  // namespace stipple::pipeline
