#pragma once
// Pictures of a detection and a fit (`--overlay DIR` of detect, track and fit --track): both views
// side by side, left | right, with
//   - every blob of a marker colour: the chosen one circled in its palette colour and labelled
//     with its letter and name, the other candidates thin grey circles;
//   - the epipolar pairing: for each marker paired in both views, the epipolar curve of its left
//     blob drawn in the right view (through the lens model) and a line joining the pair;
//   - a marker seen in one view only: its blob labelled "(one view)";
//   - the fit: the 21 keypoints' skeleton and the seven fitted marker sites reprojected into both
//     views; a bone marked guessed (a finger no marker informs) dashed and grey, so a guessed
//     finger is never mistaken for a measured one;
//   - a title line (the status and message).
// Drawing is OpenCV's (anti-aliased lines and circles), pixel centres at integers (core/camera.h).

#include <array>
#include <optional>
#include <string>
#include <vector>

#include <Eigen/Core>

#include "core/camera.h"
#include "core/image.h"
#include "core/palette.h"
#include "vision/stereo_markers.h"

namespace handfit {

// A skeleton to draw (a fit's or the truth's), in camera 1's frame, mm: points joined by bones.
// The hand's topology is the caller's (vision does not know the hand model).
struct OverlaySkeleton {
  struct Bone {
    int from = 0, to = 0;  // indices into points_in_cam1
    int group = 0;         // colour: 0-4 the fingers thumb..little, 5 the palm
    bool guessed = false;  // drawn dashed and grey: no marker informs it
  };
  std::vector<Eigen::Vector3d> points_in_cam1;
  std::vector<Bone> bones;
  std::array<std::optional<Eigen::Vector3d>, kNumMarkers> markers_in_cam1{};  // the fitted marker sites
};

struct OverlayInput {
  const ImageRgb8* left = nullptr;   // camera 1's image
  const ImageRgb8* right = nullptr;  // camera 2's
  const StereoCalibration* calibration = nullptr;
  const StereoMarkers* detection = nullptr;  // null: no blobs drawn
  std::optional<OverlaySkeleton> fit;
  std::optional<OverlaySkeleton> truth;  // drawn thin white beneath the fit, when known
  std::string title;
  const Palette* palette = nullptr;  // null: DefaultPalette()
};

// The picture: 2 x width by height (+ a title band). Throws std::invalid_argument for missing
// images or calibration, or images whose sizes differ from the calibration's.
ImageRgb8 DrawStereoOverlay(const OverlayInput& input);

// A frame of an animation: images side by side (all of one height), each with its caption in its
// top-left corner, under a title band (`title` wrapped to the width; none when empty).
struct Panel {
  const ImageRgb8* image = nullptr;
  std::string caption;
};
ImageRgb8 ComposePanels(const std::vector<Panel>& panels, const std::string& title);

}  // namespace handfit
