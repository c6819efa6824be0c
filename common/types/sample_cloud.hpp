#pragma once
// A budgeted sample cloud: the pipeline's output and the wire payload's records.
#include <cstdint>
#include <map>
#include <string>
#include <vector>

#include "common/types/clock.hpp"

namespace stipple {

// Pixel classes of the paper's classification (Section "Pixel classification").
enum class PixelClass : uint8_t { Smooth = 0, Sharp = 1, Corner = 2 };

// One sample: metres in the rectified left camera frame; u, v in rectified left pixels.
// Packed: this is also the on-wire little-endian record (37 bytes).
#pragma pack(push, 1)
struct Sample {
  float x, y, z;     // m
  float nx, ny, nz;  // unit normal towards the camera (zeros until normals exist)
  float radius;      // m, the sample's Poisson-disk radius
  float u, v;        // px
  uint8_t cls;       // PixelClass
};
#pragma pack(pop)
static_assert(sizeof(Sample) == 37, "Sample must be packed: it is the wire record");

// Flags reported with every cloud (header "flags").
struct CloudFlags {
  bool budget_clamped = false;  // budget above the eligible POI pixels: count = #eligible
  bool below_budget = false;    // the sampler returned fewer than min(budget, eligible)
  bool empty_surface = false;   // no POI pixel: an empty cloud
  bool no_dart_fits = false;    // paper mode stopped because no dart fitted
  bool cancelled = false;       // sampling was cancelled
  bool operator==(const CloudFlags&) const = default;
};

struct SampleCloud {
  std::vector<Sample> samples;
  uint64_t budget = 0;
  uint64_t poi_pixels = 0;
  uint64_t eligible_pixels = 0;
  std::string mode;  // sampler mode that produced it
  bool uniform = false;
  uint64_t seed = 0;  // the per-capture seed actually used
  CloudFlags flags;
  std::map<std::string, double> stages_ms;  // per-stage wall time
};

}  // namespace stipple
