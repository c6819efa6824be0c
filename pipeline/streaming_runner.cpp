#include "pipeline/streaming_runner.hpp"

#include <spdlog/spdlog.h>

#include <algorithm>
#include <chrono>
#include <condition_variable>
#include <deque>
#include <optional>
#include <thread>

#include "common/log/thread_name.hpp"
#include "pipeline/opencv_threads.hpp"

namespace stipple::pipeline {
namespace {

using Ms = std::chrono::duration<double, std::milli>;
using SteadyClock = std::chrono::steady_clock;
// Idle threads wake this often to beat: a watchdog sees them alive without frames.
constexpr auto kBeatPeriod = std::chrono::milliseconds(200);

struct Beat {
  std::string name;
  std::atomic<int64_t> last_ns{0};
  std::atomic<bool> busy{false};
};

// A finished surface with the cloud its worker sampled, or a marker that building or
// sampling it failed (the sampler still has to step over its ticket to keep capture
// order).
struct ReadySurface {
  CaptureInfo info;
  std::optional<Surface> surface;
  std::optional<SampleCloud> cloud;
  uint64_t generation = 0;  // of the sampler settings the cloud was sampled with
  StageTimes times;
};

struct CloudItem {
  CaptureInfo info;
  SampleCloud cloud;
  uint64_t generation = 0;  // of the sampler settings it was sampled with
};

}  // namespace

struct StreamingRunner::Impl {
  Impl(RunnerStages s, CloudSink k, const StreamingRunnerOptions& o)
      : stages(std::move(s)), sink(std::move(k)), options(o), sampler(stages.sampler) {
    options.queue_depth = std::max<size_t>(1, options.queue_depth);
    options.surface_queue_depth = std::max<size_t>(1, options.surface_queue_depth);
    options.cloud_queue_depth = std::max<size_t>(1, options.cloud_queue_depth);
    if (options.surface_workers <= 0)
      options.surface_workers = static_cast<int>(std::clamp(std::thread::hardware_concurrency(), 1u, 2u));
    // Several workers fill the cores themselves: while others are busy, a worker runs
    // OpenCV's loops on its own thread (opencv_threads.hpp).
    if (options.surface_workers > 1) install_per_thread_opencv_backend();
    worker_cancel.assign(static_cast<size_t>(options.surface_workers), nullptr);
    beats = std::vector<Beat>(static_cast<size_t>(options.surface_workers) + 2);
    for (int i = 0; i < options.surface_workers; ++i)
      beats[static_cast<size_t>(i)].name = "surface" + std::to_string(i);
    beats[beats.size() - 2].name = "sampler";
    beats.back().name = "sink";
    for (auto& b : beats) b.last_ns = now_ns();
    for (int i = 0; i < options.surface_workers; ++i)
      threads.emplace_back([this, i] { surface_loop(static_cast<size_t>(i), named(beats[static_cast<size_t>(i)])); });
    threads.emplace_back([this] { sampler_loop(named(beats[beats.size() - 2])); });
    threads.emplace_back([this] { sink_loop(named(beats.back())); });
  }

  // The calling thread takes its beat's name (common/log/thread_name.hpp).
  static Beat& named(Beat& b) {
    name_this_thread(b.name);
    return b;
  }

  static void beat(Beat& b, bool busy) {
    b.last_ns = now_ns();
    b.busy = busy;
  }

  void record(const StageTimes& times) {
    std::lock_guard lock(stats_mutex);
    for (const auto& [k, ms] : times) stage_ms.try_emplace(k).first->second.add(ms);
  }

