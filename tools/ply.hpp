#pragma once
// Binary little-endian PLY of sample clouds: vertex properties
// x y z nx ny nz radius u v (float) and class (uchar: 0 smooth, 1 sharp, 2 corner).
#include <filesystem>
#include <string>
#include <vector>

#include "common/types/sample_cloud.hpp"

namespace stipple::tools {

// Written atomically (temporary file, then rename).
void write_ply(const std::filesystem::path& file, const std::vector<Sample>& samples,
               const std::vector<std::string>& comments);

struct PlyCloud {
  std::vector<Sample> samples;
  std::vector<std::string> comments;
};
// Reads what write_ply writes; throws InputError naming the file otherwise.
PlyCloud read_ply(const std::filesystem::path& file);

}  // namespace stipple::tools
