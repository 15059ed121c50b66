#pragma once
// Markers that cannot be a human hand measured in millimetres, refused before a fit with the
// likely mistake named (the units): a fit of them would end "ok" with an absurd hand, or with
// infinite distances. The bounds are wide on purpose: they catch overflowing values and units off
// by a factor of 1000, never a real hand of the fitter's scale range with noise. A factor of 10
// (centimetres) is caught only where it leaves every hand's size: a small fist in mm spans less
// than a large open hand in cm.

#include <string>

#include "core/marker_set.h"
#include "hand/hand_model.h"

namespace handfit {

// The largest distance between two present markers over the model's open hand's at scale 1: a
// fist of scale 0.5 with 10 mm noise is above 0.15, an open hand of scale 2 below 2.2.
inline constexpr double kMinPlausibleSpanRatio = 0.05;
inline constexpr double kMaxPlausibleSpanRatio = 5.0;

// "" when `markers` (input frame, mm) could be a hand: every coordinate within
// kMaxMarkerCoordinateMm (core/marker_set.h), the span ratio above within its bounds (judged
// when at least two markers are present; a non-finite marker counts as missing, as in the fit);
// else why not, naming the marker or the span and the units mistake it suggests. `model` gives
// the marker geometry (its own scale is divided out).
std::string ImplausibleMarkers(const HandModel& model, const MarkerSet& markers);

}  // namespace handfit
