#include "tools/synth.hpp"

#include <algorithm>
#include <array>
#include <cmath>
#include <limits>
#include <numbers>
#include <opencv2/core.hpp>
#include <string>
#include <utility>
#include <vector>

#include "common/types/error.hpp"
#include "drivers/capture.hpp"
#include "pipeline/random.hpp"

namespace stipple::tools {
namespace {

using V3 = cv::Vec3d;
using nlohmann::json;
constexpr double kInf = std::numeric_limits<double>::infinity();

V3 unit(const V3& a) {
  return a / cv::norm(a);
}
double deg(double d) {
  return d * std::numbers::pi / 180.0;
}
json to_json(const V3& v) {
  return json::array({v[0], v[1], v[2]});
}

// The nearest surface along a ray o + t d. With d.z = 1 and o.z = 0 (every camera
// ray here), t is the depth Z of the hit.
struct Hit {
  double t = kInf;
  V3 normal;            // unit, on the side the ray comes from
  int face = 0;         // 0: nothing hit
  double s = 0, r = 0;  // the face's own 2D coordinates at the hit (m): the texture's domain
};

// A rectangular pocket sunk into a plane, in the plane's (u, v) coordinates; the
// plane is open over the rectangle.
struct Recess {
  double u_min, u_max, v_min, v_max, depth;
  int floor, side_u_min, side_u_max, side_v_min, side_v_max;
};

// An infinite plane: origin, orthonormal in-plane axes u, v, and the normal on the
// cameras' side. Plane coordinates of P: ((P - origin) . u, (P - origin) . v).
struct Plane {
  std::string name;
  int face = 0;
  V3 origin, u_axis, v_axis, normal;
  std::vector<Recess> recesses;
};

// A box: P = centre + R p, |p_i| <= half_i. Face order +x -x +y -y +z -z.
struct Box {
  std::string name;
  V3 centre, half;
  cv::Matx33d R, Rt;  // Rt = R^T, kept for the ray test
  std::array<int, 6> faces{};
  V3 axis(int i) const { return V3(R(0, i), R(1, i), R(2, i)); }
};

// A closed finite cylinder; caps at centre -/+ axis * length / 2. e1, e2 complete the
// axis to an orthonormal frame (the angle's reference).
struct Cylinder {
  std::string name;
  V3 centre, axis, e1, e2;
  double radius = 0, length = 0;
  int side = 0, cap_minus = 0, cap_plus = 0;
};

// A straight crease between two faces, with each face's normal on its outer (visible)
// side. A curved crease is a chain of these.
struct Crease {
  V3 a, b;
  int face0, face1;
  V3 n0, n1;
};

// A vertex where creases meet, with every face meeting there and its outer normal.
struct Vertex {
  std::string name;
  V3 p;
  std::vector<int> faces;
  std::vector<V3> normals;
};

void intersect(const Plane& pl, const V3& o, const V3& d, Hit& best) {
  const double dn = d.dot(pl.normal);
  if (std::abs(dn) < 1e-12) return;
  const double t = (pl.origin - o).dot(pl.normal) / dn;
  if (!(t > 0) || t >= best.t) return;
  const V3 rel = o + t * d - pl.origin;
  const double u = rel.dot(pl.u_axis), v = rel.dot(pl.v_axis);
  for (const Recess& r : pl.recesses) {
    if (u < r.u_min || u > r.u_max || v < r.v_min || v > r.v_max) continue;
    // Through the opening: the ray leaves the pocket through its floor or a side wall
    // (w is the depth below the plane).
    const double du = d.dot(pl.u_axis), dv = d.dot(pl.v_axis), dw = -dn;
    if (dw <= 0) return;  // from behind the plane: not a view of the pocket
    double dt = r.depth / dw;
    int face = r.floor;
    V3 n = pl.normal;
    int which = 2;  // 0: a u side, 1: a v side, 2: the floor
    if (du != 0) {
      const double tu = ((du > 0 ? r.u_max : r.u_min) - u) / du;
      if (tu < dt) {
        dt = tu;
        face = du > 0 ? r.side_u_max : r.side_u_min;
        n = du > 0 ? V3(-pl.u_axis) : pl.u_axis;  // side walls face into the pocket
        which = 0;
      }
    }
    if (dv != 0) {
      const double tv = ((dv > 0 ? r.v_max : r.v_min) - v) / dv;
      if (tv < dt) {
        dt = tv;
        face = dv > 0 ? r.side_v_max : r.side_v_min;
        n = dv > 0 ? V3(-pl.v_axis) : pl.v_axis;
        which = 1;
      }
    }
    const double th = t + dt;
    if (th >= best.t) return;
    const double eu = u + dt * du, ev = v + dt * dv, ew = dt * dw;
    best = {th, n, face, which == 0 ? ev : eu, which == 2 ? ev : ew};
    return;
  }
  best = {t, dn < 0 ? pl.normal : V3(-pl.normal), pl.face, u, v};
}

void intersect(const Box& b, const V3& o, const V3& d, Hit& best) {
  const V3 lo = b.Rt * (o - b.centre), ld = b.Rt * d;
  double t_near = -kInf, t_far = kInf;
  int axis = -1;
  bool minus = false;
  for (int i = 0; i < 3; ++i) {
    if (std::abs(ld[i]) < 1e-15) {
      if (std::abs(lo[i]) > b.half[i]) return;
      continue;
    }
    const double t1 = (-b.half[i] - lo[i]) / ld[i], t2 = (b.half[i] - lo[i]) / ld[i];
    if (std::min(t1, t2) > t_near) t_near = std::min(t1, t2), axis = i, minus = t1 < t2;
    t_far = std::min(t_far, std::max(t1, t2));
  }
  if (axis < 0 || t_near > t_far || !(t_near > 0) || t_near >= best.t) return;
  const V3 p = lo + t_near * ld;
  best = {t_near, minus ? V3(-b.axis(axis)) : b.axis(axis), b.faces[static_cast<size_t>(2 * axis + (minus ? 1 : 0))],
          p[(axis + 1) % 3], p[(axis + 2) % 3]};
}

void intersect(const Cylinder& c, const V3& o, const V3& d, Hit& best) {
  const V3 oc = o - c.centre;
  const double da = d.dot(c.axis), oa = oc.dot(c.axis);
  const V3 w = d - da * c.axis, m = oc - oa * c.axis;  // parts perpendicular to the axis
  const double A = w.dot(w), B = w.dot(m), C = m.dot(m) - c.radius * c.radius;
  const double half = c.length / 2;
  if (A > 1e-18 && C > 0) {
    const double disc = B * B - A * C;
    if (disc >= 0) {
      // The near root only: from outside, the far side is behind the near one or a cap.
      const double t = (-B - std::sqrt(disc)) / A;
      const double axial = oa + t * da;
      if (t > 0 && t < best.t && std::abs(axial) <= half) {
        const V3 radial = (m + t * w) / c.radius;
        best = {t, radial, c.side, axial, c.radius * std::atan2(radial.dot(c.e2), radial.dot(c.e1))};
      }
    }
  }
  if (std::abs(da) < 1e-15) return;
  for (const double sign : {-1.0, 1.0}) {
    const double t = (sign * half - oa) / da;
    if (!(t > 0) || t >= best.t) continue;
    const V3 radial = m + t * w;
    if (radial.dot(radial) > c.radius * c.radius) continue;
    const V3 n = sign * c.axis;
    best = {t, n.dot(d) < 0 ? n : V3(-n), sign < 0 ? c.cap_minus : c.cap_plus, radial.dot(c.e1), radial.dot(c.e2)};
  }
}

// Value noise: a random value per integer lattice point, smoothly interpolated. A
// 32-bit hash (Wellons' lowbias32) and a branch-free floor keep it cheap: the images
// evaluate it about 60 million times per pair.
inline float lattice(uint32_t i, uint32_t j, uint32_t key) {
  uint32_t h = key ^ (i * 0x8da6b343u) ^ (j * 0xd8163841u);
  h ^= h >> 16;
  h *= 0x7feb352du;
  h ^= h >> 15;
  h *= 0x846ca68bu;
  h ^= h >> 16;
  return static_cast<float>(h >> 8) * 0x1.0p-24f;
}

inline int64_t floor_int(double x) {
  const auto i = static_cast<int64_t>(x);
  return i - (x < static_cast<double>(i));
}

inline float value_noise(double x, double y, uint32_t key) {
  const int64_t ix = floor_int(x), iy = floor_int(y);
  auto tx = static_cast<float>(x - static_cast<double>(ix)), ty = static_cast<float>(y - static_cast<double>(iy));
  tx = tx * tx * (3 - 2 * tx);
  ty = ty * ty * (3 - 2 * ty);
  const auto i = static_cast<uint32_t>(ix), j = static_cast<uint32_t>(iy);
  const float a = lattice(i, j, key), b = lattice(i + 1, j, key);
  const float c = lattice(i, j + 1, key), e = lattice(i + 1, j + 1, key);
  return a + (b - a) * tx + (c - a) * ty + (a - b - c + e) * tx * ty;
}

// Texture octaves: cell sizes (m) and weights. The finest cell is about 3 px at
// 1.3 m and f = 1000 px, so the SGBM 5x5 window holds a few features; the coarser
// octaves keep far or foreshortened surfaces textured where the fine ones fade.
constexpr std::array<double, 4> kCell = {0.004, 0.008, 0.016, 0.032};
constexpr std::array<double, 4> kWeight = {1.0, 0.75, 0.55, 0.4};
constexpr double kContrast = 2.6;  // octave sums crowd around 0.5: stretch to the gray range
constexpr double kAmbient = 0.45;  // shading: ambient + (1 - ambient) * max(0, n . light)
constexpr double kMissGray = 16;   // a ray that hits nothing (only at unusual image sizes)

// The texture (0..1) at face coordinates (s, r), for a pixel footprint `fp` (m) on
// the surface: octaves finer than ~2 footprints fade out, as a mipmap would, so that
// the two views (whose footprints differ a little) do not alias differently.
double texture(double s, double r, double fp, uint32_t key) {
  const double inv_fp = 1.0 / fp;
  double sum = 0, wsum = 0;
  for (size_t k = 0; k < kCell.size(); ++k) {
    const double lod = k + 1 == kCell.size() ? 1.0 : std::clamp((kCell[k] * inv_fp - 1.5) * (1 / 1.5), 0.0, 1.0);
    if (lod <= 0) continue;
    const double w = kWeight[k] * lod, inv_cell = 1.0 / kCell[k];  // constant-folded
    sum += w * value_noise(s * inv_cell, r * inv_cell, key + static_cast<uint32_t>(k) * 0x9e3779b9u);
    wsum += w;
  }
  return std::clamp(0.5 + kContrast * (sum / wsum - 0.5), 0.0, 1.0);
}

bool faces_camera(const V3& n, const V3& p) {
  return n.dot(-p) > 1e-9 * cv::norm(p);
}

constexpr int kRimChords = 512;  // a cylinder rim as a chain of chords: 1 um sagitta at r = 0.15 m

}  // namespace

struct SynthRenderer::World {
  SynthScene scene = SynthScene::Box;
  SynthCamera camera;
  uint32_t texture_seed = 0;
  V3 light = unit(V3(-0.35, -0.6, -0.72));  // towards the light, camera frame
  std::vector<Plane> planes;
  std::vector<Box> boxes;
  std::vector<Cylinder> cylinders;
  std::vector<Crease> creases;
  std::vector<Vertex> vertices;
  std::vector<std::string> face_names{""};  // by face id; id 0 is "no surface"
  std::vector<double> albedo{0.0};
  json primitives = json::array();
  json crease_json = json::array();

