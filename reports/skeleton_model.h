#pragma once
// The page's 3-D view of a chosen case: the true and the fitted skeleton (the 21 keypoints as
// spheres, their bones as thin cylinders) and the triangulated markers, in two colours, written
// as glTF 2.0 binary through assimp (hand/mesh_io.h ExportMesh) and shown in the page by the
// <model-viewer> component (assets/fetch-model-viewer.sh), the .glb embedded as a data: URI so the
// page works from file:// (where Chromium blocks fetch() of local files).
//
// Frame: the case's points are in camera 1's frame (x right, y down, z forward, mm); the model is
// in the viewer's (glTF: y up, the viewer looking along -z), i.e. (x, -y, -z), so the viewer's
// first view is the camera's. Labels (hence glTF mesh names): "label_20" the truth, "label_21"
// the fit, "marker_<name>" the triangulated markers in their palette colours.

#include <array>
#include <filesystem>
#include <optional>
#include <string>

#include <Eigen/Core>

#include "core/palette.h"
#include "hand/joints.h"
#include "hand/mesh.h"
#include "reports/html_writer.h"

namespace handfit {

inline constexpr uint8_t kLabelTruthSkeleton = 20;
inline constexpr uint8_t kLabelFitSkeleton = 21;

struct SkeletonCase {
  std::string name;                                            // file stem: DIR/models/<name>.glb
  std::string caption;                                         // plain text
  std::array<Eigen::Vector3d, kNumKeypoints> truth_in_cam1{};  // mm
  // The fit's keypoints (mm); nullopt when the fit failed (only the truth is drawn).
  std::optional<std::array<Eigen::Vector3d, kNumKeypoints>> fit_in_cam1;
  std::array<std::optional<Eigen::Vector3d>, kNumMarkers> measured_markers_in_cam1{};  // mm
};

// The case as a triangle mesh in the viewer's frame (above), mm. Throws std::invalid_argument
// for a non-finite point.
Mesh SkeletonCaseMesh(const SkeletonCase& c);

// Writes DIR/models/<name>.glb and returns the page's view of it (its data: URI embedded).
// Throws as ExportMesh, and std::invalid_argument for a name that is not a plain file stem.
HtmlModel WriteSkeletonCase(const std::filesystem::path& dir, const SkeletonCase& c);

// RFC 4648 base64 of `bytes` (with padding).
std::string Base64(const std::string& bytes);

}  // namespace handfit
