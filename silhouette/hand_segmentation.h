#pragma once
// Hand segmentation from an RGB image by background subtraction (beyond the paper; used by the
// silhouette refinement, silhouette/silhouette_refine.h, docs/silhouette.md).
//
// What it assumes: the background is smooth along each row and varies at most linearly from the
// top row to the bottom row (a solid colour or a vertical gradient: the scenes' default
// background, scenes/default.json), and the image's left and right border columns show mostly
// background. Everything that differs from that background colour by more than a threshold is
// "hand" (skin and markers alike). It reads pixels only: no renderer mask, no depth.
//
// Method: the background colour per row is a straight line in the row index, per channel,
// fitted by least squares to the pixels of the left and right border columns (two rounds: pixels
// farther than `outlier_distance` from the first fit, e.g. a finger touching the border, are
// dropped). A pixel is hand when its RGB distance to its row's background exceeds `threshold`;
// then a 3x3 opening removes isolated noise pixels, components smaller than
// `min_component_px` are dropped and small holes (background components not touching the border, up to `max_hole_px`:
// dark skin, not the gap a thumb closes with a finger) are filled.

#include <cstddef>
#include <cstdint>

#include "core/image.h"

namespace handfit {

struct SegmentationOptions {
  int border_columns = 4;          // columns at each side used for the background model
  double threshold = 20.0;         // RGB distance (8-bit units) above which a pixel is hand
  double outlier_distance = 15.0;  // border pixels this far from the first fit are not background
  int min_component_px = 150;      // smaller hand components are noise
  int max_hole_px = 40;            // enclosed background regions up to this size are filled (dark skin)
  void Check() const;              // throws std::invalid_argument naming the value
};

// 255 = hand (skin or marker), 0 = background; same size as `rgb`. Throws std::invalid_argument
// for an empty image or one narrower than 2 * border_columns + 1 or shorter than 2 rows.
ImageGray8 SegmentHand(const ImageRgb8& rgb, const SegmentationOptions& options = {});

}  // namespace handfit
