#include "pipeline/runner.hpp"

#include <spdlog/spdlog.h>

#include <algorithm>
#include <chrono>
#include <cmath>

namespace stipple::pipeline {

void PercentileWindow::add(double v) {
  std::lock_guard lock(mutex_);
  if (ring_.size() < capacity_) {
    ring_.push_back(v);
  } else {
    ring_[next_] = v;
    next_ = (next_ + 1) % capacity_;
  }
}

PercentileWindow::Summary PercentileWindow::summary() const {
  std::vector<double> v;
  {
    std::lock_guard lock(mutex_);
    v = ring_;
  }
  Summary s;
  s.count = v.size();
  if (v.empty()) return s;
  // Nearest rank: p99 of fewer than 100 values is their maximum.
  const auto rank = [&](double q) {
    const size_t k = static_cast<size_t>(std::ceil(q * static_cast<double>(v.size()))) - 1;
    std::nth_element(v.begin(), v.begin() + static_cast<std::ptrdiff_t>(k), v.end());
    return v[k];
  };
  s.p50 = rank(0.50);
  s.p99 = rank(0.99);
  s.max = *std::max_element(v.begin(), v.end());
  return s;
}

RunnerStages stages_of(std::shared_ptr<const Pipeline> pipeline) {
  RunnerStages s;
  s.sampler = pipeline->options().sampler;
  s.surface = [pipeline](const FramePair& pair, StageTimes* times) { return pipeline->surface(pair, times); };
  s.sample = [pipeline](const Surface& surface, uint64_t capture_id, const SamplerOptions& sampler,
                        const CancelToken* cancel) { return pipeline->sample(surface, capture_id, sampler, cancel); };
  return s;
}

SerialRunner::SerialRunner(std::shared_ptr<const Pipeline> pipeline, CloudSink sink)
    : stages_(stages_of(std::move(pipeline))), sink_(std::move(sink)), sampler_(stages_.sampler) {}

void SerialRunner::submit(FramePair&& pair) {
  std::lock_guard lock(mutex_);
  ++submitted_;
  if (stopped_) {
    ++dropped_;
    return;
  }
  busy_ = true;
  const CaptureInfo info{pair.capture_id, pair.timestamp_ns, pair.clock, pair.host_arrival_ns};
  const SamplerOptions sampler = this->sampler();
  try {
    StageTimes times;
    const Surface surface = stages_.surface(pair, &times);
    const auto t0 = std::chrono::steady_clock::now();
    SampleCloud cloud = stages_.sample(surface, pair.capture_id, sampler, &cancel_);
    times["sample"] = std::chrono::duration<double, std::milli>(std::chrono::steady_clock::now() - t0).count();
    if (cloud.flags.cancelled) {
      ++cancelled_;
    } else {
      cloud.stages_ms = times;
      sink_(info, std::move(cloud));
      ++processed_;
      latency_.add(static_cast<double>(now_ns() - info.host_arrival_ns) / 1e6);
      std::lock_guard s(stage_mutex_);
      for (const auto& [k, ms] : times) stage_ms_.try_emplace(k).first->second.add(ms);
    }
  } catch (const std::exception& e) {
    // A broken capture must not stop the stream: log, count, go on.
    ++failed_;
    spdlog::error("capture {}: processing failed: {}", pair.capture_id, e.what());
  }
  busy_ = false;
}

void SerialRunner::set_sampler(const SamplerOptions& sampler) {
  // The capture in flight finishes with the old settings: waiting for it keeps the
  // contract that every later cloud uses the new ones.
  {
    std::lock_guard lock(sampler_mutex_);
    sampler_ = sampler;
  }
  if (!stopped_) std::lock_guard wait(mutex_);
}

SamplerOptions SerialRunner::sampler() const {
  std::lock_guard lock(sampler_mutex_);
  return sampler_;
}

void SerialRunner::stop() {
  stopped_ = true;
  cancel_.cancel();              // abandons the capture in flight at its next check
  std::lock_guard lock(mutex_);  // waits for it
}

RunnerCounters SerialRunner::counters() const {
  RunnerCounters c;
  c.submitted = submitted_;
  c.processed = processed_;
  c.dropped = dropped_;
  c.failed = failed_;
  c.cancelled = cancelled_;
  return c;
}

RunnerStats SerialRunner::stats() const {
  RunnerStats s;
  s.counters = counters();
  s.latency_ms = latency_.summary();
  std::lock_guard lock(stage_mutex_);
  for (const auto& [k, w] : stage_ms_) s.stages_ms[k] = w.summary();
  return s;
}

}  // namespace stipple::pipeline
