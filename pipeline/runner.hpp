#pragma once
// The runner: what turns a stream of frame pairs into a stream of clouds. It owns the
// threads, queues and drop policy around the pipeline; stages never see them.
// Implementations: SerialRunner (here: the caller's thread) and StreamingRunner
// (pipeline/streaming_runner.hpp: concurrent stages, bounded queues).
//
// Times: stage times are wall milliseconds; latency runs from FramePair::host_arrival_ns
// (CLOCK_MONOTONIC, arrival of the later frame) to the return of the cloud sink, which
// in stippled is the publish.
#include <atomic>
#include <cstdint>
#include <functional>
#include <map>
#include <memory>
#include <mutex>
#include <string>
#include <vector>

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
  uint64_t processed = 0;  // clouds given to the sink
  uint64_t dropped = 0;    // captures dropped because work backed up (or submitted after stop)
  uint64_t failed = 0;     // captures whose processing threw
  uint64_t cancelled = 0;  // captures abandoned by stop() while being sampled
  uint64_t resampled = 0;  // samplings restarted because the sampler settings changed meanwhile
};

// p50/p99 over the last `capacity` values. Thread-safe (one mutex; add() is O(1)).
class PercentileWindow {
 public:
  struct Summary {
    double p50 = 0, p99 = 0, max = 0;  // over the window; 0 when empty
    uint64_t count = 0;                // values in the window
  };
  explicit PercentileWindow(size_t capacity = 256) : capacity_(capacity) { ring_.reserve(capacity); }
  void add(double v);
  Summary summary() const;

 private:
  size_t capacity_;
  mutable std::mutex mutex_;
  std::vector<double> ring_;
  size_t next_ = 0;
};

// A bounded queue as the runner reports it.
struct QueueStats {
  std::string name;
  size_t depth = 0;      // items now
  size_t bound = 0;      // items it may ever hold
  size_t max_depth = 0;  // most items it held since start (never above bound)
};

// A runner thread's liveness: stippled's watchdog pings only while every beat is fresh.
struct ThreadBeat {
  std::string name;
  int64_t last_ns = 0;  // CLOCK_MONOTONIC of its last beat: between captures at least every 200 ms
  bool busy = false;    // inside a stage (the beat is the stage's start)
};

struct RunnerStats {
  RunnerCounters counters;
  std::map<std::string, PercentileWindow::Summary> stages_ms;  // per pipeline stage, plus "sample" and "sink"
  PercentileWindow::Summary latency_ms;                        // host arrival -> sink returned
  std::vector<QueueStats> queues;
  std::vector<ThreadBeat> threads;  // empty: no threads of its own
};

// What a runner runs on each capture: the pipeline's two halves. The default is a
// Pipeline's surface() and sample(); tests substitute controllable fakes.
struct RunnerStages {
  std::function<Surface(const FramePair&, StageTimes*)> surface;
  std::function<SampleCloud(const Surface&, uint64_t capture_id, const SamplerOptions&, const CancelToken*)> sample;
  SamplerOptions sampler;  // the initial sampler settings
};
RunnerStages stages_of(std::shared_ptr<const Pipeline> pipeline);

class Runner {
 public:
  // Receives each cloud in capture order; runs on a runner thread (SerialRunner: the
  // submitter's). Must not call back into the runner.
  using CloudSink = std::function<void(const CaptureInfo&, SampleCloud&&)>;
  virtual ~Runner() = default;

  // Thread-safe. May block (SerialRunner, StreamingRunner in Block mode) or queue and
  // drop the oldest waiting capture.
  virtual void submit(FramePair&& pair) = 0;
  // Thread-safe. Replaces the sampler settings: when it returns, every cloud the sink
  // receives from then on was sampled with them (a sampling in flight is restarted).
  virtual void set_sampler(const SamplerOptions& sampler) = 0;
  virtual SamplerOptions sampler() const = 0;
  // Finishes or abandons work in flight and joins the runner's threads; no sink call
  // runs after it returns. Later submits are dropped.
  virtual void stop() = 0;
  // True when nothing submitted is waiting or in flight.
  virtual bool idle() const = 0;
  // Lock-free: safe to call from the cloud sink.
  virtual RunnerCounters counters() const = 0;
  // Thread-safe; not from the sink.
  virtual RunnerStats stats() const = 0;
};

// Processes each pair on the thread that submits it, one at a time.
class SerialRunner final : public Runner {
 public:
  SerialRunner(std::shared_ptr<const Pipeline> pipeline, CloudSink sink);
  void submit(FramePair&& pair) override;
  void set_sampler(const SamplerOptions& sampler) override;
  SamplerOptions sampler() const override;
  void stop() override;
  bool idle() const override { return !busy_; }
  RunnerCounters counters() const override;
  RunnerStats stats() const override;

 private:
  RunnerStages stages_;
  CloudSink sink_;
  std::mutex mutex_;  // one capture at a time
  mutable std::mutex sampler_mutex_;
  SamplerOptions sampler_;
  std::atomic<uint64_t> submitted_{0}, processed_{0}, dropped_{0}, failed_{0}, cancelled_{0};
  std::atomic<bool> stopped_{false}, busy_{false};
  CancelToken cancel_;
  PercentileWindow latency_;
  mutable std::mutex stage_mutex_;
  std::map<std::string, PercentileWindow> stage_ms_;
};

}  // namespace stipple::pipeline
