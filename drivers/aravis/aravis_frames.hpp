#pragma once
// From GenICam buffers to stipple frames, without Aravis itself (testable without a
// camera): pixel format names and codes, conversion to gray, 16-bit block id
// unwrapping and the host clock conversion.
//
// Pixel formats are GenICam PFNC codes (what arv_buffer_get_image_pixel_format
// returns). Supported: Mono8, Mono10, Mono12, Mono16 (10 and 12 bit unpacked in
// 16-bit words) and the 8-bit Bayer mosaics, which are converted to gray.
#include <cstdint>
#include <opencv2/core/mat.hpp>
#include <optional>
#include <string>
#include <string_view>
#include <vector>

namespace stipple::drivers::aravis {

// PFNC code of a supported format name ("Mono8", "BayerRG8"), or nullopt.
std::optional<uint32_t> pixel_format_code(std::string_view name);
// Name of a PFNC code ("0x...": unsupported).
std::string pixel_format_name(uint32_t code);
// Every supported format name, for error messages and the config.
const std::vector<std::string>& supported_pixel_formats();

// OpenCV's cvtColor code turning a GenICam Bayer 8 format into gray, or -1. The names
// are shifted: OpenCV names a mosaic by the second row's second and third pixels, so
// GenICam BayerRG (R G / G B) is OpenCV COLOR_BayerBG2GRAY, and so on.
int bayer_to_gray_code(uint32_t code);

// Copies (Mono) or converts (Bayer) `size` bytes of a width x height image into a new
// gray Mat: CV_8UC1 for 8-bit formats, CV_16UC1 for Mono10/12/16 (little endian, as
// GVSP and U3V send them). Rows are `stride` bytes apart (0: packed). `bit_depth` gets
// the significant bits. Throws std::runtime_error when the format is unsupported or the
// data is shorter than the image.
cv::Mat to_gray(const void* data, size_t size, int width, int height, uint32_t code, int* bit_depth, size_t stride = 0);

// GigE Vision 1.x block ids are 16 bit, wrap from 65535 to 1 and skip 0 (invalid);
// GEV 2 extended ids and USB3 Vision ids are 64 bit. Turns either into a counter
// that keeps increasing. A frame a little older than the newest (out of order) gets
// its own, smaller, value.
class BlockIdUnwrapper {
 public:
  uint64_t unwrap(uint64_t raw);
  void reset() { started_ = false; }

 private:
  bool started_ = false;
  uint64_t last_raw_ = 0;
  uint64_t epoch_ = 0;  // wraps seen
};

// Aravis stamps arrival (arv_buffer_get_system_timestamp) with g_get_real_time(),
// i.e. CLOCK_REALTIME; stipple's host_arrival_ns is CLOCK_MONOTONIC. Converts with the
// two clocks' current offset (0 stays "unknown": the current monotonic time).
int64_t realtime_to_monotonic_ns(int64_t realtime_ns);

}  // namespace stipple::drivers::aravis
