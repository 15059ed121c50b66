#pragma once
// The "render a scene" pipeline: pose the hand, build its mesh with the seven marker spheres,
// render both views of the rig, and compute the ground truth the vision and fitting stages are
// scored against. Everything is deterministic: the same SceneSpec gives the same bytes.
//
// Output folder (WriteSceneOutputs, docs/renderer.md):
//   left.png, right.png          RGB, 8-bit sRGB
//   left_depth.tiff, right_depth.tiff   depth along camera z, 32-bit float mm (0 = background)
//   left_mask.png, right_mask.png       8-bit labels: 0 background, 1 hand, 2..8 marker 0..6
//   truth.json                   handfit.truth/1 (below)
//   calib.yml                    OpenCV FileStorage, cv::stereoCalibrate names (vision/calibration_io.h)
//   scene.json                   the resolved scene (SceneToJson)

#include <array>
#include <optional>
#include <string>

#include <Eigen/Core>
#include <Eigen/Geometry>

#include "core/camera.h"
#include "core/palette.h"
#include "hand/joints.h"
#include "hand/mesh.h"
#include "renderer/renderer.h"
#include "scenes/scene.h"

namespace handfit {

// Ground truth in one view.
struct ViewTruth {
  // Projection (with the view's lens distortion) of each marker sphere's centre, pixels.
  std::array<Eigen::Vector2d, kNumMarkers> marker_px{};
  // The marker's centre is in front of the camera, projects inside the image, lands on a mask
  // pixel with the marker's own label, and the rendered depth there agrees with the sphere's
  // front surface (within max(1 mm, radius)).
  std::array<bool, kNumMarkers> marker_visible{};
  // Number of mask pixels with the marker's label (0 when fully hidden or out of view).
  std::array<int, kNumMarkers> marker_pixel_count{};
  std::array<Eigen::Vector2d, kNumKeypoints> keypoint_px{};
  std::array<bool, kNumKeypoints> keypoint_in_image{};  // in front and inside the image
};

struct SceneTruth {
  HandPose pose;  // 27 DOF, mm / rad
  double hand_scale = 1.0;
  Side hand_side = Side::kRight;
  HandShape hand_shape = HandShape::Default();
  double marker_radius_mm = 5.0;
  Eigen::Isometry3d cam1_from_world = Eigen::Isometry3d::Identity();
  std::array<Eigen::Vector3d, kNumMarkers> markers_in_world{};   // sphere centres, mm
  std::array<Eigen::Vector3d, kNumMarkers> markers_in_cam1{};
  std::array<Eigen::Vector3d, kNumKeypoints> keypoints_in_world{};
  std::array<Eigen::Vector3d, kNumKeypoints> keypoints_in_cam1{};
  ViewTruth left;
  ViewTruth right;
};

struct StereoScene {
  SceneSpec spec;
  StereoCalibration calibration;  // as written to calib.yml
  Mesh mesh;                      // the posed hand with markers, world frame, mm
  RenderedView left;
  RenderedView right;
  SceneTruth truth;
};

// The posed scene mesh (hand + marker spheres, world frame) and the marker sphere centres, without
// rendering. Throws std::invalid_argument for a bad spec; std::runtime_error when the
// "webxr-right" mesh is asked for and its asset is missing (the message says how to fetch it).
struct PosedScene {
  Mesh mesh;
  std::array<Eigen::Vector3d, kNumMarkers> markers_in_world{};
  std::array<Eigen::Vector3d, kNumKeypoints> keypoints_in_world{};
};
PosedScene PoseScene(const SceneSpec& spec);

// The renderers' multisampling is set to the scene's (Renderer::SetMsaaSamples).
// Renders both views with one renderer (sequentially).
StereoScene RenderStereoScene(Renderer& renderer, const SceneSpec& spec);
// Renders the two views in two threads, one renderer each (they must be distinct objects).
StereoScene RenderStereoScene(Renderer& left_renderer, Renderer& right_renderer, const SceneSpec& spec);

// Ground truth from a rendered stereo pair (projections, depth-tested visibility). Exposed so
// that callers that render themselves get the same truth.
ViewTruth ComputeViewTruth(const CameraIntrinsics& camera,
                           const Eigen::Isometry3d& cam_from_world,
                           const std::array<Eigen::Vector3d, kNumMarkers>& markers_in_world,
                           const std::array<Eigen::Vector3d, kNumKeypoints>& keypoints_in_world,
                           double marker_radius_mm,
                           const RenderedView& view);

// An extra illustrative camera (single view, the rig's camera-1 intrinsics).
enum class ExtraView { kThreeQuarter };
ExtraView ParseExtraView(const std::string& name);  // "three-quarter"; throws listing the choices
CameraPlacement ExtraViewPlacement(const SceneSpec& spec, ExtraView view);
RenderedView RenderExtraView(Renderer& renderer, const SceneSpec& spec, const Mesh& posed_mesh, ExtraView view);

// Writes the output folder described at the top of this file (creating `dir`). Throws
// std::runtime_error when a file cannot be written.
void WriteSceneOutputs(const std::string& dir, const StereoScene& scene);
// truth.json content (handfit.truth/1).
Json SceneTruthToJson(const SceneTruth& truth, const StereoCalibration& calibration);
// What WriteSceneOutputs writes to truth.json: SceneTruthToJson plus the scene's name, seed and mesh.
Json TruthFileJson(const StereoScene& scene);

// Image files: PNG for masks, 32-bit float TIFF for depth (RGB images: vision/image_io.h). Throw
// std::runtime_error naming the file.
void WritePng(const std::string& path, const ImageGray8& image);
void WriteDepthTiff(const std::string& path, const ImageDepth32f& depth_mm);
ImageGray8 ReadPngGray(const std::string& path);
ImageDepth32f ReadDepthTiff(const std::string& path);

}  // namespace handfit
