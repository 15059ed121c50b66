#pragma once
// The marker palette (assets/markers.json): marker id, letter, name and sRGB colour. Every
// stage reads it from the same file: the mesh colours the spheres, the renderer shades them,
// the detector segments them.

#include <array>
#include <cstdint>
#include <string>

namespace handfit {

inline constexpr int kNumMarkers = 7;

// Marker ids, in the paper's order (Fig. 4): a wrist, b palm centroid, c-g fingertips.
enum MarkerId : int { kWristMarker = 0, kPalmMarker, kThumbTip, kIndexTip, kMiddleTip, kRingTip, kLittleTip };

struct MarkerColor {
  int id = 0;
  char letter = 'a';
  std::string name;               // "wrist", "palm", "thumb", "index", "middle", "ring", "little"
  std::array<uint8_t, 3> srgb{};  // 8-bit sRGB
};

using Palette = std::array<MarkerColor, kNumMarkers>;

// The marker names in id order, as used in the fitter's JSON marker format.
const std::array<std::string, kNumMarkers>& MarkerNames();

// Reads a palette file; throws std::runtime_error / std::invalid_argument naming the file on
// a missing file, a wrong count, duplicate or out-of-order ids, names that do not match
// MarkerNames(), or colours outside 0..255.
Palette LoadPalette(const std::string& path);

// The palette shipped in assets/markers.json.
std::string DefaultPalettePath();
const Palette& DefaultPalette();

}  // namespace handfit
