#include "hand/hand_mesh.h"

#include <algorithm>
#include <cmath>
#include <map>
#include <numeric>
#include <string>
#include <unordered_map>
#include <vector>

#include <gmock/gmock.h>
#include <gtest/gtest.h>

#include "core/rng.h"
#include "core/units.h"
#include "hand/hand_shape_sampler.h"
#include "hand/pose_io.h"

namespace handfit {
namespace {

constexpr double kSiteTolMm = 0.5;         // marker sphere centre vs marker site
constexpr double kSurfaceTolMm = 1.0;      // marker sites a, b and the tips lie on the skin
constexpr double kUnitNormalTol = 1e-4;
constexpr double kTipOvershootMm = 0.5;    // no skin beyond the fingertip keypoint
constexpr double kBoxSlackMm = 3.0;        // keypoints inside the skin's bounding box
constexpr size_t kMinTriangles = 5000;
constexpr size_t kMaxTriangles = 30000;

struct Topology {
  bool edges_manifold = true;  // every directed edge once, its reverse once
  int components = 0;
  std::vector<long> euler;     // V - E + F per component
};

Topology AnalyzeTopology(const Mesh& mesh) {
  Topology topo;
  const size_t nv = mesh.NumVertices();
  std::unordered_map<uint64_t, int> directed;
  const auto key = [](int a, int b) { return (static_cast<uint64_t>(a) << 32) | static_cast<uint32_t>(b); };
  for (const Eigen::Vector3i& t : mesh.triangles) {
    for (int e = 0; e < 3; ++e) {
      if (++directed[key(t[e], t[(e + 1) % 3])] != 1) topo.edges_manifold = false;
    }
  }
  for (const auto& [k, count] : directed) {
    const int a = static_cast<int>(k >> 32), b = static_cast<int>(k & 0xffffffffu);
    if (directed.count(key(b, a)) != 1) topo.edges_manifold = false;
    (void)count;
  }
  std::vector<int> parent(nv);
  std::iota(parent.begin(), parent.end(), 0);
  const auto find = [&parent](int x) {
    while (parent[x] != x) x = parent[x] = parent[parent[x]];
    return x;
  };
  for (const Eigen::Vector3i& t : mesh.triangles) {
    parent[find(t[0])] = find(t[1]);
    parent[find(t[1])] = find(t[2]);
  }
  std::map<int, long> v_count, e2_count, f_count;  // e2: directed edges (twice the edges)
  for (size_t v = 0; v < nv; ++v) ++v_count[find(static_cast<int>(v))];
  for (const Eigen::Vector3i& t : mesh.triangles) {
    ++f_count[find(t[0])];
    e2_count[find(t[0])] += 3;
  }
  for (const auto& [root, v] : v_count) topo.euler.push_back(v - e2_count[root] / 2 + f_count[root]);
  topo.components = static_cast<int>(v_count.size());
  return topo;
}

// Closest distance from p to triangle (a, b, c) (Ericson, Real-Time Collision Detection 5.1.5).
double PointTriangleDistance(const Eigen::Vector3d& p, const Eigen::Vector3d& a, const Eigen::Vector3d& b,
                             const Eigen::Vector3d& c) {
  const Eigen::Vector3d ab = b - a, ac = c - a, ap = p - a;
  const double d1 = ab.dot(ap), d2 = ac.dot(ap);
  if (d1 <= 0 && d2 <= 0) return (p - a).norm();
  const Eigen::Vector3d bp = p - b;
  const double d3 = ab.dot(bp), d4 = ac.dot(bp);
  if (d3 >= 0 && d4 <= d3) return (p - b).norm();
  const double vc = d1 * d4 - d3 * d2;
  if (vc <= 0 && d1 >= 0 && d3 <= 0) return (p - (a + d1 / (d1 - d3) * ab)).norm();
  const Eigen::Vector3d cp = p - c;
  const double d5 = ab.dot(cp), d6 = ac.dot(cp);
  if (d6 >= 0 && d5 <= d6) return (p - c).norm();
  const double vb = d5 * d2 - d1 * d6;
  if (vb <= 0 && d2 >= 0 && d6 <= 0) return (p - (a + d2 / (d2 - d6) * ac)).norm();
  const double va = d3 * d6 - d5 * d4;
  if (va <= 0 && (d4 - d3) >= 0 && (d5 - d6) >= 0) return (p - (b + (d4 - d3) / ((d4 - d3) + (d5 - d6)) * (c - b))).norm();
  const double denom = 1.0 / (va + vb + vc);
  return (p - (a + ab * vb * denom + ac * vc * denom)).norm();
}

// Distance from p to the skin (label kLabelHand triangles).
double DistanceToSkin(const Mesh& mesh, const Eigen::Vector3d& p) {
  double best = 1e30;
  for (const Eigen::Vector3i& t : mesh.triangles) {
    if (mesh.labels[t[0]] != kLabelHand) continue;
    best = std::min(best, PointTriangleDistance(p, mesh.positions[t[0]].cast<double>(), mesh.positions[t[1]].cast<double>(),
                                                mesh.positions[t[2]].cast<double>()));
  }
  return best;
}

// The point of marker m's site that lies on the skin: the surface sites a, b themselves; for a
// tip marker c-g (whose ball centre sits HandModel::TipMarkerOffsetMm() beyond the fingertip,
// docs/conventions.md) the tip keypoint, where the procedural fingertip surface ends.
Eigen::Vector3d SkinAnchor(const HandKinematics& kin, int m) {
  if (m < kThumbTip) return kin.markers[m];
  return kin.keypoints[TipKeypoint(static_cast<Finger>(m - kThumbTip))];
}


HandPose RandomPose(const HandModel& model, Rng& rng) {
  HandPose pose = SampleFingerPose(model, rng);
  const Eigen::Vector3d axis = Eigen::Vector3d(StandardNormal(rng), StandardNormal(rng), StandardNormal(rng)).normalized();
  Eigen::Isometry3d world_from_wrist = Eigen::Isometry3d::Identity();
  world_from_wrist.linear() = Eigen::AngleAxisd(UniformReal(rng, -kPi, kPi), axis).toRotationMatrix();
  world_from_wrist.translation() = Eigen::Vector3d(UniformReal(rng, -200, 200), UniformReal(rng, -200, 200),
                                                   UniformReal(rng, 300, 700));
  pose.SetWorldFromWrist(world_from_wrist);
  return pose;
}

class HandMeshTest : public ::testing::Test {
 protected:
  static void SetUpTestSuite() { mesh_model_ = new HandMeshModel(BuildHandMesh(HandModel(), DefaultPalette())); }
  static void TearDownTestSuite() { delete mesh_model_; }
  static HandMeshModel* mesh_model_;
};
HandMeshModel* HandMeshTest::mesh_model_ = nullptr;

// Everything that must hold for every pose.
void ExpectValidPosedMesh(const Mesh& mesh, const HandModel& model, const HandKinematics& kin, double radius_mm,
                          const std::string& what) {
  SCOPED_TRACE(what);
  ASSERT_EQ(mesh.normals.size(), mesh.NumVertices());
  ASSERT_EQ(mesh.colors.size(), mesh.NumVertices());
  ASSERT_EQ(mesh.labels.size(), mesh.NumVertices());
  for (size_t v = 0; v < mesh.NumVertices(); ++v) {
    ASSERT_TRUE(mesh.positions[v].allFinite()) << "vertex " << v;
    ASSERT_NEAR(mesh.normals[v].norm(), 1.0, kUnitNormalTol) << "vertex " << v;
  }
  const Topology topo = AnalyzeTopology(mesh);
  EXPECT_TRUE(topo.edges_manifold) << "an edge is not shared by exactly two consistently oriented triangles";
  EXPECT_EQ(topo.components, 1 + kNumMarkers);
  for (long e : topo.euler) EXPECT_EQ(e, 2) << "every component is a sphere";

  // Marker spheres: centred on the sites, radius as asked, palette colours.
  for (int m = 0; m < kNumMarkers; ++m) {
    Eigen::Vector3d sum = Eigen::Vector3d::Zero();
    int count = 0;
    double max_radius_error = 0.0;
    for (size_t v = 0; v < mesh.NumVertices(); ++v) {
      if (mesh.labels[v] != kLabelFirstMarker + m) continue;
      sum += mesh.positions[v].cast<double>();
      max_radius_error = std::max(max_radius_error, std::abs((mesh.positions[v].cast<double>() - kin.markers[m]).norm() - radius_mm));
      ++count;
      ASSERT_EQ(mesh.colors[v], DefaultPalette()[m].srgb);
    }
    ASSERT_GT(count, 0) << "marker " << m;
    EXPECT_LE((sum / count - kin.markers[m]).norm(), kSiteTolMm) << "marker " << m;
    EXPECT_LE(max_radius_error, 0.01) << "marker " << m;
  }
  // Keypoints inside the skin's bounding box.
  Eigen::Vector3d lo = Eigen::Vector3d::Constant(1e30), hi = Eigen::Vector3d::Constant(-1e30);
  for (size_t v = 0; v < mesh.NumVertices(); ++v) {
    if (mesh.labels[v] != kLabelHand) continue;
    lo = lo.cwiseMin(mesh.positions[v].cast<double>());
    hi = hi.cwiseMax(mesh.positions[v].cast<double>());
  }
  for (int k = 0; k < kNumKeypoints; ++k) {
    EXPECT_TRUE((kin.keypoints[k].array() >= lo.array() - kBoxSlackMm).all() &&
                (kin.keypoints[k].array() <= hi.array() + kBoxSlackMm).all())
        << KeypointNames()[k] << " outside the skin box";
  }
  (void)model;
}

TEST(HandMeshOptions, CheckRejectsBadValues) {
  EXPECT_NO_THROW(HandMeshOptions().Check());
  HandMeshOptions o;
  o.marker_radius_mm = 0.0;
  EXPECT_THROW(o.Check(), std::invalid_argument);
  o = HandMeshOptions();
  o.marker_radius_mm = std::nan("");
  EXPECT_THROW(o.Check(), std::invalid_argument);
  o = HandMeshOptions();
  o.grid_spacing_mm = 0.1;
  EXPECT_THROW(o.Check(), std::invalid_argument);
  o = HandMeshOptions();
  o.marker_subdivisions = 9;
  EXPECT_THROW(o.Check(), std::invalid_argument);
  o = HandMeshOptions();
  o.skin_band_mm = -1.0;
  EXPECT_THROW(o.Check(), std::invalid_argument);
  try {
    o = HandMeshOptions();
    o.marker_radius_mm = -2.0;
    o.Check();
    FAIL();
  } catch (const std::invalid_argument& e) {
    EXPECT_THAT(e.what(), ::testing::HasSubstr("-2"));
  }
}

TEST_F(HandMeshTest, TriangleCountWithinRange) {
  EXPECT_GE(mesh_model_->NumTriangles(), kMinTriangles);
  EXPECT_LE(mesh_model_->NumTriangles(), kMaxTriangles);
  EXPECT_EQ(mesh_model_->bone_frames.size(), mesh_model_->NumSkinVertices());
  for (const auto& w : mesh_model_->bone_weights) {
    EXPECT_NEAR(w[0] + w[1] + w[2] + w[3], 1.0f, 1e-5f);
  }
}

TEST_F(HandMeshTest, RestPoseIsValid) {
  const HandModel model;
  const HandKinematics kin = ForwardKinematics(model, HandPose{});
  ExpectValidPosedMesh(PoseHandMesh(*mesh_model_, kin), model, kin, HandMeshOptions().marker_radius_mm, "rest");
}

TEST_F(HandMeshTest, EveryGestureIsValid) {
  const HandModel model;
  for (const std::string& name : GestureNames()) {
    const HandKinematics kin = ForwardKinematics(model, LoadGesture(model, name));
    ExpectValidPosedMesh(PoseHandMesh(*mesh_model_, kin), model, kin, HandMeshOptions().marker_radius_mm, name);
  }
}

TEST_F(HandMeshTest, RandomPosesAreValidAndMarkersSitOnTheSkin) {
  const HandModel model;
  Rng rng(20240611);
  Mesh mesh;
  for (int i = 0; i < 12; ++i) {
    const HandKinematics kin = ForwardKinematics(model, RandomPose(model, rng));
    PoseHandMesh(*mesh_model_, kin, &mesh);  // buffers reused across poses
    ExpectValidPosedMesh(mesh, model, kin, HandMeshOptions().marker_radius_mm, "random pose " + std::to_string(i));
    for (int m = 0; m < kNumMarkers; ++m) {
      EXPECT_LE(DistanceToSkin(mesh, SkinAnchor(kin, m)), kSurfaceTolMm) << "pose " << i << " marker " << m;
    }
  }
}

TEST_F(HandMeshTest, SkinEndsAtTheFingertips) {
  const HandModel model;
  // Gestures with every finger extended or free of neighbours beyond its tip (at rest the thumb
  // lies across the middle finger, so the rest pose is not used here).
  for (const std::string& name : {std::string("open")}) {
    const HandPose pose = LoadGesture(model, name);
    const HandKinematics kin = ForwardKinematics(model, pose);
    const Mesh mesh = PoseHandMesh(*mesh_model_, kin);
    for (Finger f : kAllFingers) {
      const Eigen::Vector3d tip = kin.keypoints[TipKeypoint(f)];
      const Eigen::Vector3d axis = kin.WorldFromFrame(f, 5).linear().col(0);
      double overshoot = -1e30;
      for (size_t v = 0; v < mesh.NumVertices(); ++v) {
        if (mesh.labels[v] != kLabelHand) continue;
        const Eigen::Vector3d d = mesh.positions[v].cast<double>() - tip;
        const double along = d.dot(axis);
        if (along > -15.0 && (d - along * axis).norm() < 8.0) overshoot = std::max(overshoot, along);
      }
      EXPECT_LE(overshoot, kTipOvershootMm) << name << " " << FingerName(f);
      EXPECT_GE(overshoot, -kSurfaceTolMm) << name << " " << FingerName(f);
      EXPECT_LE(DistanceToSkin(mesh, tip), kSurfaceTolMm) << name << " " << FingerName(f);
    }
  }
}

TEST_F(HandMeshTest, RealisticThickness) {
  // Open hand in the wrist frame: palm about 28 mm thick at marker b, fingers 12-22 mm wide.
  const HandModel model;
  const HandKinematics kin = ForwardKinematics(model, HandPose{});
  const Mesh mesh = PoseHandMesh(*mesh_model_, kin);
  const auto extent_y = [&mesh](double x, double z, double half_width) {
    double lo = 1e30, hi = -1e30;
    for (size_t v = 0; v < mesh.NumVertices(); ++v) {
      if (mesh.labels[v] != kLabelHand) continue;
      const Eigen::Vector3f& p = mesh.positions[v];
      if (std::abs(p.x() - x) < half_width && std::abs(p.z() - z) < half_width) {
        lo = std::min<double>(lo, p.y());
        hi = std::max<double>(hi, p.y());
      }
    }
    return hi - lo;
  };
  EXPECT_NEAR(extent_y(50.0, -2.0, 3.0), 28.0, 2.0);  // palm at marker b
  const Eigen::Vector3d pip = kin.keypoints[6];       // index PIP
  const double finger = extent_y(pip.x(), pip.z(), 2.0);
  EXPECT_GE(finger, 14.0);
  EXPECT_LE(finger, 22.0);
}

TEST_F(HandMeshTest, PosingIsDeterministic) {
  const HandModel model;
  Rng rng(7);
  const HandKinematics kin = ForwardKinematics(model, RandomPose(model, rng));
  const Mesh a = PoseHandMesh(*mesh_model_, kin);
  const Mesh b = PoseHandMesh(*mesh_model_, kin);
  EXPECT_EQ(a.positions, b.positions);
  EXPECT_EQ(a.normals, b.normals);
  EXPECT_EQ(a.triangles, b.triangles);
  const HandMeshModel again = BuildHandMesh(model, DefaultPalette());
  EXPECT_EQ(again.rest_positions, mesh_model_->rest_positions);
  EXPECT_EQ(again.triangles, mesh_model_->triangles);
}

TEST(BuildHandMesh, MarkerRadiusFromOptions) {
  const HandModel model;
  HandMeshOptions options;
  options.marker_radius_mm = 8.0;
  const HandMeshModel mesh_model = BuildHandMesh(model, DefaultPalette(), options);
  const HandKinematics kin = ForwardKinematics(model, LoadGesture(model, "fist"));
  ExpectValidPosedMesh(PoseHandMesh(mesh_model, kin), model, kin, 8.0, "radius 8");
}

struct ScaleCase {
  std::string name;
  HandScale scale;
};

class BuildHandMeshScale : public ::testing::TestWithParam<ScaleCase> {};

TEST_P(BuildHandMeshScale, ClosedAndMarkersOnSkin) {
  const HandModel model(GetParam().scale);
  const HandMeshModel mesh_model = BuildHandMesh(model, DefaultPalette());
  EXPECT_GE(mesh_model.NumTriangles(), kMinTriangles);
  EXPECT_LE(mesh_model.NumTriangles(), kMaxTriangles);
  const HandKinematics kin = ForwardKinematics(model, LoadGesture(model, "open"));
  const Mesh mesh = PoseHandMesh(mesh_model, kin);
  ExpectValidPosedMesh(mesh, model, kin, HandMeshOptions().marker_radius_mm, GetParam().name);
  for (int m = 0; m < kNumMarkers; ++m) {
    EXPECT_LE(DistanceToSkin(mesh, SkinAnchor(kin, m)), kSurfaceTolMm * GetParam().scale.uniform) << "marker " << m;
  }
}

INSTANTIATE_TEST_SUITE_P(Scales, BuildHandMeshScale,
                         ::testing::Values(ScaleCase{"small", HandScale{0.5, {1, 1, 1, 1, 1}}},
                                           ScaleCase{"large", HandScale{2.0, {1, 1, 1, 1, 1}}},
                                           ScaleCase{"short_fingers", HandScale{1.0, {0.5, 0.6, 0.7, 0.8, 0.5}}},
                                           ScaleCase{"long_fingers", HandScale{1.0, {1.5, 1.4, 1.3, 1.2, 1.6}}}),
                         [](const ::testing::TestParamInfo<ScaleCase>& param_info) { return param_info.param.name; });

// Meshes of sampled hand shapes (hand/hand_shape_sampler.h), right and left: generated from the shape
// itself, so closed, with marker sites a, b and the fingertips on the skin.
class BuildHandMeshShape : public ::testing::TestWithParam<int> {};

TEST_P(BuildHandMeshShape, ClosedAndMarkersOnSkinForBothSides) {
  Rng rng(static_cast<uint64_t>(GetParam()));
  const SampledHand hand = SampleHandShape(rng);
  for (Side side : {Side::kRight, Side::kLeft}) {
    const HandModel model(hand.shape, HandScale(), side);
    const HandMeshModel mesh_model = BuildHandMesh(model, DefaultPalette());
    const HandKinematics kin = ForwardKinematics(model, LoadGesture(model, "open"));
    const Mesh mesh = PoseHandMesh(mesh_model, kin);
    const std::string name = "draw " + std::to_string(GetParam()) + " " + SideName(side);
    ExpectValidPosedMesh(mesh, model, kin, HandMeshOptions().marker_radius_mm, name);
    for (int m = 0; m < kNumMarkers; ++m) {
      EXPECT_LE(DistanceToSkin(mesh, SkinAnchor(kin, m)), kSurfaceTolMm) << name << " marker " << m;
    }
  }
}

INSTANTIATE_TEST_SUITE_P(SampledShapes, BuildHandMeshShape, ::testing::Values(1, 2, 3, 4));

}  // namespace
}  // namespace handfit