  // Builds a surface and samples it at once, on the same thread: its data are still in
  // this core's caches, and the workers alone keep the cores busy (the sampler thread
  // only restores capture order, and samples again after a settings change).
  void surface_loop(size_t worker, Beat& b) {
    std::unique_lock lock(mutex);
    for (;;) {
      beat(b, false);
      cv.wait_for(lock, kBeatPeriod, [&] { return stopping || !input.empty(); });
      if (stopping) return;
      if (input.empty()) continue;
      FramePair pair = std::move(input.front());
      input.pop_front();
      const uint64_t ticket = next_ticket++;
      ++workers_busy;
      // Alone in flight, the capture may use OpenCV's thread pool (latency); with other
      // captures in flight or waiting, the cores are busy anyway.
      const bool serial = workers_busy > 1 || !input.empty();
      cv.notify_all();  // room for a blocked submit()
      lock.unlock();

      beat(b, true);
      ReadySurface r;
      r.info = {pair.capture_id, pair.timestamp_ns, pair.clock, pair.host_arrival_ns};
      {
        const SerialOpenCv scope(serial);
        try {
          r.surface = stages.surface(pair, &r.times);
        } catch (const std::exception& e) {
          // A broken capture must not stop the stream: log, count (at the sampler), go on.
          spdlog::error("capture {}: processing failed: {}", pair.capture_id, e.what());
        }
        pair = FramePair{};  // the images are no longer needed: free them outside the lock
        if (r.surface) sample_here(worker, r);
      }

      lock.lock();
      // The ready buffer holds tickets [next_sample_ticket, +surface_queue_depth).
      for (;;) {
        beat(b, false);
        if (cv.wait_for(lock, kBeatPeriod,
                        [&] { return stopping || ticket - next_sample_ticket < options.surface_queue_depth; }))
          break;
      }
      --workers_busy;
      if (stopping) {
        ++cancelled;
        return;
      }
      ready.emplace(ticket, std::move(r));
      max_ready = std::max(max_ready, ready.size());
      cv.notify_all();
    }
  }

  // The worker's sampling of r, with the settings of the moment, cancellable by
  // set_sampler() and stop() like the sampler thread's.
  void sample_here(size_t worker, ReadySurface& r) {
    CancelToken token;
    SamplerOptions settings;
    {
      std::lock_guard lock(mutex);
      if (stopping) return;
      settings = sampler;
      r.generation = generation;
      worker_cancel[worker] = &token;
    }
    const auto t0 = SteadyClock::now();
    try {
      r.cloud = stages.sample(*r.surface, r.info.capture_id, settings, &token);
      r.times["sample"] = Ms(SteadyClock::now() - t0).count();
    } catch (const std::exception& e) {
      spdlog::error("capture {}: sampling failed: {}", r.info.capture_id, e.what());
      r.surface.reset();  // counted as failed at the sampler
    }
    std::lock_guard lock(mutex);
    worker_cancel[worker] = nullptr;
  }

  void sampler_loop(Beat& b) {
    std::unique_lock lock(mutex);
    for (;;) {
      beat(b, false);
      cv.wait_for(lock, kBeatPeriod, [&] { return stopping || ready.contains(next_sample_ticket); });
      if (stopping) return;
      auto it = ready.find(next_sample_ticket);
      if (it == ready.end()) continue;
      ReadySurface r = std::move(it->second);
      ready.erase(it);
      ++next_sample_ticket;
      sampling = true;
      cv.notify_all();  // room in the ready buffer
      if (!r.surface) {
        ++failed;
        sampling = false;
        continue;
      }
      // The worker's cloud, unless the settings changed since it was sampled.
      std::optional<SampleCloud> cloud;
      uint64_t sampled_generation = r.generation;
      if (r.cloud && r.generation == generation)
        cloud = std::move(r.cloud);
      else if (r.cloud)
        ++resampled;
      for (;;) {
        if (!cloud) {
          sampled_generation = generation;
          const SamplerOptions settings = sampler;
          CancelToken token;
          sampling_cancel = &token;
          lock.unlock();
          beat(b, true);
          const auto t0 = SteadyClock::now();
          try {
            cloud = stages.sample(*r.surface, r.info.capture_id, settings, &token);
          } catch (const std::exception& e) {
            spdlog::error("capture {}: sampling failed: {}", r.info.capture_id, e.what());
          }
          r.times["sample"] = Ms(SteadyClock::now() - t0).count();
          lock.lock();
          sampling_cancel = nullptr;
        }
        if (!cloud) {
          ++failed;
          break;
        }
        // Wait for room first, so that the settings check below and the push are one step.
        for (;;) {
          beat(b, false);
          if (cv.wait_for(lock, kBeatPeriod, [&] { return stopping || clouds.size() < options.cloud_queue_depth; }))
            break;
        }
        if (stopping) {
          ++cancelled;
          sampling = false;
          return;
        }
        if (sampled_generation != generation) {
          ++resampled;  // the settings changed while sampling: sample again with the new ones
          cloud.reset();
          continue;
        }
        cloud->stages_ms = r.times;
        clouds.push_back({r.info, std::move(*cloud), sampled_generation});
        max_clouds = std::max(max_clouds, clouds.size());
        break;
      }
      sampling = false;
      r.surface.reset();
      cv.notify_all();
    }
  }

