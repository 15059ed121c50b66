// handfit pose: pose the hand from a gesture or an angle file; write its markers and keypoints.

#include <cmath>
#include <iostream>
#include <memory>
#include <string>
#include <vector>

#include "apps/commands.h"
#include "apps/hand_cli.h"
#include "core/check.h"
#include "core/json_io.h"
#include "core/marker_set.h"
#include "hand/hand_mesh.h"
#include "hand/hand_model.h"
#include "hand/kinematics.h"
#include "hand/mesh_io.h"
#include "hand/pose_io.h"
#include "hand/range_of_motion.h"
#include "hand/webxr_hand.h"

namespace handfit::cli {
namespace {

struct PoseArgs {
  HandArgs hand;
  int range_of_motion_frames = 0;  // > 0: a range-of-motion sequence instead of one pose
  int flat_frames = RangeOfMotionOptions().flat_frames;  // its first frames: the hand held flat
  uint64_t seed = 1;
  double marker_noise_mm = 0.0;  // the sequence's Gaussian marker noise, per axis
  std::string gesture;
  std::string angles_file;
  std::string markers_out;
  std::string mesh_out;
  std::string mesh_name = "procedural";
  double marker_radius_mm = HandMeshOptions().marker_radius_mm;
  double hand_scale = 1.0;
};

// --range-of-motion N: the markers of a calibration sequence (hand/range_of_motion.h), one JSON line
// per frame with the true pose, optionally with Gaussian noise: what `handfit calibrate` reads.
void WriteRangeOfMotion(const PoseArgs& args, const HandModel& model) {
  HANDFIT_CHECK(std::isfinite(args.marker_noise_mm) && args.marker_noise_mm >= 0 && args.marker_noise_mm <= 50,
                "pose: --marker-noise-mm " << args.marker_noise_mm << " outside [0, 50]");
  RangeOfMotionOptions options;
  options.frames = args.range_of_motion_frames;
  options.flat_frames = args.flat_frames;
  Rng rng(args.seed);
  const std::vector<HandPose> poses = RangeOfMotionSequence(model, options, rng);
  std::string text;
  for (size_t k = 0; k < poses.size(); ++k) {
    const HandKinematics kin = ForwardKinematics(model, poses[k]);
    MarkerSet markers;
    for (int i = 0; i < kNumMarkers; ++i) {
      markers.position_mm[i] =
          kin.markers[i] +
          args.marker_noise_mm * Eigen::Vector3d(StandardNormal(rng), StandardNormal(rng), StandardNormal(rng));
    }
    Json line = MarkerSetToJson(markers);
    line["frame"] = k;
    line["hand"] = SideName(model.side());
    line["pose"] = PoseToJson(poses[k], "");
    text += line.dump() + "\n";
  }
  WriteTextFile(args.markers_out, text);
  std::cout << "wrote " << args.markers_out << " (" << poses.size() << " frames of a range of motion, "
            << SideName(model.side()) << " hand, the first " << options.flat_frames << " held flat, marker noise "
            << args.marker_noise_mm << " mm)\n";
}

void RunPose(const PoseArgs& args) {
  HandScale scale;
  scale.uniform = args.hand_scale;
  const HandModel model = HandModelFromCli("pose", args.hand, scale);
  if (args.range_of_motion_frames != 0) {
    HANDFIT_CHECK(args.gesture.empty() && args.angles_file.empty() && args.mesh_out.empty(),
                  "pose: --range-of-motion writes a marker sequence; it takes neither --gesture, --angles nor --out");
    HANDFIT_CHECK(!args.markers_out.empty(), "pose: --range-of-motion needs --markers-out FILE.jsonl");
    WriteRangeOfMotion(args, model);
    return;
  }
  HANDFIT_CHECK(args.gesture.empty() != args.angles_file.empty(), "pose: give exactly one of --gesture or --angles");
  HANDFIT_CHECK(!args.markers_out.empty() || !args.mesh_out.empty(), "pose: nothing to do (give --markers-out and/or --out)");
  if (!args.mesh_out.empty()) MeshFormatFromPath(args.mesh_out);  // reject a bad extension before any work
  HandMeshOptions mesh_options;
  mesh_options.marker_radius_mm = args.marker_radius_mm;
  mesh_options.Check();
  HANDFIT_CHECK(args.mesh_name == "procedural" || args.mesh_name == "webxr-right",
                "pose: unknown --mesh " << Quoted(args.mesh_name) << " (procedural, webxr-right)");
  HANDFIT_CHECK(args.mesh_name != "webxr-right" || model.side() == Side::kRight,
                "pose: --mesh webxr-right is a right hand; use the procedural mesh for --hand left");
  const HandPose pose = args.gesture.empty() ? LoadPoseFile(model, args.angles_file) : LoadGesture(model, args.gesture);
  const HandKinematics kin = ForwardKinematics(model, pose);
  if (!args.mesh_out.empty()) {
    const Mesh mesh = args.mesh_name == "webxr-right"
                          ? PoseWebXrHand(LoadWebXrHand(DefaultWebXrHandPath()), model, kin, DefaultPalette(), mesh_options)
                          : PoseHandMesh(BuildHandMesh(model, DefaultPalette(), mesh_options), kin);
    ExportMesh(mesh, args.mesh_out);
    std::cout << "wrote " << args.mesh_out << " (" << mesh.NumVertices() << " vertices, " << mesh.NumTriangles()
              << " triangles)\n";
  }
  if (args.markers_out.empty()) return;
  MarkerSet markers;
  for (int i = 0; i < kNumMarkers; ++i) markers.position_mm[i] = kin.markers[i];
  Json out = MarkerSetToJson(markers);
  Json keypoints = Json::object();
  for (int k = 0; k < kNumKeypoints; ++k) keypoints[KeypointNames()[k]] = Vector3ToJson(kin.keypoints[k]);
  out["keypoints"] = keypoints;
  out["pose"] = PoseToJson(pose, args.gesture);
  out["hand"] = SideName(model.side());
  out["hand_scale"] = args.hand_scale;
  WriteJsonFile(args.markers_out, out);
  std::cout << "wrote " << args.markers_out << "\n";
}

}  // namespace

void RegisterPoseCommand(CLI::App& app) {
  auto args = std::make_shared<PoseArgs>();
  CLI::App* cmd = app.add_subcommand("pose", "Pose the hand model from a gesture or an angle file and export it");
  cmd->add_option("--gesture", args->gesture, "named gesture from assets/gestures/ (e.g. fist, open, point)");
  cmd->add_option("--angles", args->angles_file, "pose file (handfit.pose/1 JSON, degrees)");
  cmd->add_option("--markers-out", args->markers_out,
                  "write the seven marker positions and the 21 keypoints (mm, wrist frame = world) as JSON");
  cmd->add_option("--out", args->mesh_out,
                  "export the posed procedural mesh with the marker spheres (.glb glTF 2.0 in metres, or .obj in mm)");
  cmd->add_option("--mesh", args->mesh_name,
                  "surface for --out: procedural, or webxr-right (the WebXR generic hand, assets/fetch-webxr-hand.sh)")
      ->capture_default_str();
  cmd->add_option("--marker-radius", args->marker_radius_mm, "marker sphere radius in the exported mesh, mm")
      ->capture_default_str();
  cmd->add_option("--hand-scale", args->hand_scale, "uniform hand scale")->capture_default_str();
  AddHandOptions(cmd, &args->hand);
  cmd->add_option("--range-of-motion", args->range_of_motion_frames,
                  "instead of one pose: write N frames of a calibration range of motion (the hand held flat, then "
                  "fingers bending, the hand turning) to --markers-out as JSON Lines, for handfit calibrate");
  cmd->add_option("--flat-frames", args->flat_frames,
                  "--range-of-motion: how many of its first frames hold the hand flat (every finger angle 0 within "
                  "1 deg, the wrist still); N >= this + 10; give the same to calibrate --flat-frames")
      ->capture_default_str();
  cmd->add_option("--seed", args->seed, "--range-of-motion: the seed of its jitter and noise")->capture_default_str();
  cmd->add_option("--marker-noise-mm", args->marker_noise_mm,
                  "--range-of-motion: Gaussian noise on each marker coordinate, sd in mm")
      ->capture_default_str();
  cmd->callback([args] { RunPose(*args); });
}

}  // namespace handfit::cli
