// handfit render --sequence: a pose sequence rendered into frames and one animation.

#include "apps/render_sequence.h"

#include <filesystem>
#include <fstream>
#include <iostream>
#include <optional>
#include <vector>

#include "apps/overlay_cli.h"
#include "core/check.h"
#include "core/json_io.h"
#include "hand/pose_io.h"
#include "renderer/renderer.h"
#include "scenes/render_scene.h"
#include "scenes/scene.h"
#include "vision/animation_io.h"
#include "vision/calibration_io.h"
#include "vision/fit_overlay.h"
#include "vision/image_io.h"

namespace handfit::cli {
namespace {

// One line of a sequence: a pose and its hand scale, or why there is none.
struct SequenceFrame {
  std::optional<HandPose> pose;
  double hand_scale = 1.0;
  std::string caption;  // "ok", "clamped", ... for a fit; "" for a motion file's pose
};

// A `fit` result line (its "pose" and "hand_scale"; failed and error lines have no pose) or a
// handfit.pose/1 object.
SequenceFrame FrameOfLine(const HandModel& model, const Json& line, const std::string& context) {
  SequenceFrame frame;
  if (line.contains("status")) {
    frame.caption = line["status"].get<std::string>();
    if (!line.contains("pose")) return frame;
    frame.pose = PoseFromJson(model, line["pose"], context);
    frame.hand_scale = line.value("hand_scale", 1.0);
    return frame;
  }
  frame.pose = PoseFromJson(model, line, context);
  return frame;
}

std::vector<SequenceFrame> ReadSequence(const std::string& file) {
  std::ifstream in(file);
  HANDFIT_CHECK(in.good(), "render: cannot read the sequence '" << file << "'");
  const HandModel model;
  std::vector<SequenceFrame> frames;
  long line_no = 0;
  for (std::string text; std::getline(in, text);) {
    ++line_no;
    if (text.find_first_not_of(" \t\r") == std::string::npos) continue;
    const std::string context = file + " line " + std::to_string(line_no);
    Json json;
    try {
      json = ParseJson(text);
    } catch (const JsonSyntaxError& e) {  // a syntax error, or a number like 1e999
      throw std::invalid_argument(context + ": malformed JSON (" + e.what() + ")");
    }
    frames.push_back(FrameOfLine(model, json, context));
  }
  HANDFIT_CHECK(!frames.empty(), "render: the sequence '" << file << "' has no lines");
  return frames;
}

// Where the frames are seen from: camera 1 of a calibration (poses in its frame) or of the
// scene's rig (poses in the scene's world frame).
struct Viewpoint {
  SceneSpec spec;
  CameraIntrinsics camera;
  Eigen::Isometry3d cam_from_world = Eigen::Isometry3d::Identity();
};

Viewpoint ViewpointOf(const RenderSequenceArgs& args) {
  Viewpoint v;
  v.spec = args.scene_file.empty() ? DefaultScene() : LoadSceneFile(args.scene_file);
  if (!args.calib_file.empty()) {
    const StereoCalibration calibration = ReadStereoCalibration(args.calib_file);
    v.camera = calibration.camera1;
  } else {
    v.camera = RigCalibration(v.spec.rig).camera1;
    v.cam_from_world = Cam1FromWorld(v.spec.rig);
  }
  return v;
}

ImageRgb8 RenderPose(Renderer& renderer, const Viewpoint& v, const SequenceFrame& frame) {
  if (!frame.pose) return ImageRgb8(v.camera.width_px, v.camera.height_px, 32);
  SceneSpec spec = v.spec;
  spec.pose = *frame.pose;
  spec.hand_scale = frame.hand_scale;
  RenderOutputs outputs;
  outputs.depth = outputs.mask = false;
  return renderer.Render(PoseScene(spec).mesh, v.camera, v.cam_from_world, spec.lighting, spec.background, outputs).rgb;
}

}  // namespace

void RunRenderSequence(const RenderSequenceArgs& args) {
  HANDFIT_CHECK(args.frame_ms > 0, "render: --frame-ms " << args.frame_ms << " must be > 0");
  const std::vector<SequenceFrame> fits = ReadSequence(args.sequence_file);
  std::vector<SequenceFrame> truths;
  if (!args.truth_file.empty()) {
    truths = ReadSequence(args.truth_file);
    HANDFIT_CHECK(truths.size() == fits.size(), "render: the truth '" << args.truth_file << "' has " << truths.size()
                                                                      << " poses, the sequence " << fits.size());
  }
  const Viewpoint view = ViewpointOf(args);
  RendererOptions options;
  options.msaa_samples = view.spec.msaa_samples;
  Renderer renderer(options);
  std::filesystem::create_directories(args.out_dir);
  std::vector<ImageRgb8> frames;
  for (size_t i = 0; i < fits.size(); ++i) {
    const ImageRgb8 fit = RenderPose(renderer, view, fits[i]);
    std::vector<Panel> panels;
    std::optional<ImageRgb8> truth;
    if (!truths.empty()) {
      truth = RenderPose(renderer, view, truths[i]);
      panels.push_back({&*truth, "truth"});
    }
    const std::string caption = fits[i].pose ? (truths.empty() ? fits[i].caption : "fit " + fits[i].caption)
                                             : "no pose (" + fits[i].caption + ")";
    panels.push_back({&fit, caption});
    frames.push_back(ComposePanels(panels, StrCat("frame ", i + 1, " of ", fits.size())));
    WriteImageRgb((std::filesystem::path(args.out_dir) / FramePictureName(static_cast<long>(i) + 1)).string(),
                  frames.back());
  }
  const std::string animation = (std::filesystem::path(args.out_dir) / "sequence.webp").string();
  WriteAnimatedWebp(animation, frames, args.frame_ms);
  std::cout << "rendered " << frames.size() << " frames" << (truths.empty() ? "" : " (truth | fit)") << " to "
            << args.out_dir << ", animation " << animation << "\n";
}

}  // namespace handfit::cli
