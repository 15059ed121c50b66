#include "reports/skeleton_model.h"

#include <cmath>
#include <fstream>
#include <sstream>
#include <vector>

#include "core/check.h"
#include "hand/hand_mesh.h"
#include "hand/kinematics.h"
#include "hand/mesh_io.h"

namespace handfit {
namespace {

constexpr float kJointRadiusMm = 3.0f;
constexpr float kBoneRadiusMm = 1.6f;
constexpr float kMarkerRadiusMm = 4.0f;
constexpr int kBoneSides = 8;
constexpr std::array<uint8_t, 3> kTruthSrgb = {40, 160, 70};  // green
constexpr std::array<std::array<uint8_t, 3>, kMaxCaseFits> kFitSrgb = {{{235, 110, 20}, {70, 70, 70}}};  // orange, grey

Eigen::Vector3f ToViewer(CaseFrame frame, const Eigen::Vector3d& p) {
  HANDFIT_CHECK(p.allFinite(), "3-D view: non-finite point (" << p.transpose() << ") mm");
  const Eigen::Vector3d viewer =
      frame == CaseFrame::kCamera1 ? Eigen::Vector3d(p.x(), -p.y(), -p.z()) : Eigen::Vector3d(p.z(), p.x(), p.y());
  return viewer.cast<float>();
}

void AddVertex(Mesh* mesh, const Eigen::Vector3f& p, const Eigen::Vector3f& n, const std::array<uint8_t, 3>& srgb,
               uint8_t label) {
  mesh->positions.push_back(p);
  mesh->normals.push_back(n);
  mesh->colors.push_back(srgb);
  mesh->labels.push_back(label);
}

// An icosphere of `levels` subdivisions (0: 12 vertices, 20 triangles; 1: 42, 80). The joints
// use 0: at 3 mm they read as balls, and the embedded model stays small.
void AddSphere(Mesh* mesh, const Eigen::Vector3f& centre, float radius_mm, int levels,
               const std::array<uint8_t, 3>& srgb, uint8_t label) {
  using UnitSphere = std::pair<std::vector<Eigen::Vector3f>, std::vector<Eigen::Vector3i>>;
  static const std::array<UnitSphere, 2> spheres = [] {
    std::array<UnitSphere, 2> s;
    for (int l = 0; l < 2; ++l) BuildUnitIcosphere(l, &s[l].first, &s[l].second);
    return s;
  }();
  HANDFIT_CHECK(levels == 0 || levels == 1, "3-D view: sphere subdivision " << levels << " (0 or 1)");
  const UnitSphere& unit = spheres[levels];
  const int base = static_cast<int>(mesh->positions.size());
  for (const Eigen::Vector3f& u : unit.first) AddVertex(mesh, centre + radius_mm * u, u, srgb, label);
  for (const Eigen::Vector3i& t : unit.second) mesh->triangles.emplace_back(t + Eigen::Vector3i::Constant(base));
}

// An open cylinder from a to b (the joints' spheres close it).
void AddCylinder(Mesh* mesh, const Eigen::Vector3f& a, const Eigen::Vector3f& b, float radius_mm,
                 const std::array<uint8_t, 3>& srgb, uint8_t label) {
  const Eigen::Vector3f axis = b - a;
  if (axis.norm() < 1e-3f) return;
  const Eigen::Vector3f w = axis.normalized();
  const Eigen::Vector3f helper = std::abs(w.x()) < 0.9f ? Eigen::Vector3f::UnitX() : Eigen::Vector3f::UnitY();
  const Eigen::Vector3f u = w.cross(helper).normalized();
  const Eigen::Vector3f v = w.cross(u);
  const int base = static_cast<int>(mesh->positions.size());
  for (int k = 0; k < kBoneSides; ++k) {
    const float angle = 2.0f * static_cast<float>(M_PI) * k / kBoneSides;
    const Eigen::Vector3f n = std::cos(angle) * u + std::sin(angle) * v;
    AddVertex(mesh, a + radius_mm * n, n, srgb, label);
    AddVertex(mesh, b + radius_mm * n, n, srgb, label);
  }
  for (int k = 0; k < kBoneSides; ++k) {
    const int a0 = base + 2 * k, b0 = a0 + 1;
    const int a1 = base + 2 * ((k + 1) % kBoneSides), b1 = a1 + 1;
    mesh->triangles.emplace_back(a0, a1, b1);  // counter-clockwise seen from outside
    mesh->triangles.emplace_back(a0, b1, b0);
  }
}

// The skeleton's bones as keypoint pairs: wrist to each finger's first joint, along each finger,
// across the knuckles of the four fingers (as reports/skeleton_overlay.cc draws them).
std::vector<std::pair<int, int>> SkeletonBones() {
  std::vector<std::pair<int, int>> bones;
  for (int f = 0; f < kNumFingers; ++f) {
    const int first = 1 + 4 * f;
    bones.emplace_back(0, first);
    for (int k = first; k < first + 3; ++k) bones.emplace_back(k, k + 1);
  }
  for (int f = 1; f + 1 < kNumFingers; ++f) bones.emplace_back(1 + 4 * f, 1 + 4 * (f + 1));
  return bones;
}

void AddSkeleton(Mesh* mesh, CaseFrame frame, const Keypoints3d& keypoints_mm, const std::array<uint8_t, 3>& srgb,
                 uint8_t label) {
  std::array<Eigen::Vector3f, kNumKeypoints> p;
  for (int k = 0; k < kNumKeypoints; ++k) p[k] = ToViewer(frame, keypoints_mm[k]);
  for (const Eigen::Vector3f& joint : p) AddSphere(mesh, joint, kJointRadiusMm, 0, srgb, label);
  for (const auto& [a, b] : SkeletonBones()) AddCylinder(mesh, p[a], p[b], kBoneRadiusMm, srgb, label);
}

std::string ReadBytes(const std::filesystem::path& path) {
  std::ifstream in(path, std::ios::binary);
  if (!in) throw std::runtime_error("3-D view: cannot read " + path.string());
  std::ostringstream s;
  s << in.rdbuf();
  return s.str();
}

}  // namespace

std::optional<Keypoints3d> KeypointsOf(const FitResult& fit) {
  if (fit.status == FitStatus::kFailed) return std::nullopt;
  return fit.keypoints;
}

Keypoints3d KeypointsOf(const HandModel& model, const HandPose& pose) {
  return ForwardKinematics(model, pose).keypoints;
}

Mesh SkeletonCaseMesh(const SkeletonCase& c) {
  HANDFIT_CHECK(c.fits_mm.size() <= kMaxCaseFits, "3-D view: " << c.fits_mm.size() << " fits in case '" << c.name
                                                               << "' (at most " << kMaxCaseFits << ")");
  Mesh mesh;
  AddSkeleton(&mesh, c.frame, c.truth_mm, kTruthSrgb, kLabelTruthSkeleton);
  for (size_t i = 0; i < c.fits_mm.size(); ++i) {
    if (c.fits_mm[i]) {
      AddSkeleton(&mesh, c.frame, *c.fits_mm[i], kFitSrgb[i], static_cast<uint8_t>(kLabelFitSkeleton + i));
    }
  }
  const Palette& palette = DefaultPalette();
  for (int m = 0; m < kNumMarkers; ++m) {
    if (!c.markers_mm[m]) continue;
    AddSphere(&mesh, ToViewer(c.frame, *c.markers_mm[m]), kMarkerRadiusMm, 1, palette[m].srgb,
              static_cast<uint8_t>(kLabelFirstMarker + m));
  }
  return mesh;
}

HtmlModel WriteSkeletonCase(const std::filesystem::path& dir, const SkeletonCase& c) {
  HANDFIT_CHECK(!c.name.empty() && c.name.find_first_of("/\\. ") == std::string::npos,
                "3-D view: case name '" << c.name << "' is not a plain file stem");
  const std::string relative = "models/" + c.name + ".glb";
  std::filesystem::create_directories(dir / "models");
  ExportMesh(SkeletonCaseMesh(c), (dir / relative).string());
  return {relative, "data:model/gltf-binary;base64," + Base64(ReadBytes(dir / relative)), c.caption};
}

std::string Base64(const std::string& bytes) {
  static constexpr char kAlphabet[] = "ABCDEFGHIJKLMNOPQRSTUVWXYZabcdefghijklmnopqrstuvwxyz0123456789+/";
  std::string out;
  out.reserve((bytes.size() + 2) / 3 * 4);
  for (size_t i = 0; i < bytes.size(); i += 3) {
    const size_t n = std::min<size_t>(3, bytes.size() - i);
    uint32_t chunk = 0;
    for (size_t k = 0; k < 3; ++k) chunk = (chunk << 8) | (k < n ? static_cast<uint8_t>(bytes[i + k]) : 0u);
    for (size_t k = 0; k < 4; ++k) out += k <= n ? kAlphabet[(chunk >> (18 - 6 * k)) & 63] : '=';
  }
  return out;
}

}  // namespace handfit
