#pragma once
// Zhang-Suen thinning ("A fast parallel algorithm for thinning digital patterns",
// Zhang & Suen 1984), exactly as cv::ximgproc::thinning(THINNING_ZHANGSUEN) computes
// it — the same two sub-iterations, applied in parallel, until nothing changes; pixels
// on the image border are never removed — but visiting only the pixels that can still
// change: the pattern's boundary, and the neighbours of what the last sub-iteration
// removed. cv::ximgproc::thinning sweeps the whole image every sub-iteration, which
// costs 110-290 ms on a 1.4 MP mask (NOTES.md); this costs time in proportion to the
// pattern. tests/pipeline/thinning_test.cpp checks both agree pixel for pixel.
#include <opencv2/core/mat.hpp>

namespace stipple::pipeline {

// mask: CV_8UC1, non-zero = foreground. Returns CV_8UC1 with 255 on the skeleton.
cv::Mat zhang_suen_thinning(const cv::Mat& mask);

}  // namespace stipple::pipeline
