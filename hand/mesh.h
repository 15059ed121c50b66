#pragma once
// A triangle mesh as it crosses stage boundaries (mesh generator -> renderer, assimp I/O).
// Positions in mm in the frame the producer states (posed meshes: world). Triangles are
// counter-clockwise seen from outside (outward normals). A mesh may also hold exact spheres (the
// markers): the renderer ray-casts them; consumers that need triangles (assimp export) tessellate
// them (TessellateSpheres, hand/hand_mesh.h).

#include <array>
#include <cmath>
#include <cstdint>
#include <vector>

#include <Eigen/Core>

namespace handfit {

// Per-vertex labels; the renderer's instance mask uses the same values.
inline constexpr uint8_t kLabelBackground = 0;
inline constexpr uint8_t kLabelHand = 1;
// Marker with id m (core/palette.h) has label kLabelFirstMarker + m (2..8).
inline constexpr uint8_t kLabelFirstMarker = 2;

// A sphere drawn exactly (not as triangles), with one colour and one label.
struct MeshSphere {
  Eigen::Vector3f center = Eigen::Vector3f::Zero();  // mm
  float radius_mm = 0.0f;
  std::array<uint8_t, 3> color{};  // sRGB
  uint8_t label = kLabelHand;
  // A finite centre and a finite radius > 0 (what the renderer and TessellateSpheres accept).
  bool Valid() const { return center.allFinite() && std::isfinite(radius_mm) && radius_mm > 0.0f; }
};

struct Mesh {
  std::vector<Eigen::Vector3f> positions;       // mm
  std::vector<Eigen::Vector3f> normals;         // unit, one per vertex
  std::vector<std::array<uint8_t, 3>> colors;   // sRGB per vertex
  std::vector<uint8_t> labels;                  // one per vertex (see above)
  std::vector<Eigen::Vector3i> triangles;       // vertex indices, CCW from outside
  std::vector<MeshSphere> spheres;              // exact spheres, part of the surface

  size_t NumVertices() const { return positions.size(); }
  size_t NumTriangles() const { return triangles.size(); }
};

}  // namespace handfit
