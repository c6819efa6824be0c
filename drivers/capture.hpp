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

// Writes `file` so that it holds either its old content or all of `data`, also after
// a crash or power cut: a temporary file, fsync, rename, then fsync of the directory.
// Throws InputError naming the file (disk full: "write failed: No space left on
// device"), leaving no temporary file behind.
void write_file_atomic(const std::filesystem::path& file, const void* data, size_t size);
void write_file_atomic(const std::filesystem::path& file, std::string_view text);

// Writes a capture so that a crash at any moment (SIGKILL, power cut) leaves a valid
// capture of every complete pair: each file is written under a temporary name,
// fsync'ed, renamed into place and its directory fsync'ed; images first, then the
// manifest listing them (rewritten the same way).
class CaptureWriter {
 public:
  // Creates `dir` (which must not exist or be empty) with the calibration (YAML, see
  // write_opencv_calibration) and an empty manifest.
  CaptureWriter(std::filesystem::path dir, CaptureManifest header, const StereoCalibration& calib);
  // The clock and bit depths of the frames to come, when the header could not know
  // them (a recorder sees them in the first pair). Only before the first append.
  void set_frame_format(Clock clock, int left_bit_depth, int right_bit_depth);
  // Appends one pair (its index is assigned here). Throws InputError on I/O failure
  // (disk full...), leaving the capture as it was before the call.
  void append(const FramePair& pair);
  size_t size() const { return manifest_.pairs.size(); }
  uint64_t image_bytes() const { return image_bytes_; }  // PNG bytes of the listed pairs
  const std::filesystem::path& dir() const { return dir_; }

 private:
  void write_manifest();
  std::filesystem::path dir_;
  CaptureManifest manifest_;
  uint64_t image_bytes_ = 0;
};

}  // namespace stipple::drivers
