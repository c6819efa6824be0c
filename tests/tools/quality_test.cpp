#include "tools/quality.hpp"

#include <gtest/gtest.h>

#include <cmath>

namespace stipple::tools {
namespace {

Sample at(const cv::Vec3d& p) {
  return Sample{float(p[0]), float(p[1]), float(p[2]), 0, 0, 0, 0, 0, 0, 0};
}

const nlohmann::json kPipe = nlohmann::json::parse(R"({"primitives": [
  {"type": "plane", "name": "background", "origin": [0, 0, 3], "u_axis": [1, 0, 0], "v_axis": [0, 1, 0]},
  {"type": "cylinder", "name": "pipe", "point": [0, 0, 1.2], "direction": [1, 0, 0], "radius": 0.15, "length": 2.4}
]})");

// PIPE unrolled: arc length from the line facing the camera, position along the axis;
// the background and the caps are not on it.
TEST(SurfaceFrame, PipeSideUnrolledToArcLengthAndAxialPosition) {
  const auto f = spectrum_frame(kPipe);
  ASSERT_TRUE(f);
  ASSERT_EQ(f->kind, SurfaceFrame::Kind::Cylinder);
  const double r = 0.15, theta = 1.0;  // rad, turned away from the camera
  const cv::Vec3d on_side(0.3, r * std::sin(theta), 1.2 - r * std::cos(theta));
  const auto c = f->coords(at(on_side));
  ASSERT_TRUE(c);
  EXPECT_NEAR(std::abs(c->x), r * theta, 1e-6);
  EXPECT_NEAR(c->y, 0.3, 1e-6);
  EXPECT_NEAR(f->coords(at({0.3, 0, 1.2 - r}))->x, 0.0, 1e-6);  // facing the camera: arc 0
  EXPECT_FALSE(f->coords(at({0.3, 0.0, 3.0})));                 // background
  EXPECT_FALSE(f->coords(at({1.25, 0.0, 1.2 - r})));            // beyond the cap
}

TEST(SurfaceFrame, WallBeforePipeAndNoneWithout) {
  nlohmann::json scene = kPipe;
  scene["primitives"].push_back(
      {{"type", "plane"}, {"name", "wall"}, {"origin", {0, 0, 2}}, {"u_axis", {1, 0, 0}}, {"v_axis", {0, 1, 0}}});
  EXPECT_EQ(spectrum_frame(scene)->kind, SurfaceFrame::Kind::Plane);
  EXPECT_FALSE(spectrum_frame(nlohmann::json::object()));
}

// The windows: squares as wide as the first cloud's bounding box is narrow, as many as
// fit along it, centred, the same for every cloud; samples outside them are left out.
TEST(SurfaceFrame, SetsAreSquaresOfTheFirstCloudsNarrowerSide) {
  const SurfaceFrame plane{SurfaceFrame::Kind::Plane, {0, 0, 2}, {1, 0, 0}, {0, 1, 0}};
  std::vector<Sample> wide;  // 0.4 m x 0.2 m
  for (int i = 0; i <= 40; ++i)
    for (int j = 0; j <= 20; ++j) wide.push_back(at({0.01 * i, 0.01 * j, 2}));
  const std::vector<Sample> other = {at({0.0, 0.1, 2}), at({0.2, 0.1, 2}), at({0.35, 0.1, 2})};
  // 0.4 x 0.2: two squares, [0, 0.2) and [0.2, 0.4) wide; sets: square 0 of both
  // clouds, then square 1 of both.
  const auto two = surface_sets({wide, other}, plane);
  ASSERT_EQ(two.size(), 4u);
  EXPECT_EQ(two[0].size(), 20u * 20u);
  EXPECT_EQ(two[2].size(), 20u * 20u);
  for (const auto& set : two)
    for (const auto& p : set) EXPECT_TRUE(p.x >= 0 && p.x < 1 && p.y >= 0 && p.y < 1);
  ASSERT_EQ(two[1].size(), 1u);  // (0, 0.1) in the first square
  EXPECT_NEAR(two[1][0].y, 0.5, 1e-6);
  ASSERT_EQ(two[3].size(), 2u);  // (0.2, 0.1) and (0.35, 0.1) in the second
  // 0.3 x 0.2: one square, centred: [0.05, 0.25).
  std::vector<Sample> narrower;
  for (const Sample& s : wide)
    if (s.x <= 0.3001f) narrower.push_back(s);
  const auto one = surface_sets({narrower, other}, plane);
  ASSERT_EQ(one.size(), 2u);
  EXPECT_EQ(one[0].size(), 20u * 20u);
  ASSERT_EQ(one[1].size(), 1u);  // only (0.2, 0.1)
  EXPECT_NEAR(one[1][0].x, 0.75, 1e-6);
  EXPECT_NEAR(one[1][0].y, 0.5, 1e-6);
}

}  // namespace
}  // namespace stipple::tools
