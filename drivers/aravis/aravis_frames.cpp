#include "drivers/aravis/aravis_frames.hpp"

#include <algorithm>
#include <cstdio>
#include <opencv2/imgproc.hpp>
#include <stdexcept>

#include "common/types/clock.hpp"

namespace stipple::drivers::aravis {
namespace {

struct Format {
  const char* name;
  uint32_t code;  // GenICam PFNC
  int bits;       // significant bits
  int bytes;      // per pixel
  int bayer;      // cv::COLOR_Bayer*2GRAY, -1 for Mono
};

// PFNC codes as in the GenICam Pixel Format Naming Convention (and Aravis' arvenums.h).
const Format kFormats[] = {
    {"Mono8", 0x01080001, 8, 1, -1},
    {"Mono10", 0x01100003, 10, 2, -1},
    {"Mono12", 0x01100005, 12, 2, -1},
    {"Mono16", 0x01100007, 16, 2, -1},
    // GenICam names the 2x2 tile from its top-left pixel, OpenCV from the pixels at
    // (1,1) and (1,2): the same mosaic has "opposite" names.
    {"BayerRG8", 0x01080009, 8, 1, cv::COLOR_BayerBG2GRAY},
    {"BayerBG8", 0x0108000B, 8, 1, cv::COLOR_BayerRG2GRAY},
    {"BayerGR8", 0x01080008, 8, 1, cv::COLOR_BayerGB2GRAY},
    {"BayerGB8", 0x0108000A, 8, 1, cv::COLOR_BayerGR2GRAY},
};

const Format* find(uint32_t code) {
  for (const auto& f : kFormats)
    if (f.code == code) return &f;
  return nullptr;
}

}  // namespace

std::optional<uint32_t> pixel_format_code(std::string_view name) {
  for (const auto& f : kFormats)
    if (name == f.name) return f.code;
  return std::nullopt;
}

std::string pixel_format_name(uint32_t code) {
  if (const Format* f = find(code)) return f->name;
  char buf[16];
  std::snprintf(buf, sizeof buf, "0x%08x", code);
  return buf;
}

const std::vector<std::string>& supported_pixel_formats() {
  static const std::vector<std::string> names = [] {
    std::vector<std::string> v;
    for (const auto& f : kFormats) v.emplace_back(f.name);
    return v;
  }();
  return names;
}

int bayer_to_gray_code(uint32_t code) {
  const Format* f = find(code);
  return f ? f->bayer : -1;
}

cv::Mat to_gray(const void* data, size_t size, int width, int height, uint32_t code, int* bit_depth, size_t stride) {
  const Format* f = find(code);
  if (!f) throw std::runtime_error("unsupported pixel format " + pixel_format_name(code));
  if (width <= 0 || height <= 0)
    throw std::runtime_error("bad image size " + std::to_string(width) + "x" + std::to_string(height));
  const size_t row = static_cast<size_t>(width) * static_cast<size_t>(f->bytes);
  if (stride == 0) stride = row;
  if (stride < row) throw std::runtime_error("row stride " + std::to_string(stride) + " below the row's bytes");
  const size_t need = stride * static_cast<size_t>(height - 1) + row;
  if (data == nullptr || size < need)
    throw std::runtime_error(std::string(f->name) + " " + std::to_string(width) + "x" + std::to_string(height) +
                             " needs " + std::to_string(need) + " bytes, buffer has " + std::to_string(size));
  if (bit_depth) *bit_depth = f->bits;
  // A header over the SDK's memory, then a deep copy: the frame must own its pixels.
  const cv::Mat view(height, width, f->bytes == 1 ? CV_8UC1 : CV_16UC1, const_cast<void*>(data), stride);
  if (f->bayer < 0) return view.clone();
  cv::Mat gray;
  cv::cvtColor(view, gray, f->bayer);
  return gray;
}

uint64_t BlockIdUnwrapper::unwrap(uint64_t raw) {
  if (raw == 0) return 0;
  if (raw > 0xffff) return raw;        // 64-bit ids do not wrap in practice
  constexpr int64_t kPeriod = 0xffff;  // values 1..65535
  const uint64_t pos = raw - 1;
  if (!started_) {
    started_ = true;
    last_raw_ = pos;
    epoch_ = 0;
    return raw;
  }
  int64_t diff = static_cast<int64_t>(pos) - static_cast<int64_t>(last_raw_);
  if (diff < -kPeriod / 2) diff += kPeriod;
  if (diff > kPeriod / 2) diff -= kPeriod;
  const int64_t last = static_cast<int64_t>(epoch_) * kPeriod + static_cast<int64_t>(last_raw_);
  const int64_t value = last + diff;
  if (diff > 0) {
    epoch_ = static_cast<uint64_t>(value / kPeriod);
    last_raw_ = static_cast<uint64_t>(value % kPeriod);
  }
  return static_cast<uint64_t>(std::max<int64_t>(value, 0)) + 1;
}

int64_t realtime_to_monotonic_ns(int64_t realtime_ns) {
  const int64_t mono = now_ns(CLOCK_MONOTONIC);
  if (realtime_ns <= 0) return mono;
  const int64_t real = now_ns(CLOCK_REALTIME);
  return realtime_ns - (real - mono);
}

}  // namespace stipple::drivers::aravis
