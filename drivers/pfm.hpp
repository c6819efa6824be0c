#pragma once
// PFM (Portable Float Map) images: the Middlebury ground-truth format, and how
// synthetic captures store depth, disparity and normals (ground_truth.hpp).
//
// "Pf" is one channel (CV_32FC1), "PF" three (CV_32FC3). The file stores rows bottom
// first; the cv::Mat has the top row first, as every other image. Channels keep the
// file's order (channel 0 is the file's first, "R"): stipple stores vectors (normals
// x y z) this way, not colours, so there is no BGR swap. Values, inf and NaN included,
// are kept bit for bit. Errors throw stipple::InputError naming the file.
#include <filesystem>

#include <opencv2/core/mat.hpp>

namespace stipple::drivers {

// Reads little-endian (negative scale, as written below) and big-endian (positive
// scale) files; the scale's magnitude is ignored.
cv::Mat read_pfm(const std::filesystem::path& file);

// Writes a CV_32FC1 ("Pf") or CV_32FC3 ("PF") image, little-endian, scale -1.
void write_pfm(const std::filesystem::path& file, const cv::Mat& image);

}  // namespace stipple::drivers