  int add_face(const std::string& name, double face_albedo = 1.0) {
    face_names.push_back(name);
    // A little brightness of its own per face, so that parallel faces (a box top and
    // the ground: equal shading) still tell apart in the image.
    albedo.push_back(face_albedo * (0.75 + 0.25 * lattice(static_cast<uint32_t>(face_names.size()), 0, 0xa1bed0u)));
    return static_cast<int>(face_names.size()) - 1;
  }

  Hit trace(const V3& o, const V3& d) const {
    Hit h;
    for (const auto& p : planes) intersect(p, o, d, h);
    for (const auto& b : boxes) intersect(b, o, d, h);
    for (const auto& c : cylinders) intersect(c, o, d, h);
    return h;
  }

  // Seen from the left camera: nothing lies in front of p (p itself is on a surface).
  bool visible(const V3& p) const { return trace(V3(0, 0, 0), p / p[2]).t >= p[2] - 1e-6; }

  cv::Point2d project(const V3& p) const {
    return {camera.f * p[0] / p[2] + camera.cx, camera.f * p[1] / p[2] + camera.cy};
  }

  double radiance(const Hit& h, const V3& d) const {
    const double len = std::sqrt(d.dot(d));
    const double footprint = h.t * len / (camera.f * std::max(std::abs(h.normal.dot(d)) / len, 0.2));
    const double tex = texture(h.s, h.r, footprint, texture_seed + static_cast<uint32_t>(h.face) * 0x632be5abu);
    const double shade = kAmbient + (1 - kAmbient) * std::max(0.0, h.normal.dot(light));
    return 255.0 * albedo[static_cast<size_t>(h.face)] * shade * (0.1 + 0.9 * tex);
  }

