#include "fitter/marker_plausibility.h"

#include <algorithm>
#include <cmath>

#include "core/check.h"
#include "core/palette.h"
#include "hand/kinematics.h"

namespace handfit {
namespace {

// The units mistake that would make a hand `ratio` times the model's.
std::string UnitsHint(double ratio) {
  if (ratio < 0.01) return "markers in metres written as mm? (set \"units\": \"m\")";
  if (ratio < kMinPlausibleSpanRatio) return "markers in centimetres written as mm? (set \"units\": \"cm\")";
  if (ratio > 100) return "markers in mm labelled \"m\"? (set \"units\": \"mm\")";
  return "markers in mm labelled \"cm\"? (set \"units\": \"mm\")";
}

// The largest distance between two of `points` that are present.
double SpanMm(const std::array<std::optional<Eigen::Vector3d>, kNumMarkers>& points) {
  double span = 0.0;
  for (int i = 0; i < kNumMarkers; ++i) {
    for (int j = i + 1; j < kNumMarkers; ++j) {
      if (points[i] && points[j]) span = std::max(span, (*points[i] - *points[j]).norm());
    }
  }
  return span;
}

}  // namespace

std::string ImplausibleMarkers(const HandModel& model, const MarkerSet& given) {
  MarkerSet markers = given;
  for (auto& p : markers.position_mm) {
    if (p && !p->allFinite()) p.reset();  // the fit treats a non-finite marker as missing
  }
  for (int i = 0; i < kNumMarkers; ++i) {
    const auto& p = markers.position_mm[i];
    if (!p) continue;
    for (int c = 0; c < 3; ++c) {
      if (!(std::abs((*p)[c]) <= kMaxMarkerCoordinateMm)) {
        return StrCat("marker '", MarkerNames()[i], "' coordinate ", c, " is ", ExactNumber((*p)[c]),
                      " mm, farther than 1 km from the frame's origin: not a hand measured in millimetres");
      }
    }
  }
  if (markers.NumPresent() < 2) return "";
  const HandKinematics open = ForwardKinematics(model, HandPose());  // all joints 0: the flat open hand
  std::array<std::optional<Eigen::Vector3d>, kNumMarkers> model_markers;
  for (int i = 0; i < kNumMarkers; ++i) model_markers[i] = open.markers[i];
  const double model_span_mm = SpanMm(model_markers) / model.scale().uniform;
  const double span_mm = SpanMm(markers.position_mm);
  const double ratio = span_mm / model_span_mm;
  // Coincident markers (span 0) are the wrist fit's to report; they are no units mistake.
  if (span_mm == 0.0 || (ratio >= kMinPlausibleSpanRatio && ratio <= kMaxPlausibleSpanRatio)) return "";
  return StrCat("the markers span ", span_mm, " mm, ", ratio, " times the model's open hand (", model_span_mm,
                " mm; hands of scale 0.5-2 fit): ", UnitsHint(ratio));
}

}  // namespace handfit
