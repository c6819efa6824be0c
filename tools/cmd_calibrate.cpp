// stipple calibrate: stereo calibration from chessboard pairs, written as the OpenCV
// calibration YAML the rig configs and captures use (drivers::write_opencv_calibration).
//
// Input: two globs (--left 'dir/left*.jpg' --right 'dir/right*.jpg'), an image list
// (--list: OpenCV's stereo_calib.xml format, left and right alternating, or a text
// file with one "left right" pair per line), or a recorded capture (--capture DIR).
// Each image: findChessboardCorners (at 2x too, for small boards), cornerSubPix.
// Then each camera alone (calibrateCamera), and the pair twice: with those
// intrinsics fixed (CALIB_FIX_INTRINSIC) and jointly refined from them
// (CALIB_USE_INTRINSIC_GUESS); the lower RMS wins. stereoRectify as the loader does
// (drivers::compute_rectification: zero disparity at infinity, alpha 0).
#include <fmt/format.h>
#include <glob.h>

#include <algorithm>
#include <cmath>
#include <filesystem>
#include <fstream>
#include <iostream>
#include <map>
#include <opencv2/calib3d.hpp>
#include <opencv2/core/persistence.hpp>
#include <opencv2/imgcodecs.hpp>
#include <opencv2/imgproc.hpp>
#include <optional>
#include <regex>
#include <sstream>

#include "common/types/error.hpp"
#include "drivers/calibration.hpp"
#include "drivers/capture.hpp"
#include "tools/commands.hpp"