  void add_crease(const V3& a, const V3& b, int f0, const V3& n0, int f1, const V3& n1) {
    creases.push_back({a, b, f0, f1, n0, n1});
    crease_json.push_back({{"faces", {f0, f1}}, {"from", to_json(a)}, {"to", to_json(b)}});
  }

  void add_plane(Plane p, double face_albedo = 1.0) {
    p.face = add_face(p.name, face_albedo);
    planes.push_back(std::move(p));
  }

  // A box's faces, creases and vertices. `support` (a face index, or -1) is the face
  // lying on another surface (a box resting on the ground, standing out of a wall): it
  // is never seen, and its edges are creases with the support face instead.
  void add_box(Box b, int support = -1, int support_face = 0, const V3& support_normal = {}) {
    static constexpr const char* kFaceNames[6] = {"+x", "-x", "+y", "-y", "+z", "-z"};
    for (int k = 0; k < 6; ++k) b.faces[static_cast<size_t>(k)] = add_face(b.name + " " + kFaceNames[k]);
    auto face_of = [&](int k) { return k == support ? support_face : b.faces[static_cast<size_t>(k)]; };
    auto normal_of = [&](int k) {
      return k == support ? support_normal : V3((k % 2 == 0 ? 1.0 : -1.0) * b.axis(k / 2));
    };
    auto corner = [&](int sx, int sy, int sz) {
      return b.centre + sx * b.half[0] * b.axis(0) + sy * b.half[1] * b.axis(1) + sz * b.half[2] * b.axis(2);
    };
    // Face index of side s (+1/-1) on axis i.
    auto face_index = [](int i, int s) { return 2 * i + (s > 0 ? 0 : 1); };
    for (int i = 0; i < 3; ++i) {
      const int j = (i + 1) % 3, k = (i + 2) % 3;  // the edge runs along axis k
      for (int si : {1, -1})
        for (int sj : {1, -1}) {
          int s[3] = {0, 0, 0};
          s[i] = si;
          s[j] = sj;
          s[k] = -1;
          const V3 a = corner(s[0], s[1], s[2]);
          s[k] = 1;
          const V3 e = corner(s[0], s[1], s[2]);
          const int fi = face_index(i, si), fj = face_index(j, sj);
          add_crease(a, e, face_of(fi), normal_of(fi), face_of(fj), normal_of(fj));
        }
    }
    for (int sx : {1, -1})
      for (int sy : {1, -1})
        for (int sz : {1, -1}) {
          Vertex v{b.name + " (" + (sx > 0 ? "+" : "-") + (sy > 0 ? "+" : "-") + (sz > 0 ? "+" : "-") + ")",
                   corner(sx, sy, sz),
                   {},
                   {}};
          for (const int f : {face_index(0, sx), face_index(1, sy), face_index(2, sz)}) {
            v.faces.push_back(face_of(f));
            v.normals.push_back(normal_of(f));
          }
          vertices.push_back(std::move(v));
        }
    json rot = json::array();
    for (int r = 0; r < 3; ++r) rot.push_back({b.R(r, 0), b.R(r, 1), b.R(r, 2)});
    json faces = json::object();
    for (int k = 0; k < 6; ++k) faces[kFaceNames[k]] = b.faces[static_cast<size_t>(k)];
    json j = {{"type", "box"},   {"name", b.name}, {"centre", to_json(b.centre)}, {"half_extents", to_json(b.half)},
              {"rotation", rot}, {"faces", faces}};
    if (support >= 0) j["hidden_face"] = {{"face", kFaceNames[support]}, {"on", support_face}};
    primitives.push_back(j);
    b.Rt = b.R.t();
    boxes.push_back(std::move(b));
  }

