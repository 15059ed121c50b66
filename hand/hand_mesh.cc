#include "hand/hand_mesh.h"

#include <algorithm>
#include <cmath>
#include <cstdint>
#include <map>
#include <mutex>
#include <stdexcept>
#include <unordered_map>
#include <utility>

#include "core/check.h"
#include "core/units.h"

namespace handfit {

void HandMeshOptions::Check() const {
  HANDFIT_CHECK(std::isfinite(marker_radius_mm) && marker_radius_mm > 0.0 && marker_radius_mm <= 50.0,
                "marker radius " << marker_radius_mm << " mm outside (0, 50] mm");
  HANDFIT_CHECK(std::isfinite(grid_spacing_mm) && grid_spacing_mm >= 0.5 && grid_spacing_mm <= 10.0,
                "mesh grid spacing " << grid_spacing_mm << " mm outside [0.5, 10] mm");
  HANDFIT_CHECK(marker_subdivisions >= 0 && marker_subdivisions <= 5,
                "marker sphere subdivisions " << marker_subdivisions << " outside [0, 5]");
  HANDFIT_CHECK(std::isfinite(palm_blend_mm) && palm_blend_mm >= 0.0 && palm_blend_mm <= 30.0,
                "palm blend " << palm_blend_mm << " mm outside [0, 30] mm");
  HANDFIT_CHECK(std::isfinite(joint_blend_mm) && joint_blend_mm >= 0.0 && joint_blend_mm <= 30.0,
                "joint blend " << joint_blend_mm << " mm outside [0, 30] mm");
  HANDFIT_CHECK(std::isfinite(skin_band_mm) && skin_band_mm > 0.0 && skin_band_mm <= 30.0,
                "skinning band " << skin_band_mm << " mm outside (0, 30] mm");
}

namespace {

using Eigen::Vector2d;
using Eigen::Vector3d;

// ---------------------------------------------------------------------------------------------
// Shape parameters at scale 1 (mm). docs/mesh.md tabulates them.

// Phalanx radii at (MCP, PIP, DIP, tip) for fingers II-V, and (CMC, MCP, IP, tip) for the thumb.
constexpr std::array<std::array<double, 4>, kNumFingers> kRadiiMm = {{
    {13.0, 10.5, 9.5, 8.5},  // thumb: metacarpal (thenar) at CMC, MCP, IP, tip
    {9.5, 8.8, 7.9, 7.1},    // index
    {9.8, 9.1, 8.1, 7.3},    // middle
    {9.2, 8.5, 7.6, 6.9},    // ring
    {8.2, 7.6, 6.8, 6.2},    // little
}};

// Palm and wrist slab: inner outlines in the wrist frame's (x distal, z radial) plane; the
// surface is these outlines offset by kSlabRoundMm. Both convex, listed clockwise in (x, z).
constexpr double kSlabRoundMm = 10.0;
constexpr double kOutlineBlendMm = 14.0;
const std::vector<Vector2d>& PalmOutline() {
  static const std::vector<Vector2d> outline = {
      {12, 20}, {60, 24}, {86, 20}, {92, 4}, {93, -4}, {88, -20}, {78, -31}, {58, -36}, {20, -27}, {12, -22}};
  return outline;
}
const std::vector<Vector2d>& WristOutline() {
  static const std::vector<Vector2d> outline = {{-38, 17}, {18, 19}, {18, -19}, {-38, -17}};
  return outline;
}
// Volar (+y) and dorsal (-y) surfaces of the slab as functions of x: the volar surface is flat
// at the marker height (marker sites a and b lie on it) up to kVolarFlatEndMm, then thins
// towards the knuckles.
constexpr double kVolarFlatEndMm = 62.0;
constexpr double kKnuckleXMm = 100.0;
constexpr double kVolarAtKnucklesMm = 11.5;
constexpr double kDorsalAtWristMm = -14.0;
constexpr double kDorsalAtKnucklesMm = -11.0;

// The pose in which the implicit surface is meshed: fingers spread and straight, the thumb
// abducted away from the palm, so that no two parts touch (the surface is then a sphere
// topologically and the skinning weights separate the fingers).
HandPose MeshPose() {
  HandPose pose;
  pose[kThumbCmcRot] = DegToRad(10.0);
  pose[kThumbCmcFlex] = DegToRad(40.0);
  pose[kIndexMcpAbd] = DegToRad(9.0);
  pose[kRingMcpAbd] = DegToRad(-7.0);
  pose[kLittleMcpAbd] = DegToRad(-15.0);
  for (Finger f : {Finger::kIndex, Finger::kMiddle, Finger::kRing, Finger::kLittle}) {
    pose[FirstDof(f) + 1] = DegToRad(4.0);
    pose[FirstDof(f) + 2] = DegToRad(6.0);
    pose[FirstDof(f) + 3] = DegToRad(4.0);
  }
  pose[kThumbMcpFlex] = DegToRad(5.0);
  pose[kThumbIp] = DegToRad(5.0);
  return pose;
}

// Polynomial smooth minimum (quadratic); k = 0 gives min. Never above min(a, b), equal to it
// when |a - b| >= k.
double SmoothMin(double a, double b, double k) {
  if (k <= 0.0) return std::min(a, b);
  const double h = std::max(k - std::abs(a - b), 0.0) / k;
  return std::min(a, b) - h * h * k * 0.25;
}

// Signed distance to a convex or concave polygon (Inigo Quilez's sdPolygon).
double PolygonDistance(const std::vector<Vector2d>& v, const Vector2d& p) {
  double d = (p - v[0]).squaredNorm();
  double s = 1.0;
  const size_t n = v.size();
  for (size_t i = 0, j = n - 1; i < n; j = i, ++i) {
    const Vector2d e = v[j] - v[i];
    const Vector2d w = p - v[i];
    const Vector2d b = w - e * std::clamp(w.dot(e) / e.dot(e), 0.0, 1.0);
    d = std::min(d, b.squaredNorm());
    const bool c0 = p.y() >= v[i].y(), c1 = p.y() < v[j].y(), c2 = e.x() * w.y() > e.y() * w.x();
    if ((c0 && c1 && c2) || (!c0 && !c1 && !c2)) s = -s;
  }
  return s * std::sqrt(d);
}

// A tapered capsule from a (radius ra) to b (radius rb): the convex hull of two spheres.
struct RoundCone {
  Vector3d a, b;
  double ra = 0.0, rb = 0.0;
  int frame = 0;  // kinematic frame the phalanx is rigidly attached to

