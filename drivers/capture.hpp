#pragma once
// Recorded captures: reading and writing the capture directory format
// (drivers/replay/CAPTURE_FORMAT.md), and reading a Middlebury scene directory as a
// one-pair capture. Errors are stipple::InputError naming the file and JSON path.
#include <cstdint>
#include <filesystem>
#include <optional>
#include <string>
#include <string_view>
#include <vector>

#include "common/types/calibration.hpp"
#include "common/types/clock.hpp"
#include "common/types/frame.hpp"

namespace stipple::drivers {

inline constexpr std::string_view kCaptureFormat = "stipple-capture";
inline constexpr int kCaptureFormatVersion = 1;
inline constexpr std::string_view kManifestName = "manifest.json";

struct CaptureCamera {
  std::string serial;
  std::string pixel_format = "Mono8";  // as the camera delivered it (Mono8, Mono16, BayerRG8, ...)
  int bit_depth = 8;                   // significant bits of the stored PNG (8, 10, 12, 16)
};

struct CaptureFrame {
  uint64_t frame_id = 0;
  int64_t timestamp_ns = 0;
  std::string image;  // path relative to the capture directory
};

struct CapturePair {
  uint64_t index = 0;       // position in the capture, from 0
  uint64_t capture_id = 0;  // the rig's capture counter when recorded (seeds the sampler)
  CaptureFrame left, right;
};

struct CaptureManifest {
  int format_version = kCaptureFormatVersion;
  std::string rig = "replay";
  Clock clock = Clock::HostMonotonic;
  std::string calibration = "calibration.yml";  // relative to the capture directory
  CaptureCamera cameras[2];
  int num_disparities = 0;  // optional matching hint (0: none)
  std::vector<CapturePair> pairs;
};

// Parses manifest JSON; `source` names it in errors. Paths are checked to stay inside
// the capture directory (relative, no "..").
CaptureManifest parse_manifest(std::string_view text, const std::string& source);
std::string manifest_json(const CaptureManifest& m);

struct Capture {
  std::filesystem::path dir;
  CaptureManifest manifest;
  StereoCalibration calibration;
  bool middlebury = false;

  std::filesystem::path image_path(const std::string& rel) const { return dir / rel; }
};

// Opens a capture directory (manifest.json) or a Middlebury scene directory (im0.png,
// im1.png, calib.txt). Checks the calibration, that every referenced image exists,
// and that the first pair decodes at the calibration's image size.
Capture open_capture(const std::filesystem::path& dir);

// Reads one image of a capture as a Frame image: 8-bit gray, or 16-bit gray (kept,
// with its bit depth); colour is converted to gray. Throws InputError naming the file
// if it cannot be decoded or its size differs from `expected`.
cv::Mat read_capture_image(const std::filesystem::path& file, cv::Size expected);

// Reads pair `index` of a capture (both images, ids, time stamps, bit depths) as the
// replay driver delivers it. Throws InputError naming the file.
FramePair read_pair(const Capture& capture, size_t index);

// Writes a capture so that a crash at any moment leaves a valid capture of every
// complete pair: images are written under temporary names and renamed, then the
// manifest is rewritten to a temporary file, flushed and renamed over the old one.
class CaptureWriter {
 public:
  // Creates `dir` (which must not exist or be empty) with the calibration and an
  // empty manifest.
  CaptureWriter(std::filesystem::path dir, CaptureManifest header, const StereoCalibration& calib);
  // Appends one pair (its index is assigned here). Throws InputError on I/O failure
  // (disk full...), leaving the capture as it was before the call.
  void append(const FramePair& pair);
  size_t size() const { return manifest_.pairs.size(); }
  const std::filesystem::path& dir() const { return dir_; }

 private:
  void write_manifest();
  std::filesystem::path dir_;
  CaptureManifest manifest_;
};

}  // namespace stipple::drivers
