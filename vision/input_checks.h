#pragma once
// What `handfit detect` can tell about its inputs beyond their format: the likely mistakes of a
// user's own stereo pair and calibration, each with what to do about it (docs/vision.md, "When
// markers are not found"). Each check returns a message, or nothing when all looks right.

#include <array>
#include <optional>
#include <string>

#include <Eigen/Core>

#include "core/camera.h"
#include "core/image.h"
#include "core/palette.h"
#include "vision/image_io.h"
#include "vision/marker_detection.h"
#include "vision/stereo_markers.h"

namespace handfit {

// A grey image (one channel, or three equal ones everywhere): the markers are told apart by colour
// alone, so nothing can be found in it. `what` names the file.
std::optional<std::string> GreyImageProblem(const ImageRgb8& image, const ImageFileFormat& format,
                                            const std::string& what);

// A 16-bit image, read as 8 bits (value / 257): said, and when its largest value is far below
// 65535 (12- or 10-bit data in a 16-bit file), that the read image is dark.
std::optional<std::string> SixteenBitNote(const ImageFileFormat& format, const std::string& what);

// The image colour nearest to one palette colour, as the classifier measures colours.
struct NearestColour {
  std::array<uint8_t, 3> srgb{};
  Eigen::Vector2i pixel = Eigen::Vector2i::Zero();  // where it was seen (x, y), px
  double hue_distance_deg = 180.0;                  // from the palette hue
  double saturation = 0.0, value = 0.0;             // HSV of the colour seen
};

// For each palette colour, the pixel of `image` nearest to it: the smallest hue distance among the
// pixels the classifier's saturation, chroma and value thresholds accept, or, when none is, among
// all pixels with some colour (chroma at least 0.04); ties go to the more saturated (every 2nd pixel
// of every 2nd row).
std::array<NearestColour, kNumMarkers> NearestPaletteColours(const ImageRgb8& image, const MarkerDetector& detector);

// No blob of any marker colour in either view: the palette looked for and the nearest colours seen
// in the left view, as one message.
std::optional<std::string> NoMarkerColourProblem(const StereoMarkers& result, const ImageRgb8& left,
                                                 const MarkerDetector& detector);

// Left and right exchanged: with the views' detections swapped, markers triangulate that do not
// as given (a negative disparity pattern: points behind the cameras). Said when the swap measures
// at least two markers more and at least three in all.
std::optional<std::string> SwappedViewsProblem(const StereoMarkers& result, const StereoCalibration& calibration,
                                               const StereoMatchOptions& options);

}  // namespace handfit
