#include "drivers/ground_truth.hpp"

#include <gtest/gtest.h>

#include <cstring>
#include <functional>
#include <limits>
#include <opencv2/imgcodecs.hpp>

#include "common/types/error.hpp"
#include "tests/support/test_support.hpp"

namespace stipple::drivers {
namespace {
namespace fs = std::filesystem;

std::string error_of(const std::function<void()>& f) {
  try {
    f();
  } catch (const InputError& e) {
    return e.what();
  }
  return "(no error)";
}

bool bitwise_equal(const cv::Mat& a, const cv::Mat& b) {
  if (a.size() != b.size() || a.type() != b.type()) return false;
  for (int y = 0; y < a.rows; ++y)
    if (std::memcmp(a.ptr(y), b.ptr(y), a.cols * a.elemSize()) != 0) return false;
  return true;
}

GroundTruth sample_truth() {
  const cv::Size size(7, 5);
  GroundTruth gt;
  cv::RNG rng(3);
  gt.depth.create(size, CV_32FC1);
  rng.fill(gt.depth, cv::RNG::UNIFORM, 0.5, 3.0);
  gt.depth.at<float>(0, 0) = std::numeric_limits<float>::infinity();
  gt.disparity = 120.0f / gt.depth;
  gt.normals.create(size, CV_32FC3);
  rng.fill(gt.normals, cv::RNG::UNIFORM, -1.0, 1.0);
  gt.normals.at<cv::Vec3f>(0, 0) = cv::Vec3f(0, 0, 0);
  gt.faces.create(size, CV_16UC1);
  rng.fill(gt.faces, cv::RNG::UNIFORM, 1, 40000);
  gt.faces.at<uint16_t>(0, 0) = 0;
  gt.edges = cv::Mat::zeros(size, CV_8UC1);
  gt.edges.row(2).setTo(255);
  gt.corners = cv::Mat::zeros(size, CV_8UC1);
  gt.corners.at<uint8_t>(2, 3) = 255;
  gt.scene = {{"scene", "test"}, {"camera", {{"f", 1000.0}}}};
  return gt;
}

TEST(GroundTruth, RoundTrip) {
  test::TempDir tmp;
  const GroundTruth gt = sample_truth();
  EXPECT_FALSE(has_ground_truth(tmp.path()));
  write_ground_truth(tmp.path(), gt);
  EXPECT_TRUE(has_ground_truth(tmp.path()));
  for (const char* f :
       {"depth.pfm", "disparity.pfm", "normals.pfm", "faces.png", "edges.png", "corners.png", "scene.json"})
    EXPECT_TRUE(fs::exists(tmp / "ground_truth" / f)) << f;
  // faces.png is a 16-bit PNG any image tool reads.
  EXPECT_EQ(cv::imread((tmp / "ground_truth" / "faces.png").string(), cv::IMREAD_UNCHANGED).type(), CV_16UC1);

  const GroundTruth back = read_ground_truth(tmp.path());
  EXPECT_TRUE(bitwise_equal(back.depth, gt.depth));
  EXPECT_TRUE(bitwise_equal(back.disparity, gt.disparity));
  EXPECT_TRUE(bitwise_equal(back.normals, gt.normals));
  EXPECT_TRUE(bitwise_equal(back.faces, gt.faces));
  EXPECT_TRUE(bitwise_equal(back.edges, gt.edges));
  EXPECT_TRUE(bitwise_equal(back.corners, gt.corners));
  EXPECT_EQ(back.scene, gt.scene);

  // Rewriting in place works.
  GroundTruth again = gt;
  again.scene["scene"] = "again";
  write_ground_truth(tmp.path(), again);
  EXPECT_EQ(read_ground_truth(tmp.path()).scene.at("scene"), "again");
}

TEST(GroundTruth, WriteChecksLayers) {
  test::TempDir tmp;
  GroundTruth gt = sample_truth();
  gt.faces.convertTo(gt.faces, CV_8UC1);
  EXPECT_EQ(error_of([&] { write_ground_truth(tmp.path(), gt); }),
            (tmp / "ground_truth" / "faces.png").string() + ": expected CV_16UC1, got type 0");
  gt = sample_truth();
  gt.edges = cv::Mat::zeros(4, 7, CV_8UC1);
  EXPECT_EQ(error_of([&] { write_ground_truth(tmp.path(), gt); }),
            (tmp / "ground_truth" / "edges.png").string() + ": is 7x4 but depth.pfm is 7x5");
  EXPECT_FALSE(has_ground_truth(tmp.path()));
}

TEST(GroundTruth, ReadErrorsNameTheFile) {
  test::TempDir tmp;
  const fs::path gt_dir = tmp / "ground_truth";
  EXPECT_EQ(error_of([&] { read_ground_truth(tmp.path()); }),
            gt_dir.string() + ": no ground truth directory (not a synthetic capture?)");
  write_ground_truth(tmp.path(), sample_truth());

  fs::remove(gt_dir / "corners.png");
  EXPECT_EQ(error_of([&] { read_ground_truth(tmp.path()); }), (gt_dir / "corners.png").string() + ": file missing");
  cv::imwrite((gt_dir / "corners.png").string(), cv::Mat::zeros(5, 6, CV_8UC1));
  EXPECT_EQ(error_of([&] { read_ground_truth(tmp.path()); }),
            (gt_dir / "corners.png").string() + ": is 6x5 but depth.pfm is 7x5");
  cv::imwrite((gt_dir / "corners.png").string(), cv::Mat::zeros(5, 7, CV_8UC1));
  EXPECT_NO_THROW(read_ground_truth(tmp.path()));

  test::write_text(gt_dir / "normals.pfm", "Pf\n7 5\n-1\n" + std::string(7 * 5 * 4, '\0'));
  EXPECT_EQ(error_of([&] { read_ground_truth(tmp.path()); }),
            (gt_dir / "normals.pfm").string() + ": expected CV_32FC3, got type 5");
  write_ground_truth(tmp.path(), sample_truth());
  test::write_text(gt_dir / "scene.json", "{\"scene\": ");
  EXPECT_NE(error_of([&] { read_ground_truth(tmp.path()); }).find((gt_dir / "scene.json").string() + ":1:"),
            std::string::npos);
  test::write_text(gt_dir / "scene.json", "[1, 2]");
  EXPECT_EQ(error_of([&] { read_ground_truth(tmp.path()); }),
            (gt_dir / "scene.json").string() + ": expected a JSON object");
}

}  // namespace
}  // namespace stipple::drivers