namespace handfit {
namespace {

// Exact marker spheres (HandMeshOptions::exact_marker_spheres): the skin alone as triangles and
// the seven markers as Mesh::spheres; tessellated at level L they are, byte for byte, the mesh
// posed with icospheres of level L.
TEST(ExactMarkerSpheres, PosedMeshIsTheSkinPlusSevenSpheresAtTheMarkers) {
  const HandModel model;
  const HandKinematics kin = ForwardKinematics(model, LoadGesture(model, "fist"));
  HandMeshOptions options;
  options.exact_marker_spheres = true;
  options.marker_radius_mm = 6.5;
  const HandMeshModel exact_model = BuildHandMesh(model, DefaultPalette(), options);
  const Mesh exact = PoseHandMesh(exact_model, kin);
  EXPECT_EQ(exact.NumVertices(), exact_model.NumSkinVertices());
  EXPECT_EQ(exact.NumTriangles(), exact_model.triangles.size());
  EXPECT_TRUE(std::all_of(exact.labels.begin(), exact.labels.end(), [](uint8_t l) { return l == kLabelHand; }));
  ASSERT_EQ(exact.spheres.size(), static_cast<size_t>(kNumMarkers));
  for (int m = 0; m < kNumMarkers; ++m) {
    EXPECT_EQ(exact.spheres[m].center, kin.markers[m].cast<float>()) << "marker " << m;
    EXPECT_EQ(exact.spheres[m].radius_mm, 6.5f);
    EXPECT_EQ(exact.spheres[m].label, kLabelFirstMarker + m);
    EXPECT_EQ(exact.spheres[m].color, DefaultPalette()[m].srgb);
  }
  // Posing into a buffer that held icospheres leaves none behind, and back.
  options.exact_marker_spheres = false;
  options.marker_subdivisions = 3;
  const HandMeshModel icosphere_model = BuildHandMesh(model, DefaultPalette(), options);
  Mesh reused = PoseHandMesh(icosphere_model, kin);
  EXPECT_TRUE(reused.spheres.empty());
  PoseHandMesh(exact_model, kin, &reused);
  EXPECT_EQ(reused.positions, exact.positions);
  EXPECT_EQ(reused.triangles, exact.triangles);
  EXPECT_EQ(reused.spheres.size(), exact.spheres.size());

  const Mesh tessellated = TessellateSpheres(exact, 3);
  const Mesh icospheres = PoseHandMesh(icosphere_model, kin);
  EXPECT_TRUE(tessellated.spheres.empty());
  EXPECT_EQ(tessellated.positions, icospheres.positions);
  EXPECT_EQ(tessellated.normals, icospheres.normals);
  EXPECT_EQ(tessellated.colors, icospheres.colors);
  EXPECT_EQ(tessellated.labels, icospheres.labels);
  EXPECT_EQ(tessellated.triangles, icospheres.triangles);
}

TEST(TessellateSpheres, FillsMissingAttributesAndRejectsBadInput) {
  Mesh mesh;  // a triangle without normals, colours or labels, and one sphere
  mesh.positions = {{0, 0, 0}, {1, 0, 0}, {0, 1, 0}};
  mesh.triangles = {{0, 1, 2}};
  mesh.spheres.push_back({Eigen::Vector3f(5, 0, 0), 2.0f, {10, 20, 30}, kLabelFirstMarker});
  const Mesh out = TessellateSpheres(mesh, 0);
  ASSERT_EQ(out.NumVertices(), 3u + 12u);
  EXPECT_EQ(out.normals.size(), out.NumVertices());
  EXPECT_EQ(out.colors.size(), out.NumVertices());
  EXPECT_EQ(out.labels.size(), out.NumVertices());
  EXPECT_EQ(out.NumTriangles(), 1u + 20u);
  EXPECT_EQ(out.labels[0], kLabelHand);
  for (size_t v = 3; v < out.NumVertices(); ++v) {
    EXPECT_NEAR((out.positions[v] - mesh.spheres[0].center).norm(), 2.0f, 1e-5f);
    EXPECT_EQ(out.labels[v], kLabelFirstMarker);
  }
  EXPECT_THROW(TessellateSpheres(mesh, 6), std::invalid_argument);
  mesh.spheres[0].radius_mm = 0.0f;
  EXPECT_THROW(TessellateSpheres(mesh, 2), std::invalid_argument);
  mesh.spheres[0].radius_mm = 1.0f;
  mesh.spheres[0].center.x() = std::nanf("");
  EXPECT_THROW(TessellateSpheres(mesh, 2), std::invalid_argument);
}

}  // namespace
}  // namespace handfit
