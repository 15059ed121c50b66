#pragma once
// Mesh file I/O through assimp (the only place assimp is used besides hand/webxr_hand.cc; its
// scene is converted to our Mesh at once).
//
// Formats, chosen by the file extension (case-insensitive):
//   .glb   glTF 2.0 binary. Positions in metres as glTF requires (our mm / 1000), normals, and
//          vertex colours as COLOR_0 in linear RGB (converted from/to our 8-bit sRGB).
//   .gltf  glTF 2.0 text + embedded/side buffer (same content as .glb).
//   .obj   Wavefront OBJ, positions in mm, vertex colours as "v x y z r g b" (sRGB in [0, 1]).
// Each vertex label becomes its own mesh/object: "hand" (kLabelHand), "marker_<name>" (marker
// with that palette name, e.g. "marker_thumb"), "label_<n>" otherwise, each with a material of
// its colour, so plain viewers show the markers coloured even without vertex colours. Import
// maps these names back to labels (any other mesh: kLabelHand) and concatenates all meshes of
// the scene (node transforms applied) into one Mesh, vertex order per mesh preserved.
// Exact spheres (Mesh::spheres) are written as icospheres of kExportSphereSubdivisions levels
// (formats without spheres); they come back as triangles.

#include <string>

#include "hand/mesh.h"

namespace handfit {

inline constexpr int kExportSphereSubdivisions = 3;  // 1280 triangles per sphere

// Writes `mesh` (positions in mm). Throws std::invalid_argument for an unsupported extension
// or an inconsistent mesh (attribute sizes, indices), std::runtime_error naming the path when
// assimp cannot write it.
void ExportMesh(const Mesh& mesh, const std::string& path);

// Reads any format assimp knows (triangulated; identical vertices joined, so an OBJ comes back
// with one vertex per distinct position/normal/colour). Positions in mm (glTF metres are
// converted). Missing normals are computed; missing colours are white. Throws
// std::runtime_error naming the path and assimp's message on failure.
Mesh ImportMesh(const std::string& path);

// "glb", "gltf", "obj" when `path` ends in a supported extension, else throws
// std::invalid_argument listing the supported ones.
std::string MeshFormatFromPath(const std::string& path);

}  // namespace handfit
