#pragma once
// The pipeline of one capture: rectify -> match (POI) -> normals (and smoothed
// disparity) -> triangulate -> classify -> sample.
// Pure with respect to its inputs: a Pipeline holds only precomputed, read-only state
// (rectification maps) and may be used from several threads at once.
#include <map>
#include <string>

#include "common/types/calibration.hpp"
#include "common/types/frame.hpp"
#include "common/types/sample_cloud.hpp"
#include "pipeline/cancel.hpp"
#include "pipeline/classify.hpp"
#include "pipeline/match.hpp"
#include "pipeline/normals.hpp"
#include "pipeline/poi_graph.hpp"
#include "pipeline/rectify.hpp"
#include "pipeline/sampler.hpp"
#include "pipeline/surface.hpp"

namespace stipple::pipeline {

struct PipelineOptions {
  MatchOptions match;
  PoiGraphOptions graph;
  NormalsOptions normals;
  ClassifyOptions classify;
  bool classification = true;  // false: every pixel smooth (no normals tensor, no skeleton)
  SamplerOptions sampler;
};

using StageTimes = std::map<std::string, double>;  // stage name -> wall ms

class Pipeline {
 public:
  Pipeline(const StereoCalibration& calibration, const PipelineOptions& options);

  // Every stage before sampling: the per-pixel surface.
  Surface surface(const FramePair& pair, StageTimes* times = nullptr) const;
  // Stage 4 on a surface, seeded for capture `capture_id`.
  SampleCloud sample(const Surface& surface, uint64_t capture_id, const SamplerOptions& sampler,
                     const CancelToken* cancel = nullptr) const;
  // The whole pipeline with the options' sampler; stage times in the cloud.
  SampleCloud process(const FramePair& pair, const CancelToken* cancel = nullptr) const;
  SampleCloud process(const FramePair& pair, const SamplerOptions& sampler, const CancelToken* cancel) const;

  const PipelineOptions& options() const { return options_; }
  const StereoCalibration& calibration() const { return calibration_; }
  int num_disparities() const { return num_disp_; }

 private:
  StereoCalibration calibration_;
  PipelineOptions options_;
  RectifyMaps maps_;
  int num_disp_;
};

}  // namespace stipple::pipeline
