// stipple calibrate on OpenCV's own stereo chessboard pairs (opencv-doc:
// left01.jpg ... right14.jpg, 9x6 inner corners, pair 10 missing): RMS below 1 px (the
// stereo_calib sample reaches about 0.5 px), a YAML the project's calibration loader
// reads and that rectifies the boards onto common rows; the same from a recorded
// capture (--capture); and clear errors for a board not found and too few pairs.
#include <gtest/gtest.h>

#include <cmath>
#include <filesystem>
#include <opencv2/calib3d.hpp>
#include <opencv2/core/persistence.hpp>
#include <opencv2/imgcodecs.hpp>
#include <opencv2/imgproc.hpp>
#include <regex>

#include "drivers/calibration.hpp"
#include "drivers/capture.hpp"
#include "pipeline/rectify.hpp"
#include "tests/support/test_support.hpp"

namespace stipple {
namespace {

namespace fs = std::filesystem;
const std::string kStipple = STIPPLE_STIPPLE;
const fs::path kBoards = "/usr/share/doc/opencv-doc/examples/data";
const cv::Size kBoard(9, 6);

// The numbers of opencv-doc's pairs: 1-14 without 10.
std::vector<int> pair_numbers() {
  std::vector<int> n;
  for (int i = 1; i <= 14; ++i)
    if (i != 10) n.push_back(i);
  return n;
}
fs::path board_image(const char* side, int n) {
  char name[32];
  std::snprintf(name, sizeof name, "%s%02d.jpg", side, n);
  return kBoards / name;
}

#define SKIP_WITHOUT_OPENCV_DOC()                                                   \
  if (!fs::exists(board_image("left", 1)) || !fs::exists(board_image("right", 14))) \
  GTEST_SKIP() << "opencv-doc's chessboard images are not in " << kBoards           \
               << " (apt-get install opencv-doc; tools/install-deps installs it)"

// The figure after "RMS " in the summary line.
double summary_rms(const std::string& out) {
  static const std::regex re(R"(\nRMS ([0-9.]+) px \()");
  std::smatch m;
  if (!std::regex_search(out, m, re)) return -1;
  return std::stod(m[1].str());
}

// Corners of the board found in both rectified views, and how far apart their rows
// are (mean and max |y_left - y_right|, px) over every pair.
struct RowError {
  int pairs = 0;
  double mean = 0, max = 0;
};
RowError rectified_row_error(const StereoCalibration& calib) {
  const pipeline::RectifyMaps maps = pipeline::rectify_maps(calib);
  RowError e;
  double sum = 0;
  size_t n = 0;
  for (const int k : pair_numbers()) {
    const cv::Mat l = cv::imread(board_image("left", k).string(), cv::IMREAD_GRAYSCALE);
    const cv::Mat r = cv::imread(board_image("right", k).string(), cv::IMREAD_GRAYSCALE);
    const pipeline::RectifiedPair rect = pipeline::rectify(maps, l, r);
    std::vector<cv::Point2f> cl, cr;
    if (!cv::findChessboardCorners(rect.left, kBoard, cl) || !cv::findChessboardCorners(rect.right, kBoard, cr))
      continue;
    const cv::TermCriteria crit(cv::TermCriteria::COUNT + cv::TermCriteria::EPS, 30, 0.01);
    cv::cornerSubPix(rect.left, cl, {11, 11}, {-1, -1}, crit);
    cv::cornerSubPix(rect.right, cr, {11, 11}, {-1, -1}, crit);
    ++e.pairs;
    for (size_t i = 0; i < cl.size(); ++i) {
      const double dy = std::abs(cl[i].y - cr[i].y);
      sum += dy;
      e.max = std::max(e.max, dy);
      ++n;
    }
  }
  e.mean = n ? sum / static_cast<double>(n) : 1e9;
  return e;
}

TEST(Calibrate, OpenCvChessboardPairsBelowOnePixel) {
  SKIP_WITHOUT_OPENCV_DOC();
  test::TempDir tmp;
  const fs::path yml = tmp / "calib.yml";
  std::string out, err;
  ASSERT_EQ(test::run(kStipple,
                      {"calibrate", "--left", (kBoards / "left*.jpg").string(), "--right",
                       (kBoards / "right*.jpg").string(), "--board", "9x6", "--square", "0.025", "-o", yml.string()},
                      &out, &err, std::chrono::seconds(300)),
            0)
      << out << err;
  // Every numbered pair is used (left.jpg / right.jpg carry no number and are skipped).
  EXPECT_NE(out.find("board found in 13 of 13 pairs"), std::string::npos) << out;
  const double rms = summary_rms(out);
  ASSERT_GT(rms, 0) << out;
  EXPECT_LT(rms, 1.0) << out;
  std::cout << "stereo RMS of opencv-doc's 13 pairs: " << rms << " px\n";

  // The YAML: the RMS it was made with, and the project's loader reads it.
  cv::FileStorage fs(yml.string(), cv::FileStorage::READ);
  ASSERT_TRUE(fs.isOpened());
  EXPECT_NEAR(static_cast<double>(fs["rms"]), rms, 1e-3);
  fs.release();
  const StereoCalibration calib = drivers::load_calibration(yml);
  EXPECT_EQ(calib.image_size, cv::Size(640, 480));
  EXPECT_FALSE(calib.prerectified);
  // The boards' squares are 25 mm as given; the sample's cameras are a few cm apart.
  EXPECT_GT(calib.baseline_m(), 0.02);
  EXPECT_LT(calib.baseline_m(), 0.5);
  EXPECT_GT(calib.focal_px(), 100);

  // Rectified with the pipeline's own stage, a board's corners lie on the same rows.
  const RowError rows = rectified_row_error(calib);
  EXPECT_GE(rows.pairs, 10);
  EXPECT_LT(rows.mean, 1.0) << "max " << rows.max;
  std::cout << "rectified rows differ by " << rows.mean << " px on average, " << rows.max << " px at most over "
            << rows.pairs << " pairs\n";

  // The same images from a recorded capture (as `stipple record` writes one).
  const fs::path cap = tmp / "capture";
  {
    drivers::CaptureManifest header;
    header.rig = "boards";
    header.cameras[0].serial = "L";
    header.cameras[1].serial = "R";
    drivers::CaptureWriter writer(cap, header, calib);
    uint64_t id = 0;
    for (const int k : pair_numbers()) {
      FramePair p;
      p.capture_id = id++;
      p.left.image = cv::imread(board_image("left", k).string(), cv::IMREAD_GRAYSCALE);
      p.right.image = cv::imread(board_image("right", k).string(), cv::IMREAD_GRAYSCALE);
      p.left.frame_id = p.right.frame_id = p.capture_id;
      writer.append(p);
    }
  }
  const fs::path yml2 = tmp / "from_capture.yml";
  ASSERT_EQ(test::run(kStipple, {"calibrate", "--capture", cap.string(), "--square", "0.025", "-o", yml2.string()},
                      &out, &err, std::chrono::seconds(300)),
            0)
      << out << err;
  EXPECT_NE(out.find("board found in 13 of 13 pairs"), std::string::npos) << out;
  const double rms2 = summary_rms(out);
  // The capture holds the same pixels (gray, lossless): the same calibration.
  EXPECT_NEAR(rms2, rms, 1e-3) << out;
  const StereoCalibration calib2 = drivers::load_calibration(yml2);
  EXPECT_NEAR(calib2.baseline_m(), calib.baseline_m(), 1e-4);
  EXPECT_NEAR(calib2.focal_px(), calib.focal_px(), 0.1);
}

TEST(Calibrate, NoBoardNamesTheFileAndTooFewPairsFail) {
  SKIP_WITHOUT_OPENCV_DOC();
  test::TempDir tmp;
  fs::create_directories(tmp / "img");
  for (const int k : {1, 2}) {
    fs::copy_file(board_image("left", k), tmp / "img" / fs::path(board_image("left", k)).filename());
    fs::copy_file(board_image("right", k), tmp / "img" / fs::path(board_image("right", k)).filename());
  }
  // Pair 3: no board in the right image (a blank frame of the same size).
  fs::copy_file(board_image("left", 3), tmp / "img" / "left03.jpg");
  cv::imwrite((tmp / "img" / "right03.jpg").string(), cv::Mat(480, 640, CV_8UC1, cv::Scalar(128)));
  const std::string right03 = (tmp / "img" / "right03.jpg").string();

  std::string out, err;
  EXPECT_EQ(test::run(kStipple,
                      {"calibrate", "--left", (tmp / "img" / "left*.jpg").string(), "--right",
                       (tmp / "img" / "right*.jpg").string(), "--square", "0.025", "-o", (tmp / "c.yml").string()},
                      &out, &err, std::chrono::seconds(120)),
            2)
      << out << err;
  // The image without a board is named by its path; the error says what is missing.
  EXPECT_NE(out.find(right03 + ": no 9x6 board found"), std::string::npos) << out;
  EXPECT_EQ(out.find("left03.jpg: no 9x6 board"), std::string::npos) << out;
  EXPECT_EQ(err, "stipple: input: the board was found in 2 of 3 pairs; calibration needs at least 3\n");
  EXPECT_FALSE(fs::exists(tmp / "c.yml"));

  // An image that is not there, and a glob that matches nothing: named too.
  EXPECT_EQ(test::run(kStipple,
                      {"calibrate", "--left", (tmp / "none*.jpg").string(), "--right",
                       (tmp / "img" / "right*.jpg").string(), "--square", "0.025", "-o", (tmp / "c.yml").string()},
                      &out, &err),
            2);
  EXPECT_EQ(err, "stipple: --left: no file matches \"" + (tmp / "none*.jpg").string() + "\"\n");
  test::write_text(tmp / "list.txt", "img/left01.jpg img/right01.jpg\nimg/left99.jpg img/right99.jpg\n");
  EXPECT_EQ(test::run(kStipple,
                      {"calibrate", "--list", (tmp / "list.txt").string(), "--square", "0.025", "-o",
                       (tmp / "c.yml").string()},
                      &out, &err),
            2);
  EXPECT_EQ(err, "stipple: " + (tmp / "img" / "left99.jpg").string() + ": image file missing\n");
  // A bad board size.
  EXPECT_EQ(test::run(kStipple,
                      {"calibrate", "--list", (tmp / "list.txt").string(), "--board", "9by6", "--square", "0.025", "-o",
                       (tmp / "c.yml").string()},
                      &out, &err),
            2);
  EXPECT_NE(err.find("--board: expected inner corners as COLSxROWS"), std::string::npos) << err;
}

}  // namespace
}  // namespace stipple
