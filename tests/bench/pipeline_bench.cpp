// Google Benchmark microbenchmarks of the pipeline's hot loops, on the 1282x1110 Aloe
// pair (opencv-doc, with the bench's stated calibration) and a Middlebury scene.
// Run: build/<preset>/tests/pipeline_bench [--benchmark_filter=...]; pin with taskset -c 0.
#include <benchmark/benchmark.h>

#include <filesystem>
#include <map>

#include "common/log/memory.hpp"
#include "drivers/capture.hpp"
#include "pipeline/classify.hpp"
#include "pipeline/fast_sampler.hpp"
#include "pipeline/match.hpp"
#include "pipeline/normals.hpp"
#include "pipeline/pipeline.hpp"
#include "pipeline/sampling_graph.hpp"
#include "pipeline/thinning.hpp"
#include "tools/bench_scenes.hpp"

namespace {
using namespace stipple;

struct Scene {
  drivers::Capture capture;
  FramePair pair;
  pipeline::Surface surface;
  pipeline::Classification classification;
};

const Scene& scene(const std::string& name) {
  static std::map<std::string, Scene> cache;
  auto it = cache.find(name);
  if (it == cache.end()) {
    const auto dir = tools::prepare_scene(name, std::filesystem::temp_directory_path() / "stipple-bench",
                                          STIPPLE_TEST_DATA_DIR "/middlebury");
    Scene s{drivers::open_capture(dir), {}, {}, {}};
    s.pair = drivers::read_pair(s.capture, 0);
    const pipeline::Pipeline pl(s.capture.calibration, pipeline::PipelineOptions{});
    s.surface = pl.surface(s.pair);
    s.classification = pipeline::classify_pixels(s.surface.normals, s.surface.graph, {});
    it = cache.emplace(name, std::move(s)).first;
  }
  return it->second;
}

void BM_Normals(benchmark::State& st, const char* name) {
  const Scene& s = scene(name);
  for (auto _ : st)
    benchmark::DoNotOptimize(
        pipeline::estimate_normals(s.surface.disparity, s.surface.graph, s.capture.calibration.Q, {}));
}
void BM_Classify(benchmark::State& st, const char* name) {
  const Scene& s = scene(name);
  for (auto _ : st) benchmark::DoNotOptimize(pipeline::classify_pixels(s.surface.normals, s.surface.graph, {}));
}
void BM_Thinning(benchmark::State& st, const char* name) {
  const Scene& s = scene(name);
  for (auto _ : st) benchmark::DoNotOptimize(pipeline::zhang_suen_thinning(s.classification.high_curvature));
}
void BM_SamplingGraph(benchmark::State& st, const char* name) {
  const Scene& s = scene(name);
  for (auto _ : st) benchmark::DoNotOptimize(pipeline::SamplingGraph(s.surface, static_cast<int>(st.range(0))));
}
void BM_Sampler(benchmark::State& st, const char* name, pipeline::SamplerMode mode, bool uniform, int level = 0) {
  const Scene& s = scene(name);
  pipeline::SamplerOptions o;
  o.mode = mode;
  o.uniform = uniform;
  o.level = level;
  o.budget = static_cast<uint64_t>(st.range(0));
  for (auto _ : st) benchmark::DoNotOptimize(pipeline::sample_surface(s.surface, o, 1));
  st.SetComplexityN(st.range(0));
}

// One capture of the daemon's bundled replay, stage by stage (single thread): where the
// daemon's CPU goes per cloud, beside the matcher that `stipple bench --daemon` compares
// it with. Counters: mean ms per stage.
void BM_Capture(benchmark::State& st) {
  const drivers::Capture cap = drivers::open_capture(STIPPLE_TEST_DATA_DIR "/captures/adirondack");
  const FramePair pair = drivers::read_pair(cap, 0);
  const pipeline::Pipeline pl(cap.calibration, pipeline::PipelineOptions{});
  std::map<std::string, double> total;
  for (auto _ : st) {
    const SampleCloud c = pl.process(pair);
    for (const auto& [k, v] : c.stages_ms) total[k] += v;
  }
  for (const auto& [k, v] : total) st.counters[k] = v / static_cast<double>(st.iterations());
}

using pipeline::SamplerMode;
BENCHMARK(BM_Capture)->Unit(benchmark::kMillisecond);
BENCHMARK_CAPTURE(BM_Normals, aloe, "aloe")->Unit(benchmark::kMillisecond);
BENCHMARK_CAPTURE(BM_Classify, aloe, "aloe")->Unit(benchmark::kMillisecond);
BENCHMARK_CAPTURE(BM_Thinning, aloe, "aloe")->Unit(benchmark::kMillisecond);
BENCHMARK_CAPTURE(BM_SamplingGraph, aloe, "aloe")->Arg(1)->Arg(3)->Unit(benchmark::kMillisecond);
BENCHMARK_CAPTURE(BM_Sampler, fast_uniform_aloe, "aloe", SamplerMode::Fast, true)
    ->Arg(500)
    ->Arg(1000)
    ->Arg(5000)
    ->Arg(20000)
    ->Unit(benchmark::kMillisecond);
// The full-resolution graph (what fast uses below 6 px spacing, e.g. WALL at N = 20k).
BENCHMARK_CAPTURE(BM_Sampler, fast_uniform_full_resolution_aloe, "aloe", SamplerMode::Fast, true, 1)
    ->Arg(20000)
    ->Unit(benchmark::kMillisecond);
BENCHMARK_CAPTURE(BM_Sampler, fast_features_aloe, "aloe", SamplerMode::Fast, false)
    ->Arg(5000)
    ->Unit(benchmark::kMillisecond);
BENCHMARK_CAPTURE(BM_Sampler, paper_uniform_aloe, "aloe", SamplerMode::Paper, true)
    ->Arg(5000)
    ->Unit(benchmark::kMillisecond);
BENCHMARK_CAPTURE(BM_Sampler, naive2d_uniform_aloe, "aloe", SamplerMode::Naive2d, true)
    ->Arg(5000)
    ->Unit(benchmark::kMillisecond);
BENCHMARK_CAPTURE(BM_Sampler, fast_uniform_teddy, "Teddy", SamplerMode::Fast, true)
    ->Arg(1000)
    ->Unit(benchmark::kMillisecond);

}  // namespace

int main(int argc, char** argv) {
  stipple::keep_freed_memory();  // as stipple and stippled do: no page faults per capture
  benchmark::Initialize(&argc, argv);
  if (benchmark::ReportUnrecognizedArguments(argc, argv)) return 1;
  benchmark::RunSpecifiedBenchmarks();
  benchmark::Shutdown();
  return 0;
}
