// The checks of `handfit detect`'s inputs (vision/input_checks.h).

#include "vision/input_checks.h"

#include <algorithm>
#include <cmath>
#include <sstream>

#include "core/check.h"
#include "vision/hsv.h"

namespace handfit {
namespace {

// Below this fraction of coloured pixels (chroma over the classifier's threshold) a three-channel
// image is grey: a colour photograph of a hand with markers has far more.
constexpr double kMinColouredFraction = 1e-4;

// Below this chroma a pixel is grey (sensor noise on a white or black surface): its hue says nothing.
constexpr double kMinNearestChroma = 0.04;

double Rounded(double v, double step) { return std::round(v / step) * step; }

}  // namespace

std::optional<std::string> GreyImageProblem(const ImageRgb8& image, const ImageFileFormat& format,
                                            const std::string& what) {
  const std::string fix =
      ": the markers are told apart by colour, so none can be found in it; give the camera's colour images "
      "(a debayered RGB image, not the raw or grey channel)";
  if (format.channels == 1) return StrCat(what, " is a grey image (one channel)", fix);
  size_t coloured = 0;
  for (size_t i = 0; i + 2 < image.data.size(); i += 3) {
    const int mx = std::max({image.data[i], image.data[i + 1], image.data[i + 2]});
    const int mn = std::min({image.data[i], image.data[i + 1], image.data[i + 2]});
    if (mx - mn > 8) ++coloured;
  }
  const double pixels = static_cast<double>(image.data.size()) / 3.0;
  if (pixels > 0 && static_cast<double>(coloured) / pixels < kMinColouredFraction) {
    return StrCat(what, " holds no colour (its three channels are equal, to within 8 levels, everywhere)", fix);
  }
  return std::nullopt;
}

std::optional<std::string> SixteenBitNote(const ImageFileFormat& format, const std::string& what) {
  if (format.bits != 16) return std::nullopt;
  std::string note = StrCat(what, " is a 16-bit image, read as 8 bits (value / 257)");
  if (format.max_value > 0 && format.max_value < 16384) {
    note +=
        StrCat("; its largest value is ", format.max_value,
               " of 65535 (10- or 12-bit data?), so it reads dark: scale it to the full 16-bit range or save 8 bits");
  }
  return note;
}

std::array<NearestColour, kNumMarkers> NearestPaletteColours(const ImageRgb8& image, const MarkerDetector& detector) {
  const DetectionOptions& o = detector.options();
  std::array<double, kNumMarkers> palette_hue{};
  for (int m = 0; m < kNumMarkers; ++m) {
    const auto& c = detector.palette()[m].srgb;
    palette_hue[m] = internal::ToHsv(c[0], c[1], c[2]).hue_deg;
  }
  std::array<NearestColour, kNumMarkers> nearest{};
  std::array<bool, kNumMarkers> accepted{};  // the best so far passes the classifier's thresholds
  for (int y = 0; y < image.height; y += 2) {
    for (int x = 0; x < image.width; x += 2) {
      const uint8_t* p = image.Pixel(x, y);
      const internal::Hsv hsv = internal::ToHsv(p[0], p[1], p[2]);
      const bool passes = hsv.saturation >= o.min_saturation && hsv.chroma >= o.min_chroma && hsv.value >= o.min_value;
      for (int m = 0; m < kNumMarkers; ++m) {
        const double d = internal::HueDistanceDeg(hsv.hue_deg, palette_hue[m]);
        NearestColour& n = nearest[m];
        const bool nearer = d < n.hue_distance_deg || (d == n.hue_distance_deg && hsv.saturation > n.saturation);
        const bool better = passes ? (!accepted[m] || nearer) : (!accepted[m] && nearer);
        if (!better || hsv.chroma < kMinNearestChroma) continue;
        n = {{p[0], p[1], p[2]}, {x, y}, d, hsv.saturation, hsv.value};
        accepted[m] = accepted[m] || passes;
      }
    }
  }
  return nearest;
}

std::optional<std::string> NoMarkerColourProblem(const StereoMarkers& result, const ImageRgb8& left,
                                                 const MarkerDetector& detector) {
  for (int m = 0; m < kNumMarkers; ++m) {
    if (result.left.markers[m].Found() || result.right.markers[m].Found()) return std::nullopt;
    if (!result.left.markers[m].rejected.empty() || !result.right.markers[m].rejected.empty()) return std::nullopt;
  }
  const DetectionOptions& o = detector.options();
  const std::array<NearestColour, kNumMarkers> nearest = NearestPaletteColours(left, detector);
  std::ostringstream msg;
  msg << "no marker colour found in either image. Looked for (hue within " << o.hue_tolerance_deg
      << " deg, saturation >= " << o.min_saturation << ", value >= " << o.min_value << "):";
  for (int m = 0; m < kNumMarkers; ++m) {
    const MarkerColor& c = detector.palette()[m];
    const NearestColour& n = nearest[m];
    msg << "\n  " << c.name << " rgb(" << int(c.srgb[0]) << ", " << int(c.srgb[1]) << ", " << int(c.srgb[2])
        << "): nearest seen in the left image ";
    if (n.saturation <= 0) {
      msg << "none (no coloured pixel at all)";
    } else {
      msg << "rgb(" << int(n.srgb[0]) << ", " << int(n.srgb[1]) << ", " << int(n.srgb[2]) << ") at (" << n.pixel.x()
          << ", " << n.pixel.y() << "), hue " << Rounded(n.hue_distance_deg, 0.1) << " deg off, saturation "
          << Rounded(n.saturation, 0.01) << ", value " << Rounded(n.value, 0.01);
    }
  }
  msg << "\nAre these the marker colours (--palette FILE gives your own), and is the exposure right?";
  return msg.str();
}

std::optional<std::string> SwappedViewsProblem(const StereoMarkers& result, const StereoCalibration& calibration,
                                               const StereoMatchOptions& options) {
  const int measured = result.markers_in_cam1.NumPresent();
  if (measured == kNumMarkers) return std::nullopt;
  const StereoMarkers swapped = MatchAndTriangulate(result.right, result.left, calibration, options);
  const int measured_swapped = swapped.markers_in_cam1.NumPresent();
  if (!(measured_swapped >= measured + 2 && measured_swapped >= 3)) return std::nullopt;
  return StrCat("left and right look swapped: as given ", measured, " of ", kNumMarkers,
                " markers triangulate, with the images exchanged ", measured_swapped,
                " do (the given pairs put them behind the cameras); give camera 1's image as --left");
}

}  // namespace handfit
