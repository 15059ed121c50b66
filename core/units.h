#pragma once
// Units: lengths in millimetres, angles in radians inside the API. Degrees appear only at I/O,
// through the explicit Degrees type, which converts once.

#include <numbers>

namespace handfit {

inline constexpr double kPi = std::numbers::pi;

constexpr double DegToRad(double deg) { return deg * kPi / 180.0; }
constexpr double RadToDeg(double rad) { return rad * 180.0 / kPi; }

// An angle read from or written to a file in degrees. Construction is explicit so that a
// bare number is never taken for degrees by accident.
struct Degrees {
  constexpr explicit Degrees(double value) : value_deg(value) {}
  constexpr double ToRad() const { return DegToRad(value_deg); }
  double value_deg;
};

}  // namespace handfit
