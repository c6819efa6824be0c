#pragma once
// The streaming runner: capture, surface building, sampling and the sink run
// concurrently, joined by bounded queues, so that matching of capture k+1 overlaps
// sampling of capture k.
//
//   submit() --[input: queue_depth]--> surface workers (rectify .. classify, then the
//   sampling; several captures at once) --[surfaces: surface_queue_depth, put back in
//   capture order]--> sampler thread --[clouds: cloud_queue_depth]--> sink thread
//
// Each worker samples the surface it built: its data are still in that core's caches,
// and the workers alone keep the cores busy. The sampler thread restores capture order
// and samples again when the settings changed after a worker's sampling began. While
// other captures are in flight a worker runs OpenCV's loops on its own thread; alone,
// it may use OpenCV's thread pool (opencv_threads.hpp). Measured: pipeline/README.md,
// "The streaming runner's threads".
//
// Back-pressure: only the input queue drops. When it is full a new capture pushes out
// the oldest waiting one (DropOldest, counted in `dropped`), or submit() waits for room
// (Block: a replay as fast as possible loses nothing). Downstream queues never drop:
// a full one makes its producer wait, which backs work up into the input queue.
// Memory is bounded by the queue bounds plus one capture per thread.
//
// Threads: submit(), set_sampler(), stop(), idle(), counters() and stats() may be
// called from any thread. Surfaces are touched by one worker, then by the sampler
// thread; clouds by a worker or the sampler, then by the sink thread; the sink runs on
// the sink thread only, one call at a time, in capture order.
#include <memory>

#include "pipeline/runner.hpp"

namespace stipple::pipeline {

enum class Backpressure {
  DropOldest,  // a full input queue drops its oldest capture (live cameras: stay current)
  Block,       // submit() waits for room (replay "fast": lose nothing)
};

struct StreamingRunnerOptions {
  size_t queue_depth = 2;  // captures waiting for a surface worker
  Backpressure backpressure = Backpressure::DropOldest;
  int surface_workers = 0;  // threads building surfaces at once; 0: one per core, at most 2
  // Finished (sampled) surfaces waiting to go out in capture order. Two: with one, a
  // worker that finished the capture after next waits while its core idles (the daemon
  // used 1.90 of 2 cores; 1.97 with two).
  size_t surface_queue_depth = 2;
  size_t cloud_queue_depth = 2;  // clouds waiting for the sink
};

class StreamingRunner final : public Runner {
 public:
  StreamingRunner(std::shared_ptr<const Pipeline> pipeline, CloudSink sink, const StreamingRunnerOptions& options = {});
  StreamingRunner(RunnerStages stages, CloudSink sink, const StreamingRunnerOptions& options = {});
  ~StreamingRunner() override;
  StreamingRunner(const StreamingRunner&) = delete;
  StreamingRunner& operator=(const StreamingRunner&) = delete;

  void submit(FramePair&& pair) override;
  void set_sampler(const SamplerOptions& sampler) override;
  SamplerOptions sampler() const override;
  void stop() override;
  bool idle() const override;
  RunnerCounters counters() const override;
  RunnerStats stats() const override;

 private:
  struct Impl;
  std::unique_ptr<Impl> impl_;
};

}  // namespace stipple::pipeline
