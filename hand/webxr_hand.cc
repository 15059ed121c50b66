#include "hand/webxr_hand.h"

#include <algorithm>
#include <filesystem>
#include <map>
#include <stdexcept>
#include <string>

#include <assimp/Importer.hpp>
#include <assimp/postprocess.h>
#include <assimp/scene.h>

#include "core/check.h"

namespace handfit {

const std::array<std::string, kNumWebXrJoints>& WebXrJointNames() {
  static const std::array<std::string, kNumWebXrJoints> names = {
      "wrist",
      "thumb-metacarpal", "thumb-phalanx-proximal", "thumb-phalanx-distal", "thumb-tip",
      "index-finger-metacarpal", "index-finger-phalanx-proximal", "index-finger-phalanx-intermediate",
      "index-finger-phalanx-distal", "index-finger-tip",
      "middle-finger-metacarpal", "middle-finger-phalanx-proximal", "middle-finger-phalanx-intermediate",
      "middle-finger-phalanx-distal", "middle-finger-tip",
      "ring-finger-metacarpal", "ring-finger-phalanx-proximal", "ring-finger-phalanx-intermediate",
      "ring-finger-phalanx-distal", "ring-finger-tip",
      "pinky-finger-metacarpal", "pinky-finger-phalanx-proximal", "pinky-finger-phalanx-intermediate",
      "pinky-finger-phalanx-distal", "pinky-finger-tip"};
  return names;
}

std::string DefaultWebXrHandPath() {
  return std::string(HANDFIT_ASSETS_DIR) + "/external/webxr-generic-hand/right.glb";
}

namespace {

constexpr double kMmPerMetre = 1000.0;

Eigen::Matrix4d ToEigen(const aiMatrix4x4& m) {
  Eigen::Matrix4d out;
  out << m.a1, m.a2, m.a3, m.a4, m.b1, m.b2, m.b3, m.b4, m.c1, m.c2, m.c3, m.c4, m.d1, m.d2, m.d3, m.d4;
  return out;
}

const aiNode* FindNode(const aiNode* node, const std::string& name) {
  if (name == node->mName.C_Str()) return node;
  for (unsigned int c = 0; c < node->mNumChildren; ++c) {
    if (const aiNode* found = FindNode(node->mChildren[c], name)) return found;
  }
  return nullptr;
}

Eigen::Matrix4d GlobalTransform(const aiNode* node) {
  Eigen::Matrix4d m = Eigen::Matrix4d::Identity();
  for (; node != nullptr; node = node->mParent) m = ToEigen(node->mTransformation) * m;
  return m;
}

// A rigid frame from an origin, a point to aim the bone axis at and a dorsal reference:
// columns (bone, dorsal, bone x dorsal).
Eigen::Matrix3d BoneFrame(const Eigen::Vector3d& origin, const Eigen::Vector3d& aim, const Eigen::Vector3d& dorsal) {
  const Eigen::Vector3d bone = (aim - origin).normalized();
  const Eigen::Vector3d up = (dorsal - dorsal.dot(bone) * bone).normalized();
  Eigen::Matrix3d r;
  r.col(0) = bone;
  r.col(1) = up;
  r.col(2) = bone.cross(up);
  return r;
}

// How each WebXR joint is driven from our model (docs/mesh.md, "WebXR mapping").
struct JointDrive {
  int our_origin_keypoint = -1;  // -1: the joint's bind position carried by the wrist matrix
  int our_aim_keypoint = 0;
  int webxr_child = 0;           // their joint the bone aims at in the bind pose
  int dorsal_frame = 0;          // our frame whose -y is the dorsal direction of this bone
  int same_as = -1;              // tips: reuse this joint's matrix
};

std::array<JointDrive, kNumWebXrJoints> JointDrives() {
  std::array<JointDrive, kNumWebXrJoints> d;
  d[0] = {0, 9, 11, 0, -1};  // wrist -> middle MCP
  d[1] = {1, 2, 2, FrameIndex(Finger::kThumb, 3), -1};  // thumb metacarpal: CMC -> MCP
  d[2] = {2, 3, 3, FrameIndex(Finger::kThumb, 4), -1};  // thumb proximal: MCP -> IP
  d[3] = {3, 4, 4, FrameIndex(Finger::kThumb, 5), -1};  // thumb distal: IP -> tip
  d[4] = {4, 4, 4, FrameIndex(Finger::kThumb, 5), 3};
  for (Finger f : {Finger::kIndex, Finger::kMiddle, Finger::kRing, Finger::kLittle}) {
    const int b = 5 * FingerIndex(f);
    const int k = 1 + 4 * FingerIndex(f);  // our MCP keypoint
    d[b] = {-1, k, b + 1, FrameIndex(f, 0), -1};                 // metacarpal -> MCP
    d[b + 1] = {k, k + 1, b + 2, FrameIndex(f, 3), -1};          // proximal: MCP -> PIP
    d[b + 2] = {k + 1, k + 2, b + 3, FrameIndex(f, 4), -1};      // intermediate: PIP -> DIP
    d[b + 3] = {k + 2, k + 3, b + 4, FrameIndex(f, 5), -1};      // distal: DIP -> tip
    d[b + 4] = {k + 3, k + 3, b + 4, FrameIndex(f, 5), b + 3};  // tip
  }
  return d;
}

}  // namespace

WebXrHand LoadWebXrHand(const std::string& path) {
  if (!std::filesystem::exists(path)) {
    throw std::runtime_error("WebXR hand '" + path + "' not found (run assets/fetch-webxr-hand.sh)");
  }
  Assimp::Importer importer;
  const aiScene* scene = importer.ReadFile(path, aiProcess_Triangulate | aiProcess_LimitBoneWeights);
  if (scene == nullptr || scene->mRootNode == nullptr) {
    throw std::runtime_error("cannot read WebXR hand '" + path + "': " + importer.GetErrorString());
  }
  const aiMesh* mesh = nullptr;
  for (unsigned int i = 0; i < scene->mNumMeshes && mesh == nullptr; ++i) {
    if (scene->mMeshes[i]->HasBones()) mesh = scene->mMeshes[i];
  }
  if (mesh == nullptr) throw std::runtime_error("WebXR hand '" + path + "' has no skinned mesh");

  WebXrHand hand;
  std::map<std::string, int> joint_of_name;
  for (int j = 0; j < kNumWebXrJoints; ++j) joint_of_name[WebXrJointNames()[j]] = j;
  // Bind frames: from the bone's inverse bind matrix where the joint has weights, else from
  // the node hierarchy (tips carry no weight).
  std::array<bool, kNumWebXrJoints> have{};
  for (int j = 0; j < kNumWebXrJoints; ++j) {
    const aiNode* node = FindNode(scene->mRootNode, WebXrJointNames()[j]);
    if (node == nullptr) continue;
    Eigen::Matrix4d m = GlobalTransform(node);
    m.block<3, 1>(0, 3) *= kMmPerMetre;
    hand.mesh_from_joint[j].matrix() = m;
    have[j] = true;
  }
  const size_t nv = mesh->mNumVertices;
  std::vector<std::vector<std::pair<float, int>>> influences(nv);
  for (unsigned int b = 0; b < mesh->mNumBones; ++b) {
    const aiBone* bone = mesh->mBones[b];
    const auto it = joint_of_name.find(bone->mName.C_Str());
    if (it == joint_of_name.end()) continue;
    Eigen::Matrix4d mesh_from_joint = ToEigen(bone->mOffsetMatrix).inverse();
    mesh_from_joint.block<3, 1>(0, 3) *= kMmPerMetre;
    hand.mesh_from_joint[it->second].matrix() = mesh_from_joint;
    have[it->second] = true;
    for (unsigned int w = 0; w < bone->mNumWeights; ++w) {
      const aiVertexWeight& vw = bone->mWeights[w];
      if (vw.mVertexId < nv && vw.mWeight > 0.0f) influences[vw.mVertexId].emplace_back(vw.mWeight, it->second);
    }
  }
  for (int j = 0; j < kNumWebXrJoints; ++j) {
    if (!have[j]) throw std::runtime_error("WebXR hand '" + path + "' has no joint '" + WebXrJointNames()[j] + "'");
  }

  hand.bind_positions.reserve(nv);
  for (size_t v = 0; v < nv; ++v) {
    const aiVector3D& p = mesh->mVertices[v];
    hand.bind_positions.emplace_back(static_cast<float>(p.x * kMmPerMetre), static_cast<float>(p.y * kMmPerMetre),
                                     static_cast<float>(p.z * kMmPerMetre));
    auto& inf = influences[v];
    std::sort(inf.begin(), inf.end(), [](const auto& a, const auto& b) { return a.first > b.first; });
    std::array<uint8_t, 4> joints{};
    std::array<float, 4> weights{};
    float total = 0.0f;
    for (size_t k = 0; k < inf.size() && k < 4; ++k) total += inf[k].first;
    if (total <= 0.0f) throw std::runtime_error(StrCat("WebXR hand '", path, "': vertex ", v, " has no skin weight"));
    for (size_t k = 0; k < inf.size() && k < 4; ++k) {
      joints[k] = static_cast<uint8_t>(inf[k].second);
      weights[k] = inf[k].first / total;
    }
    hand.joints.push_back(joints);
    hand.weights.push_back(weights);
  }
  for (unsigned int f = 0; f < mesh->mNumFaces; ++f) {
    const aiFace& face = mesh->mFaces[f];
    if (face.mNumIndices != 3) continue;
    hand.triangles.emplace_back(face.mIndices[0], face.mIndices[1], face.mIndices[2]);
  }
  // Fingertip surface ends: the farthest skin point along each distal bone beyond its tip joint,
  // among the vertices the distal and tip joints dominate.
  for (Finger f : kAllFingers) {
    const int distal = f == Finger::kThumb ? 3 : 5 * FingerIndex(f) + 3;
    const Eigen::Vector3d tip = hand.mesh_from_joint[distal + 1].translation();
    const Eigen::Vector3d dir = (tip - hand.mesh_from_joint[distal].translation()).normalized();
    double extent_mm = 0.0;
    for (size_t v = 0; v < nv; ++v) {
      const int dominant = hand.joints[v][0];
      if (dominant != distal && dominant != distal + 1) continue;
      extent_mm = std::max(extent_mm, (hand.bind_positions[v].cast<double>() - tip).dot(dir));
    }
    hand.fingertip_in_mesh[FingerIndex(f)] = tip + extent_mm * dir;
  }
  BuildUnitIcosphere(HandMeshOptions().marker_subdivisions, &hand.unit_sphere_positions, &hand.unit_sphere_triangles);
  return hand;
}

std::array<Eigen::Affine3d, kNumWebXrJoints> WebXrSkinningMatrices(const WebXrHand& hand, const HandModel& model,
                                                                   const HandKinematics& kin) {
  (void)model;
  const std::array<JointDrive, kNumWebXrJoints> drives = JointDrives();
  const auto bind_origin = [&hand](int j) -> Eigen::Vector3d { return hand.mesh_from_joint[j].translation(); };
  // Across-bone scale: our wrist-to-middle-MCP distance over theirs.
  const double cross_scale = (kin.keypoints[9] - kin.keypoints[0]).norm() / (bind_origin(11) - bind_origin(0)).norm();
  std::array<Eigen::Affine3d, kNumWebXrJoints> world_from_mesh;
  for (int j = 0; j < kNumWebXrJoints; ++j) {
    const JointDrive& d = drives[j];
    if (d.same_as >= 0) continue;  // filled below; same_as always refers to a lower index
    const Eigen::Vector3d p = bind_origin(j);
    // Distal bones (their child is a tip joint) aim at the fingertip surface end.
    const bool distal = d.webxr_child % 5 == 4;
    const Eigen::Vector3d p_child =
        distal ? hand.fingertip_in_mesh[d.webxr_child / 5] : Eigen::Vector3d(bind_origin(d.webxr_child));
    const Eigen::Matrix3d their = BoneFrame(p, p_child, hand.mesh_from_joint[j].linear().col(1));
    const Eigen::Vector3d q = d.our_origin_keypoint >= 0 ? kin.keypoints[d.our_origin_keypoint]
                                                         : Eigen::Vector3d(world_from_mesh[0] * p);
    const Eigen::Vector3d aim = kin.keypoints[d.our_aim_keypoint];
    const Eigen::Vector3d dorsal = -kin.world_from_frame[d.dorsal_frame].linear().col(1);
    const Eigen::Matrix3d ours = BoneFrame(q, aim, dorsal);
    const double stretch = (aim - q).norm() / (p_child - p).norm();
    const Eigen::Matrix3d linear = ours * Eigen::Vector3d(stretch, cross_scale, cross_scale).asDiagonal() * their.transpose();
    Eigen::Affine3d m = Eigen::Affine3d::Identity();
    m.linear() = linear;
    m.translation() = q - linear * p;
    world_from_mesh[j] = m;
  }
  for (int j = 0; j < kNumWebXrJoints; ++j) {
    if (drives[j].same_as >= 0) world_from_mesh[j] = world_from_mesh[drives[j].same_as];
  }
  return world_from_mesh;
}

Mesh PoseWebXrHand(const WebXrHand& hand, const HandModel& model, const HandKinematics& kinematics,
                   const Palette& palette, const HandMeshOptions& options) {
  options.Check();
  const std::array<Eigen::Affine3d, kNumWebXrJoints> skin = WebXrSkinningMatrices(hand, model, kinematics);
  std::array<Eigen::Matrix3f, kNumWebXrJoints> linear;
  std::array<Eigen::Vector3f, kNumWebXrJoints> trans;
  for (int j = 0; j < kNumWebXrJoints; ++j) {
    linear[j] = skin[j].linear().cast<float>();
    trans[j] = skin[j].translation().cast<float>();
  }
  Mesh mesh;
  const size_t n_skin = hand.bind_positions.size();
  const size_t n_sphere = hand.unit_sphere_positions.size();
  mesh.positions.resize(n_skin);
  for (size_t v = 0; v < n_skin; ++v) {
    Eigen::Vector3f q = Eigen::Vector3f::Zero();
    for (int k = 0; k < 4; ++k) {
      const float w = hand.weights[v][k];
      if (w == 0.0f) continue;
      const int j = hand.joints[v][k];
      q += w * (linear[j] * hand.bind_positions[v] + trans[j]);
    }
    mesh.positions[v] = q;
  }
  mesh.triangles = hand.triangles;
  // An affine map with a reflection would flip the winding; ours never reflects (det > 0).
  ComputeVertexNormals(&mesh);
  mesh.colors.assign(n_skin, options.skin_srgb);
  mesh.labels.assign(n_skin, kLabelHand);
  const float radius = static_cast<float>(options.marker_radius_mm);
  if (options.exact_marker_spheres) {
    for (int m = 0; m < kNumMarkers; ++m) {
      mesh.spheres.push_back(MarkerSphere(kinematics, m, radius, palette[m].srgb));
    }
    return mesh;
  }
  for (int m = 0; m < kNumMarkers; ++m) {
    const int base = static_cast<int>(mesh.positions.size());
    const Eigen::Vector3f centre = kinematics.markers[m].cast<float>();
    for (size_t v = 0; v < n_sphere; ++v) {
      mesh.positions.push_back(centre + radius * hand.unit_sphere_positions[v]);
      mesh.normals.push_back(hand.unit_sphere_positions[v]);
      mesh.colors.push_back(palette[m].srgb);
      mesh.labels.push_back(static_cast<uint8_t>(kLabelFirstMarker + m));
    }
    for (const Eigen::Vector3i& t : hand.unit_sphere_triangles) mesh.triangles.push_back(t + Eigen::Vector3i::Constant(base));
  }
  return mesh;
}

}  // namespace handfit
