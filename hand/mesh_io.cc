#include "hand/mesh_io.h"

#include <algorithm>
#include <cctype>
#include <cmath>
#include <filesystem>
#include <map>
#include <memory>
#include <stdexcept>
#include <string>
#include <vector>

#include <assimp/Exporter.hpp>
#include <assimp/Importer.hpp>
#include <assimp/material.h>
#include <assimp/postprocess.h>
#include <assimp/scene.h>

#include "core/check.h"
#include "core/palette.h"
#include "hand/hand_mesh.h"

namespace handfit {
namespace {

constexpr float kMetresPerMm = 1e-3f;

std::string Lower(std::string s) {
  std::transform(s.begin(), s.end(), s.begin(), [](unsigned char c) { return static_cast<char>(std::tolower(c)); });
  return s;
}

float SrgbToLinear(uint8_t c) {
  const float v = c / 255.0f;
  return v <= 0.04045f ? v / 12.92f : std::pow((v + 0.055f) / 1.055f, 2.4f);
}

uint8_t LinearToSrgb(float v) {
  v = std::clamp(v, 0.0f, 1.0f);
  const float s = v <= 0.0031308f ? 12.92f * v : 1.055f * std::pow(v, 1.0f / 2.4f) - 0.055f;
  return static_cast<uint8_t>(std::lround(std::clamp(s, 0.0f, 1.0f) * 255.0f));
}

std::string LabelName(uint8_t label) {
  if (label == kLabelHand) return "hand";
  if (label >= kLabelFirstMarker && label < kLabelFirstMarker + kNumMarkers) {
    return "marker_" + MarkerNames()[label - kLabelFirstMarker];
  }
  return "label_" + std::to_string(label);
}

uint8_t LabelFromName(const std::string& name) {
  for (int m = 0; m < kNumMarkers; ++m) {
    if (name == "marker_" + MarkerNames()[m]) return static_cast<uint8_t>(kLabelFirstMarker + m);
  }
  if (name.rfind("label_", 0) == 0) {
    try {
      const int value = std::stoi(name.substr(6));
      if (value >= 0 && value <= 255) return static_cast<uint8_t>(value);
    } catch (const std::exception&) {
    }
  }
  return kLabelHand;
}

void CheckMesh(const Mesh& mesh) {
  const size_t nv = mesh.positions.size();
  HANDFIT_CHECK((nv > 0 && !mesh.triangles.empty()) || !mesh.spheres.empty(),
                "ExportMesh: empty mesh (" << nv << " vertices, " << mesh.triangles.size() << " triangles, no spheres)");
  HANDFIT_CHECK(mesh.normals.empty() || mesh.normals.size() == nv,
                "ExportMesh: " << mesh.normals.size() << " normals for " << nv << " vertices");
  HANDFIT_CHECK(mesh.colors.empty() || mesh.colors.size() == nv,
                "ExportMesh: " << mesh.colors.size() << " colours for " << nv << " vertices");
  HANDFIT_CHECK(mesh.labels.empty() || mesh.labels.size() == nv,
                "ExportMesh: " << mesh.labels.size() << " labels for " << nv << " vertices");
  for (size_t t = 0; t < mesh.triangles.size(); ++t) {
    for (int c = 0; c < 3; ++c) {
      const int index = mesh.triangles[t][c];
      HANDFIT_CHECK(index >= 0 && static_cast<size_t>(index) < nv,
                    "ExportMesh: triangle " << t << " has vertex index " << index << " (mesh has " << nv << ")");
    }
  }
  for (size_t v = 0; v < nv; ++v) {
    HANDFIT_CHECK(mesh.positions[v].allFinite(), "ExportMesh: vertex " << v << " has a non-finite position");
  }
}

// One aiMesh per label (in label order); a triangle goes to its first vertex's label, and
// vertices are duplicated into every group that uses them.
std::unique_ptr<aiScene> BuildScene(const Mesh& mesh, bool gltf) {
  const size_t nv = mesh.positions.size();
  std::map<uint8_t, std::vector<size_t>> triangles_of_label;
  for (size_t t = 0; t < mesh.triangles.size(); ++t) {
    const uint8_t label = mesh.labels.empty() ? kLabelHand : mesh.labels[mesh.triangles[t][0]];
    triangles_of_label[label].push_back(t);
  }
  auto scene = std::make_unique<aiScene>();
  const unsigned int num_meshes = static_cast<unsigned int>(triangles_of_label.size());
  // One child node per mesh: assimp's glTF exporter merges the meshes of one node into one
  // glTF mesh (and the names would be lost).
  scene->mRootNode = new aiNode("handfit_mesh");
  scene->mRootNode->mNumChildren = num_meshes;
  scene->mRootNode->mChildren = new aiNode*[num_meshes];
  scene->mNumMeshes = num_meshes;
  scene->mMeshes = new aiMesh*[num_meshes];
  scene->mNumMaterials = num_meshes;
  scene->mMaterials = new aiMaterial*[num_meshes];
  const float position_scale = gltf ? kMetresPerMm : 1.0f;
  unsigned int mesh_index = 0;
  for (const auto& [label, tris] : triangles_of_label) {
    std::vector<int> local(nv, -1);
    std::vector<size_t> vertices;
    for (size_t t : tris) {
      for (int c = 0; c < 3; ++c) {
        const int v = mesh.triangles[t][c];
        if (local[v] < 0) {
          local[v] = static_cast<int>(vertices.size());
          vertices.push_back(static_cast<size_t>(v));
        }
      }
    }
    // Keep the original vertex order within the group (stable round trips).
    std::sort(vertices.begin(), vertices.end());
    for (size_t i = 0; i < vertices.size(); ++i) local[vertices[i]] = static_cast<int>(i);

    auto* out = new aiMesh();
    scene->mMeshes[mesh_index] = out;
    auto* node = new aiNode(LabelName(label));
    node->mParent = scene->mRootNode;
    node->mNumMeshes = 1;
    node->mMeshes = new unsigned int[1]{mesh_index};
    scene->mRootNode->mChildren[mesh_index] = node;
    out->mName = LabelName(label);
    out->mMaterialIndex = mesh_index;
    out->mPrimitiveTypes = aiPrimitiveType_TRIANGLE;
    out->mNumVertices = static_cast<unsigned int>(vertices.size());
    out->mVertices = new aiVector3D[vertices.size()];
    if (!mesh.normals.empty()) out->mNormals = new aiVector3D[vertices.size()];
    if (!mesh.colors.empty()) out->mColors[0] = new aiColor4D[vertices.size()];
    std::array<double, 3> color_sum = {0, 0, 0};
    for (size_t i = 0; i < vertices.size(); ++i) {
      const size_t v = vertices[i];
      const Eigen::Vector3f& p = mesh.positions[v];
      out->mVertices[i] = aiVector3D(p.x() * position_scale, p.y() * position_scale, p.z() * position_scale);
      if (out->mNormals != nullptr) {
        const Eigen::Vector3f& n = mesh.normals[v];
        out->mNormals[i] = aiVector3D(n.x(), n.y(), n.z());
      }
      if (out->mColors[0] != nullptr) {
        const auto& c = mesh.colors[v];
        out->mColors[0][i] = gltf ? aiColor4D(SrgbToLinear(c[0]), SrgbToLinear(c[1]), SrgbToLinear(c[2]), 1.0f)
                                  : aiColor4D(c[0] / 255.0f, c[1] / 255.0f, c[2] / 255.0f, 1.0f);
        for (int k = 0; k < 3; ++k) color_sum[k] += c[k];
      }
    }
    out->mNumFaces = static_cast<unsigned int>(tris.size());
    out->mFaces = new aiFace[tris.size()];
    for (size_t f = 0; f < tris.size(); ++f) {
      aiFace& face = out->mFaces[f];
      face.mNumIndices = 3;
      face.mIndices = new unsigned int[3];
      for (int c = 0; c < 3; ++c) face.mIndices[c] = static_cast<unsigned int>(local[mesh.triangles[tris[f]][c]]);
    }

    auto* material = new aiMaterial();
    const aiString material_name(LabelName(label));
    material->AddProperty(&material_name, AI_MATKEY_NAME);
    std::array<uint8_t, 3> mean = {255, 255, 255};
    if (!mesh.colors.empty()) {
      for (int k = 0; k < 3; ++k) mean[k] = static_cast<uint8_t>(std::lround(color_sum[k] / vertices.size()));
    }
    const aiColor4D diffuse = gltf ? aiColor4D(SrgbToLinear(mean[0]), SrgbToLinear(mean[1]), SrgbToLinear(mean[2]), 1.0f)
                                   : aiColor4D(mean[0] / 255.0f, mean[1] / 255.0f, mean[2] / 255.0f, 1.0f);
    material->AddProperty(&diffuse, 1, AI_MATKEY_COLOR_DIFFUSE);
    material->AddProperty(&diffuse, 1, AI_MATKEY_BASE_COLOR);
    scene->mMaterials[mesh_index] = material;
    ++mesh_index;
  }
  return scene;
}

void AppendMeshes(const aiScene& scene, const aiNode& node, const aiMatrix4x4& parent, float position_scale,
                  bool srgb_colours, Mesh* out) {
  const aiMatrix4x4 world = parent * node.mTransformation;
  aiMatrix3x3 normal_matrix(world);
  normal_matrix.Inverse().Transpose();
  for (unsigned int i = 0; i < node.mNumMeshes; ++i) {
    const aiMesh& m = *scene.mMeshes[node.mMeshes[i]];
    if ((m.mPrimitiveTypes & aiPrimitiveType_TRIANGLE) == 0) continue;
    const int base = static_cast<int>(out->positions.size());
    uint8_t label = LabelFromName(m.mName.C_Str());
    if (label == kLabelHand) label = LabelFromName(node.mName.C_Str());
    for (unsigned int v = 0; v < m.mNumVertices; ++v) {
      const aiVector3D p = world * m.mVertices[v];
      out->positions.emplace_back(p.x * position_scale, p.y * position_scale, p.z * position_scale);
      if (m.mNormals != nullptr) {
        aiVector3D n = normal_matrix * m.mNormals[v];
        n.Normalize();
        out->normals.emplace_back(n.x, n.y, n.z);
      }
      if (m.mColors[0] != nullptr) {
        const aiColor4D& c = m.mColors[0][v];
        out->colors.push_back(srgb_colours ? std::array<uint8_t, 3>{LinearToSrgb(c.r), LinearToSrgb(c.g), LinearToSrgb(c.b)}
                                           : std::array<uint8_t, 3>{
                                                 static_cast<uint8_t>(std::lround(std::clamp(c.r, 0.0f, 1.0f) * 255)),
                                                 static_cast<uint8_t>(std::lround(std::clamp(c.g, 0.0f, 1.0f) * 255)),
                                                 static_cast<uint8_t>(std::lround(std::clamp(c.b, 0.0f, 1.0f) * 255))});
      } else {
        out->colors.push_back({255, 255, 255});
      }
      out->labels.push_back(label);
    }
    if (m.mNormals == nullptr) out->normals.resize(out->positions.size(), Eigen::Vector3f::Zero());
    for (unsigned int f = 0; f < m.mNumFaces; ++f) {
      const aiFace& face = m.mFaces[f];
      if (face.mNumIndices != 3) continue;
      out->triangles.emplace_back(base + static_cast<int>(face.mIndices[0]), base + static_cast<int>(face.mIndices[1]),
                                  base + static_cast<int>(face.mIndices[2]));
    }
  }
  for (unsigned int c = 0; c < node.mNumChildren; ++c) {
    AppendMeshes(scene, *node.mChildren[c], world, position_scale, srgb_colours, out);
  }
}

}  // namespace

std::string MeshFormatFromPath(const std::string& path) {
  const std::string ext = Lower(std::filesystem::path(path).extension().string());
  if (ext == ".glb") return "glb";
  if (ext == ".gltf") return "gltf";
  if (ext == ".obj") return "obj";
  throw std::invalid_argument("mesh file '" + path + "': unsupported extension '" + ext +
                              "' (supported: .glb, .gltf, .obj)");
}

void ExportMesh(const Mesh& mesh, const std::string& path) {
  const std::string format = MeshFormatFromPath(path);
  CheckMesh(mesh);
  const Mesh triangles = TessellateSpheres(mesh, kExportSphereSubdivisions);
  const bool gltf = format != "obj";
  std::unique_ptr<aiScene> scene = BuildScene(triangles, gltf);
  const char* format_id = format == "glb" ? "glb2" : format == "gltf" ? "gltf2" : "obj";
  Assimp::Exporter exporter;
  // Write the scene as built: no post-processing (it would join or reorder vertices).
  if (exporter.Export(scene.get(), format_id, path, 0u) != aiReturn_SUCCESS) {
    throw std::runtime_error("cannot write mesh file '" + path + "': " + exporter.GetErrorString());
  }
  if (!std::filesystem::exists(path)) throw std::runtime_error("cannot write mesh file '" + path + "'");
}

Mesh ImportMesh(const std::string& path) {
  if (!std::filesystem::exists(path)) throw std::runtime_error("mesh file '" + path + "' does not exist");
  Assimp::Importer importer;
  const aiScene* scene =
      importer.ReadFile(path, aiProcess_Triangulate | aiProcess_JoinIdenticalVertices | aiProcess_SortByPType);
  if (scene == nullptr || scene->mRootNode == nullptr) {
    throw std::runtime_error("cannot read mesh file '" + path + "': " + importer.GetErrorString());
  }
  const std::string ext = Lower(std::filesystem::path(path).extension().string());
  const bool gltf = ext == ".glb" || ext == ".gltf";
  Mesh mesh;
  AppendMeshes(*scene, *scene->mRootNode, aiMatrix4x4(), gltf ? 1.0f / kMetresPerMm : 1.0f, gltf, &mesh);
  if (mesh.triangles.empty()) throw std::runtime_error("mesh file '" + path + "' has no triangles");
  bool missing_normals = false;
  for (const Eigen::Vector3f& n : mesh.normals) missing_normals |= !(n.squaredNorm() > 0.5f);
  if (missing_normals) ComputeVertexNormals(&mesh);
  return mesh;
}

}  // namespace handfit
