#include "drivers/pixel_layout.hpp"

#include <bit>
#include <opencv2/imgcodecs.hpp>
#include <opencv2/imgproc.hpp>
#include <stdexcept>
#include <string>

namespace stipple::drivers {

static_assert(std::endian::native == std::endian::little, "16-bit camera words are read as little endian");

namespace {

std::string size_text(int w, int h) {
  return std::to_string(w) + "x" + std::to_string(h);
}

// Unpacks MIPI CSI-2 RAW10 / RAW12 rows into 16-bit values.
cv::Mat unpack_csi2(const uint8_t* data, int width, int height, size_t stride, int bits) {
  cv::Mat out(height, width, CV_16UC1);
  for (int y = 0; y < height; ++y) {
    const uint8_t* s = data + stride * static_cast<size_t>(y);
    auto* d = out.ptr<uint16_t>(y);
    if (bits == 10) {
      for (int x = 0; x < width; x += 4, s += 5)
        for (int i = 0; i < 4; ++i) d[x + i] = static_cast<uint16_t>((s[i] << 2) | ((s[4] >> (2 * i)) & 0x3));
    } else {
      for (int x = 0; x < width; x += 2, s += 3) {
        d[x] = static_cast<uint16_t>((s[0] << 4) | (s[2] & 0xf));
        d[x + 1] = static_cast<uint16_t>((s[1] << 4) | (s[2] >> 4));
      }
    }
  }
  return out;
}

}  // namespace

int bayer_to_gray(std::string_view tile) {
  if (tile == "RGGB") return cv::COLOR_BayerBG2GRAY;
  if (tile == "BGGR") return cv::COLOR_BayerRG2GRAY;
  if (tile == "GRBG") return cv::COLOR_BayerGB2GRAY;
  if (tile == "GBRG") return cv::COLOR_BayerGR2GRAY;
  return -1;
}

size_t row_bytes(const PixelLayoutInfo& f, int width) {
  const auto w = static_cast<size_t>(width);
  switch (f.layout) {
    case PixelLayout::Gray8: return w;
    case PixelLayout::Gray16: return 2 * w;
    case PixelLayout::Yuyv:
    case PixelLayout::Uyvy: return 2 * w;
    case PixelLayout::PlanarY: return w;
    case PixelLayout::Packed10: return w * 5 / 4;
    case PixelLayout::Packed12: return w * 3 / 2;
    case PixelLayout::Jpeg: return 0;
  }
  return 0;
}

size_t image_bytes(const PixelLayoutInfo& f, int width, int height, size_t stride) {
  if (f.layout == PixelLayout::Jpeg || height <= 0) return 0;
  const size_t row = row_bytes(f, width);
  if (stride == 0) stride = row;
  return stride * static_cast<size_t>(height - 1) + row;
}

cv::Mat to_gray(const uint8_t* data, size_t size, int width, int height, size_t stride, const PixelLayoutInfo& f) {
  if (width <= 0 || height <= 0) throw std::runtime_error("bad image size " + size_text(width, height));
  if (data == nullptr) throw std::runtime_error("no image data");
  if (f.layout == PixelLayout::Jpeg) {
    // A header over the camera's memory: imdecode copies out of it.
    const cv::Mat encoded(1, static_cast<int>(size), CV_8UC1, const_cast<uint8_t*>(data));
    cv::Mat gray = cv::imdecode(encoded, cv::IMREAD_GRAYSCALE);
    if (gray.empty()) throw std::runtime_error("JPEG frame of " + std::to_string(size) + " bytes does not decode");
    if (gray.cols != width || gray.rows != height)
      throw std::runtime_error("JPEG frame decodes to " + size_text(gray.cols, gray.rows) + ", not " +
                               size_text(width, height));
    return gray;
  }
  if ((f.layout == PixelLayout::Yuyv || f.layout == PixelLayout::Uyvy || f.layout == PixelLayout::Packed12) &&
      width % 2 != 0)
    throw std::runtime_error("width " + std::to_string(width) + " must be even for this pixel layout");
  if (f.layout == PixelLayout::Packed10 && width % 4 != 0)
    throw std::runtime_error("width " + std::to_string(width) + " must be a multiple of 4 for RAW10 packing");
  const size_t row = row_bytes(f, width);
  if (stride == 0) stride = row;
  if (stride < row)
    throw std::runtime_error("row stride " + std::to_string(stride) + " below the row's " + std::to_string(row) +
                             " bytes");
  const size_t need = image_bytes(f, width, height, stride);
  if (size < need)
    throw std::runtime_error(size_text(width, height) + " image needs " + std::to_string(need) + " bytes, frame has " +
                             std::to_string(size));

  // Views over the camera's memory, then a copy or a conversion: the frame must own
  // its pixels (common/types/frame.hpp).
  auto* p = const_cast<uint8_t*>(data);
  cv::Mat gray;
  switch (f.layout) {
    case PixelLayout::Gray8:
    case PixelLayout::PlanarY: gray = cv::Mat(height, width, CV_8UC1, p, stride).clone(); break;
    case PixelLayout::Gray16: gray = cv::Mat(height, width, CV_16UC1, p, stride).clone(); break;
    case PixelLayout::Yuyv:
    case PixelLayout::Uyvy:
      cv::extractChannel(cv::Mat(height, width, CV_8UC2, p, stride), gray, f.layout == PixelLayout::Yuyv ? 0 : 1);
      break;
    case PixelLayout::Packed10: gray = unpack_csi2(data, width, height, stride, 10); break;
    case PixelLayout::Packed12: gray = unpack_csi2(data, width, height, stride, 12); break;
    case PixelLayout::Jpeg: break;
  }
  if (f.bayer >= 0) {
    cv::Mat demosaiced;
    cv::cvtColor(gray, demosaiced, f.bayer);
    return demosaiced;
  }
  return gray;
}

}  // namespace stipple::drivers