namespace stipple::tools {
namespace {
namespace fs = std::filesystem;

struct CalibrateOptions {
  std::string left, right;  // globs
  std::string list;         // image list file
  std::string capture;      // capture directory
  std::string board = "9x6";
  double square_m = 0;
  std::string out;
};

struct ImagePair {
  std::string left, right;  // file paths, or names inside a capture
  std::optional<size_t> capture_index;
};

std::vector<std::string> expand_glob(const std::string& pattern, const char* option) {
  glob_t g{};
  const int rc = ::glob(pattern.c_str(), 0, nullptr, &g);
  std::vector<std::string> out;
  if (rc == 0)
    for (size_t i = 0; i < g.gl_pathc; ++i) out.emplace_back(g.gl_pathv[i]);
  globfree(&g);
  if (out.empty()) throw InputError(option, "no file matches \"" + pattern + "\"");
  std::sort(out.begin(), out.end());
  return out;
}

// The last run of digits in a file name ("left07.jpg": 7), which pairs left07 with right07.
std::optional<long> image_number(const std::string& path) {
  static const std::regex digits("([0-9]+)[^0-9]*$");
  std::smatch m;
  const std::string stem = fs::path(path).filename().string();
  if (!std::regex_search(stem, m, digits)) return std::nullopt;
  return std::stol(m[1].str());
}

std::vector<ImagePair> pairs_from_globs(const CalibrateOptions& o) {
  const auto lefts = expand_glob(o.left, "--left"), rights = expand_glob(o.right, "--right");
  // By number when the names carry one (left07 with right07; a name without one, as
  // OpenCV's left.jpg beside left01.jpg..., is skipped); else in sorted order.
  std::map<long, std::string> by_number[2];
  std::vector<std::string> unnumbered;
  bool unique = true;
  for (int side = 0; side < 2; ++side)
    for (const auto& f : side == 0 ? lefts : rights) {
      if (const auto n = image_number(f))
        unique = by_number[side].emplace(*n, f).second && unique;
      else
        unnumbered.push_back(f);
    }
  std::vector<ImagePair> out;
  if (unique && !by_number[0].empty() && !by_number[1].empty()) {
    for (const auto& f : unnumbered) std::cout << fmt::format("{}: no number in the name to pair it by, skipped\n", f);
    for (const auto& [n, l] : by_number[0]) {
      const auto r = by_number[1].find(n);
      if (r == by_number[1].end())
        std::cout << fmt::format("{}: no right image numbered {}, skipped\n", l, n);
      else
        out.push_back({l, r->second, std::nullopt});
    }
    for (const auto& [n, r] : by_number[1])
      if (!by_number[0].count(n)) std::cout << fmt::format("{}: no left image numbered {}, skipped\n", r, n);
    return out;
  }
  if (lefts.size() != rights.size())
    throw InputError("--left/--right", fmt::format("{} left and {} right images, and their names carry no numbers to "
                                                   "pair them by",
                                                   lefts.size(), rights.size()));
  for (size_t i = 0; i < lefts.size(); ++i) out.push_back({lefts[i], rights[i], std::nullopt});
  return out;
}

std::vector<ImagePair> pairs_from_list(const std::string& list) {
  if (!fs::exists(list)) throw InputError(list, "image list does not exist");
  const fs::path base = fs::path(list).parent_path();
  auto resolve = [&](const std::string& p) { return fs::path(p).is_absolute() ? p : (base / p).string(); };
  std::vector<std::string> names;
  bool filestorage = false;
  try {
    cv::FileStorage store(list, cv::FileStorage::READ);
    const cv::FileNode n = store.getFirstTopLevelNode();
    if (n.isSeq()) {
      filestorage = true;
      for (const auto& item : n) names.push_back(static_cast<std::string>(item));
    }
  } catch (const cv::Exception&) {
    // Not a FileStorage document: a text list.
  }
  if (!filestorage) {
    std::ifstream in(list);
    std::string line;
    int lineno = 0;
    while (std::getline(in, line)) {
      ++lineno;
      std::istringstream ls(line);
      std::string l, r, extra;
      if (!(ls >> l) || l.starts_with("#")) continue;
      if (!(ls >> r) || (ls >> extra))
        throw InputError(list + ":" + std::to_string(lineno), "expected \"LEFT RIGHT\", got \"" + line + "\"");
      names.push_back(l);
      names.push_back(r);
    }
  }
  if (names.empty() || names.size() % 2)
    throw InputError(list, fmt::format("expected left and right images in pairs, got {} names", names.size()));
  std::vector<ImagePair> out;
  for (size_t i = 0; i < names.size(); i += 2) out.push_back({resolve(names[i]), resolve(names[i + 1]), std::nullopt});
  return out;
}

cv::Size parse_board(const std::string& s) {
  int w = 0, h = 0;
  char x = 0, rest = 0;
  if (std::sscanf(s.c_str(), "%d%c%d%c", &w, &x, &h, &rest) != 3 || (x != 'x' && x != 'X') || w < 2 || h < 2 ||
      w > 100 || h > 100)
    throw InputError("--board", "expected inner corners as COLSxROWS (e.g. 9x6), got \"" + s + "\"");
  return {w, h};
}

// An 8-bit gray image of a pair, by the capture format's 16-bit rule.
cv::Mat load_gray(const std::string& file, int bit_depth = 8) {
  cv::Mat img = drivers::read_capture_image(file, {});
  if (img.depth() == CV_16U) {
    cv::Mat out(img.size(), CV_8UC1);
    const int shift = std::max(0, bit_depth - 8);
    for (int y = 0; y < img.rows; ++y)
      for (int x = 0; x < img.cols; ++x)
        out.at<uint8_t>(y, x) = static_cast<uint8_t>(std::min(255, img.at<uint16_t>(y, x) >> shift));
    img = out;
  }
  return img;
}

// Corners of the board in `img`, refined, or nothing.
std::optional<std::vector<cv::Point2f>> find_corners(const cv::Mat& img, cv::Size board) {
  std::vector<cv::Point2f> corners;
  for (int scale = 1; scale <= 2; ++scale) {
    cv::Mat timg = img;
    if (scale > 1) cv::resize(img, timg, cv::Size(), scale, scale, cv::INTER_LINEAR_EXACT);
    if (cv::findChessboardCorners(timg, board, corners, cv::CALIB_CB_ADAPTIVE_THRESH | cv::CALIB_CB_NORMALIZE_IMAGE)) {
      for (auto& c : corners) c *= 1.0f / static_cast<float>(scale);
      cv::cornerSubPix(img, corners, cv::Size(11, 11), cv::Size(-1, -1),
                       cv::TermCriteria(cv::TermCriteria::COUNT + cv::TermCriteria::EPS, 30, 0.01));
      return corners;
    }
  }
  return std::nullopt;
}

int run_calibrate(const CalibrateOptions& o) {
  const int inputs = (!o.left.empty() || !o.right.empty()) + !o.list.empty() + !o.capture.empty();
  if (inputs != 1) throw InputError("input", "give exactly one of --left/--right, --list and --capture");
  if (o.list.empty() && o.capture.empty() && (o.left.empty() || o.right.empty()))
    throw InputError(o.left.empty() ? "--left" : "--right", "missing: give both --left and --right globs");
  if (!(o.square_m > 0) || o.square_m > 10)
    throw InputError("--square", fmt::format("the board's square size in metres, in (0, 10], got {}", o.square_m));
  const cv::Size board = parse_board(o.board);

  std::vector<ImagePair> pairs;
  std::optional<drivers::CaptureManifest> manifest;
  if (!o.capture.empty()) {
    const fs::path file = fs::path(o.capture) / drivers::kManifestName;
    std::ifstream in(file, std::ios::binary);
    if (!in) throw InputError(file.string(), "cannot open (not a capture directory)");
    std::ostringstream ss;
    ss << in.rdbuf();
    manifest = drivers::parse_manifest(ss.str(), file.string());
    for (const auto& p : manifest->pairs)
      pairs.push_back(
          {(fs::path(o.capture) / p.left.image).string(), (fs::path(o.capture) / p.right.image).string(), p.index});
  } else if (!o.list.empty()) {
    pairs = pairs_from_list(o.list);
  } else {
    pairs = pairs_from_globs(o);
  }

  // Detection, pair by pair.
  std::vector<std::vector<cv::Point2f>> points[2];
  std::vector<std::string> used;
  cv::Size size;
  for (const ImagePair& p : pairs) {
    const std::string name =
        fmt::format("{} + {}", fs::path(p.left).filename().string(), fs::path(p.right).filename().string());
    cv::Mat img[2];
    for (int s = 0; s < 2; ++s)
      img[s] = load_gray(s == 0 ? p.left : p.right, manifest ? manifest->cameras[s].bit_depth : 8);
    if (size.area() == 0) size = img[0].size();
    if (img[0].size() != size || img[1].size() != size) {
      std::cout << fmt::format("{}: images are {}x{} and {}x{}, the first pair's {}x{}: skipped\n", name, img[0].cols,
                               img[0].rows, img[1].cols, img[1].rows, size.width, size.height);
      continue;
    }
    const auto l = find_corners(img[0], board), r = find_corners(img[1], board);
    if (l && r) {
      points[0].push_back(*l);
      points[1].push_back(*r);
      used.push_back(name);
      std::cout << fmt::format("{}: {} + {} corners\n", name, l->size(), r->size());
    } else {
      // Name each image without a board by its path, so that it can be looked at.
      for (int s = 0; s < 2; ++s)
        if (!(s == 0 ? l : r))
          std::cout << fmt::format("{}: no {}x{} board found (the {} image of pair {}), pair skipped\n",
                                   s == 0 ? p.left : p.right, board.width, board.height, s == 0 ? "left" : "right",
                                   name);
    }
  }
  if (points[0].size() < 3)
    throw InputError("input", fmt::format("the board was found in {} of {} pairs; calibration needs at least 3",
                                          points[0].size(), pairs.size()));

  std::vector<cv::Point3f> board_points;
  for (int y = 0; y < board.height; ++y)
    for (int x = 0; x < board.width; ++x)
      board_points.emplace_back(static_cast<float>(x * o.square_m), static_cast<float>(y * o.square_m), 0.0f);
  const std::vector<std::vector<cv::Point3f>> objects(points[0].size(), board_points);

  // Each camera alone, then the pair: intrinsics fixed, or refined jointly.
  StereoCalibration c;
  c.image_size = size;
  std::vector<cv::Mat> rv, tv;
  const double rms_left = cv::calibrateCamera(objects, points[0], size, c.M1, c.D1, rv, tv);
  const double rms_right = cv::calibrateCamera(objects, points[1], size, c.M2, c.D2, rv, tv);
  const cv::TermCriteria criteria(cv::TermCriteria::COUNT + cv::TermCriteria::EPS, 100, 1e-6);
  cv::Mat E, F;
  cv::Mat R_fix, T_fix;
  const double rms_fixed = cv::stereoCalibrate(objects, points[0], points[1], c.M1, c.D1, c.M2, c.D2, size, R_fix,
                                               T_fix, E, F, cv::CALIB_FIX_INTRINSIC, criteria);
  cv::Mat M1 = c.M1.clone(), D1 = c.D1.clone(), M2 = c.M2.clone(), D2 = c.D2.clone(), R_joint, T_joint;
  const double rms_joint = cv::stereoCalibrate(objects, points[0], points[1], M1, D1, M2, D2, size, R_joint, T_joint, E,
                                               F, cv::CALIB_USE_INTRINSIC_GUESS, criteria);
  std::cout << fmt::format("board found in {} of {} pairs\n", used.size(), pairs.size());
  std::cout << fmt::format("RMS reprojection error: left camera {:.3f} px, right camera {:.3f} px\n", rms_left,
                           rms_right);
  std::cout << fmt::format("stereo RMS: intrinsics fixed {:.3f} px, jointly refined {:.3f} px\n", rms_fixed, rms_joint);
  const bool joint = std::isfinite(rms_joint) && rms_joint < rms_fixed;
  double rms = rms_fixed;
  if (joint) {
    c.M1 = M1;
    c.D1 = D1;
    c.M2 = M2;
    c.D2 = D2;
    c.R = R_joint;
    c.T = T_joint;
    rms = rms_joint;
  } else {
    c.R = R_fix;
    c.T = T_fix;
  }
  c.source = o.out;
  drivers::compute_rectification(c);

  // How well rectification lines the boards up: the rows of a corner in the two views.
  double sum_dy = 0, max_dy = 0;
  size_t n = 0;
  for (size_t i = 0; i < points[0].size(); ++i) {
    std::vector<cv::Point2f> rl, rr;
    cv::undistortPoints(points[0][i], rl, c.M1, c.D1, c.R1, c.P1);
    cv::undistortPoints(points[1][i], rr, c.M2, c.D2, c.R2, c.P2);
    double pair_sum = 0, pair_max = 0;
    for (size_t k = 0; k < rl.size(); ++k) {
      const double dy = std::abs(rl[k].y - rr[k].y);
      pair_sum += dy;
      pair_max = std::max(pair_max, dy);
    }
    std::cout << fmt::format("{}: rectified rows differ by {:.3f} px on average, {:.3f} px at most\n", used[i],
                             pair_sum / static_cast<double>(rl.size()), pair_max);
    sum_dy += pair_sum;
    max_dy = std::max(max_dy, pair_max);
    n += rl.size();
  }
  std::cout << fmt::format(
      "RMS {:.3f} px ({}), baseline {:.4f} m, rectified corner rows differ by {:.3f} px on average, {:.3f} px at "
      "most\n",
      rms, joint ? "jointly refined" : "intrinsics fixed", cv::norm(c.T), sum_dy / static_cast<double>(n), max_dy);
  drivers::write_opencv_calibration(o.out, c, rms);
  std::cout << "wrote " << o.out << "\n";
  return 0;
}

}  // namespace

void add_calibrate_command(CLI::App& app, int& exit_code) {
  auto o = std::make_shared<CalibrateOptions>();
  CLI::App* cmd = app.add_subcommand(
      "calibrate", "stereo calibration from chessboard image pairs, written as the OpenCV YAML rigs and captures use");
  cmd->add_option("--left", o->left, "left images: a glob, quoted ('dir/left*.jpg'); paired with --right by number");
  cmd->add_option("--right", o->right, "right images: a glob, quoted ('dir/right*.jpg')");
  cmd->add_option("--list", o->list,
                  "image list instead: OpenCV stereo_calib.xml (left, right alternating) or a text file of "
                  "\"LEFT RIGHT\" lines; relative paths from its directory");
  cmd->add_option("--capture", o->capture, "a recorded capture directory instead: every pair of it");
  cmd->add_option("--board", o->board, "inner corners of the chessboard, COLSxROWS")->capture_default_str();
  cmd->add_option("--square", o->square_m, "side of one board square in metres (T comes out in metres)")->required();
  cmd->add_option("-o,--out", o->out, "calibration YAML to write")->required();
  cmd->callback([o, &exit_code] { exit_code = run_calibrate(*o); });
}

}  // namespace stipple::tools
