#pragma once
// The page's 3-D view of a chosen case: the true skeleton and one or two fitted ones (the 21
// keypoints as spheres, their bones as thin cylinders) and the measured markers, written
// as glTF 2.0 binary through assimp (hand/mesh_io.h ExportMesh) and shown in the page by the
// <model-viewer> component (assets/fetch-model-viewer.sh), the .glb embedded as a data: URI so the
// page works from file:// (where Chromium blocks fetch() of local files).
//
// Frames: the model is in the viewer's (glTF: y up, the viewer looking along -z). A rendered case's
// points are in camera 1's frame (x right, y down, z forward, mm), drawn as (x, -y, -z), so the
// viewer's first view is the camera's. A marker-only case's points are in the markers' world frame,
// which is the unposed hand's wrist frame (x distal, y volar, z radial; docs/conventions.md), drawn
// as (z, x, y): the first view looks at the palm with the fingers up. Labels (hence glTF mesh
// names): "label_20" the truth, "label_21" the first fit, "label_22" the second, "marker_<name>"
// the markers in their palette colours.

#include <array>
#include <filesystem>
#include <optional>
#include <string>
#include <vector>

#include <Eigen/Core>

#include "core/palette.h"
#include "fitter/fitter.h"
#include "hand/joints.h"
#include "hand/mesh.h"
#include "reports/html_writer.h"

namespace handfit {

inline constexpr uint8_t kLabelTruthSkeleton = 20;
inline constexpr uint8_t kLabelFitSkeleton = 21;  // the first fit; the second is 22
inline constexpr int kMaxCaseFits = 2;

// The frame of a case's points (above).
enum class CaseFrame { kCamera1, kWorld };

using Keypoints3d = std::array<Eigen::Vector3d, kNumKeypoints>;

struct SkeletonCase {
  std::string name;     // file stem: DIR/models/<name>.glb
  std::string caption;  // plain text
  CaseFrame frame = CaseFrame::kCamera1;
  Keypoints3d truth_mm{};
  // The fits' keypoints (mm), drawn in orange, then grey; nullopt for a fit that failed (not drawn).
  std::vector<std::optional<Keypoints3d>> fits_mm;
  std::array<std::optional<Eigen::Vector3d>, kNumMarkers> markers_mm{};  // triangulated or noisy
};

// A fit's keypoints for a case: nullopt when the fit failed.
std::optional<Keypoints3d> KeypointsOf(const FitResult& fit);
// The keypoints of `pose` (forward kinematics of `model`), in the pose's world frame.
Keypoints3d KeypointsOf(const HandModel& model, const HandPose& pose);

// The case as a triangle mesh in the viewer's frame (above), mm. Throws std::invalid_argument
// for a non-finite point or more than kMaxCaseFits fits.
Mesh SkeletonCaseMesh(const SkeletonCase& c);

// Writes DIR/models/<name>.glb and returns the page's view of it (its data: URI embedded).
// Throws as ExportMesh, and std::invalid_argument for a name that is not a plain file stem.
HtmlModel WriteSkeletonCase(const std::filesystem::path& dir, const SkeletonCase& c);

// RFC 4648 base64 of `bytes` (with padding).
std::string Base64(const std::string& bytes);

}  // namespace handfit