  // Exact signed distance (Inigo Quilez's sdRoundCone); needs |b - a| > |ra - rb|.
  double Distance(const Vector3d& p) const {
    const Vector3d ba = b - a;
    const double l2 = ba.squaredNorm();
    const double rr = ra - rb;
    const double a2 = l2 - rr * rr;
    const double il2 = 1.0 / l2;
    const Vector3d pa = p - a;
    const double y = pa.dot(ba);
    const double z = y - l2;
    const double x2 = (pa * l2 - ba * y).squaredNorm();
    const double y2 = y * y * l2;
    const double z2 = z * z * l2;
    const double k = (rr > 0 ? 1.0 : rr < 0 ? -1.0 : 0.0) * rr * rr * x2;
    if ((z > 0 ? 1.0 : z < 0 ? -1.0 : 0.0) * a2 * z2 > k) return std::sqrt(x2 + z2) * il2 - rb;
    if ((y > 0 ? 1.0 : y < 0 ? -1.0 : 0.0) * a2 * y2 < k) return std::sqrt(x2 + y2) * il2 - ra;
    return (std::sqrt(x2 * a2 * il2) + y * rr) * il2 - ra;
  }
};

// The implicit hand: negative inside. Primitive 0 is the palm/wrist slab (wrist frame), then
// three phalanges per finger in finger order (thumb: metacarpal, proximal, distal).
class HandField {
 public:
  static constexpr int kNumPrimitives = 1 + 3 * kNumFingers;

  // `model` must be a right hand (BuildHandMesh mirrors a left one afterwards).
  HandField(const HandModel& model, const HandKinematics& kin, const HandMeshOptions& options)
      : scale_(model.scale().uniform),
        length_scale_(scale_ * (model.shape().palm_length_mm / kDefaultShape.palm_length_mm)),
        palm_blend_mm_(options.palm_blend_mm * scale_), joint_blend_mm_(options.joint_blend_mm * scale_) {
    // The slab's outlines follow the shape's palm length (x) and width (z).
    const Vector2d outline_scale(length_scale_, scale_ * (model.shape().palm_width_mm / kDefaultShape.palm_width_mm));
    for (const Vector2d& v : PalmOutline()) palm_outline_.push_back(outline_scale.cwiseProduct(v));
    for (const Vector2d& v : WristOutline()) wrist_outline_.push_back(outline_scale.cwiseProduct(v));
    volar_flat_mm_ = model.PalmMarkerInWrist().y();
    for (Finger f : kAllFingers) {
      const int i = FingerIndex(f);
      // Thickness follows the uniform scale and, damped, the finger's own length against the
      // default hand's (shape and per-finger scale).
      const double length_ratio = model.shape().FingerLengthMm(f) / kDefaultShape.FingerLengthMm(f);
      const double s = scale_ * std::sqrt(model.scale().finger[i] * length_ratio);
      std::array<Vector3d, 4> joints;
      std::array<int, 3> frames;
      if (f == Finger::kThumb) {
        joints = {kin.keypoints[1], kin.keypoints[2], kin.keypoints[3], kin.keypoints[4]};
        frames = {FrameIndex(f, 2), FrameIndex(f, 4), FrameIndex(f, 5)};
      } else {
        const int first = 1 + 4 * i;
        joints = {kin.keypoints[first], kin.keypoints[first + 1], kin.keypoints[first + 2], kin.keypoints[first + 3]};
        frames = {FrameIndex(f, 3), FrameIndex(f, 4), FrameIndex(f, 5)};
      }
      std::array<double, 4> r;
      for (int j = 0; j < 4; ++j) r[j] = kRadiiMm[i][j] * s;
      // Keep every phalanx a proper tapered capsule: radii at most 0.45 of the adjacent lengths.
      for (int j = 0; j < 3; ++j) {
        const double len = (joints[j + 1] - joints[j]).norm();
        r[j] = std::min(r[j], 0.9 * len);
        r[j + 1] = std::min(r[j + 1], 0.45 * len);
      }
      for (int j = 0; j < 3; ++j) {
        RoundCone& cone = cones_[3 * i + j];
        cone.a = joints[j];
        cone.ra = r[j];
        cone.rb = r[j + 1];
        cone.frame = frames[j];
        if (j < 2) {
          cone.b = joints[j + 1];
        } else {
          // The end cap touches the tip keypoint: the surface ends exactly at the tip.
          const Vector3d dir = (joints[3] - joints[2]).normalized();
          cone.b = joints[3] - r[3] * dir;
        }
        HANDFIT_CHECK((cone.b - cone.a).norm() > std::abs(cone.ra - cone.rb) + 1e-6,
                      FingerName(f) << " phalanx " << j << " too short for its radii in the mesh");
      }
    }
  }

