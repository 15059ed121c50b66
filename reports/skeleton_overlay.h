#pragma once
// Fig. 14's overlay: the fitted skeleton (21 keypoints and their bones) drawn over the rendered
// left image, written as a PNG. Drawing is OpenCV's (cv::line / cv::circle, anti-aliased); the
// report's plots are gnuplot's, this is an annotated image, not a plot.

#include <array>
#include <filesystem>
#include <optional>
#include <string>

#include <Eigen/Core>

#include "core/image.h"
#include "core/palette.h"
#include "hand/joints.h"

namespace handfit {

struct OverlayInputs {
  const ImageRgb8* image = nullptr;
  std::array<std::optional<Eigen::Vector2d>, kNumKeypoints> fitted_keypoints_px{};
  // The detected marker centroids (left view), drawn as small crosses when present.
  std::array<std::optional<Eigen::Vector2d>, kNumMarkers> detected_markers_px{};
  std::string label;  // drawn in the top-left corner
};

// Throws std::invalid_argument for a missing/empty image, std::runtime_error when the PNG
// cannot be written.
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

}  // namespace handfit
