#pragma once
// Scene and rig files: what to render (pose, hand size, mesh, markers), from where (the stereo
// rig), and how (lights, background, multisampling, distortion, image noise). JSON, degrees
// and millimetres at the edge, parsed strictly (unknown keys are errors). docs/renderer.md
// describes both formats; scenes/rigs/ holds the rigs and scenes/*.json the shipped scenes.
//
// Frames: the world frame is the frame the hand pose's wrist transform is expressed in
// (world_from_wrist = HandPose::WorldFromWrist()); with the default identity wrist pose it is
// the wrist frame (x distal, y volar, z radial). The rig is placed in the world frame.
//
// Rig placement: the rig centre sits at look_at + distance * d with
//   d = (sin(el), cos(el) cos(az), cos(el) sin(az))
// (az = el = 0: on the volar side, +y, looking at the palm), its optical axis pointing at the
// look-at point, image "up" (-y_cam) as close as possible to world +x (fingers up in the
// image). Camera 1 ("left") sits at -baseline/2 along the rig's x axis, camera 2 at
// +baseline/2; each is turned towards the other by vergence/2 about the rig's y axis
// (vergence 0: parallel axes; "converge": the axes meet at the look-at point).

#include <array>
#include <cstdint>
#include <optional>
#include <string>
#include <vector>

#include <Eigen/Geometry>

#include "core/camera.h"
#include "core/json_io.h"
#include "hand/hand_model.h"
#include "hand/hand_pose.h"
#include "renderer/renderer.h"

namespace handfit {

// Where a camera (or a rig's centre) sits around the hand, world frame.
struct CameraPlacement {
  double distance_mm = 500.0;
  double azimuth_rad = 0.0;
  double elevation_rad = 0.0;
  Eigen::Vector3d look_at_in_world = Eigen::Vector3d(70, 0, 0);
  void Check() const;  // distance > 0, |elevation| < 89 deg, finite
};

// cam_from_world of a single camera at `placement`, looking at its look-at point.
Eigen::Isometry3d CamFromWorldForPlacement(const CameraPlacement& placement);

struct RigSpec {
  std::string name = "default";
  CameraIntrinsics camera1;  // size, K, distortion
  CameraIntrinsics camera2;
  double baseline_mm = 120.0;
  double vergence_rad = 0.0;  // total angle between the two optical axes
  CameraPlacement placement;
  void Check() const;  // throws std::invalid_argument naming the field
};

// The calibration of the rig (cv::stereoCalibrate convention: R, T map camera-1 coordinates to
// camera 2) and where camera 1 sits.
StereoCalibration RigCalibration(const RigSpec& rig);
Eigen::Isometry3d Cam1FromWorld(const RigSpec& rig);

// How the hand pose is given.
struct PoseSource {
  enum class Kind { kGesture, kFile, kInline, kRandom };
  Kind kind = Kind::kGesture;
  std::string gesture = "open";  // kGesture
  std::string file;              // kFile (absolute after loading)
  Json inline_pose;              // kInline: a handfit.pose/1 object (angles_deg, constrained)
};

enum class MeshKind { kProcedural, kWebXrRight };
std::string MeshKindName(MeshKind kind);  // "procedural", "webxr-right"
MeshKind ParseMeshKind(const std::string& name);  // throws std::invalid_argument listing the choices

struct SceneSpec {
  std::string name = "default";
  PoseSource pose_source;
  HandPose pose;            // resolved from pose_source (+ wrist override), 27 DOF
  double hand_scale = 1.0;  // HandScale::uniform
  Side hand_side = Side::kRight;
  HandShape hand_shape = HandShape::Default();  // the hand's dimensions (a hand file's shape)
  RigSpec rig;
  Lighting lighting;
  Background background;
  std::string background_file;  // for the record when background.kind == kImage
  uint64_t seed = 1;            // random pose, image noise
  MeshKind mesh = MeshKind::kProcedural;
  double marker_radius_mm = 5.0;
  int msaa_samples = 4;
  bool distortion = true;          // false: render with zero distortion whatever the rig says
  double image_noise_sigma = 0.0;  // Gaussian noise added to RGB, 8-bit units, seeded by `seed`
  void Check() const;
};

// Rig files: handfit.rig/1. `name_or_path` is a rig name under scenes/rigs/ ("default") or a
// path to a .json file. Throws std::runtime_error (unreadable file) or std::invalid_argument
// naming the file and key (missing or unknown key, zero focal length, bad size, ...).
RigSpec LoadRig(const std::string& name_or_path);
RigSpec RigFromJson(const Json& json, const std::string& context);
Json RigToJson(const RigSpec& rig);
std::string RigDir();  // scenes/rigs/

// Scene files: handfit.scene/1. Relative paths inside (pose file, rig file, background image)
// are resolved against the scene file's folder. Throws like LoadRig; an unknown gesture lists
// the known ones.
SceneSpec LoadSceneFile(const std::string& path);
SceneSpec SceneFromJson(const Json& json, const std::string& context, const std::string& base_dir);
// The resolved scene (pose as 27 angles, rig inline), which LoadSceneFile reads back to the
// same SceneSpec.
Json SceneToJson(const SceneSpec& scene);

// The default scene: open hand, default rig (scenes/rigs/default.json), two lights, gradient
// background, procedural mesh, 5 mm markers, 4x MSAA.
SceneSpec DefaultScene();
// The default scene with `pose` and a seed; what tests and dataset generators start from.
SceneSpec MakeScene(const HandPose& pose, uint64_t seed);

// The hand model the scene's pose is interpreted with: its shape, scale and side.
HandModel SceneHandModel(const SceneSpec& scene);

}  // namespace handfit
