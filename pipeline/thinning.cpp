#include "pipeline/thinning.hpp"

#include <array>
#include <opencv2/core.hpp>
#include <vector>

#include "pipeline/mask_scan.hpp"

namespace stipple::pipeline {
namespace {

// removable[iter][code]: the pixel goes in sub-iteration `iter` (0 or 1). Neighbour
// code bits: p2 (N) = 1, p3 (NE) = 2, p4 (E) = 4, p5 (SE) = 8, p6 (S) = 16, p7 (SW) = 32,
// p8 (W) = 64, p9 (NW) = 128 — Zhang & Suen's clockwise order from north.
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
  cv::Mat img = (mask != 0) / 255;  // 0 / 1, continuous
  if (w < 3 || h < 3) return img * 255;
  uint8_t* px = img.ptr<uint8_t>(0);
  // Neighbour offsets in code order (p2 ... p9).
  const int off[8] = {-w, -w + 1, 1, w + 1, w, w - 1, -1, -w - 1};
  auto code_of = [&](int p) {
    const uint8_t* b = px + p;
    return b[off[0]] | b[off[1]] << 1 | b[off[2]] << 2 | b[off[3]] << 3 | b[off[4]] << 4 | b[off[5]] << 5 |
           b[off[6]] << 6 | b[off[7]] << 7;
  };
  // Candidates: interior foreground pixels with a background neighbour (only those can
  // be removed: removal needs at most six foreground neighbours).
  std::vector<int> candidates, removed, next;
  // Queued, or on the image's border (never a candidate: marked queued from the start,
  // which saves a division per neighbour below).
  std::vector<uint8_t> queued(static_cast<size_t>(w) * h, 0);
  for (int u = 0; u < w; ++u) queued[static_cast<size_t>(u)] = queued[static_cast<size_t>((h - 1) * w + u)] = 1;
  for (int v = 0; v < h; ++v) queued[static_cast<size_t>(v * w)] = queued[static_cast<size_t>(v * w + w - 1)] = 1;
  for_each_set(img, [&](int u, int v) {
    const int p = v * w + u;
    if (!queued[static_cast<size_t>(p)] && code_of(p) != 255) {  // not on the border
      candidates.push_back(p);
      queued[static_cast<size_t>(p)] = 1;
    }
  });
  // The candidate loops are branchless (write, then advance by the condition): which
  // pixels go is data, and mispredicted branches were most of the time.
  std::vector<uint8_t> again;  // per candidate: the next sub-iteration would remove it
  size_t removed_in_pair = 0;
  for (int iter = 0;; iter ^= 1) {
    const auto& table = kRemovable[static_cast<size_t>(iter)];
    const auto& other = kRemovable[static_cast<size_t>(iter ^ 1)];
    removed.resize(candidates.size());
    again.resize(candidates.size());
    size_t k = 0;
    for (size_t i = 0; i < candidates.size(); ++i) {
      const int p = candidates[i];
      const auto code = static_cast<size_t>(code_of(p));
      removed[k] = p;
      k += table[code];
      again[i] = other[code];
    }
    removed.resize(k);
    for (const int p : removed) px[p] = 0;
    // Next candidates: those that stay and that the next sub-iteration would remove if
    // their neighbourhood stays as it is, and the foreground neighbours of what went.
    // A pixel that neither sub-iteration removes, as things are, can go only once a
    // neighbour goes, which queues it again: most of the band's outline, and the
    // skeleton itself, are not visited over and over.
    next.resize(candidates.size() + 8 * removed.size());
    k = 0;
    for (size_t i = 0; i < candidates.size(); ++i) {
      const int p = candidates[i];
      const uint8_t stay = px[p] & again[i];
      next[k] = p;
      k += stay;
      queued[static_cast<size_t>(p)] = stay;
    }
    for (const int p : removed)
      for (const int o : off) {
        const auto q = static_cast<size_t>(p + o);
        const uint8_t add = px[q] & (queued[q] ^ 1);
        queued[q] |= add;
        next[k] = static_cast<int>(q);
        k += add;
      }
    next.resize(k);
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
