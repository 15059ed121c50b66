#pragma once
// The WebXR generic hand (MIT licence, immersive-web/webxr-input-profiles, npm package
// @webxr-input-profiles/assets@1.0.20, dist/profiles/generic-hand/right.glb) posed from our
// HandKinematics, as an external, artist-made alternative to the procedural mesh.
//
// The asset is a skinned glTF (metres, 1360 vertices, 2314 triangles) with 25 joints in a flat
// hierarchy, WebXR joint conventions: -Z along the bone towards the fingertip, +Y dorsal.
// Posing (docs/mesh.md has the table): each joint J gets an affine skinning matrix that maps its
// bind frame onto a target frame built from our kinematics — origin at our corresponding joint,
// -Z aimed at our next joint, +Y towards the dorsal side of our corresponding frame — with the
// bone stretched along its axis so that the child joint lands on our child keypoint (across
// the bone the rig is scaled by the ratio of hand sizes). Distal bones aim the end of the
// asset's fingertip surface (not its tip joint, which is inside the finger) at our tip. Vertices are linear-blend skinned with
// the asset's own weights; normals are recomputed. Our seven marker spheres are added at our
// marker sites (tips c-g sit on its fingertips; a and b are not guaranteed to touch this surface: its
// palm is thinner than ours).
//
// assimp is used only inside webxr_hand.cc (besides mesh_io.cc).

#include <array>
#include <string>
#include <vector>

#include <Eigen/Core>
#include <Eigen/Geometry>

#include "core/palette.h"
#include "hand/hand_mesh.h"
#include "hand/hand_model.h"
#include "hand/kinematics.h"
#include "hand/mesh.h"

namespace handfit {

inline constexpr int kNumWebXrJoints = 25;

// The WebXR joint names in their order (wrist, thumb-metacarpal, ..., pinky-finger-tip).
const std::array<std::string, kNumWebXrJoints>& WebXrJointNames();

// The loaded asset, in mm, in its bind pose (plain data; PoseWebXrHand only reads it).
class WebXrHand {
 public:
  std::vector<Eigen::Vector3f> bind_positions;  // mesh space, mm
  std::vector<Eigen::Vector3i> triangles;       // CCW from outside
  std::vector<std::array<uint8_t, 4>> joints;   // per vertex: WebXR joint indices (0..24)
  std::vector<std::array<float, 4>> weights;    // per vertex: weights, sum 1
  // Bind-pose joint frames in mesh space (mm): mesh_from_joint.
  std::array<Eigen::Isometry3d, kNumWebXrJoints> mesh_from_joint;
  // Per finger (thumb..little): the end of the fingertip surface along the distal bone, mesh
  // space, mm (the asset's tip joint lies inside the fingertip; our tip keypoint is on the
  // surface, so the distal bone is aimed at this point instead).
  std::array<Eigen::Vector3d, kNumFingers> fingertip_in_mesh;
  std::vector<Eigen::Vector3f> unit_sphere_positions;  // marker sphere template
  std::vector<Eigen::Vector3i> unit_sphere_triangles;
};

// Reads the asset (any file with those 25 joint names). Throws std::runtime_error naming the
// path when it is missing, unreadable, has no skinned mesh or lacks a joint.
WebXrHand LoadWebXrHand(const std::string& path);

// assets/external/webxr-generic-hand/right.glb (fetched by assets/fetch-webxr-hand.sh).
std::string DefaultWebXrHandPath();

// Affine skinning matrices world_from_mesh for each WebXR joint (mm), for tests and renderers
// that skin on their own.
std::array<Eigen::Affine3d, kNumWebXrJoints> WebXrSkinningMatrices(const WebXrHand& hand, const HandModel& model,
                                                                   const HandKinematics& kinematics);

// Posed WebXR skin (label kLabelHand, options.skin_srgb) followed by the seven marker spheres
// (options.marker_radius_mm, palette colours, labels kLabelFirstMarker + m), world frame, mm.
Mesh PoseWebXrHand(const WebXrHand& hand, const HandModel& model, const HandKinematics& kinematics,
                   const Palette& palette, const HandMeshOptions& options = {});

}  // namespace handfit