  void sink_loop(Beat& b) {
    std::unique_lock lock(mutex);
    for (;;) {
      beat(b, false);
      cv.wait_for(lock, kBeatPeriod, [&] { return stopping || !clouds.empty(); });
      if (stopping) {
        cancelled += clouds.size();  // sampled but abandoned: stop() does not wait for the sink
        clouds.clear();
        return;
      }
      if (clouds.empty()) continue;
      CloudItem item = std::move(clouds.front());
      clouds.pop_front();
      sinking = true;
      sinking_generation = item.generation;
      cv.notify_all();
      lock.unlock();

      beat(b, true);
      StageTimes times = item.cloud.stages_ms;
      const auto t0 = SteadyClock::now();
      try {
        sink(item.info, std::move(item.cloud));
        ++processed;
        latency.add(static_cast<double>(now_ns() - item.info.host_arrival_ns) / 1e6);
      } catch (const std::exception& e) {
        ++failed;
        spdlog::error("capture {}: the cloud sink failed: {}", item.info.capture_id, e.what());
      }
      times["sink"] = Ms(SteadyClock::now() - t0).count();
      record(times);

      lock.lock();
      sinking = false;
      cv.notify_all();
    }
  }

  void submit(FramePair&& pair) {
    std::unique_lock lock(mutex);
    ++submitted;
    if (options.backpressure == Backpressure::Block)
      cv.wait(lock, [&] { return stopping || input.size() < options.queue_depth; });
    if (stopping) {
      ++dropped;
      return;
    }
    while (input.size() >= options.queue_depth) {
      input.pop_front();
      ++dropped;
    }
    input.push_back(std::move(pair));
    max_input = std::max(max_input, input.size());
    cv.notify_all();
  }

  void set_sampler(const SamplerOptions& s) {
    std::unique_lock lock(mutex);
    sampler = s;
    const uint64_t g = ++generation;
    cancel_sampling();  // the sampler thread samples again (a worker's cloud too, if sampled before)
    cv.notify_all();
    // Clouds already sampled with the old settings go out first; the sink is quick, and
    // the bound keeps a wedged sink from holding the caller.
    cv.wait_for(lock, std::chrono::seconds(2), [&] {
      const bool old_queued =
          std::any_of(clouds.begin(), clouds.end(), [&](const CloudItem& c) { return c.generation < g; });
      return stopping || (!old_queued && !(sinking && sinking_generation < g));
    });
  }

  // Every sampling in flight, the workers' and the sampler thread's (under the lock).
  void cancel_sampling() {
    if (sampling_cancel) sampling_cancel->cancel();
    for (CancelToken* t : worker_cancel)
      if (t) t->cancel();
  }

  void stop() {
    std::lock_guard once(stop_mutex);
    {
      std::lock_guard lock(mutex);
      if (threads.empty()) return;
      stopping = true;
      cancel_sampling();
      // Waiting captures are abandoned, as dropped.
      dropped += input.size();
      input.clear();
      cv.notify_all();
    }
    for (auto& t : threads) t.join();
    threads.clear();
    std::lock_guard lock(mutex);
    cancelled += ready.size();  // surfaces built but never sampled
    ready.clear();
  }

