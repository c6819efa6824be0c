#include "tools/ply.hpp"

#include <cstring>
#include <fstream>
#include <sstream>

#include "common/types/error.hpp"

namespace stipple::tools {
namespace {
constexpr const char* kProperties[] = {"float x",  "float y",      "float z", "float nx", "float ny",
                                       "float nz", "float radius", "float u", "float v",  "uchar class"};
}

void write_ply(const std::filesystem::path& file, const std::vector<Sample>& samples,
               const std::vector<std::string>& comments) {
  const std::filesystem::path tmp = file.string() + ".tmp";
  {
    std::ofstream out(tmp, std::ios::binary | std::ios::trunc);
    if (!out) throw InputError(file.string(), "cannot create PLY file");
    out << "ply\nformat binary_little_endian 1.0\n";
    for (const auto& c : comments) out << "comment " << c << "\n";
    out << "element vertex " << samples.size() << "\n";
    for (const char* p : kProperties) out << "property " << p << "\n";
    out << "end_header\n";
    // Sample is the packed little-endian record (static_assert in sample_cloud.hpp).
    out.write(reinterpret_cast<const char*>(samples.data()),
              static_cast<std::streamsize>(samples.size() * sizeof(Sample)));
    out.flush();
    if (!out) throw InputError(tmp.string(), "write failed (disk full?)");
  }
  std::filesystem::rename(tmp, file);
}

PlyCloud read_ply(const std::filesystem::path& file) {
  std::ifstream in(file, std::ios::binary);
  if (!in) throw InputError(file.string(), "cannot open PLY file");
  std::string line;
  auto next = [&] {
    if (!std::getline(in, line)) throw InputError(file.string(), "truncated PLY header");
  };
  next();
  if (line != "ply") throw InputError(file.string(), "not a PLY file");
  next();
  if (line != "format binary_little_endian 1.0")
    throw InputError(file.string(), "expected binary_little_endian, got '" + line + "'");
  PlyCloud cloud;
  size_t count = 0;
  size_t prop = 0;
  for (;;) {
    next();
    if (line == "end_header") break;
    if (line.rfind("comment ", 0) == 0) {
      cloud.comments.push_back(line.substr(8));
    } else if (line.rfind("element vertex ", 0) == 0) {
      count = std::stoull(line.substr(15));
    } else if (line.rfind("property ", 0) == 0) {
      if (prop >= std::size(kProperties) || line.substr(9) != kProperties[prop])
        throw InputError(file.string(), "unexpected property '" + line + "'");
      ++prop;
    } else {
      throw InputError(file.string(), "unexpected header line '" + line + "'");
    }
  }
  if (prop != std::size(kProperties)) throw InputError(file.string(), "missing vertex properties");
  cloud.samples.resize(count);
  in.read(reinterpret_cast<char*>(cloud.samples.data()), static_cast<std::streamsize>(count * sizeof(Sample)));
  if (static_cast<size_t>(in.gcount()) != count * sizeof(Sample))
    throw InputError(file.string(), "truncated vertex data");
  return cloud;
}

}  // namespace stipple::tools