  double Palm(const Vector3d& p) const {
    const Vector2d xz(p.x(), p.z());
    const double d2 = SmoothMin(PolygonDistance(palm_outline_, xz), PolygonDistance(wrist_outline_, xz),
                                kOutlineBlendMm * scale_);
    const double x = p.x() / length_scale_;
    const double t_volar = std::clamp((x - kVolarFlatEndMm) / (kKnuckleXMm - kVolarFlatEndMm), 0.0, 1.0);
    const double t_dorsal = std::clamp(x / kKnuckleXMm, 0.0, 1.0);
    const double smooth_volar = t_volar * t_volar * (3.0 - 2.0 * t_volar);
    const double smooth_dorsal = t_dorsal * t_dorsal * (3.0 - 2.0 * t_dorsal);
    const double volar = volar_flat_mm_ + (kVolarAtKnucklesMm * scale_ - volar_flat_mm_) * smooth_volar;
    const double dorsal = scale_ * (kDorsalAtWristMm + (kDorsalAtKnucklesMm - kDorsalAtWristMm) * smooth_dorsal);
    const double centre = 0.5 * (volar + dorsal);
    const double half = 0.5 * (volar - dorsal);
    const double round = kSlabRoundMm * scale_;
    const double dy = std::abs(p.y() - centre) - (half - round);
    const double outside = Vector2d(std::max(d2, 0.0), std::max(dy, 0.0)).norm();
    return outside + std::min(std::max(d2, dy), 0.0) - round;
  }

  double Primitive(int index, const Vector3d& p) const { return index == 0 ? Palm(p) : cones_[index - 1].Distance(p); }
  int PrimitiveFrame(int index) const { return index == 0 ? 0 : cones_[index - 1].frame; }

  double Value(const Vector3d& p) const {
    double value = Palm(p);
    for (int i = 0; i < kNumFingers; ++i) {
      const double d0 = cones_[3 * i].Distance(p);
      const double d1 = cones_[3 * i + 1].Distance(p);
      const double d2 = cones_[3 * i + 2].Distance(p);
      const double finger = SmoothMin(d0, SmoothMin(d1, d2, joint_blend_mm_), joint_blend_mm_);
      value = SmoothMin(value, finger, palm_blend_mm_);
    }
    return value;
  }

  Vector3d Gradient(const Vector3d& p, double step_mm) const {
    Vector3d g;
    for (int a = 0; a < 3; ++a) {
      Vector3d e = Vector3d::Zero();
      e[a] = step_mm;
      g[a] = (Value(p + e) - Value(p - e)) / (2.0 * step_mm);
    }
    return g;
  }

  // Axis-aligned bounds of the union of primitives (mm).
  void Bounds(Vector3d* lo, Vector3d* hi) const {
    *lo = Vector3d::Constant(1e30);
    *hi = Vector3d::Constant(-1e30);
    const double round = kSlabRoundMm * scale_;
    for (const auto* outline : {&palm_outline_, &wrist_outline_}) {
      for (const Vector2d& v : *outline) {
        *lo = lo->cwiseMin(Vector3d(v.x() - round, -20.0 * scale_, v.y() - round));
        *hi = hi->cwiseMax(Vector3d(v.x() + round, 20.0 * scale_, v.y() + round));
      }
    }
    for (const RoundCone& c : cones_) {
      *lo = lo->cwiseMin(c.a - Vector3d::Constant(c.ra)).cwiseMin(c.b - Vector3d::Constant(c.rb));
      *hi = hi->cwiseMax(c.a + Vector3d::Constant(c.ra)).cwiseMax(c.b + Vector3d::Constant(c.rb));
    }
  }