  RunnerStages stages;
  CloudSink sink;
  StreamingRunnerOptions options;

  std::mutex stop_mutex;     // one stop() at a time
  mutable std::mutex mutex;  // everything below up to the counters
  std::condition_variable cv;
  bool stopping = false;
  std::deque<FramePair> input;
  uint64_t next_ticket = 0;         // given to captures in input order
  uint64_t next_sample_ticket = 0;  // the sampler takes tickets in order
  std::map<uint64_t, ReadySurface> ready;
  std::deque<CloudItem> clouds;
  int workers_busy = 0;
  bool sampling = false, sinking = false;
  uint64_t sinking_generation = 0;
  SamplerOptions sampler;
  uint64_t generation = 0;
  CancelToken* sampling_cancel = nullptr;   // the sampler thread's sampling in flight
  std::vector<CancelToken*> worker_cancel;  // each worker's
  size_t max_input = 0, max_ready = 0, max_clouds = 0;

  std::atomic<uint64_t> submitted{0}, processed{0}, dropped{0}, failed{0}, cancelled{0}, resampled{0};
  PercentileWindow latency;
  mutable std::mutex stats_mutex;
  std::map<std::string, PercentileWindow> stage_ms;
  std::vector<Beat> beats;
  std::vector<std::thread> threads;
};

StreamingRunner::StreamingRunner(std::shared_ptr<const Pipeline> pipeline, CloudSink sink,
                                 const StreamingRunnerOptions& options)
    : StreamingRunner(stages_of(std::move(pipeline)), std::move(sink), options) {}

StreamingRunner::StreamingRunner(RunnerStages stages, CloudSink sink, const StreamingRunnerOptions& options)
    : impl_(std::make_unique<Impl>(std::move(stages), std::move(sink), options)) {}

StreamingRunner::~StreamingRunner() {
  stop();
}

void StreamingRunner::submit(FramePair&& pair) {
  impl_->submit(std::move(pair));
}

void StreamingRunner::set_sampler(const SamplerOptions& sampler) {
  impl_->set_sampler(sampler);
}

SamplerOptions StreamingRunner::sampler() const {
  std::lock_guard lock(impl_->mutex);
  return impl_->sampler;
}

void StreamingRunner::stop() {
  impl_->stop();
}

bool StreamingRunner::idle() const {
  std::lock_guard lock(impl_->mutex);
  const Impl& i = *impl_;
  return i.input.empty() && i.workers_busy == 0 && i.ready.empty() && !i.sampling && i.clouds.empty() && !i.sinking;
}

RunnerCounters StreamingRunner::counters() const {
  const Impl& i = *impl_;
  RunnerCounters c;
  c.submitted = i.submitted;
  c.processed = i.processed;
  c.dropped = i.dropped;
  c.failed = i.failed;
  c.cancelled = i.cancelled;
  c.resampled = i.resampled;
  return c;
}

RunnerStats StreamingRunner::stats() const {
  const Impl& i = *impl_;
  RunnerStats s;
  s.counters = counters();
  s.latency_ms = i.latency.summary();
  {
    std::lock_guard lock(i.stats_mutex);
    for (const auto& [k, w] : i.stage_ms) s.stages_ms[k] = w.summary();
  }
  {
    std::lock_guard lock(i.mutex);
    s.queues = {{"input", i.input.size(), i.options.queue_depth, i.max_input},
                {"surfaces", i.ready.size(), i.options.surface_queue_depth, i.max_ready},
                {"clouds", i.clouds.size(), i.options.cloud_queue_depth, i.max_clouds}};
  }
  for (const auto& b : i.beats) s.threads.push_back({b.name, b.last_ns.load(), b.busy.load()});
  return s;
}

}  // namespace stipple::pipeline
