#include "pipeline/pipeline.hpp"

#include <chrono>

#include "pipeline/random.hpp"
#include "pipeline/triangulate.hpp"

namespace stipple::pipeline {
namespace {

class StageTimer {
 public:
  explicit StageTimer(StageTimes* times) : times_(times), t0_(std::chrono::steady_clock::now()) {}
  void lap(const char* stage) {
    const auto t1 = std::chrono::steady_clock::now();
    if (times_) (*times_)[stage] = std::chrono::duration<double, std::milli>(t1 - t0_).count();
    t0_ = t1;
  }

 private:
  StageTimes* times_;
  std::chrono::steady_clock::time_point t0_;
};

}  // namespace

Pipeline::Pipeline(const StereoCalibration& calibration, const PipelineOptions& options)
    : calibration_(calibration),
      options_(options),
      maps_(rectify_maps(calibration)),
      num_disp_(pipeline::num_disparities(options.match, calibration.disparity_hint)) {}

Surface Pipeline::surface(const FramePair& pair, StageTimes* times) const {
  StageTimer timer(times);
  Surface s;
  RectifiedPair rect =
      rectify(maps_, to_gray8(pair.left.image, pair.left.bit_depth), to_gray8(pair.right.image, pair.right.bit_depth));
  timer.lap("rectify");
  MatchResult m = poi_mask(rect.left, rect.right, options_.match, num_disp_);
  timer.lap("match");
  // Cuts come from the matched disparity; normals and smoothing respect them.
  s.graph = PoiGraph(m.poi, m.disparity, options_.graph);
  timer.lap("graph");
  Normals nrm = estimate_normals(m.disparity, s.graph, calibration_.Q, options_.normals);
  timer.lap("normals");
  Triangulation t = triangulate(nrm.disparity, m.poi, calibration_.Q);
  s.graph.measure(t.points);
  timer.lap("triangulate");
  if (options_.classification) {
    Classification c = classify_pixels(nrm.normals, s.graph, options_.classify);
    s.classes = c.classes;
    s.invariants = c.invariants;
    s.high_curvature = c.high_curvature;
    timer.lap("classify");
  }
  s.left = rect.left;
  s.disparity = nrm.disparity;
  s.normals = nrm.normals;
  s.poi = t.poi;
  s.points = t.points;
  s.focal_px = calibration_.focal_px();
  return s;
}

SampleCloud Pipeline::sample(const Surface& surface, uint64_t capture_id, const SamplerOptions& sampler,
                             const CancelToken* cancel) const {
  return sample_surface(surface, sampler, mix_seed(sampler.seed, capture_id), cancel);
}

SampleCloud Pipeline::process(const FramePair& pair, const CancelToken* cancel) const {
  return process(pair, options_.sampler, cancel);
}

SampleCloud Pipeline::process(const FramePair& pair, const SamplerOptions& sampler, const CancelToken* cancel) const {
  StageTimes times;
  const Surface s = surface(pair, &times);
  StageTimer timer(&times);
  SampleCloud cloud = sample(s, pair.capture_id, sampler, cancel);
  timer.lap("sample");
  cloud.stages_ms = std::move(times);
  return cloud;
}

}  // namespace stipple::pipeline
