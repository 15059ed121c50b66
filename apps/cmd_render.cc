// handfit render: render a scene file as a stereo pair with ground truth (docs/renderer.md).

#include <iostream>
#include <memory>
#include <string>

#include "apps/commands.h"
#include "apps/hand_cli.h"
#include "apps/render_sequence.h"
#include "core/check.h"
#include "renderer/renderer.h"
#include "scenes/render_scene.h"
#include "scenes/scene.h"
#include "vision/image_io.h"

namespace handfit::cli {
namespace {

struct RenderArgs {
  std::string scene_file;
  std::string out_dir;
  std::string view;
  std::string mesh;
  HandArgs hand;
  RenderSequenceArgs sequence;  // --sequence FILE: render a pose sequence instead
};

void RunRender(const RenderArgs& args) {
  HANDFIT_CHECK(!args.out_dir.empty(), "render: give --out DIR");
  if (!args.sequence.sequence_file.empty()) {
    RenderSequenceArgs sequence = args.sequence;
    sequence.scene_file = args.scene_file;
    sequence.out_dir = args.out_dir;
    RunRenderSequence(sequence);
    return;
  }
  SceneSpec spec = args.scene_file.empty() ? DefaultScene() : LoadSceneFile(args.scene_file);
  if (!args.mesh.empty()) spec.mesh = ParseMeshKind(args.mesh);
  if (!args.hand.model_file.empty()) {
    const HandFile file = ReadHandFile(args.hand.model_file);
    spec.hand_shape = file.shape;
    spec.hand_side = file.side;
  }
  if (!args.hand.side.empty()) spec.hand_side = SideFromName(args.hand.side);
  spec.Check();
  std::optional<ExtraView> extra;
  if (!args.view.empty()) extra = ParseExtraView(args.view);
  RendererOptions options;
  options.msaa_samples = spec.msaa_samples;
  Renderer left(options);
  Renderer right(options);
  const StereoScene scene = RenderStereoScene(left, right, spec);
  WriteSceneOutputs(args.out_dir, scene);
  if (extra) {
    const RenderedView view = RenderExtraView(left, spec, scene.mesh, *extra);
    WriteImageRgb(args.out_dir + "/" + args.view + ".png", view.rgb);
  }
  int visible_left = 0;
  int visible_right = 0;
  for (int m = 0; m < kNumMarkers; ++m) {
    visible_left += scene.truth.left.marker_visible[m] ? 1 : 0;
    visible_right += scene.truth.right.marker_visible[m] ? 1 : 0;
  }
  std::cout << "rendered scene " << Quoted(spec.name) << " (" << MeshKindName(spec.mesh) << " mesh, "
            << scene.mesh.NumTriangles() << " triangles + " << scene.mesh.spheres.size() << " exact spheres, "
            << spec.rig.camera1.width_px << "x" << spec.rig.camera1.height_px << ") to " << args.out_dir
            << ": markers visible left " << visible_left << "/7, right " << visible_right << "/7\n";
}

}  // namespace

void RegisterRenderCommand(CLI::App& app) {
  auto args = std::make_shared<RenderArgs>();
  CLI::App* cmd = app.add_subcommand(
      "render", "Render a scene as a stereo pair: left/right PNG, depth (float TIFF, mm), masks, truth.json, calib.yml");
  cmd->add_option("--scene", args->scene_file, "scene file (handfit.scene/1 JSON); default: scenes/default.json");
  cmd->add_option("--out", args->out_dir, "output folder (created)")->required();
  cmd->add_option("--view", args->view, "also render an illustrative camera: three-quarter");
  cmd->add_option("--mesh", args->mesh, "override the scene's mesh: procedural | webxr-right");
  AddHandOptions(cmd, &args->hand);
  CLI::Option* sequence =
      cmd->add_option("--sequence", args->sequence.sequence_file,
                      "render a pose sequence instead: fit --track output or JSON Lines of handfit.pose/1 poses, into "
                      "DIR/frame_NNNNNN.png and the animation DIR/sequence.webp");
  cmd->add_option("--truth", args->sequence.truth_file,
                  "with --sequence: the true poses, one per frame, rendered beside the fit")
      ->needs(sequence);
  cmd->add_option("--calib", args->sequence.calib_file,
                  "with --sequence: render from camera 1 of this calibration (the poses in its frame, as "
                  "detect's fits are); default: the scene's rig, the poses in its world frame")
      ->needs(sequence);
  cmd->add_option("--frame-ms", args->sequence.frame_ms, "with --sequence: each frame's duration in the animation")
      ->capture_default_str()
      ->needs(sequence);
  cmd->callback([args] { RunRender(*args); });
}

}  // namespace handfit::cli
