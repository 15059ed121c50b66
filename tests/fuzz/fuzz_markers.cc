// The marker file reader (a marker JSON object, or one line of JSON Lines: core/marker_set.h) and
// the fit of what it accepts (fitter/fitter.h): accepted markers are finite and within 1 km, and
// a fit that does not fail has a finite error and finite keypoints.

#include <cmath>

#include "core/marker_set.h"
#include "fitter/fitter.h"
#include "fitter/ray_refine.h"
#include "tests/fuzz/fuzz_util.h"

extern "C" int LLVMFuzzerTestOneInput(const uint8_t* data, size_t size) {
  using namespace handfit;
  static const HandFitter fitter{HandModel()};
  const std::optional<Json> json = fuzz::AsJson(data, size);
  if (!json) return 0;
  const auto o = fuzz::Accepted([&] { return MarkerObservationsFromJson(*json, "fuzz"); });
  if (!o) return 0;
  for (const auto& p : o->points.position_mm) {
    if (p) FUZZ_EXPECT(p->allFinite() && p->cwiseAbs().maxCoeff() <= kMaxMarkerCoordinateMm);
  }
  FitOptions options;
  options.method = o->NumRays() > 0 ? FitMethod::kRefined : FitMethod::kExact;
  options.refine_starts = 1;
  // The fit refuses implausible markers (fitter/marker_plausibility.h) with std::invalid_argument.
  const auto fit = fuzz::Accepted([&] { return FitObservations(fitter, *o, options); });
  if (fit && fit->status != FitStatus::kFailed) {
    FUZZ_EXPECT(std::isfinite(fit->error_rate));
    for (const Eigen::Vector3d& k : fit->keypoints) FUZZ_EXPECT(k.allFinite());
  }
  return 0;
}
