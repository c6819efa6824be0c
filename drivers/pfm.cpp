#include "drivers/pfm.hpp"

#include <bit>
#include <cctype>
#include <cerrno>
#include <cmath>
#include <cstdint>
#include <cstring>
#include <fstream>
#include <sstream>
#include <string>
#include <vector>

#include "common/types/error.hpp"

namespace stipple::drivers {
namespace {

static_assert(std::endian::native == std::endian::little, "PFM writing assumes a little-endian host");

// One header token: PFM separates its three header fields by any whitespace.
std::string next_token(const std::string& data, size_t& pos) {
  while (pos < data.size() && std::isspace(static_cast<unsigned char>(data[pos]))) ++pos;
  const size_t start = pos;
  while (pos < data.size() && !std::isspace(static_cast<unsigned char>(data[pos]))) ++pos;
  return data.substr(start, pos - start);
}

int parse_dimension(const std::string& token, const std::string& where, const char* name) {
  size_t used = 0;
  long v = 0;
  try {
    v = std::stol(token, &used);
  } catch (const std::exception&) {
    used = 0;
  }
  if (used == 0 || used != token.size() || v <= 0 || v > 1 << 20)
    throw InputError(where, std::string("bad ") + name + " '" + token + "' in the PFM header");
  return static_cast<int>(v);
}

}  // namespace

cv::Mat read_pfm(const std::filesystem::path& file) {
  const std::string where = file.string();
  std::ifstream in(file, std::ios::binary);
  if (!in) throw InputError(where, std::filesystem::exists(file) ? "cannot open" : "file missing");
  std::ostringstream ss;
  ss << in.rdbuf();
  const std::string data = ss.str();

  size_t pos = 0;
  const std::string magic = next_token(data, pos);
  if (magic != "Pf" && magic != "PF") throw InputError(where, "not a PFM file (magic '" + magic.substr(0, 8) + "')");
  const int channels = magic == "PF" ? 3 : 1;
  const int w = parse_dimension(next_token(data, pos), where, "width");
  const int h = parse_dimension(next_token(data, pos), where, "height");
  const std::string scale_token = next_token(data, pos);
  double scale = 0;
  try {
    size_t used = 0;
    scale = std::stod(scale_token, &used);
    if (used != scale_token.size()) scale = 0;
  } catch (const std::exception&) {
    scale = 0;
  }
  if (!(scale != 0) || !std::isfinite(scale))
    throw InputError(where, "bad scale '" + scale_token + "' in the PFM header (non-zero number expected)");
  // Exactly one whitespace character ends the header; the raster follows.
  if (pos >= data.size()) throw InputError(where, "truncated: no raster after the header");
  ++pos;

  const size_t row_bytes = static_cast<size_t>(w) * static_cast<size_t>(channels) * sizeof(float);
  const size_t expected = row_bytes * static_cast<size_t>(h);
  if (data.size() - pos != expected)
    throw InputError(where, "raster has " + std::to_string(data.size() - pos) + " bytes, " + std::to_string(w) + "x" +
                                std::to_string(h) + "x" + std::to_string(channels) + " floats need " +
                                std::to_string(expected));
  cv::Mat m(h, w, channels == 3 ? CV_32FC3 : CV_32FC1);
  for (int row = 0; row < h; ++row)
    std::memcpy(m.ptr(h - 1 - row), data.data() + pos + row_bytes * static_cast<size_t>(row), row_bytes);
  if (scale > 0) {  // big-endian file
    for (int row = 0; row < h; ++row) {
      auto* p = m.ptr<uint32_t>(row);
      for (size_t i = 0; i < static_cast<size_t>(w) * static_cast<size_t>(channels); ++i)
        p[i] = __builtin_bswap32(p[i]);
    }
  }
  return m;
}

void write_pfm(const std::filesystem::path& file, const cv::Mat& image) {
  const std::string where = file.string();
  if (image.type() != CV_32FC1 && image.type() != CV_32FC3)
    throw InputError(where, "PFM holds CV_32FC1 or CV_32FC3 images, got type " + std::to_string(image.type()));
  if (image.empty()) throw InputError(where, "cannot write an empty image");
  std::ofstream out(file, std::ios::binary | std::ios::trunc);
  if (!out) throw InputError(where, std::string("cannot create: ") + std::strerror(errno));
  out << (image.channels() == 3 ? "PF" : "Pf") << "\n" << image.cols << " " << image.rows << "\n-1\n";
  const auto row_bytes = static_cast<std::streamsize>(image.cols * image.channels() * sizeof(float));
  for (int row = image.rows - 1; row >= 0; --row) out.write(image.ptr<char>(row), row_bytes);
  out.flush();
  if (!out) throw InputError(where, "write failed");
}

}  // namespace stipple::drivers
