// stipple synth: the rendered captures open like recorded ones, the ground truth agrees
// with the analytic scene it describes, the feature masks mark creases and corners
// only, and OpenCV's SGBM matches the texture to sub-pixel accuracy.
#include "tools/synth.hpp"

#include <gtest/gtest.h>

#include <algorithm>
#include <cmath>
#include <cstring>
#include <iostream>
#include <nlohmann/json.hpp>
#include <opencv2/calib3d.hpp>
#include <opencv2/core.hpp>
#include <opencv2/imgcodecs.hpp>
#include <optional>
#include <set>
#include <utility>
#include <vector>

#include "drivers/calibration.hpp"
#include "drivers/capture.hpp"
#include "drivers/ground_truth.hpp"
#include "tests/support/test_support.hpp"

namespace stipple::tools {
namespace {
namespace fs = std::filesystem;
using nlohmann::json;
using V3 = cv::Vec3d;

const std::string kStipple = STIPPLE_STIPPLE;

SynthOptions small(SynthScene scene) {
  SynthOptions o;
  o.scene = scene;
  o.camera = SynthCamera::with_size(640, 480);
  return o;
}

V3 vec(const json& j) {
  return V3(j.at(0).get<double>(), j.at(1).get<double>(), j.at(2).get<double>());
}

int face_id(const json& scene, const std::string& name) {
  for (const auto& f : scene.at("faces"))
    if (f.at("name") == name) return f.at("id").get<int>();
  ADD_FAILURE() << "no face named " << name;
  return -1;
}

const json& primitive(const json& scene, const std::string& name) {
  for (const auto& p : scene.at("primitives"))
    if (p.at("name") == name) return p;
  throw std::runtime_error("no primitive named " + name);
}

// The 3D point seen at pixel (u, v) with depth Z, from the camera block of scene.json.
V3 point_at(const json& scene, int u, int v, double z) {
  const json& c = scene.at("camera");
  const double f = c.at("f"), cx = c.at("cx"), cy = c.at("cy");
  return V3((u - cx) / f * z, (v - cy) / f * z, z);
}

struct Surface {
  double distance;  // of the point from the analytic face (m), including overshoot past its boundary
  V3 normal;        // the face's normal on its visible side
};

// Face `id` of scene.json as an analytic surface, evaluated at P. Written from the
// scene.json description alone (not from the renderer's code).
std::optional<Surface> analytic_surface(const json& scene, int id, const V3& P) {
  for (const auto& p : scene.at("primitives")) {
    const std::string type = p.at("type");
    if (type == "plane") {
      const V3 o = vec(p.at("origin")), n = vec(p.at("normal")), u = vec(p.at("u_axis")), v = vec(p.at("v_axis"));
      const double pu = (P - o).dot(u), pv = (P - o).dot(v), ph = (P - o).dot(n);
      if (p.at("face") == id) return Surface{std::abs(ph), n};
      for (const auto& r : p.value("recesses", json::array())) {
        const double u0 = r.at("u_min"), u1 = r.at("u_max"), v0 = r.at("v_min"), v1 = r.at("v_max");
        const double depth = r.at("depth");
        const auto& f = r.at("faces");
        auto outside = [](double x, double lo, double hi) { return std::max({0.0, lo - x, x - hi}); };
        const double over_uv = std::max(outside(pu, u0, u1), outside(pv, v0, v1));
        const double over_h = outside(-ph, 0, depth);
        if (f.at("floor") == id) return Surface{std::max(std::abs(ph + depth), over_uv), n};
        if (f.at("side_u_min") == id) return Surface{std::max({std::abs(pu - u0), outside(pv, v0, v1), over_h}), u};
        if (f.at("side_u_max") == id) return Surface{std::max({std::abs(pu - u1), outside(pv, v0, v1), over_h}), -u};
        if (f.at("side_v_min") == id) return Surface{std::max({std::abs(pv - v0), outside(pu, u0, u1), over_h}), v};
        if (f.at("side_v_max") == id) return Surface{std::max({std::abs(pv - v1), outside(pu, u0, u1), over_h}), -v};
      }
    } else if (type == "box") {
      const auto& rot = p.at("rotation");
      cv::Matx33d R;
      for (int r = 0; r < 3; ++r)
        for (int c = 0; c < 3; ++c) R(r, c) = rot.at(r).at(c);
      const V3 local = R.t() * (P - vec(p.at("centre"))), half = vec(p.at("half_extents"));
      const char* names[6] = {"+x", "-x", "+y", "-y", "+z", "-z"};
      for (int k = 0; k < 6; ++k) {
        if (p.at("faces").at(names[k]) != id) continue;
        const int axis = k / 2;
        const double sign = k % 2 == 0 ? 1 : -1;
        double d = std::abs(local[axis] - sign * half[axis]);
        for (int other = 0; other < 3; ++other)
          if (other != axis) d = std::max(d, std::abs(local[other]) - half[other]);
        return Surface{d, sign * V3(R(0, axis), R(1, axis), R(2, axis))};
      }
    } else if (type == "cylinder") {
      const V3 c = vec(p.at("point")), a = vec(p.at("direction"));
      const double radius = p.at("radius"), half = p.at("length").get<double>() / 2;
      const double axial = (P - c).dot(a);
      const V3 radial = P - c - axial * a;
      if (p.at("faces").at("side") == id)
        return Surface{std::max(std::abs(cv::norm(radial) - radius), std::abs(axial) - half),
                       radial / cv::norm(radial)};
      for (const double sign : {-1.0, 1.0})
        if (p.at("faces").at(sign < 0 ? "cap-" : "cap+") == id)
          return Surface{std::max(std::abs(axial - sign * half), cv::norm(radial) - radius), sign * a};
    }
  }
  return std::nullopt;
}

// Pixels of the left image that the right camera sees too: along a row, a surface
// point is hidden in the right view when a point to its right lands at or left of it.
cv::Mat right_visible(const cv::Mat& disparity) {
  cv::Mat vis = cv::Mat::zeros(disparity.size(), CV_8UC1);
  for (int y = 0; y < disparity.rows; ++y) {
    double min_xr = 1e18;
    for (int x = disparity.cols - 1; x >= 0; --x) {
      const float d = disparity.at<float>(y, x);
      if (!std::isfinite(d)) continue;
      const double xr = x - d;
      if (xr >= 0 && xr < min_xr + 0.5) vis.at<uint8_t>(y, x) = 255;
      min_xr = std::min(min_xr, xr);
    }
  }
  return vis;
}

bool same_mat(const cv::Mat& a, const cv::Mat& b) {
  if (a.size() != b.size() || a.type() != b.type()) return false;
  for (int y = 0; y < a.rows; ++y)
    if (std::memcmp(a.ptr(y), b.ptr(y), a.cols * a.elemSize()) != 0) return false;
  return true;
}

}  // namespace

// gtest prints the scene by name.
void PrintTo(SynthScene s, std::ostream* os) {
  *os << to_string(s);
}

namespace {

class SynthScenes : public ::testing::TestWithParam<SynthScene> {};

INSTANTIATE_TEST_SUITE_P(Synth, SynthScenes, ::testing::Values(SynthScene::Box, SynthScene::Pipe, SynthScene::Wall),
                         [](const auto& p) { return std::string(to_string(p.param)); });

TEST_P(SynthScenes, CaptureOpensAndCalibrationRoundTrips) {
  test::TempDir tmp;
  const SynthRenderer renderer(small(GetParam()));
  const fs::path dir = tmp / "cap";
  std::vector<int> seen;
  write_synth_capture(dir, renderer, 2, [&](int k) { seen.push_back(k); });
  EXPECT_EQ(seen, (std::vector<int>{0, 1}));

  const drivers::Capture cap = drivers::open_capture(dir);
  ASSERT_EQ(cap.manifest.pairs.size(), 2u);
  EXPECT_EQ(cap.manifest.pairs[0].left.frame_id, 1u);
  EXPECT_EQ(cap.manifest.pairs[1].right.frame_id, 2u);
  EXPECT_EQ(cap.manifest.pairs[1].left.timestamp_ns - cap.manifest.pairs[0].left.timestamp_ns, 33'333'333);
  EXPECT_EQ(cap.manifest.pairs[0].left.timestamp_ns, cap.manifest.pairs[0].right.timestamp_ns);
  EXPECT_EQ(cap.manifest.clock, Clock::HostMonotonic);
  EXPECT_EQ(cap.manifest.cameras[0].pixel_format, "Mono8");

  // The search range covers every ground-truth disparity.
  const drivers::GroundTruth& gt = renderer.ground_truth();
  double max_d = 0;
  cv::minMaxLoc(gt.disparity, nullptr, &max_d, nullptr, nullptr, gt.faces > 0);
  EXPECT_EQ(cap.manifest.num_disparities % 16, 0);
  EXPECT_GT(cap.manifest.num_disparities, max_d);
  EXPECT_EQ(cap.calibration.disparity_hint, cap.manifest.num_disparities);

  // The calibration reads back as written, and is rectified as stated.
  const SynthCamera& cam = renderer.options().camera;
  const StereoCalibration c = drivers::load_opencv_calibration(dir / "calibration.yml");
  EXPECT_EQ(c.image_size, cv::Size(640, 480));
  EXPECT_NEAR(c.focal_px(), cam.f, 1e-9);
  EXPECT_NEAR(c.baseline_m(), cam.baseline, 1e-12);
  EXPECT_EQ(cv::norm(c.M1, c.M2, cv::NORM_INF), 0);
  EXPECT_EQ(cv::norm(c.R, cv::Mat::eye(3, 3, CV_64F), cv::NORM_INF), 0);
  EXPECT_EQ(cv::norm(c.R1, cv::Mat::eye(3, 3, CV_64F), cv::NORM_INF), 0);
  EXPECT_EQ(cv::norm(c.D1, cv::NORM_INF) + cv::norm(c.D2, cv::NORM_INF), 0);
  EXPECT_NEAR(c.P2.at<double>(0, 3), -cam.f * cam.baseline, 1e-9);
  EXPECT_NEAR(c.T.at<double>(0), -cam.baseline, 1e-12);
  for (const cv::Mat* m : {&c.M1, &c.T, &c.P1, &c.P2, &c.Q}) {
    const cv::Mat* w = m == &c.M1   ? &renderer.calibration().M1
                       : m == &c.T  ? &renderer.calibration().T
                       : m == &c.P1 ? &renderer.calibration().P1
                       : m == &c.P2 ? &renderer.calibration().P2
                                    : &renderer.calibration().Q;
    EXPECT_LT(cv::norm(*m, *w, cv::NORM_INF), 1e-9);
  }
  // Q triangulates the ground-truth disparity to the ground-truth depth.
  for (const cv::Point px : {cv::Point(100, 80), cv::Point(320, 240), cv::Point(600, 400)}) {
    const double d = gt.disparity.at<float>(px), z = gt.depth.at<float>(px);
    const cv::Vec4d X = cv::Matx44d(reinterpret_cast<const double*>(c.Q.data)) * cv::Vec4d(px.x, px.y, d, 1);
    EXPECT_NEAR(X[2] / X[3], z, 1e-5 * z) << px;
    EXPECT_NEAR(X[0] / X[3], point_at(gt.scene, px.x, px.y, z)[0], 1e-5) << px;
  }

  // The ground truth reads back bit for bit.
  ASSERT_TRUE(drivers::has_ground_truth(dir));
  const drivers::GroundTruth back = drivers::read_ground_truth(dir);
  EXPECT_TRUE(same_mat(back.depth, gt.depth));
  EXPECT_TRUE(same_mat(back.disparity, gt.disparity));
  EXPECT_TRUE(same_mat(back.normals, gt.normals));
  EXPECT_TRUE(same_mat(back.faces, gt.faces));
  EXPECT_TRUE(same_mat(back.edges, gt.edges));
  EXPECT_TRUE(same_mat(back.corners, gt.corners));
  EXPECT_EQ(back.scene, gt.scene);

  // Same scene, new sensor noise per pair: the pairs differ by about the noise only.
  const cv::Mat l0 = drivers::read_capture_image(cap.image_path(cap.manifest.pairs[0].left.image), c.image_size);
  const cv::Mat l1 = drivers::read_capture_image(cap.image_path(cap.manifest.pairs[1].left.image), c.image_size);
  ASSERT_EQ(l0.type(), CV_8UC1);
  const double mad = cv::norm(l0, l1, cv::NORM_L1) / static_cast<double>(l0.total());
  EXPECT_GT(mad, 0.5);  // sigma 1.5 each: E|n0 - n1| = 2 sigma / sqrt(pi) = 1.7
  EXPECT_LT(mad, 3.0);
  EXPECT_TRUE(same_mat(l0, renderer.render(Side::Left, 0)));
}

TEST_P(SynthScenes, GroundTruthAgreesWithTheAnalyticScene) {
  const SynthRenderer renderer(small(GetParam()));
  const drivers::GroundTruth& gt = renderer.ground_truth();
  const json& scene = gt.scene;
  const double f = scene.at("camera").at("f"), B = scene.at("camera").at("baseline");
  int surface = 0, off = 0, bad_normal = 0, bad_disp = 0;
  double worst = 0;
  std::set<int> faces_seen;
  for (int v = 0; v < gt.depth.rows; ++v)
    for (int u = 0; u < gt.depth.cols; ++u) {
      const int id = gt.faces.at<uint16_t>(v, u);
      const float z = gt.depth.at<float>(v, u);
      if (id == 0) {
        EXPECT_TRUE(std::isinf(z));
        continue;
      }
      ++surface;
      faces_seen.insert(id);
      const V3 P = point_at(scene, u, v, z);
      const auto s = analytic_surface(scene, id, P);
      ASSERT_TRUE(s) << "face " << id << " is not in scene.json";
      worst = std::max(worst, s->distance);
      off += s->distance > 1e-4;
      const V3 n(gt.normals.at<cv::Vec3f>(v, u));
      // Unit, towards the camera (n . (0 - P) > 0), and the analytic normal.
      bad_normal += std::abs(cv::norm(n) - 1) > 1e-5 || n.dot(-P) <= 0 || n.dot(s->normal) < 1 - 1e-6;
      bad_disp += std::abs(gt.disparity.at<float>(v, u) - f * B / z) > 1e-4;
    }
  EXPECT_EQ(surface, gt.depth.rows * gt.depth.cols);  // every scene closes the view
  EXPECT_EQ(off, 0) << "worst distance from the analytic surface " << worst << " m";
  EXPECT_EQ(bad_normal, 0);
  EXPECT_EQ(bad_disp, 0);
  // Pipe: background and side; box: ground, top, two sides; wall: wall, the raised
  // front and two of its sides, the recess floor and two of its sides.
  EXPECT_EQ(faces_seen.size(), GetParam() == SynthScene::Pipe ? 2u : GetParam() == SynthScene::Box ? 4u : 7u);

  // Disparities in the stated range for the objects (~75-120 px at f = 1000 px).
  double min_d = 0, max_d = 0;
  cv::minMaxLoc(gt.disparity, &min_d, &max_d);
  EXPECT_LT(max_d, 150 * f / 1000) << "objects closer than planned";
  EXPECT_GT(max_d, 90 * f / 1000);
}

// Edge pixels lie on creases: each has a neighbour on another face with no depth jump,
// and every clear crease boundary is marked. Silhouettes (a face boundary with a depth
// jump) are not marked. "No depth jump" between neighbours p, q: |Z_p - Z_q| below 3
// pixel footprints (Z / f), divided by the cosine between the ray and the more oblique
// of the two normals, as a face seen at a grazing angle changes depth faster per pixel.
// Within 2 px of a vertex, where a crease meets a silhouette, the first rule is waived.
struct EdgeCheck {
  int edge_pixels = 0, not_crease = 0;
  int at_crease_end = 0;  // edge pixels without a crease neighbour, within 2 px of a vertex
  int boundary_pixels = 0, boundary_unmarked = 0;
  std::set<std::pair<int, int>> pairs;  // face pairs meeting at edge pixels
};

EdgeCheck check_edges(const drivers::GroundTruth& gt, const json& scene) {
  const double f = scene.at("camera").at("f");
  EdgeCheck r;
  const cv::Rect frame(0, 0, gt.depth.cols, gt.depth.rows);
  auto near_edge = [&](int u, int v) {
    for (int dv = -1; dv <= 1; ++dv)
      for (int du = -1; du <= 1; ++du)
        if (frame.contains({u + du, v + dv}) && gt.edges.at<uint8_t>(v + dv, u + du)) return true;
    return false;
  };
  // Where a crease runs into a silhouette the pixel grid cannot show both faces: the
  // rule is waived within 2 px of a vertex.
  auto near_vertex = [&](int u, int v) {
    for (const auto& vx : scene.at("vertices"))
      if (std::abs(vx.at("pixel")[0].get<double>() - u) <= 2.5 && std::abs(vx.at("pixel")[1].get<double>() - v) <= 2.5)
        return true;
    return false;
  };
  auto obliquity = [&](int u, int v) {  // |cos| between the pixel's ray and the normal
    const V3 ray = point_at(scene, u, v, 1.0);
    return std::abs(V3(gt.normals.at<cv::Vec3f>(v, u)).dot(ray)) / cv::norm(ray);
  };
  for (int v = 0; v < gt.depth.rows; ++v)
    for (int u = 0; u < gt.depth.cols; ++u) {
      const int id = gt.faces.at<uint16_t>(v, u);
      const double z = gt.depth.at<float>(v, u), footprint = z / f;
      bool crease = false, boundary = false;
      int other = 0;
      for (int dv = -1; dv <= 1; ++dv)
        for (int du = -1; du <= 1; ++du) {
          if (!frame.contains({u + du, v + dv})) continue;
          const int q = gt.faces.at<uint16_t>(v + dv, u + du);
          if (q == id) continue;
          const double jump = std::abs(gt.depth.at<float>(v + dv, u + du) - z);
          const double cos = std::max(std::min(obliquity(u, v), obliquity(u + du, v + dv)), 0.1);
          if (jump < 3 * footprint / cos) {
            crease = true;
            other = q;
          }
          if ((du == 0 || dv == 0) && jump < 3 * footprint) boundary = true;
        }
      if (gt.edges.at<uint8_t>(v, u)) {
        ++r.edge_pixels;
        if (!crease && !near_vertex(u, v)) ++r.not_crease;
        if (!crease && near_vertex(u, v)) ++r.at_crease_end;
        if (crease) r.pairs.insert(std::minmax(id, other));
      }
      if (boundary) {
        ++r.boundary_pixels;
        if (!near_edge(u, v)) ++r.boundary_unmarked;
      }
    }
  return r;
}

TEST(Synth, BoxCornersAndEdges) {
  const SynthRenderer renderer(small(SynthScene::Box));
  const drivers::GroundTruth& gt = renderer.ground_truth();
  const json& scene = gt.scene;
  const json& box = primitive(scene, "box");
  const double f = scene.at("camera").at("f"), cx = scene.at("camera").at("cx"), cy = scene.at("camera").at("cy");

  // The box stands on +y; of its four vertical edges (along local y) the one nearest
  // the camera joins the two sides facing it: its two ends are the visible corners.
  ASSERT_EQ(box.at("hidden_face").at("face"), "+y");
  cv::Matx33d R;
  for (int r = 0; r < 3; ++r)
    for (int c = 0; c < 3; ++c) R(r, c) = box.at("rotation").at(r).at(c);
  const V3 centre = vec(box.at("centre")), half = vec(box.at("half_extents"));
  auto corner = [&](double sx, double sy, double sz) {
    return centre + R * V3(sx * half[0], sy * half[1], sz * half[2]);
  };
  double best = 1e9;
  std::pair<double, double> near_edge;
  for (const double sx : {-1.0, 1.0})
    for (const double sz : {-1.0, 1.0})
      if (const double d = cv::norm(corner(sx, 0, sz)); d < best) {
        best = d;
        near_edge = {sx, sz};
      }
  std::vector<cv::Point2d> expected;
  for (const double sy : {-1.0, 1.0}) {
    const V3 p = corner(near_edge.first, sy, near_edge.second);
    expected.emplace_back(f * p[0] / p[2] + cx, f * p[1] / p[2] + cy);
  }
  std::vector<cv::Point> found;
  cv::findNonZero(gt.corners, found);
  ASSERT_EQ(found.size(), 2u) << "the top and the bottom vertex of the near vertical edge";
  for (const auto& e : expected) {
    const bool hit = std::any_of(found.begin(), found.end(), [&](const cv::Point& p) {
      return std::abs(p.x - e.x) <= 0.5 + 1e-9 && std::abs(p.y - e.y) <= 0.5 + 1e-9;
    });
    EXPECT_TRUE(hit) << "no corner pixel at the projection " << e;
  }
  int flagged = 0;
  for (const auto& v : scene.at("vertices")) flagged += v.at("corner").get<bool>();
  EXPECT_EQ(flagged, 2);

  // Edges: the five visible creases (top with the two near sides, the two near sides
  // with each other and with the ground), and nothing on the silhouette.
  const EdgeCheck e = check_edges(gt, scene);
  EXPECT_GT(e.edge_pixels, 400);
  EXPECT_EQ(e.not_crease, 0);
  EXPECT_LE(e.at_crease_end, 6);
  std::cout << e.edge_pixels << " edge px (" << e.at_crease_end << " at crease ends), " << e.boundary_unmarked << " of "
            << e.boundary_pixels << " crease boundary px unmarked\n";
  EXPECT_GT(e.boundary_pixels, 400);
  EXPECT_LE(e.boundary_unmarked, e.boundary_pixels / 100) << "crease boundaries without an edge pixel nearby";
  const auto names = box.at("faces");
  auto id = [&](const char* k) { return names.at(k).get<int>(); };
  const int ground = face_id(scene, "ground");
  const char* sx = near_edge.first > 0 ? "+x" : "-x";
  const char* sz = near_edge.second > 0 ? "+z" : "-z";
  const std::set<std::pair<int, int>> creases = {std::minmax(id("-y"), id(sx)), std::minmax(id("-y"), id(sz)),
                                                 std::minmax(id(sx), id(sz)), std::minmax(ground, id(sx)),
                                                 std::minmax(ground, id(sz))};
  EXPECT_EQ(e.pairs, creases);

  // The top face is seen, and no crease with a hidden side is marked.
  int top = 0;
  for (int v = 0; v < gt.faces.rows; ++v)
    for (int u = 0; u < gt.faces.cols; ++u) top += gt.faces.at<uint16_t>(v, u) == id("-y");
  EXPECT_GT(top, 2000);
}

TEST(Synth, PipePointsLieOnTheCylinder) {
  const SynthRenderer renderer(small(SynthScene::Pipe));
  const drivers::GroundTruth& gt = renderer.ground_truth();
  const json& pipe = primitive(gt.scene, "pipe");
  const V3 c = vec(pipe.at("point")), a = vec(pipe.at("direction"));
  const double radius = pipe.at("radius");
  const int side = pipe.at("faces").at("side");
  int n = 0, off = 0, caps = 0;
  for (int v = 0; v < gt.depth.rows; ++v)
    for (int u = 0; u < gt.depth.cols; ++u) {
      const int id = gt.faces.at<uint16_t>(v, u);
      caps += id == pipe.at("faces").at("cap-") || id == pipe.at("faces").at("cap+");
      if (id != side) continue;
      ++n;
      const V3 P = point_at(gt.scene, u, v, gt.depth.at<float>(v, u));
      const V3 radial = (P - c) - (P - c).dot(a) * a;
      off += std::abs(cv::norm(radial) - radius) > 1e-4;
    }
  EXPECT_GT(n, gt.depth.rows * gt.depth.cols / 4) << "the pipe should fill a good part of the view";
  EXPECT_EQ(off, 0);
  EXPECT_EQ(caps, 0) << "the caps are out of view";
  EXPECT_EQ(cv::countNonZero(gt.edges), 0) << "a cylinder has no sharp edges";
  EXPECT_EQ(cv::countNonZero(gt.corners), 0);
}

TEST(Synth, WallPlaneCoordinates) {
  const SynthRenderer renderer(small(SynthScene::Wall));
  const drivers::GroundTruth& gt = renderer.ground_truth();
  const json& wall = primitive(gt.scene, "wall");
  const json& raised = primitive(gt.scene, "raised");
  const V3 o = vec(wall.at("origin")), u_axis = vec(wall.at("u_axis")), v_axis = vec(wall.at("v_axis"));
  const V3 n = vec(wall.at("normal"));
  EXPECT_NEAR(u_axis.dot(v_axis), 0, 1e-12);
  EXPECT_NEAR(u_axis.cross(v_axis).dot(n), -1, 1e-12);  // (u, v, -n) right-handed: w = -n points into the wall
  EXPECT_NEAR(std::abs(n[0]), std::sin(25 * CV_PI / 180), 1e-9) << "turned 25 degrees about the vertical";
  ASSERT_EQ(wall.at("recesses").size(), 1u);
  const json& rec = wall.at("recesses")[0];
  const json& rr = raised.at("plane_rect");
  auto inside = [](double x, double y, const json& r, double margin) {
    return x > r.at("u_min").get<double>() + margin && x < r.at("u_max").get<double>() - margin &&
           y > r.at("v_min").get<double>() + margin && y < r.at("v_max").get<double>() - margin;
  };
  const int wall_face = wall.at("face"), front = raised.at("faces").at("-z"), floor = rec.at("faces").at("floor");
  int n_wall = 0, n_front = 0, n_floor = 0, bad = 0;
  for (int v = 0; v < gt.depth.rows; ++v)
    for (int u = 0; u < gt.depth.cols; ++u) {
      const int id = gt.faces.at<uint16_t>(v, u);
      const V3 P = point_at(gt.scene, u, v, gt.depth.at<float>(v, u));
      // Plane coordinates, and back: P = origin + pu u + pv v + h n.
      const double pu = (P - o).dot(u_axis), pv = (P - o).dot(v_axis), h = (P - o).dot(n);
      bad += cv::norm(o + pu * u_axis + pv * v_axis + h * n - P) > 1e-9;
      if (id == wall_face) {
        ++n_wall;
        bad += std::abs(h) > 1e-4 || inside(pu, pv, rec, 1e-4) || inside(pu, pv, rr, 1e-4);
      } else if (id == front) {
        ++n_front;
        bad += std::abs(h - rr.at("height").get<double>()) > 1e-4 || !inside(pu, pv, rr, -1e-4);
      } else if (id == floor) {
        ++n_floor;
        bad += std::abs(h + rec.at("depth").get<double>()) > 1e-4 || !inside(pu, pv, rec, -1e-4);
      }
    }
  EXPECT_EQ(bad, 0);
  EXPECT_GT(n_wall, gt.depth.rows * gt.depth.cols / 2) << "the wall fills most of the view";
  EXPECT_GT(n_front, 5000);
  EXPECT_GT(n_floor, 5000);

  // Two corners on the raised rectangle (front and foot of its near vertical edge) and
  // two in the recess (rim and floor of its far vertical edge).
  std::vector<cv::Point> corners;
  cv::findNonZero(gt.corners, corners);
  EXPECT_EQ(corners.size(), 4u);
  for (const auto& vx : gt.scene.at("vertices")) {
    if (!vx.at("corner").get<bool>()) continue;
    const cv::Point px(static_cast<int>(std::lround(vx.at("pixel")[0].get<double>())),
                       static_cast<int>(std::lround(vx.at("pixel")[1].get<double>())));
    EXPECT_TRUE(gt.corners.at<uint8_t>(px)) << vx.at("name");
  }
  const EdgeCheck e = check_edges(gt, gt.scene);
  EXPECT_GT(e.edge_pixels, 800);
  EXPECT_EQ(e.not_crease, 0);
  EXPECT_LE(e.at_crease_end, 6);
  std::cout << e.edge_pixels << " edge px (" << e.at_crease_end << " at crease ends), " << e.boundary_unmarked << " of "
            << e.boundary_pixels << " crease boundary px unmarked\n";
  EXPECT_LE(e.boundary_unmarked, e.boundary_pixels / 100);
}

// OpenCV SGBM on a rendered pair at the default size: the texture is matchable to
// sub-pixel accuracy almost everywhere the right camera sees.
TEST_P(SynthScenes, SgbmMatchesTheTexture) {
  SynthOptions o;
  o.scene = GetParam();
  const SynthRenderer renderer(o);
  const drivers::GroundTruth& gt = renderer.ground_truth();
  const cv::Mat left = renderer.render(Side::Left, 0), right = renderer.render(Side::Right, 0);
  const int nd = renderer.num_disparities(), bs = 5;
  const auto sgbm =
      cv::StereoSGBM::create(0, nd, bs, 8 * bs * bs, 32 * bs * bs, 0, 0, 10, 0, 0, cv::StereoSGBM::MODE_SGBM_3WAY);
  cv::Mat d16;
  sgbm->compute(left, right, d16);
  const cv::Mat seen = right_visible(gt.disparity);
  // Surface pixels SGBM can match: ground truth, seen by the right camera, and right of
  // the num_disparities columns SGBM leaves out. Figures for all of them, and for the
  // object alone (every face but the scene's first plane: ground, background, wall).
  const int plane_face = gt.scene.at("primitives").at(0).at("face");
  struct Figures {
    std::vector<float> err;
    int surface = 0;
  } all, object;
  for (int v = 0; v < gt.depth.rows; ++v)
    for (int u = nd; u < gt.depth.cols; ++u) {
      if (!std::isfinite(gt.disparity.at<float>(v, u)) || !seen.at<uint8_t>(v, u)) continue;
      const bool on_object = gt.faces.at<uint16_t>(v, u) != plane_face;
      ++all.surface;
      object.surface += on_object;
      const int16_t d = d16.at<int16_t>(v, u);
      if (d < 0) continue;  // SGBM's invalid (minDisparity - 1) * 16
      const float e = std::abs(d / 16.0f - gt.disparity.at<float>(v, u));
      all.err.push_back(e);
      if (on_object) object.err.push_back(e);
    }
  ASSERT_GT(all.surface, gt.depth.rows * (gt.depth.cols - nd) / 2);
  ASSERT_GT(object.surface, 5000);
  for (auto* fig : {&all, &object}) {
    auto& err = fig->err;
    ASSERT_FALSE(err.empty());
    std::nth_element(err.begin(), err.begin() + static_cast<long>(err.size() / 2), err.end());
    const double median = err[err.size() / 2];
    const double coverage = static_cast<double>(err.size()) / fig->surface;
    const double bad1 = static_cast<double>(std::count_if(err.begin(), err.end(), [](float x) { return x > 1; })) /
                        static_cast<double>(err.size());
    const std::string what = fig == &all ? "all surface" : "object";
    std::cout << to_string(GetParam()) << ", " << what << " (" << fig->surface << " px): SGBM median |d - d_gt| "
              << median << " px, coverage " << 100 * coverage << " %, > 1 px " << 100 * bad1 << " % (num_disparities "
              << nd << ")\n";
    RecordProperty(what == "object" ? "object_median_error_px" : "median_error_px", std::to_string(median));
    RecordProperty(what == "object" ? "object_coverage" : "coverage", std::to_string(coverage));
    EXPECT_LT(median, 0.25) << what;
    EXPECT_GE(coverage, 0.8) << what;
  }
}

TEST(Synth, NoiseIsSeededPerPairAndView) {
  SynthOptions o = small(SynthScene::Wall);
  o.camera = SynthCamera::with_size(160, 120);
  const SynthRenderer noisy(o);
  EXPECT_TRUE(same_mat(noisy.render(Side::Left, 3), noisy.render(Side::Left, 3)));
  EXPECT_FALSE(same_mat(noisy.render(Side::Left, 3), noisy.render(Side::Left, 4)));
  o.noise_sigma = 0;
  const SynthRenderer clean(o);
  EXPECT_TRUE(same_mat(clean.render(Side::Left, 0), clean.render(Side::Left, 1)));
  EXPECT_FALSE(same_mat(clean.render(Side::Left, 0), clean.render(Side::Right, 0)));
  o.seed = 2;  // another texture
  EXPECT_FALSE(same_mat(clean.render(Side::Left, 0), SynthRenderer(o).render(Side::Left, 0)));
  // The noise has the asked sigma.
  cv::Mat diff;
  cv::subtract(noisy.render(Side::Left, 0), clean.render(Side::Left, 0), diff, cv::noArray(), CV_32F);
  cv::Scalar mean, sd;
  cv::meanStdDev(diff, mean, sd);
  EXPECT_NEAR(sd[0], 1.5, 0.2);
  EXPECT_NEAR(mean[0], 0, 0.2);
}

TEST(Synth, CommandWritesACapture) {
  test::TempDir tmp;
  std::string out, err;
  const std::string dir = (tmp / "wall").string();
  ASSERT_EQ(test::run(kStipple,
                      {"synth", "wall", "-o", dir, "--width", "320", "--height", "240", "--pairs", "3", "--seed", "7",
                       "--noise", "0"},
                      &out, &err),
            0)
      << err;
  EXPECT_NE(out.find("rendering 3 pairs: 1 2 3"), std::string::npos) << out;
  for (const char* what : {"calibration.yml", "left/", "right/", "ground_truth/", "manifest.json", "4 corners"})
    EXPECT_NE(out.find(what), std::string::npos) << what << " in\n" << out;
  const drivers::Capture cap = drivers::open_capture(dir);
  EXPECT_EQ(cap.manifest.pairs.size(), 3u);
  EXPECT_EQ(cap.manifest.rig, "synth-wall");
  EXPECT_EQ(cap.calibration.image_size, cv::Size(320, 240));
  EXPECT_NEAR(cap.calibration.focal_px(), 1000.0 * 320 / 1024, 1e-9);
  const drivers::GroundTruth gt = drivers::read_ground_truth(dir);
  EXPECT_EQ(gt.scene.at("seed"), 7);
  EXPECT_EQ(gt.scene.at("scene"), "wall");
  // --noise 0: the pairs of a static scene are identical.
  const cv::Mat a = cv::imread((fs::path(dir) / cap.manifest.pairs[0].left.image).string(), cv::IMREAD_UNCHANGED);
  const cv::Mat b = cv::imread((fs::path(dir) / cap.manifest.pairs[2].left.image).string(), cv::IMREAD_UNCHANGED);
  EXPECT_TRUE(same_mat(a, b));

  EXPECT_EQ(test::run(kStipple, {"synth", "--help"}, &out, &err), 0);
  for (const char* word : {"box", "pipe", "wall", "--pairs", "--noise", "--seed", "--width"})
    EXPECT_NE(out.find(word), std::string::npos) << word;
}

TEST(Synth, CommandErrorsAreOneLine) {
  test::TempDir tmp;
  std::string out, err;
  auto one_line = [](const std::string& s) { return !s.empty() && s.find('\n') == s.size() - 1; };
  const std::string dir = (tmp / "c").string();
  EXPECT_EQ(test::run(kStipple, {"synth", "cube", "-o", dir}, &out, &err), 2);
  EXPECT_TRUE(one_line(err)) << err;
  EXPECT_NE(err.find("cube"), std::string::npos) << err;
  EXPECT_EQ(test::run(kStipple, {"synth", "box"}, &out, &err), 2);
  EXPECT_TRUE(one_line(err)) << err;
  EXPECT_EQ(test::run(kStipple, {"synth", "box", "-o", dir, "--pairs", "0"}, &out, &err), 2);
  EXPECT_TRUE(one_line(err)) << err;
  EXPECT_EQ(test::run(kStipple, {"synth", "box", "-o", dir, "--width", "10"}, &out, &err), 2);
  EXPECT_TRUE(one_line(err)) << err;
  EXPECT_EQ(test::run(kStipple, {"synth", "box", "-o", dir, "--noise", "-1"}, &out, &err), 2);
  EXPECT_TRUE(one_line(err)) << err;
  // An existing, non-empty output directory is refused, and left alone.
  fs::create_directories(tmp / "full");
  test::write_text(tmp / "full" / "keep.txt", "x");
  EXPECT_EQ(test::run(kStipple, {"synth", "box", "-o", (tmp / "full").string()}, &out, &err), 2);
  EXPECT_EQ(err, "stipple: " + (tmp / "full").string() + ": output directory exists and is not empty\n");
  EXPECT_EQ(test::read_text(tmp / "full" / "keep.txt"), "x");
  EXPECT_FALSE(fs::exists(dir));
}

}  // namespace
}  // namespace stipple::tools