  // A pocket in plane `pi`: its five faces, creases and vertices.
  void add_recess(size_t pi, double u_min, double u_max, double v_min, double v_max, double depth) {
    Plane& pl = planes[pi];
    const std::string base = pl.name + " recess";
    Recess r{u_min,
             u_max,
             v_min,
             v_max,
             depth,
             add_face(base + " floor"),
             add_face(base + " side u_min"),
             add_face(base + " side u_max"),
             add_face(base + " side v_min"),
             add_face(base + " side v_max")};
    auto at = [&](double u, double v, double w) { return pl.origin + u * pl.u_axis + v * pl.v_axis - w * pl.normal; };
    // Inner normals: each side wall faces into the pocket.
    const int side_u[2] = {r.side_u_min, r.side_u_max}, side_v[2] = {r.side_v_min, r.side_v_max};
    const V3 n_u[2] = {pl.u_axis, -pl.u_axis}, n_v[2] = {pl.v_axis, -pl.v_axis};
    const double us[2] = {u_min, u_max}, vs[2] = {v_min, v_max};
    for (int a = 0; a < 2; ++a) {
      for (const double w : {0.0, depth}) {
        const int top = w == 0 ? pl.face : r.floor;
        add_crease(at(us[a], v_min, w), at(us[a], v_max, w), top, pl.normal, side_u[a], n_u[a]);
        add_crease(at(u_min, vs[a], w), at(u_max, vs[a], w), top, pl.normal, side_v[a], n_v[a]);
      }
      for (int b = 0; b < 2; ++b) {
        add_crease(at(us[a], vs[b], 0), at(us[a], vs[b], depth), side_u[a], n_u[a], side_v[b], n_v[b]);
        for (const double w : {0.0, depth})
          vertices.push_back(
              {base + (w == 0 ? " rim (" : " floor (") + (a ? "u_max" : "u_min") + ", " + (b ? "v_max" : "v_min") + ")",
               at(us[a], vs[b], w),
               {w == 0 ? pl.face : r.floor, side_u[a], side_v[b]},
               {pl.normal, n_u[a], n_v[b]}});
      }
    }
    pl.recesses.push_back(r);
  }

