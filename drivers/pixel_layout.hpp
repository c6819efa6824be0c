#pragma once
// Camera pixel layouts to stipple's gray frames, shared by the V4L2 and libcamera
// drivers: both name the same memory layouts with their own codes (V4L2 "GREY" is
// libcamera "R8", V4L2 "Y10P" is libcamera "R10_CSI2P").
//
// Results are CV_8UC1 (8-bit layouts) or CV_16UC1 (more than 8 significant bits, the
// value in the low bits as V4L2 and libcamera store it). 16-bit words are little
// endian, which is what V4L2 and libcamera deliver on the little-endian hosts stipple
// runs on (checked at compile time).
#include <cstddef>
#include <cstdint>
#include <opencv2/core/mat.hpp>
#include <string_view>

namespace stipple::drivers {

enum class PixelLayout {
  Gray8,     // one byte per pixel
  Gray16,    // 16-bit words, `bits` significant
  Yuyv,      // packed 4:2:2, Y0 U Y1 V: gray is Y
  Uyvy,      // packed 4:2:2, U Y0 V Y1
  PlanarY,   // a full-resolution Y plane first (NV12, NV21, YUV420): gray is that plane
  Packed10,  // MIPI CSI-2 RAW10: 4 pixels in 5 bytes (high bytes, then the 4 x 2 low bits)
  Packed12,  // MIPI CSI-2 RAW12: 2 pixels in 3 bytes (high bytes, then the 2 x 4 low bits)
  Jpeg,      // Motion-JPEG: decoded to gray, size checked
};

struct PixelLayoutInfo {
  PixelLayout layout = PixelLayout::Gray8;
  int bits = 8;    // significant bits of the result (8: CV_8UC1, else CV_16UC1)
  int bayer = -1;  // a colour mosaic: cv::COLOR_Bayer*2GRAY; -1: monochrome or YUV
};

// OpenCV's demosaic-to-gray code for a mosaic named by its top-left 2x2 tile, as V4L2,
// libcamera and GenICam name them ("RGGB": R G / G B), or -1. OpenCV names the same
// mosaic by the second row's second and third pixels, so RGGB is COLOR_BayerBG2GRAY.
int bayer_to_gray(std::string_view tile);

// Bytes of one row of `width` pixels without padding (0 for Jpeg: no rows).
size_t row_bytes(const PixelLayoutInfo& f, int width);
// Bytes of a width x height image with rows `stride` bytes apart (0 for Jpeg); planar
// layouts count the Y plane only.
size_t image_bytes(const PixelLayoutInfo& f, int width, int height, size_t stride);

// Converts `size` bytes at `data` (rows `stride` bytes apart, 0: packed) into a new
// gray image that owns its pixels. Throws std::runtime_error, saying why, when the data
// is shorter than the image, the stride below a row, the width unfit for the layout
// (Yuyv: even, Packed10: multiple of 4, Packed12: even) or a JPEG does not decode to
// width x height.
cv::Mat to_gray(const uint8_t* data, size_t size, int width, int height, size_t stride, const PixelLayoutInfo& f);

}  // namespace stipple::drivers
