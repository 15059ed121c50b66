#pragma once
// The report's overlays: the fitted skeleton (21 keypoints and their bones) drawn over a rendered
// left image, with the true skeleton thin and white beneath it, written as a PNG; and an animation
// of such overlays, frame by frame, written as an animated WebP (vision/animation_io.h). Drawing
// is OpenCV's (cv::line / cv::circle, anti-aliased); the report's plots are gnuplot's, these are
// annotated images, not plots.

#include <array>
#include <filesystem>
#include <optional>
#include <string>
#include <vector>

#include <Eigen/Core>

#include "core/image.h"
#include "core/palette.h"
#include "hand/joints.h"

namespace handfit {

// Keypoints projected into an image, pixels; nullopt: not drawn (behind the camera, or unknown).
using KeypointsPx = std::array<std::optional<Eigen::Vector2d>, kNumKeypoints>;

struct OverlayInputs {
  const ImageRgb8* image = nullptr;
  KeypointsPx fitted_keypoints_px{};
  KeypointsPx truth_keypoints_px{};  // drawn thin and white beneath the fit, when present
  // The detected marker centroids (left view), drawn as small crosses when present.
  std::array<std::optional<Eigen::Vector2d>, kNumMarkers> detected_markers_px{};
  std::string label;  // drawn in the top-left corner
};

// The picture: `inputs.image` with the skeletons, crosses and label drawn over it. Throws
// std::invalid_argument for a missing/empty image or one whose data does not match its size.
ImageRgb8 DrawSkeletonOverlay(const OverlayInputs& inputs);

// Throws as DrawSkeletonOverlay, and std::runtime_error when the PNG cannot be written.
void WriteSkeletonOverlayPng(const std::string& path, const OverlayInputs& inputs);

// An overlay figure of the report page: the image and what is drawn over it, kept by an
// experiment's compute step and written by its present step.
struct OverlayFigure {
  std::string png;      // path relative to the page's folder
  std::string caption;  // plain text
  ImageRgb8 image;
  OverlayInputs overlay;  // its `image` is ignored: `image` above is drawn
};

// Writes `figure` to DIR/<figure.png>, making its folder; throws as WriteSkeletonOverlayPng.
void WriteOverlayFigure(const std::filesystem::path& dir, const OverlayFigure& figure);

// An animation of the report page: per frame, panels drawn side by side under the frame's title
// (vision/fit_overlay.h ComposePanels), every panel cropped to one rectangle, the union of every
// frame's keypoints with a margin, so the hand fills the picture and the file stays small.
struct AnimationFigure {
  std::string webp;     // path relative to the page's folder
  std::string caption;  // plain text
  struct Frame {
    std::string title;
    std::vector<OverlayFigure> panels;  // their png is unused; their label is the panel's caption
  };
  std::vector<Frame> frames;
  int frame_ms = 200;
};

// Writes `figure` to DIR/<figure.webp>, making its folder, and returns what the crop leaves out
// (for HtmlFigure::clipping). Throws std::invalid_argument for no frames, panels of different
// sizes or counts, std::runtime_error when the file cannot be written.
std::string WriteAnimationFigure(const std::filesystem::path& dir, const AnimationFigure& figure);

}  // namespace handfit
