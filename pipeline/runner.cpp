#include "pipeline/runner.hpp"

#include <spdlog/spdlog.h>

namespace stipple::pipeline {

SerialRunner::SerialRunner(std::shared_ptr<const Pipeline> pipeline, CloudSink sink)
    : pipeline_(std::move(pipeline)), sink_(std::move(sink)), sampler_(pipeline_->options().sampler) {}

void SerialRunner::submit(FramePair&& pair) {
  std::lock_guard lock(mutex_);
  ++submitted_;
  if (stopped_) {
    ++dropped_;
    return;
  }
  const CaptureInfo info{pair.capture_id, pair.timestamp_ns, pair.clock, pair.host_arrival_ns};
  SamplerOptions sampler;
  {
    std::lock_guard s(sampler_mutex_);
    sampler = sampler_;
  }
  try {
    SampleCloud cloud = pipeline_->process(pair, sampler, &cancel_);
    ++processed_;
    sink_(info, std::move(cloud));
  } catch (const std::exception& e) {
    // A broken capture must not stop the stream: log, count, go on.
    ++failed_;
    spdlog::error("capture {}: processing failed: {}", pair.capture_id, e.what());
  }
}

void SerialRunner::set_sampler(const SamplerOptions& sampler) {
  std::lock_guard lock(sampler_mutex_);
  sampler_ = sampler;
}

void SerialRunner::stop() {
  stopped_ = true;
  cancel_.cancel();              // abandons the capture in flight at its next check
  std::lock_guard lock(mutex_);  // waits for it
}

RunnerCounters SerialRunner::counters() const {
  return {submitted_.load(), processed_.load(), dropped_.load(), failed_.load()};
}

}  // namespace stipple::pipeline
