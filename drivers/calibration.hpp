#pragma once
// Loading and writing stereo calibrations (see common/types/calibration.hpp for the
// matrices, units and frames). All loaders throw stipple::InputError naming the file
// and the field at fault.
#include <filesystem>
#include <string>
#include <string_view>

#include "common/types/calibration.hpp"

namespace stipple::drivers {

// OpenCV FileStorage (YAML/XML/JSON) as written by cv::stereoCalibrate and OpenCV's
// stereo_calib sample: M1 D1 M2 D2 R T and the image size (image_width/image_height
// or image_size), T in metres. If R1 R2 P1 P2 Q are present too they are used as
// given; otherwise they are computed with cv::stereoRectify (zero disparity at
// infinity, alpha 0: only valid pixels).
StereoCalibration load_opencv_calibration(const std::filesystem::path& file);
// The same from text in memory; `source` names it in errors (for fuzzing and tests).
StereoCalibration parse_opencv_calibration(std::string_view text, const std::string& source);

// Middlebury 2014 calib.txt: cam0, cam1, doffs, baseline (mm), width, height, ndisp.
// Images are already rectified: identity rectification, Q from f, cx, cy, doffs and B.
StereoCalibration load_middlebury_calibration(const std::filesystem::path& file);
StereoCalibration parse_middlebury_calibration(std::string_view text, const std::string& source);

// Either of the above, chosen by file name (calib.txt is Middlebury).
StereoCalibration load_calibration(const std::filesystem::path& file);

// Writes M1 D1 M2 D2 R T, the image size and R1 R2 P1 P2 Q (OpenCV YAML; doubles
// with 17 significant digits, so loading it back gives the same matrices and id),
// `rms` when given (the calibration's RMS reprojection error, px), and
// `prerectified: 1` for images that need no remap (Middlebury). Written to a
// temporary file, fsync'ed and renamed; throws InputError naming the file.
void write_opencv_calibration(const std::filesystem::path& file, const StereoCalibration& calib, double rms = -1);
// The same document as text.
std::string opencv_calibration_yaml(const StereoCalibration& calib, double rms = -1);

// Fills R1 R2 P1 P2 Q with cv::stereoRectify from the raw matrices, and the id.
void compute_rectification(StereoCalibration& calib);

}  // namespace stipple::drivers