  void add_cylinder(Cylinder c) {
    c.side = add_face(c.name + " side");
    c.cap_minus = add_face(c.name + " cap -");
    c.cap_plus = add_face(c.name + " cap +");
    // The rims are creases.
    constexpr int kChords = kRimChords;
    for (const double sign : {-1.0, 1.0}) {
      const V3 centre = c.centre + sign * c.length / 2 * c.axis;
      auto rim = [&](int i) {
        const double phi = 2 * std::numbers::pi * i / kChords;
        return std::pair(centre + c.radius * (std::cos(phi) * c.e1 + std::sin(phi) * c.e2),
                         V3(std::cos(phi) * c.e1 + std::sin(phi) * c.e2));
      };
      for (int i = 0; i < kChords; ++i) {
        const auto [a, na] = rim(i);
        const auto [b, nb] = rim(i + 1);
        creases.push_back({a, b, c.side, sign < 0 ? c.cap_minus : c.cap_plus, unit(na + nb), sign * c.axis});
      }
      crease_json.push_back(
          {{"faces", {c.side, sign < 0 ? c.cap_minus : c.cap_plus}},
           {"circle", {{"centre", to_json(centre)}, {"normal", to_json(c.axis)}, {"radius", c.radius}}}});
    }
    primitives.push_back({{"type", "cylinder"},
                          {"name", c.name},
                          {"point", to_json(c.centre)},
                          {"direction", to_json(c.axis)},
                          {"radius", c.radius},
                          {"length", c.length},
                          {"faces", {{"side", c.side}, {"cap-", c.cap_minus}, {"cap+", c.cap_plus}}}});
    cylinders.push_back(std::move(c));
  }
};

namespace {

using World = SynthRenderer::World;

json plane_json(const Plane& p) {
  json recesses = json::array();
  for (const Recess& r : p.recesses)
    recesses.push_back({{"u_min", r.u_min},
                        {"u_max", r.u_max},
                        {"v_min", r.v_min},
                        {"v_max", r.v_max},
                        {"depth", r.depth},
                        {"faces",
                         {{"floor", r.floor},
                          {"side_u_min", r.side_u_min},
                          {"side_u_max", r.side_u_max},
                          {"side_v_min", r.side_v_min},
                          {"side_v_max", r.side_v_max}}}});
  json j = {{"type", "plane"},
            {"name", p.name},
            {"face", p.face},
            {"point", to_json(p.origin)},
            {"normal", to_json(p.normal)},
            {"origin", to_json(p.origin)},
            {"u_axis", to_json(p.u_axis)},
            {"v_axis", to_json(p.v_axis)}};
  if (!recesses.empty()) j["recesses"] = recesses;
  return j;
}

// BOX: the camera looks down at a ground plane; a box rests on it, turned about the
// plane's normal so that its top and two sides are seen.
void build_box(World& w) {
  const double pitch = deg(35), yaw = deg(45), dist = 1.35;  // dist: along the optical axis to the ground
  const V3 up(0, -std::cos(pitch), -std::sin(pitch)), fwd(0, -std::sin(pitch), std::cos(pitch)), right(1, 0, 0);
  w.add_plane({"ground", 0, V3(0, 0, dist), right, fwd, up, {}});
  Box b;
  b.name = "box";
  b.half = V3(0.15, 0.125, 0.10);  // 0.30 wide, 0.25 high, 0.20 deep
  const V3 ex = std::cos(yaw) * right + std::sin(yaw) * fwd, ey = -up, ez = ex.cross(ey);
  b.R = cv::Matx33d(ex[0], ey[0], ez[0], ex[1], ey[1], ez[1], ex[2], ey[2], ez[2]);
  b.centre = V3(0, 0, dist) - 0.08 * fwd + b.half[1] * up;
  w.add_box(b, /*+y rests on the ground*/ 2, w.planes[0].face, up);
}

// PIPE: a long cylinder across the view, its caps out of the image, in front of a
// dark background wall.
void build_pipe(World& w) {
  // Turned by 10 degrees about the vertical, so that its disparity (~40 px) is not
  // one integer everywhere.
  const double yaw = deg(10);
  w.add_plane({"background",
               0,
               V3(0, 0, 2.9),
               V3(std::cos(yaw), 0, std::sin(yaw)),
               V3(0, 1, 0),
               V3(std::sin(yaw), 0, -std::cos(yaw)),
               {}},
              0.5);
  Cylinder c;
  c.name = "pipe";
  c.centre = V3(0, 0.03, 1.2);
  c.axis = unit(V3(std::cos(deg(8)), std::sin(deg(8)), 0.06));
  c.e1 = unit(c.axis.cross(V3(0, 0, 1)));
  c.e2 = c.axis.cross(c.e1);
  c.radius = 0.15;
  c.length = 2.4;
  w.add_cylinder(c);
}

// WALL: a wall turned about the vertical axis, with a raised rectangle (upper right)
// and a recessed one (lower left), placed so that one vertical and one horizontal
// side of each are seen.
void build_wall(World& w) {
  const double yaw = deg(25), dist = 1.3;
  const V3 u(std::cos(yaw), 0, std::sin(yaw)), v(0, 1, 0), n(std::sin(yaw), 0, -std::cos(yaw));
  const V3 origin(0, 0, dist);
  w.add_plane({"wall", 0, origin, u, v, n, {}});
  const double height = 0.04, depth = 0.04;
  const double ru[2] = {0.08, 0.50}, rv[2] = {-0.40, -0.16};
  Box b;
  b.name = "raised";
  b.half = V3((ru[1] - ru[0]) / 2, (rv[1] - rv[0]) / 2, height / 2);
  b.R = cv::Matx33d(u[0], v[0], -n[0], u[1], v[1], -n[1], u[2], v[2], -n[2]);  // local +z into the wall
  b.centre = origin + (ru[0] + ru[1]) / 2 * u + (rv[0] + rv[1]) / 2 * v + height / 2 * n;
  w.add_box(b, /*+z stands on the wall*/ 4, w.planes[0].face, n);
  w.primitives.back()["plane_rect"] = {{"plane", "wall"}, {"u_min", ru[0]}, {"u_max", ru[1]},
                                       {"v_min", rv[0]},  {"v_max", rv[1]}, {"height", height}};
  w.add_recess(0, -0.50, -0.10, 0.16, 0.36, depth);
}

}  // namespace

std::string_view to_string(SynthScene s) {
  switch (s) {
    case SynthScene::Box: return "box";
    case SynthScene::Pipe: return "pipe";
    case SynthScene::Wall: return "wall";
  }
  return "box";
}

std::optional<SynthScene> synth_scene_from_string(std::string_view name) {
  for (SynthScene s : {SynthScene::Box, SynthScene::Pipe, SynthScene::Wall})
    if (to_string(s) == name) return s;
  return std::nullopt;
}

SynthCamera SynthCamera::with_size(int width, int height) {
  SynthCamera c;
  c.f = SynthCamera{}.f * width / SynthCamera{}.width;
  c.width = width;
  c.height = height;
  c.cx = (width - 1) / 2.0;
  c.cy = (height - 1) / 2.0;
  return c;
}

StereoCalibration synth_calibration(const SynthCamera& cam) {
  StereoCalibration c;
  c.image_size = cv::Size(cam.width, cam.height);
  const cv::Matx33d K(cam.f, 0, cam.cx, 0, cam.f, cam.cy, 0, 0, 1);
  c.M1 = cv::Mat(K).clone();
  c.M2 = cv::Mat(K).clone();
  c.D1 = cv::Mat::zeros(1, 5, CV_64F);
  c.D2 = cv::Mat::zeros(1, 5, CV_64F);
  c.R = cv::Mat::eye(3, 3, CV_64F);
  c.T = (cv::Mat_<double>(3, 1) << -cam.baseline, 0, 0);
  c.R1 = cv::Mat::eye(3, 3, CV_64F);
  c.R2 = cv::Mat::eye(3, 3, CV_64F);
  c.P1 = cv::Mat::zeros(3, 4, CV_64F);
  c.M1.copyTo(c.P1(cv::Rect(0, 0, 3, 3)));
  c.P2 = c.P1.clone();
  c.P2.at<double>(0, 3) = -cam.f * cam.baseline;
  c.Q = (cv::Mat_<double>(4, 4) << 1, 0, 0, -cam.cx, 0, 1, 0, -cam.cy, 0, 0, 0, cam.f, 0, 0, 1.0 / cam.baseline, 0);
  return c;
}

SynthRenderer::SynthRenderer(const SynthOptions& options) : options_(options) {
  const SynthCamera& cam = options_.camera;
  if (cam.width < 16 || cam.height < 16 || !(cam.f > 0) || !(cam.baseline > 0))
    throw InputError("synth", "bad camera: " + std::to_string(cam.width) + "x" + std::to_string(cam.height) + ", f " +
                                  std::to_string(cam.f) + ", B " + std::to_string(cam.baseline));
  if (options_.supersampling < 1) throw InputError("synth", "supersampling must be at least 1");
  auto world = std::make_unique<World>();
  World& w = *world;
  w.scene = options_.scene;
  w.camera = cam;
  w.texture_seed = static_cast<uint32_t>(pipeline::mix_seed(options_.seed, 0x7465787475726521ull));  // "texture!"
  switch (options_.scene) {
    case SynthScene::Box: build_box(w); break;
    case SynthScene::Pipe: build_pipe(w); break;
    case SynthScene::Wall: build_wall(w); break;
  }
  calibration_ = synth_calibration(cam);

  // Ground truth: one ray through each left pixel centre.
  const cv::Size size(cam.width, cam.height);
  drivers::GroundTruth& gt = truth_;
  gt.depth.create(size, CV_32FC1);
  gt.disparity.create(size, CV_32FC1);
  gt.normals.create(size, CV_32FC3);
  gt.faces.create(size, CV_16UC1);
  const float inf = std::numeric_limits<float>::infinity();
  cv::parallel_for_(cv::Range(0, cam.height), [&](const cv::Range& rows) {
    for (int v = rows.start; v < rows.end; ++v) {
      auto* depth = gt.depth.ptr<float>(v);
      auto* disp = gt.disparity.ptr<float>(v);
      auto* normal = gt.normals.ptr<cv::Vec3f>(v);
      auto* face = gt.faces.ptr<uint16_t>(v);
      for (int u = 0; u < cam.width; ++u) {
        const Hit h = w.trace(V3(0, 0, 0), V3((u - cam.cx) / cam.f, (v - cam.cy) / cam.f, 1));
        if (h.face == 0) {
          depth[u] = disp[u] = inf;
          normal[u] = cv::Vec3f(0, 0, 0);
          face[u] = 0;
          continue;
        }
        depth[u] = static_cast<float>(h.t);
        disp[u] = static_cast<float>(cam.f * cam.baseline / h.t);
        normal[u] = cv::Vec3f(h.normal);
        face[u] = static_cast<uint16_t>(h.face);
      }
    }
  });

  // Sharp edges: the creases, sampled every <= 1/8 px in the image, where both faces
  // turn towards the camera (else the crease is a silhouette) and nothing hides them;
  // each sample marks the pixel it rounds to.
  gt.edges = cv::Mat::zeros(size, CV_8UC1);
  const cv::Rect frame(0, 0, cam.width, cam.height);
  std::vector<int> crease_pixels;
  for (const Crease& c : w.creases) {
    int marked = 0;
    if (c.a[2] > 0 && c.b[2] > 0) {
      const int n = static_cast<int>(std::ceil(8 * cv::norm(w.project(c.b) - w.project(c.a)))) + 1;
      for (int i = 0; i <= n; ++i) {
        const V3 p = c.a + (c.b - c.a) * (static_cast<double>(i) / n);
        if (!faces_camera(c.n0, p) || !faces_camera(c.n1, p) || !w.visible(p)) continue;
        const cv::Point2d q = w.project(p);
        const cv::Point px(static_cast<int>(std::lround(q.x)), static_cast<int>(std::lround(q.y)));
        if (!frame.contains(px)) continue;
        // The pixel must see one of the two faces: where a crease runs into a silhouette
        // its last point can round to a pixel of the surface behind.
        const int seen = gt.faces.at<uint16_t>(px);
        if (seen != c.face0 && seen != c.face1) continue;
        marked += gt.edges.at<uint8_t>(px) == 0;
        gt.edges.at<uint8_t>(px) = 255;
      }
    }
    crease_pixels.push_back(marked);
  }

  // Corners: vertices where three or more creases meet, every face there turned
  // towards the camera and the vertex itself not hidden.
  gt.corners = cv::Mat::zeros(size, CV_8UC1);
  json vertices = json::array();
  for (const Vertex& vx : w.vertices) {
    bool corner = vx.faces.size() >= 3 && vx.p[2] > 0 && w.visible(vx.p);
    for (const V3& n : vx.normals) corner = corner && faces_camera(n, vx.p);
    const cv::Point2d q = w.project(vx.p);
    const cv::Point px(static_cast<int>(std::lround(q.x)), static_cast<int>(std::lround(q.y)));
    corner = corner && frame.contains(px);
    if (corner) gt.corners.at<uint8_t>(px) = 255;
    vertices.push_back(
        {{"name", vx.name}, {"point", to_json(vx.p)}, {"faces", vx.faces}, {"pixel", {q.x, q.y}}, {"corner", corner}});
  }

  double max_disp = 0;
  for (int v = 0; v < cam.height; ++v)
    for (int u = 0; u < cam.width; ++u)
      if (std::isfinite(gt.disparity.at<float>(v, u)))
        max_disp = std::max<double>(max_disp, gt.disparity.at<float>(v, u));
  num_disparities_ = static_cast<int>(std::ceil((max_disp + 8) / 16)) * 16;

  json faces = json::array();
  for (size_t i = 1; i < w.face_names.size(); ++i) faces.push_back({{"id", i}, {"name", w.face_names[i]}});
  json primitives = json::array();
  for (const Plane& p : w.planes) primitives.push_back(plane_json(p));
  for (const auto& p : w.primitives) primitives.push_back(p);
  // Per crease: how many edge pixels it marked (0: hidden or a silhouette). Circles
  // (cylinder rims) are summed over their chords.
  size_t next = 0;
  for (auto& c : w.crease_json) {
    const size_t count = c.contains("circle") ? kRimChords : 1;
    int sum = 0;
    for (size_t i = 0; i < count && next < crease_pixels.size(); ++i) sum += crease_pixels[next++];
    c["edge_pixels"] = sum;
  }
  gt.scene = {{"format", "stipple-synth-scene"},
              {"version", 1},
              {"scene", to_string(options_.scene)},
              {"frame", "rectified left camera: x right, y down, z forward; metres"},
              {"camera",
               {{"f", cam.f},
                {"cx", cam.cx},
                {"cy", cam.cy},
                {"baseline", cam.baseline},
                {"width", cam.width},
                {"height", cam.height}}},
              {"seed", options_.seed},
              {"light", to_json(w.light)},
              {"faces", faces},
              {"primitives", primitives},
              {"creases", w.crease_json},
              {"vertices", vertices},
              {"num_disparities", num_disparities_}};
  world_ = std::move(world);
}

SynthRenderer::~SynthRenderer() = default;
SynthRenderer::SynthRenderer(SynthRenderer&&) noexcept = default;
SynthRenderer& SynthRenderer::operator=(SynthRenderer&&) noexcept = default;

cv::Mat SynthRenderer::render(Side side, uint64_t pair) const {
  const World& w = *world_;
  const SynthCamera& cam = w.camera;
  const int n = options_.supersampling;
  const V3 origin(side == Side::Left ? 0.0 : cam.baseline, 0, 0);
  cv::Mat img(cam.height, cam.width, CV_32FC1);
  cv::parallel_for_(cv::Range(0, cam.height), [&](const cv::Range& rows) {
    for (int v = rows.start; v < rows.end; ++v) {
      auto* out = img.ptr<float>(v);
      for (int u = 0; u < cam.width; ++u) {
        double sum = 0;
        for (int j = 0; j < n; ++j)
          for (int i = 0; i < n; ++i) {
            // Sub-pixel sample centres of an n x n grid over the pixel's square.
            const double su = u + (i + 0.5) / n - 0.5, sv = v + (j + 0.5) / n - 0.5;
            const V3 d((su - cam.cx) / cam.f, (sv - cam.cy) / cam.f, 1);
            const Hit h = w.trace(origin, d);
            sum += h.face ? w.radiance(h, d) : kMissGray;
          }
        out[u] = static_cast<float>(sum / (n * n));
      }
    }
  });
  if (options_.noise_sigma > 0) {
    const uint64_t frame_seed = pipeline::mix_seed(options_.seed, pair);
    cv::RNG rng(pipeline::mix_seed(frame_seed, side == Side::Left ? 0 : 1));
    cv::Mat noise(img.size(), CV_32FC1);
    rng.fill(noise, cv::RNG::NORMAL, 0.0, options_.noise_sigma);
    img += noise;
  }
  cv::Mat out;
  img.convertTo(out, CV_8UC1);  // rounds and saturates
  return out;
}

void write_synth_capture(const std::filesystem::path& dir, const SynthRenderer& renderer, int pairs,
                         const std::function<void(int)>& on_pair) {
  if (pairs < 1) throw InputError("synth", "pairs must be at least 1, got " + std::to_string(pairs));
  drivers::CaptureManifest m;
  m.rig = "synth-" + std::string(to_string(renderer.options().scene));
  m.clock = Clock::HostMonotonic;
  m.cameras[0] = {"synth-left", "Mono8", 8};
  m.cameras[1] = {"synth-right", "Mono8", 8};
  m.num_disparities = renderer.num_disparities();
  drivers::CaptureWriter writer(dir, m, renderer.calibration());
  drivers::write_ground_truth(dir, renderer.ground_truth());
  constexpr int64_t kStart = 1'000'000'000, kSecond = 1'000'000'000, kFps = 30;
  for (int k = 0; k < pairs; ++k) {
    const auto index = static_cast<uint64_t>(k);
    FramePair p;
    p.capture_id = index;
    p.timestamp_ns = kStart + k * kSecond / kFps;
    p.clock = Clock::HostMonotonic;
    p.host_arrival_ns = p.timestamp_ns;
    for (Frame* f : {&p.left, &p.right}) {
      f->side = f == &p.left ? Side::Left : Side::Right;
      f->image = renderer.render(f->side, index);
      f->frame_id = index + 1;  // GigE convention: 0 is no id
      f->timestamp_ns = p.timestamp_ns;
      f->clock = p.clock;
      f->host_arrival_ns = p.timestamp_ns;
    }
    writer.append(p);
    if (on_pair) on_pair(k);
  }
}

}  // namespace stipple::tools
