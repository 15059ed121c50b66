#pragma once
// handfit render --sequence FILE: each pose of a sequence (a fit --track output, or a motion file:
// JSON Lines of handfit.pose/1 objects) rendered from camera 1 of a calibration file (--calib: the
// poses are in its frame, as detect's fits are) or of the scene's rig, into DIR/frame_NNNNNN.png and
// one animated WebP, DIR/sequence.webp; with --truth FILE (the true poses, same frames) truth and
// fit side by side.

#include <string>

namespace handfit::cli {

struct RenderSequenceArgs {
  std::string sequence_file;
  std::string truth_file;  // optional
  std::string calib_file;  // optional: else the scene's rig
  std::string scene_file;  // lights, background, mesh, rig; default scenes/default.json
  std::string out_dir;
  int frame_ms = 100;  // per frame in the animation
};

// Throws std::invalid_argument naming the file and line for a bad line, a truth of another length
// or a bad frame duration; std::runtime_error when OSMesa or a file fails.
void RunRenderSequence(const RenderSequenceArgs& args);

}  // namespace handfit::cli
