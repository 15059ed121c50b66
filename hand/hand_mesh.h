#pragma once
// The procedural hand surface: a smooth, closed, consistently oriented triangle mesh generated
// from a HandModel's dimensions, skinned to its kinematic frames, plus the seven marker spheres.
//
// Construction (docs/mesh.md): an implicit surface — a rounded palm/wrist slab and one tapered
// capsule ("round cone") per phalanx, joined by a polynomial smooth minimum — is meshed once
// (surface nets on a regular grid, vertices projected onto the zero set) in a fixed "mesh pose"
// with the fingers spread, then skinned by linear-blend skinning over the kinematic frames
// (HandKinematics.world_from_frame). Normals are recomputed from the posed triangles.
//
// The fingertip surface ends at the tip keypoint (each distal capsule's end cap touches it) and
// the volar palm/wrist surface passes through marker sites a and b. The marker spheres are
// centred exactly on HandKinematics.markers.
//
// Frames: HandMeshModel stores rest positions in the mesh pose's wrist frame (= world for the
// mesh pose, whose wrist is the identity); PoseHandMesh outputs world coordinates, mm.

#include <array>
#include <cstdint>
#include <vector>

#include <Eigen/Core>
#include <Eigen/Geometry>

#include "core/palette.h"
#include "hand/hand_model.h"
#include "hand/kinematics.h"
#include "hand/mesh.h"

namespace handfit {

struct HandMeshOptions {
  double marker_radius_mm = 5.0;                   // radius of the seven marker spheres
  std::array<uint8_t, 3> skin_srgb = {224, 172, 140};  // skin colour, 8-bit sRGB
  // Resolution knobs. The grid spacing is multiplied by the model's uniform scale, so the
  // triangle count does not depend on the hand size.
  double grid_spacing_mm = 3.0;  // surface-nets cell size at scale 1 (about 14k skin triangles)
  int marker_subdivisions = 2;   // icosphere subdivision level of each marker sphere (320 tris)
  // true: the markers are exact spheres (Mesh::spheres, ray-cast by the renderer) instead of
  // icospheres; marker_subdivisions is then unused.
  bool exact_marker_spheres = false;
  // Blending: smooth-minimum radius between phalanges and the palm (webbing), and between
  // consecutive phalanges of a finger (joint creases).
  double palm_blend_mm = 7.0;
  double joint_blend_mm = 3.0;
  // Skinning: a vertex takes weight from every bone whose surface lies within this band of the
  // nearest bone surface (larger = softer joints).
  double skin_band_mm = 5.0;

  // Throws std::invalid_argument naming the value: radius outside (0, 50] mm, spacing outside
  // [0.5, 10] mm, subdivisions outside [0, 5], blends outside [0, 30] mm, band outside (0, 30] mm.
  void Check() const;
};

// Up to four bone influences per vertex.
inline constexpr int kMaxInfluences = 4;

// The rest-pose surface with skinning weights, built once per HandModel by BuildHandMesh.
// Plain data; PoseHandMesh only reads it.
class HandMeshModel {
 public:
  // Skin surface in the mesh pose (wrist frame, mm), and its triangles (CCW from outside).
  std::vector<Eigen::Vector3f> rest_positions;
  std::vector<Eigen::Vector3i> triangles;
  // Per vertex: frame indices (into HandKinematics.world_from_frame) and weights summing to 1;
  // unused slots have weight 0 and frame 0.
  std::vector<std::array<uint8_t, kMaxInfluences>> bone_frames;
  std::vector<std::array<float, kMaxInfluences>> bone_weights;
  // Inverse of each frame's world_from_frame in the mesh pose (frame_from_rest).
  std::array<Eigen::Isometry3d, kNumFrames> frame_from_rest;
  // One unit marker sphere (centred at the origin, radius 1) replicated for the seven markers;
  // empty with exact_marker_spheres.
  std::vector<Eigen::Vector3f> unit_sphere_positions;
  std::vector<Eigen::Vector3i> unit_sphere_triangles;
  double marker_radius_mm = 5.0;
  bool exact_marker_spheres = false;  // HandMeshOptions::exact_marker_spheres
  std::array<uint8_t, 3> skin_srgb{};
  std::array<std::array<uint8_t, 3>, kNumMarkers> marker_srgb{};

  size_t NumSkinVertices() const { return rest_positions.size(); }
  size_t NumVertices() const { return rest_positions.size() + kNumMarkers * unit_sphere_positions.size(); }
  size_t NumTriangles() const { return triangles.size() + kNumMarkers * unit_sphere_triangles.size(); }
};

// Builds the surface for `model` (any valid shape and scale; a left hand gets the right hand's
// surface mirrored, hand/handedness.h). Throws std::invalid_argument for bad options
// and std::runtime_error if the meshed surface is not a closed 2-manifold (a bug, not an input).
HandMeshModel BuildHandMesh(const HandModel& model, const Palette& palette, const HandMeshOptions& options = {});

// Poses the skin by linear-blend skinning and places the seven marker spheres at
// kinematics.markers. World frame, mm. Vertex order: skin vertices first (label kLabelHand),
// then marker m's sphere (label kLabelFirstMarker + m), m = 0..6 — or, with exact marker spheres,
// skin vertices only and Mesh::spheres[m] for marker m.
Mesh PoseHandMesh(const HandMeshModel& mesh_model, const HandKinematics& kinematics);
// Same, reusing `out`'s buffers (no allocation after the first call with the same model).
void PoseHandMesh(const HandMeshModel& mesh_model, const HandKinematics& kinematics, Mesh* out);

// Unit icosphere (radius 1, centred at the origin): an icosahedron subdivided `levels` times,
// triangles CCW from outside. 20 * 4^levels triangles.
void BuildUnitIcosphere(int levels, std::vector<Eigen::Vector3f>* positions, std::vector<Eigen::Vector3i>* triangles);

// Marker `marker`'s exact sphere: centred on kinematics.markers[marker], labelled
// kLabelFirstMarker + marker.
MeshSphere MarkerSphere(const HandKinematics& kinematics, int marker, float radius_mm,
                        const std::array<uint8_t, 3>& srgb);

// `mesh` with its exact spheres replaced by icospheres of `levels` subdivisions (triangles appended
// after the mesh's own, one vertex set per sphere, normals exact): for consumers that need
// triangles only (assimp export, triangle-only renderers). Throws std::invalid_argument for
// levels outside [0, 5] or a sphere with a non-finite centre or a radius <= 0.
Mesh TessellateSpheres(const Mesh& mesh, int levels);

// Recomputes unit per-vertex normals as the normalised sum of area-weighted face normals.
void ComputeVertexNormals(Mesh* mesh);

}  // namespace handfit
