#include "drivers/v4l2/v4l2_formats.hpp"

#include <linux/videodev2.h>

#include <cstdio>

namespace stipple::drivers::v4l2 {
namespace {

struct Format {
  const char* name;
  uint32_t code;
  PixelLayout layout;
  int bits;
  const char* tile;  // Bayer mosaics: top-left 2x2 tile; nullptr: monochrome / YUV
};

const Format kFormats[] = {
    {"GREY", V4L2_PIX_FMT_GREY, PixelLayout::Gray8, 8, nullptr},
    {"Y10", V4L2_PIX_FMT_Y10, PixelLayout::Gray16, 10, nullptr},
    {"Y12", V4L2_PIX_FMT_Y12, PixelLayout::Gray16, 12, nullptr},
    {"Y16", V4L2_PIX_FMT_Y16, PixelLayout::Gray16, 16, nullptr},
    {"Y10P", V4L2_PIX_FMT_Y10P, PixelLayout::Packed10, 10, nullptr},
    {"YUYV", V4L2_PIX_FMT_YUYV, PixelLayout::Yuyv, 8, nullptr},
    {"UYVY", V4L2_PIX_FMT_UYVY, PixelLayout::Uyvy, 8, nullptr},
    {"MJPG", V4L2_PIX_FMT_MJPEG, PixelLayout::Jpeg, 8, nullptr},
    {"BA81", V4L2_PIX_FMT_SBGGR8, PixelLayout::Gray8, 8, "BGGR"},
    {"GBRG", V4L2_PIX_FMT_SGBRG8, PixelLayout::Gray8, 8, "GBRG"},
    {"GRBG", V4L2_PIX_FMT_SGRBG8, PixelLayout::Gray8, 8, "GRBG"},
    {"RGGB", V4L2_PIX_FMT_SRGGB8, PixelLayout::Gray8, 8, "RGGB"},
};

}  // namespace

std::optional<uint32_t> pixel_format_code(std::string_view name) {
  for (const auto& f : kFormats)
    if (name == f.name) return f.code;
  return std::nullopt;
}

std::optional<PixelLayoutInfo> pixel_layout(uint32_t fourcc) {
  for (const auto& f : kFormats)
    if (f.code == fourcc) return PixelLayoutInfo{f.layout, f.bits, f.tile ? bayer_to_gray(f.tile) : -1};
  return std::nullopt;
}

std::string fourcc_name(uint32_t fourcc) {
  std::string s;
  for (int i = 0; i < 4; ++i) {
    const char c = static_cast<char>((fourcc >> (8 * i)) & 0xff);
    if (c < 0x20 || c > 0x7e) {
      char buf[16];
      std::snprintf(buf, sizeof buf, "0x%08x", fourcc);
      return buf;
    }
    s += c;
  }
  while (!s.empty() && s.back() == ' ') s.pop_back();
  return s;
}

const std::vector<std::string>& supported_pixel_formats() {
  static const std::vector<std::string> names = [] {
    std::vector<std::string> v;
    for (const auto& f : kFormats) v.emplace_back(f.name);
    return v;
  }();
  return names;
}

}  // namespace stipple::drivers::v4l2
