#pragma once
// HSV of 8-bit sRGB values as the marker classifier measures them (vision/marker_detection.cc) and
// the detection hints report them (vision/input_checks.cc). Internal to handfit_vision.

#include <algorithm>
#include <cmath>

namespace handfit::internal {

struct Hsv {
  double hue_deg = 0;  // [0, 360)
  double saturation = 0;
  double chroma = 0;  // (max - min) / 255
  double value = 0;   // max / 255
};

// r, g, b in [0, 255].
inline Hsv ToHsv(double r, double g, double b) {
  const double mx = std::max({r, g, b});
  const double mn = std::min({r, g, b});
  const double c = mx - mn;
  Hsv hsv;
  hsv.value = mx / 255.0;
  hsv.chroma = c / 255.0;
  hsv.saturation = mx > 0 ? c / mx : 0.0;
  if (c <= 0) return hsv;
  double h;
  if (mx == r) {
    h = std::fmod((g - b) / c, 6.0);
  } else if (mx == g) {
    h = (b - r) / c + 2.0;
  } else {
    h = (r - g) / c + 4.0;
  }
  h *= 60.0;
  if (h < 0) h += 360.0;
  hsv.hue_deg = h;
  return hsv;
}

inline double HueDistanceDeg(double a, double b) {
  const double d = std::fabs(a - b);
  return std::min(d, 360.0 - d);
}

}  // namespace handfit::internal
