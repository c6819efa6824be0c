#include "pipeline/thinning.hpp"

#include <array>
#include <opencv2/core.hpp>
#include <vector>

namespace stipple::pipeline {
namespace {

// Neighbour code bits: p2 (N) = 1, p3 (NE) = 2, p4 (E) = 4, p5 (SE) = 8, p6 (S) = 16,
// p7 (SW) = 32, p8 (W) = 64, p9 (NW) = 128 — Zhang & Suen's clockwise order from north.
constexpr int kDu[8] = {0, 1, 1, 1, 0, -1, -1, -1};
constexpr int kDv[8] = {-1, -1, 0, 1, 1, 1, 0, -1};

// removable[iter][code]: the pixel goes in sub-iteration `iter` (0 or 1).
std::array<std::array<uint8_t, 256>, 2> removable_table() {
  std::array<std::array<uint8_t, 256>, 2> t{};
  for (int code = 0; code < 256; ++code) {
    int p[8];
    for (int i = 0; i < 8; ++i) p[i] = (code >> i) & 1;  // p[0] = p2 ... p[7] = p9
    int a = 0, b = 0;
    for (int i = 0; i < 8; ++i) {
      a += p[i] == 0 && p[(i + 1) % 8] == 1;  // 0 -> 1 transitions around p2, p3, ..., p9, p2
      b += p[i];
    }
    const int p2 = p[0], p4 = p[2], p6 = p[4], p8 = p[6];
    for (int iter = 0; iter < 2; ++iter) {
      const int m1 = iter == 0 ? p2 * p4 * p6 : p2 * p4 * p8;
      const int m2 = iter == 0 ? p4 * p6 * p8 : p2 * p6 * p8;
      t[static_cast<size_t>(iter)][static_cast<size_t>(code)] = a == 1 && b >= 2 && b <= 6 && m1 == 0 && m2 == 0;
    }
  }
  return t;
}

}  // namespace

cv::Mat zhang_suen_thinning(const cv::Mat& mask) {
  CV_CheckTypeEQ(mask.type(), CV_8UC1, "thinning takes an 8-bit mask");
  static const auto kRemovable = removable_table();
  const int w = mask.cols, h = mask.rows;
  cv::Mat img = (mask != 0) / 255;  // 0 / 1
  if (w < 3 || h < 3) return img * 255;
  auto code_of = [&](int u, int v) {
    int code = 0;
    for (int i = 0; i < 8; ++i) code |= img.at<uint8_t>(v + kDv[i], u + kDu[i]) << i;
    return code;
  };
  // Candidates: interior foreground pixels with a background neighbour (only those can
  // be removed: removal needs at most six foreground neighbours).
  std::vector<cv::Point> candidates, removed, next;
  cv::Mat queued = cv::Mat::zeros(h, w, CV_8UC1);
  for (int v = 1; v + 1 < h; ++v)
    for (int u = 1; u + 1 < w; ++u)
      if (img.at<uint8_t>(v, u) && code_of(u, v) != 255) {
        candidates.emplace_back(u, v);
        queued.at<uint8_t>(v, u) = 1;
      }
  size_t removed_in_pair = 0;
  for (int iter = 0;; iter ^= 1) {
    removed.clear();
    for (const cv::Point c : candidates)
      if (kRemovable[static_cast<size_t>(iter)][static_cast<size_t>(code_of(c.x, c.y))]) removed.push_back(c);
    for (const cv::Point c : removed) img.at<uint8_t>(c) = 0;
    // Next candidates: those that stay, and the foreground neighbours of what went.
    next.clear();
    for (const cv::Point c : candidates)
      if (img.at<uint8_t>(c))
        next.push_back(c);
      else
        queued.at<uint8_t>(c) = 0;
    for (const cv::Point c : removed)
      for (int i = 0; i < 8; ++i) {
        const cv::Point q(c.x + kDu[i], c.y + kDv[i]);
        if (q.x < 1 || q.y < 1 || q.x + 1 >= w || q.y + 1 >= h) continue;
        if (img.at<uint8_t>(q) && !queued.at<uint8_t>(q)) {
          queued.at<uint8_t>(q) = 1;
          next.push_back(q);
        }
      }
    candidates.swap(next);
    // Like OpenCV: stop after a pair of sub-iterations that removed nothing.
    removed_in_pair += removed.size();
    if (iter == 1) {
      if (removed_in_pair == 0) break;
      removed_in_pair = 0;
    }
  }
  return img * 255;
}

}  // namespace stipple::pipeline
