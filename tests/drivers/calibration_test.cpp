#include "drivers/calibration.hpp"

#include <gtest/gtest.h>

#include <opencv2/calib3d.hpp>
#include <opencv2/core.hpp>

#include "common/types/error.hpp"
#include "tests/support/test_support.hpp"

namespace stipple::drivers {
namespace {

std::string error_of(const std::function<void()>& f) {
  try {
    f();
  } catch (const InputError& e) {
    return e.what();
  }
  return "(no error)";
}

TEST(Calibration, MiddleburyCalibTxt) {
  const auto c = load_middlebury_calibration(test::middlebury_dir("Adirondack") / "calib.txt");
  EXPECT_TRUE(c.prerectified);
  EXPECT_EQ(c.image_size, cv::Size(718, 496));
  EXPECT_EQ(c.disparity_hint, 73);
  EXPECT_NEAR(c.baseline_m(), 0.176252, 1e-9);
  EXPECT_NEAR(c.focal_px(), 1038.018, 1e-9);
  // Z = f B / (d + doffs) through Q.
  const double d = 40;
  cv::Mat x = c.Q * (cv::Mat_<double>(4, 1) << 300, 200, d, 1);
  EXPECT_NEAR(x.at<double>(2) / x.at<double>(3), 1038.018 * 0.176252 / (d + 53.271), 1e-9);
  EXPECT_EQ(c.id.size(), 16u);
}

TEST(Calibration, MiddleburyErrorsNameTheField) {
  EXPECT_EQ(error_of([] { parse_middlebury_calibration("cam0=[1 0 0; 0 1 0; 0 0 1]\n", "calib.txt"); }),
            "calib.txt: cam1: missing");
  const std::string good =
      "cam0=[100 0 50; 0 100 40; 0 0 1]\ncam1=[100 0 60; 0 100 40; 0 0 "
      "1]\ndoffs=10\nbaseline=100\nwidth=100\nheight=80\n";
  EXPECT_NO_THROW(parse_middlebury_calibration(good, "calib.txt"));
  std::string bad = good;
  bad.replace(bad.find("baseline=100"), 12, "baseline=abc");
  EXPECT_EQ(error_of([&] { parse_middlebury_calibration(bad, "calib.txt"); }),
            "calib.txt: baseline: expected a number, got 'abc'");
  bad = good;
  bad.replace(bad.find("doffs=10"), 8, "doffs=12");
  EXPECT_NE(error_of([&] { parse_middlebury_calibration(bad, "calib.txt"); }).find("calib.txt: doffs: must equal"),
            std::string::npos);
  bad = good;
  bad.replace(bad.find("cam1=[100 0 60;"), 15, "cam1=[100 0 60 ");
  EXPECT_NE(error_of([&] { parse_middlebury_calibration(bad + "x", "calib.txt"); }).find("calib.txt:"),
            std::string::npos);
}

TEST(Calibration, BundledCaptureYamlAgreesWithMiddlebury) {
  const auto yml = load_opencv_calibration(test::bundled_capture() / "calibration.yml");
  const auto txt = load_middlebury_calibration(test::middlebury_dir("Adirondack") / "calib.txt");
  EXPECT_EQ(yml.image_size, txt.image_size);
  EXPECT_LT(cv::norm(yml.Q, txt.Q, cv::NORM_INF), 1e-9);
  EXPECT_LT(cv::norm(yml.P1, txt.P1, cv::NORM_INF), 1e-9);
}

// A calibration without R1..Q gets them from cv::stereoRectify.
TEST(Calibration, ComputesRectificationWhenAbsent) {
  test::TempDir tmp;
  cv::Mat M = (cv::Mat_<double>(3, 3) << 800, 0, 320, 0, 800, 240, 0, 0, 1);
  cv::Mat rvec = (cv::Mat_<double>(3, 1) << 0.01, -0.02, 0.005), R;
  cv::Rodrigues(rvec, R);
  cv::Mat T = (cv::Mat_<double>(3, 1) << -0.12, 0.002, 0.001);
  {
    cv::FileStorage fs((tmp / "c.yml").string(), cv::FileStorage::WRITE);
    fs << "image_width" << 640 << "image_height" << 480 << "M1" << M << "D1" << cv::Mat::zeros(1, 5, CV_64F) << "M2"
       << M << "D2" << cv::Mat::zeros(1, 5, CV_64F) << "R" << R << "T" << T;
  }
  const auto c = load_opencv_calibration(tmp / "c.yml");
  EXPECT_FALSE(c.prerectified);
  ASSERT_FALSE(c.Q.empty());
  EXPECT_NEAR(c.baseline_m(), cv::norm(T), 1e-6);
  // Rectified rows: a point seen by both cameras lands on the same rectified row.
  const cv::Point3d X(0.1, -0.05, 1.5);
  std::vector<cv::Point3d> pts = {X};
  std::vector<cv::Point2d> l, r;
  cv::projectPoints(pts, cv::Mat::zeros(3, 1, CV_64F), cv::Mat::zeros(3, 1, CV_64F), M, c.D1, l);
  cv::projectPoints(pts, rvec, T, M, c.D2, r);
  std::vector<cv::Point2d> lr, rr;
  cv::undistortPoints(l, lr, M, c.D1, c.R1, c.P1);
  cv::undistortPoints(r, rr, M, c.D2, c.R2, c.P2);
  EXPECT_NEAR(lr[0].y, rr[0].y, 1e-6);
  // And triangulates back to the point (in the rectified left frame).
  const double d = lr[0].x - rr[0].x;
  cv::Mat h = c.Q * (cv::Mat_<double>(4, 1) << lr[0].x, lr[0].y, d, 1);
  cv::Mat p = (cv::Mat_<double>(3, 1) << h.at<double>(0) / h.at<double>(3), h.at<double>(1) / h.at<double>(3),
               h.at<double>(2) / h.at<double>(3));
  cv::Mat expected = c.R1 * cv::Mat(cv::Vec3d(X.x, X.y, X.z));
  EXPECT_LT(cv::norm(p, expected), 1e-6);
}

TEST(Calibration, OpenCvErrorsNameTheField) {
  const std::string head = "%YAML:1.0\n---\nimage_width: 640\nimage_height: 480\n";
  const std::string m3 =
      "!!opencv-matrix\n   rows: 3\n   cols: 3\n   dt: d\n   data: [800, 0, 320, 0, 800, 240, 0, 0, 1]\n";
  const std::string d5 = "!!opencv-matrix\n   rows: 1\n   cols: 5\n   dt: d\n   data: [0, 0, 0, 0, 0]\n";
  const std::string eye = "!!opencv-matrix\n   rows: 3\n   cols: 3\n   dt: d\n   data: [1, 0, 0, 0, 1, 0, 0, 0, 1]\n";
  const std::string t = "!!opencv-matrix\n   rows: 3\n   cols: 1\n   dt: d\n   data: [-0.1, 0, 0]\n";
  const std::string good = head + "M1: " + m3 + "D1: " + d5 + "M2: " + m3 + "D2: " + d5 + "R: " + eye + "T: " + t;
  EXPECT_NO_THROW(parse_opencv_calibration(good, "c.yml"));
  // A key with an inline value followed by indented lines (OpenCV 4.6's YAML parser can
  // loop on such text: tests/fuzz/regressions/fuzz_opencv_calibration/timeout-*).
  EXPECT_EQ(error_of([&] { parse_opencv_calibration(head + "D2: -3\n   dt: d\n" + "M1: " + m3, "c.yml"); }),
            "c.yml: line 5: indented lines after a key with a value on its line, or before any key (not valid "
            "YAML)");
  EXPECT_EQ(error_of([&] { parse_opencv_calibration(head + "M1: " + m3, "c.yml"); }), "c.yml: D1: missing");
  const std::string m2x2 = "!!opencv-matrix\n   rows: 2\n   cols: 2\n   dt: d\n   data: [1, 0, 0, 1]\n";
  EXPECT_EQ(error_of([&] { parse_opencv_calibration(head + "M1: " + m2x2, "c.yml"); }),
            "c.yml: M1: expected 3x3, got 2x2");
  EXPECT_EQ(error_of([&] { parse_opencv_calibration("%YAML:1.0\n---\nM1: 3\n", "c.yml"); }),
            "c.yml: image_width/image_height: missing (or image_size: [width, height])");
  const std::string t_mm = "!!opencv-matrix\n   rows: 3\n   cols: 1\n   dt: d\n   data: [-120, 0, 0]\n";
  std::string bad = head + "M1: " + m3 + "D1: " + d5 + "M2: " + m3 + "D2: " + d5 + "R: " + eye + "T: " + t_mm;
  EXPECT_EQ(error_of([&] { parse_opencv_calibration(bad, "c.yml"); }),
            "c.yml: T: baseline 120.000000 m is implausible: T must be in metres");
  EXPECT_EQ(error_of([] { parse_opencv_calibration("garbage: [", "c.yml"); }).rfind("c.yml", 0), 0u);
  EXPECT_EQ(error_of([] { load_opencv_calibration("/nonexistent.yml"); }),
            "/nonexistent.yml: cannot open calibration file");
}

// Found by fuzz_opencv_calibration: OpenCV allocated rows x cols (7.2 GB here) before
// checking the data's length.
TEST(Calibration, HugeDeclaredMatrixIsRefusedBeforeAllocating) {
  const std::string yaml =
      "%YAML:1.0\n---\nimage_width: 10\nimage_height: 10\n"
      "M1: !!opencv-matrix\n   rows: 30000\n   cols: 30000\n   dt: d\n   data: [ 1.0 ]\n";
  EXPECT_EQ(error_of([&] { parse_opencv_calibration(yaml, "c.yml"); }),
            "c.yml: M1: rows must be in [0, 64], got 30000");
}

TEST(Calibration, WriteThenLoadRoundTrips) {
  test::TempDir tmp;
  const auto a = load_middlebury_calibration(test::middlebury_dir("Teddy") / "calib.txt");
  write_opencv_calibration(tmp / "c.yml", a);
  const auto b = load_opencv_calibration(tmp / "c.yml");
  EXPECT_EQ(a.id, b.id);
  EXPECT_EQ(b.image_size, a.image_size);
}

TEST(Calibration, RecordedMiddleburyCalibrationStaysPrerectifiedAndExact) {
  // A rig calibrated with a Middlebury calib.txt, recorded as YAML: the replay must
  // skip the remap as live did and see bit-identical matrices.
  test::TempDir tmp;
  const auto a = load_middlebury_calibration(test::middlebury_dir("ArtL") / "calib.txt");
  write_opencv_calibration(tmp / "c.yml", a, 0.25);
  const auto b = load_opencv_calibration(tmp / "c.yml");
  EXPECT_TRUE(b.prerectified);
  EXPECT_EQ(a.id, b.id);
  for (const auto& [x, y] : {std::pair{&a.M1, &b.M1}, {&a.D1, &b.D1}, {&a.R1, &b.R1}, {&a.P2, &b.P2}, {&a.Q, &b.Q}})
    EXPECT_EQ(cv::norm(*x, *y, cv::NORM_INF), 0.0);
  EXPECT_FALSE(std::filesystem::exists(tmp / "c.yml.tmp"));
  EXPECT_NE(test::read_text(tmp / "c.yml").find("rms: 2.5"), std::string::npos);
  std::string text = test::read_text(tmp / "c.yml");
  text.replace(text.find("prerectified: 1"), 15, "prerectified: 2");
  EXPECT_EQ(error_of([&] { parse_opencv_calibration(text, "c.yml"); }), "c.yml: prerectified: must be 0 or 1");
}

}  // namespace
}  // namespace stipple::drivers
