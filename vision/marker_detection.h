#pragma once
// Coloured-marker detection in one view (docs/vision.md, "Detection").
//
// One pass classifies every pixel once: a 6-bit-per-channel RGB lookup table (built once per
// palette and options) maps the pixel to a palette label or to nothing, by hue distance to the
// palette hues, saturation, chroma and value. Marker pixels are collected as horizontal runs
// and labelled in the same pass by a run-based union-find that only joins runs of the same
// label (8-connectivity), accumulating each blob's moments; no per-colour full-image pass is
// made. Each blob is then cleaned up locally (row spans filled, which closes specular
// highlight holes and one-pixel notches), filtered by area and shape (axis ratio and ellipse
// fill from second moments), and given a sub-pixel centroid (area centroid of the filled
// blob). A partially hidden sphere is recovered by a robust circle fit to the blob's outline
// when its shape says that a part is cut off.
//
// Pixel coordinates follow core/camera.h: the centre of the top-left pixel is (0, 0).
// Image coordinates in pixels throughout.

#include <array>
#include <memory>
#include <string>
#include <vector>

#include <Eigen/Core>

#include "core/image.h"
#include "core/palette.h"

namespace handfit {

struct DetectionOptions {
  // Classifier (per pixel, HSV of the 8-bit sRGB value, hue in degrees at the edge).
  double hue_tolerance_deg = 20.0;  // |hue - palette hue| (palette hues are 48 deg apart)
  double min_saturation = 0.45;     // (max - min) / max; skin is about 0.2-0.6 in hue 10-40
  double min_chroma = 0.14;         // (max - min) / 255: rejects dark, noisy pixels
  double min_value = 0.08;          // max / 255
  // Blob filters.
  int min_area_px = 8;                 // pixels; smaller blobs are noise
  double max_area_fraction = 0.05;     // of the image; larger blobs are not markers
  double min_axis_ratio = 0.3;         // sqrt(minor / major eigenvalue of the covariance)
  double min_ellipse_fill = 0.6;       // pixels / area of the moment-equivalent ellipse
  int max_candidates = 6;              // per colour, best first; the rest are rejected
  // Sub-pixel centroid from per-pixel coverage of the edge band (false: binary area centroid).
  bool coverage_centroid = true;
  // Partial occlusion: when the blob's outline deviates from its moment-equivalent ellipse by
  // more than this (RMS, px), a part is cut off and a circle is fitted to the outline. A whole
  // sphere's image is an ellipse (elongated towards the image border by perspective, axis ratio
  // down to ~0.85 at the corners), so roundness alone does not tell a hidden part.
  double circle_fit_above_ellipse_residual_px = 0.45;
  void Check() const;  // throws std::invalid_argument naming the value
};

// One connected blob of a marker colour.
struct BlobCandidate {
  Eigen::Vector2d centroid_px = Eigen::Vector2d::Zero();  // sub-pixel marker centre estimate
  int area_px = 0;                                       // pixels after clean-up
  double radius_px = 0.0;       // sphere image radius: circle fit, or sqrt(area / pi)
  double axis_ratio = 0.0;      // 1 for a disc
  double ellipse_fill = 0.0;    // ~1 for a filled ellipse
  double ellipse_residual_px = 0.0;  // RMS distance of the outline from the moment ellipse
  bool circle_fit = false;      // centre from the outline circle fit (partially hidden)
  double confidence = 0.0;      // 0..1, from shape and size
  Eigen::Vector4i bbox_px = Eigen::Vector4i::Zero();  // x, y, width, height
  // The outline points (sub-pixel, px) on the fitted circle, i.e. the visible part of the
  // sphere's silhouette (every blob whose circle fit succeeded, cut or not); the stereo step
  // refits the sphere centre on them with the angular radius its depth predicts.
  std::vector<Eigen::Vector2d> outline_px;
};

// Refits a circle of known radius to outline points (robust: points farther than 1 px from
// the circle are dropped after the first round), starting from `centre_px`.
Eigen::Vector2d FitCircleCentreWithRadius(const std::vector<Eigen::Vector2d>& outline_px,
                                          const Eigen::Vector2d& centre_px, double radius_px);

struct RejectedBlob {
  BlobCandidate blob;
  std::string reason;  // "too small: 3 px < 8 px", "not round: axis ratio 0.12 < 0.3", ...
};

struct MarkerDetection2D {
  // Candidates that passed the filters, best (highest confidence) first. The stereo step picks
  // one of them per view; a single-view caller takes candidates.front().
  std::vector<BlobCandidate> candidates;
  std::vector<RejectedBlob> rejected;
  bool Found() const { return !candidates.empty(); }
};

struct ViewDetections {
  int width_px = 0;
  int height_px = 0;
  std::array<MarkerDetection2D, kNumMarkers> markers;
};

class MarkerDetector {
 public:
  // Builds the classification table for `palette` (about 1 ms). Throws std::invalid_argument
  // for bad options or a palette colour the classifier itself would not accept (grey, dark).
  explicit MarkerDetector(const Palette& palette, const DetectionOptions& options = DetectionOptions());

  // Detects all seven marker colours in one pass. Throws std::invalid_argument for an empty
  // image or a data size that does not match width x height x 3.
  ViewDetections Detect(const ImageRgb8& image) const;

  // The per-pixel classification: 0 = no marker colour, 1 + marker id otherwise.
  ImageGray8 Classify(const ImageRgb8& image) const;
  // Label of one colour (0 or 1 + id).
  uint8_t ClassifyPixel(uint8_t r, uint8_t g, uint8_t b) const;

  const DetectionOptions& options() const { return options_; }
  const Palette& palette() const { return palette_; }

 private:
  Palette palette_;
  DetectionOptions options_;
  std::vector<uint8_t> lut_;  // 64^3 labels, index (r >> 2) << 12 | (g >> 2) << 6 | (b >> 2)
};

// The baseline the single pass replaces, kept for the benchmark and as a cross-check: per
// colour, a full-image cv::inRange on HSV and a cv::connectedComponentsWithStats pass (seven
// passes), the same filters, area centroid without clean-up or circle fit.
ViewDetections DetectMarkersSevenPass(const ImageRgb8& image, const Palette& palette, const DetectionOptions& options);

}  // namespace handfit
