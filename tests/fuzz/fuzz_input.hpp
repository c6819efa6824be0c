#pragma once
// Shared by the fuzz targets: the input as text, and split into message frames.
// Every target calls a parser that promises to throw only stipple::InputError on bad
// input; any other exception escapes LLVMFuzzerTestOneInput and libFuzzer reports it
// (as it reports every sanitizer finding).
#include <cstddef>
#include <cstdint>
#include <string_view>
#include <vector>

namespace stipple::fuzz {

inline std::string_view text(const uint8_t* data, size_t size) {
  return {reinterpret_cast<const char*>(data), size};
}

// A multipart message as one input: its frames separated by NUL bytes. Only the first
// `n - 1` NULs split, so the last frame (a binary payload) may hold any byte. Missing
// frames are empty.
inline std::vector<std::string_view> frames(std::string_view in, size_t n) {
  std::vector<std::string_view> out;
  while (out.size() + 1 < n) {
    const size_t nul = in.find('\0');
    if (nul == std::string_view::npos) break;
    out.push_back(in.substr(0, nul));
    in.remove_prefix(nul + 1);
  }
  out.push_back(in);
  out.resize(n);
  return out;
}

}  // namespace stipple::fuzz