 private:
  inline static const HandShape kDefaultShape = HandShape::Default();
  double scale_;
  double length_scale_;  // uniform scale x the shape's palm length against the default's
  double palm_blend_mm_;
  double joint_blend_mm_;
  double volar_flat_mm_ = 14.0;
  std::vector<Vector2d> palm_outline_;
  std::vector<Vector2d> wrist_outline_;
  std::array<RoundCone, 3 * kNumFingers> cones_;
};

struct SurfaceNet {
  std::vector<Vector3d> positions;
  std::vector<Eigen::Vector3i> triangles;
};

// Surface nets (dual contouring with the mass point of the edge crossings) on a regular grid,
// each vertex then projected onto the zero set by a few Newton steps. Quads are oriented from
// the sign along their grid edge (outward = towards positive values) and split along the
// shorter diagonal.
SurfaceNet MeshZeroSet(const HandField& field, double spacing_mm, const Vector3d& offset) {
  Vector3d lo, hi;
  field.Bounds(&lo, &hi);
  const Vector3d origin = lo - Vector3d::Constant(3.0 * spacing_mm) + offset;
  const Eigen::Vector3i n = ((hi - origin) / spacing_mm).array().ceil().cast<int>() + 4;
  const auto point_index = [&n](int i, int j, int k) -> size_t {
    return (static_cast<size_t>(k) * n.y() + j) * n.x() + i;
  };
  std::vector<float> values(static_cast<size_t>(n.x()) * n.y() * n.z());
  for (int k = 0; k < n.z(); ++k) {
    for (int j = 0; j < n.y(); ++j) {
      for (int i = 0; i < n.x(); ++i) {
        const Vector3d p = origin + spacing_mm * Vector3d(i, j, k);
        float v = static_cast<float>(field.Value(p));
        if (v == 0.0f) v = 1e-7f;  // no grid point exactly on the surface
        values[point_index(i, j, k)] = v;
      }
    }
  }

  // One vertex per cell with a sign change (cells indexed by their lowest corner).
  SurfaceNet net;
  std::vector<int> cell_vertex(values.size(), -1);
  static constexpr int kCorner[8][3] = {{0, 0, 0}, {1, 0, 0}, {0, 1, 0}, {1, 1, 0},
                                        {0, 0, 1}, {1, 0, 1}, {0, 1, 1}, {1, 1, 1}};
  static constexpr int kEdge[12][2] = {{0, 1}, {2, 3}, {4, 5}, {6, 7}, {0, 2}, {1, 3},
                                       {4, 6}, {5, 7}, {0, 4}, {1, 5}, {2, 6}, {3, 7}};
  for (int k = 0; k + 1 < n.z(); ++k) {
    for (int j = 0; j + 1 < n.y(); ++j) {
      for (int i = 0; i + 1 < n.x(); ++i) {
        float corner[8];
        int inside = 0;
        for (int c = 0; c < 8; ++c) {
          corner[c] = values[point_index(i + kCorner[c][0], j + kCorner[c][1], k + kCorner[c][2])];
          inside += corner[c] < 0.0f;
        }
        if (inside == 0 || inside == 8) continue;
        Vector3d sum = Vector3d::Zero();
        int count = 0;
        for (const auto& e : kEdge) {
          const float va = corner[e[0]], vb = corner[e[1]];
          if ((va < 0.0f) == (vb < 0.0f)) continue;
          const double t = va / (va - vb);
          const Vector3d pa(kCorner[e[0]][0], kCorner[e[0]][1], kCorner[e[0]][2]);
          const Vector3d pb(kCorner[e[1]][0], kCorner[e[1]][1], kCorner[e[1]][2]);
          sum += pa + t * (pb - pa);
          ++count;
        }
        Vector3d p = origin + spacing_mm * (Vector3d(i, j, k) + sum / count);
        for (int iter = 0; iter < 4; ++iter) {
          const double v = field.Value(p);
          const Vector3d g = field.Gradient(p, 0.05 * spacing_mm);
          const double g2 = g.squaredNorm();
          if (g2 < 1e-12) break;
          Vector3d step = -v * g / g2;
          if (step.norm() > 0.5 * spacing_mm) step *= 0.5 * spacing_mm / step.norm();
          p += step;
          if (std::abs(v) < 1e-6 * spacing_mm) break;
        }
        cell_vertex[point_index(i, j, k)] = static_cast<int>(net.positions.size());
        net.positions.push_back(p);
      }
    }
  }

  // One quad per grid edge with a sign change, joining the four cells around the edge.
  for (int k = 1; k + 1 < n.z(); ++k) {
    for (int j = 1; j + 1 < n.y(); ++j) {
      for (int i = 1; i + 1 < n.x(); ++i) {
        const float v0 = values[point_index(i, j, k)];
        for (int axis = 0; axis < 3; ++axis) {
          const int b = (axis + 1) % 3, c = (axis + 2) % 3;
          int q[3] = {i, j, k};
          q[axis] += 1;
          const float v1 = values[point_index(q[0], q[1], q[2])];
          if ((v0 < 0.0f) == (v1 < 0.0f)) continue;
          // Cells around the edge, counter-clockwise about +axis: (-b,-c), (0,-c), (0,0), (-b,0).
          int quad[4];
          static constexpr int kAround[4][2] = {{-1, -1}, {0, -1}, {0, 0}, {-1, 0}};
          for (int m = 0; m < 4; ++m) {
            int cell[3] = {i, j, k};
            cell[b] += kAround[m][0];
            cell[c] += kAround[m][1];
            quad[m] = cell_vertex[point_index(cell[0], cell[1], cell[2])];
          }
          if (!(v0 < 0.0f)) std::swap(quad[1], quad[3]);  // outside at the low end: flip
          const double d02 = (net.positions[quad[0]] - net.positions[quad[2]]).squaredNorm();
          const double d13 = (net.positions[quad[1]] - net.positions[quad[3]]).squaredNorm();
          if (d02 <= d13) {
            net.triangles.emplace_back(quad[0], quad[1], quad[2]);
            net.triangles.emplace_back(quad[0], quad[2], quad[3]);
          } else {
            net.triangles.emplace_back(quad[0], quad[1], quad[3]);
            net.triangles.emplace_back(quad[1], quad[2], quad[3]);
          }
        }
      }
    }
  }
  return net;
}

// True when every directed edge occurs once and its reverse once, every vertex's triangle fan
// is a single cycle, the surface is connected and its Euler characteristic is 2 (a sphere).
bool IsClosedSphere(const std::vector<Vector3d>& positions, const std::vector<Eigen::Vector3i>& triangles) {
  const size_t nv = positions.size();
  std::unordered_map<uint64_t, int> directed;
  directed.reserve(triangles.size() * 4);
  const auto key = [](int a, int b) { return (static_cast<uint64_t>(a) << 32) | static_cast<uint32_t>(b); };
  std::vector<std::vector<std::pair<int, int>>> fan(nv);  // per vertex: (next, prev) of each triangle
  for (const Eigen::Vector3i& t : triangles) {
    for (int e = 0; e < 3; ++e) {
      const int a = t[e], b = t[(e + 1) % 3];
      if (a == b) return false;
      if (++directed[key(a, b)] > 1) return false;
      fan[a].emplace_back(b, t[(e + 2) % 3]);
    }
  }
  for (const auto& [k, count] : directed) {
    const int a = static_cast<int>(k >> 32), b = static_cast<int>(k & 0xffffffffu);
    if (directed.find(key(b, a)) == directed.end()) return false;
    (void)count;
  }
  for (size_t v = 0; v < nv; ++v) {
    const auto& f = fan[v];
    if (f.size() < 3) return false;
    std::map<int, int> next_of;  // triangle (v, b, c) links b -> c around v
    for (const auto& [b, c] : f) next_of[b] = c;
    int start = f[0].first, cur = start;
    size_t steps = 0;
    do {
      auto it = next_of.find(cur);
      if (it == next_of.end()) return false;
      cur = it->second;
      ++steps;
    } while (cur != start && steps <= f.size());
    if (steps != f.size()) return false;
  }
  // Connected, and V - E + F = 2.
  std::vector<int> parent(nv);
  for (size_t i = 0; i < nv; ++i) parent[i] = static_cast<int>(i);
  const auto find = [&parent](int x) {
    while (parent[x] != x) x = parent[x] = parent[parent[x]];
    return x;
  };
  for (const Eigen::Vector3i& t : triangles) {
    parent[find(t[0])] = find(t[1]);
    parent[find(t[1])] = find(t[2]);
  }
  int components = 0;
  for (size_t i = 0; i < nv; ++i) components += find(static_cast<int>(i)) == static_cast<int>(i);
  const long euler = static_cast<long>(nv) - static_cast<long>(directed.size() / 2) + static_cast<long>(triangles.size());
  return components == 1 && euler == 2;
}

// Skinning weights from the distance to each primitive's surface: every primitive within
// `band_mm` of the nearest takes weight (1 - excess/band)^2; the four largest are kept.
void ComputeSkinWeights(const HandField& field, double band_mm, HandMeshModel* out) {
  const size_t nv = out->rest_positions.size();
  out->bone_frames.assign(nv, {0, 0, 0, 0});
  out->bone_weights.assign(nv, {1.0f, 0.0f, 0.0f, 0.0f});
  for (size_t v = 0; v < nv; ++v) {
    const Vector3d p = out->rest_positions[v].cast<double>();
    std::array<double, HandField::kNumPrimitives> d;
    double d_min = 1e30;
    for (int i = 0; i < HandField::kNumPrimitives; ++i) {
      d[i] = field.Primitive(i, p);
      d_min = std::min(d_min, d[i]);
    }
    // Weight per frame (several primitives never share a frame, but sum to be safe).
    std::array<double, kNumFrames> w{};
    for (int i = 0; i < HandField::kNumPrimitives; ++i) {
      const double t = 1.0 - (d[i] - d_min) / band_mm;
      if (t > 0.0) w[field.PrimitiveFrame(i)] += t * t;
    }
    std::array<int, kNumFrames> order;
    for (int i = 0; i < kNumFrames; ++i) order[i] = i;
    std::stable_sort(order.begin(), order.end(), [&w](int a, int b) { return w[a] > w[b]; });
    double total = 0.0;
    for (int m = 0; m < kMaxInfluences; ++m) total += w[order[m]];
    for (int m = 0; m < kMaxInfluences; ++m) {
      out->bone_frames[v][m] = static_cast<uint8_t>(w[order[m]] > 0.0 ? order[m] : 0);
      out->bone_weights[v][m] = static_cast<float>(w[order[m]] / total);
    }
  }
}

}  // namespace

// Unit icosphere: an icosahedron subdivided `levels` times, vertices projected to the sphere.
void BuildUnitIcosphere(int levels, std::vector<Eigen::Vector3f>* positions, std::vector<Eigen::Vector3i>* triangles) {
  const float t = (1.0f + std::sqrt(5.0f)) / 2.0f;
  std::vector<Eigen::Vector3f> p = {{-1, t, 0}, {1, t, 0}, {-1, -t, 0}, {1, -t, 0}, {0, -1, t}, {0, 1, t},
                                    {0, -1, -t}, {0, 1, -t}, {t, 0, -1}, {t, 0, 1}, {-t, 0, -1}, {-t, 0, 1}};
  std::vector<Eigen::Vector3i> f = {{0, 11, 5}, {0, 5, 1}, {0, 1, 7}, {0, 7, 10}, {0, 10, 11}, {1, 5, 9}, {5, 11, 4},
                                    {11, 10, 2}, {10, 7, 6}, {7, 1, 8}, {3, 9, 4}, {3, 4, 2}, {3, 2, 6}, {3, 6, 8},
                                    {3, 8, 9}, {4, 9, 5}, {2, 4, 11}, {6, 2, 10}, {8, 6, 7}, {9, 8, 1}};
  for (auto& v : p) v.normalize();
  for (int level = 0; level < levels; ++level) {
    std::map<std::pair<int, int>, int> midpoint;
    const auto mid = [&p, &midpoint](int a, int b) {
      const std::pair<int, int> key(std::min(a, b), std::max(a, b));
      auto it = midpoint.find(key);
      if (it != midpoint.end()) return it->second;
      p.push_back((p[a] + p[b]).normalized());
      midpoint[key] = static_cast<int>(p.size()) - 1;
      return static_cast<int>(p.size()) - 1;
    };
    std::vector<Eigen::Vector3i> next;
    next.reserve(f.size() * 4);
    for (const Eigen::Vector3i& tri : f) {
      const int a = mid(tri[0], tri[1]), b = mid(tri[1], tri[2]), c = mid(tri[2], tri[0]);
      next.emplace_back(tri[0], a, c);
      next.emplace_back(tri[1], b, a);
      next.emplace_back(tri[2], c, b);
      next.emplace_back(a, b, c);
    }
    f = std::move(next);
  }
  *positions = std::move(p);
  *triangles = std::move(f);
}

namespace {

// The mirror image of a right hand's surface (hand/handedness.h): positions mirrored, triangles
// turned over so that they stay counter-clockwise from outside, frames those of the left model.
void MirrorToLeft(const HandModel& left, HandMeshModel* mesh) {
  for (Eigen::Vector3f& p : mesh->rest_positions) p.z() = -p.z();
  for (Eigen::Vector3i& t : mesh->triangles) std::swap(t[1], t[2]);
  const HandKinematics mesh_kin = ForwardKinematics(left, MeshPose());
  for (int i = 0; i < kNumFrames; ++i) mesh->frame_from_rest[i] = mesh_kin.world_from_frame[i].inverse();
}

}  // namespace

HandMeshModel BuildHandMesh(const HandModel& model, const Palette& palette, const HandMeshOptions& options) {
  if (model.side() == Side::kLeft) {
    HandMeshModel mesh = BuildHandMesh(model.OnSide(Side::kRight), palette, options);
    MirrorToLeft(model, &mesh);
    return mesh;
  }
  options.Check();
  const HandKinematics mesh_kin = ForwardKinematics(model, MeshPose());
  const HandField field(model, mesh_kin, options);
  const double spacing_mm = options.grid_spacing_mm * model.scale().uniform;

  // The grid's phase decides nothing but the sampling; if a rare ambiguous cell makes the net
  // non-manifold, shift the grid by a fraction of a cell and mesh again (deterministic).
  SurfaceNet net;
  bool closed = false;
  constexpr int kMaxAttempts = 6;
  for (int attempt = 0; attempt < kMaxAttempts && !closed; ++attempt) {
    const Vector3d offset = spacing_mm * Vector3d(0.137, 0.291, 0.413) * attempt;
    net = MeshZeroSet(field, spacing_mm, offset);
    closed = IsClosedSphere(net.positions, net.triangles);
  }
  if (!closed) throw std::runtime_error(StrCat("BuildHandMesh: surface at grid spacing ", spacing_mm,
                                               " mm is not a closed sphere after ", kMaxAttempts, " grid shifts"));

  HandMeshModel out;
  out.rest_positions.reserve(net.positions.size());
  for (const Vector3d& p : net.positions) out.rest_positions.push_back(p.cast<float>());
  out.triangles = std::move(net.triangles);
  ComputeSkinWeights(field, options.skin_band_mm * model.scale().uniform, &out);
  for (int i = 0; i < kNumFrames; ++i) out.frame_from_rest[i] = mesh_kin.world_from_frame[i].inverse();
  if (!options.exact_marker_spheres) {
    BuildUnitIcosphere(options.marker_subdivisions, &out.unit_sphere_positions, &out.unit_sphere_triangles);
  }
  out.marker_radius_mm = options.marker_radius_mm;
  out.exact_marker_spheres = options.exact_marker_spheres;
  out.skin_srgb = options.skin_srgb;
  for (int m = 0; m < kNumMarkers; ++m) out.marker_srgb[m] = palette[m].srgb;
  return out;
}

void PoseHandMesh(const HandMeshModel& mesh_model, const HandKinematics& kinematics, Mesh* out) {
  const size_t n_skin = mesh_model.rest_positions.size();
  const size_t n_sphere = mesh_model.unit_sphere_positions.size();
  const size_t nv = n_skin + kNumMarkers * n_sphere;
  const size_t n_skin_tris = mesh_model.triangles.size();
  const size_t n_sphere_tris = mesh_model.unit_sphere_triangles.size();

  // Skinning matrices: world_from_frame(pose) * frame_from_rest, in float.
  std::array<Eigen::Matrix3f, kNumFrames> rot;
  std::array<Eigen::Vector3f, kNumFrames> trans;
  for (int i = 0; i < kNumFrames; ++i) {
    const Eigen::Isometry3d world_from_rest = kinematics.world_from_frame[i] * mesh_model.frame_from_rest[i];
    rot[i] = world_from_rest.linear().cast<float>();
    trans[i] = world_from_rest.translation().cast<float>();
  }

  out->positions.resize(nv);
  out->normals.resize(nv);
  for (size_t v = 0; v < n_skin; ++v) {
    const Eigen::Vector3f& p = mesh_model.rest_positions[v];
    const auto& frames = mesh_model.bone_frames[v];
    const auto& weights = mesh_model.bone_weights[v];
    Eigen::Vector3f q = weights[0] * (rot[frames[0]] * p + trans[frames[0]]);
    for (int m = 1; m < kMaxInfluences; ++m) {
      if (weights[m] == 0.0f) break;
      q += weights[m] * (rot[frames[m]] * p + trans[frames[m]]);
    }
    out->positions[v] = q;
  }
  const float radius = static_cast<float>(mesh_model.marker_radius_mm);
  for (int m = 0; m < kNumMarkers; ++m) {
    const Eigen::Vector3f centre = kinematics.markers[m].cast<float>();
    const size_t base = n_skin + m * n_sphere;
    for (size_t v = 0; v < n_sphere; ++v) {
      out->positions[base + v] = centre + radius * mesh_model.unit_sphere_positions[v];
      out->normals[base + v] = mesh_model.unit_sphere_positions[v];
    }
  }
  out->spheres.clear();
  if (mesh_model.exact_marker_spheres) {
    for (int m = 0; m < kNumMarkers; ++m) {
      out->spheres.push_back(MarkerSphere(kinematics, m, radius, mesh_model.marker_srgb[m]));
    }
  }

  // Topology, colours and labels do not depend on the pose; refill only when they differ in size.
  const size_t nt = n_skin_tris + kNumMarkers * n_sphere_tris;
  if (out->triangles.size() != nt || out->labels.size() != nv || out->colors.size() != nv) {
    out->triangles.resize(nt);
    std::copy(mesh_model.triangles.begin(), mesh_model.triangles.end(), out->triangles.begin());
    for (int m = 0; m < kNumMarkers; ++m) {
      const int base = static_cast<int>(n_skin + m * n_sphere);
      for (size_t t = 0; t < n_sphere_tris; ++t) {
        out->triangles[n_skin_tris + m * n_sphere_tris + t] =
            mesh_model.unit_sphere_triangles[t] + Eigen::Vector3i::Constant(base);
      }
    }
    out->labels.resize(nv);
    out->colors.resize(nv);
  }
  std::fill(out->labels.begin(), out->labels.begin() + n_skin, kLabelHand);
  std::fill(out->colors.begin(), out->colors.begin() + n_skin, mesh_model.skin_srgb);
  for (int m = 0; m < kNumMarkers; ++m) {
    const size_t base = n_skin + m * n_sphere;
    std::fill(out->labels.begin() + base, out->labels.begin() + base + n_sphere,
              static_cast<uint8_t>(kLabelFirstMarker + m));
    std::fill(out->colors.begin() + base, out->colors.begin() + base + n_sphere, mesh_model.marker_srgb[m]);
  }

  // Skin normals: area-weighted face normals summed per vertex (sphere normals are exact).
  std::fill(out->normals.begin(), out->normals.begin() + n_skin, Eigen::Vector3f::Zero());
  for (size_t t = 0; t < n_skin_tris; ++t) {
    const Eigen::Vector3i& tri = mesh_model.triangles[t];
    const Eigen::Vector3f& a = out->positions[tri[0]];
    const Eigen::Vector3f face = (out->positions[tri[1]] - a).cross(out->positions[tri[2]] - a);
    out->normals[tri[0]] += face;
    out->normals[tri[1]] += face;
    out->normals[tri[2]] += face;
  }
  for (size_t v = 0; v < n_skin; ++v) {
    const float norm = out->normals[v].norm();
    out->normals[v] = norm > 0.0f ? Eigen::Vector3f(out->normals[v] / norm) : Eigen::Vector3f::UnitY();
  }
}

MeshSphere MarkerSphere(const HandKinematics& kinematics, int marker, float radius_mm,
                        const std::array<uint8_t, 3>& srgb) {
  return {kinematics.markers[marker].cast<float>(), radius_mm, srgb, static_cast<uint8_t>(kLabelFirstMarker + marker)};
}

Mesh TessellateSpheres(const Mesh& mesh, int levels) {
  HANDFIT_CHECK(levels >= 0 && levels <= 5, "TessellateSpheres: levels " << levels << " outside [0, 5]");
  Mesh out = mesh;
  out.spheres.clear();
  if (mesh.spheres.empty()) return out;
  // Optional per-vertex arrays get their defaults first, so that the spheres' can be appended.
  const size_t nv = out.positions.size();
  if (out.normals.empty() && nv > 0) ComputeVertexNormals(&out);
  if (out.colors.empty()) out.colors.assign(nv, {255, 255, 255});
  if (out.labels.empty()) out.labels.assign(nv, kLabelHand);
  // Built once per level (a renderer's reference mode tessellates every frame).
  struct UnitIcosphere {
    std::vector<Eigen::Vector3f> positions;
    std::vector<Eigen::Vector3i> triangles;
  };
  static std::array<UnitIcosphere, 6> unit_spheres;
  static std::array<std::once_flag, 6> built;
  std::call_once(built[levels], [levels] {
    BuildUnitIcosphere(levels, &unit_spheres[levels].positions, &unit_spheres[levels].triangles);
  });
  const std::vector<Eigen::Vector3f>& unit_positions = unit_spheres[levels].positions;
  const std::vector<Eigen::Vector3i>& unit_triangles = unit_spheres[levels].triangles;
  for (size_t s = 0; s < mesh.spheres.size(); ++s) {
    const MeshSphere& sphere = mesh.spheres[s];
    HANDFIT_CHECK(sphere.Valid(), "TessellateSpheres: sphere " << s << " has a non-finite centre or a radius <= 0");
    const int base = static_cast<int>(out.positions.size());
    for (const Eigen::Vector3f& u : unit_positions) {
      out.positions.push_back(sphere.center + sphere.radius_mm * u);
      out.normals.push_back(u);
      out.colors.push_back(sphere.color);
      out.labels.push_back(sphere.label);
    }
    for (const Eigen::Vector3i& t : unit_triangles) out.triangles.push_back(t + Eigen::Vector3i::Constant(base));
  }
  return out;
}

Mesh PoseHandMesh(const HandMeshModel& mesh_model, const HandKinematics& kinematics) {
  Mesh mesh;
  PoseHandMesh(mesh_model, kinematics, &mesh);
  return mesh;
}

void ComputeVertexNormals(Mesh* mesh) {
  mesh->normals.assign(mesh->positions.size(), Eigen::Vector3f::Zero());
  for (const Eigen::Vector3i& tri : mesh->triangles) {
    const Eigen::Vector3f& a = mesh->positions[tri[0]];
    const Eigen::Vector3f face = (mesh->positions[tri[1]] - a).cross(mesh->positions[tri[2]] - a);
    for (int c = 0; c < 3; ++c) mesh->normals[tri[c]] += face;
  }
  for (Eigen::Vector3f& n : mesh->normals) {
    const float norm = n.norm();
    n = norm > 0.0f ? Eigen::Vector3f(n / norm) : Eigen::Vector3f::UnitY();
  }
}

}  // namespace handfit
