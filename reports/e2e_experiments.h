#pragma once
// The end-to-end sections: render -> detect -> triangulate -> fit (reports/stereo_pipeline.h).

#include <string>
#include <vector>

#include "fitter/fitter.h"
#include "reports/experiment.h"
#include "reports/gesture_classifier.h"

namespace handfit {

// Fig. 14 (gestures rendered, fitted, skeleton over the left image; with E(j) end to end), the
// accuracy run with per-stage error attribution, gesture recognition on rendered images, and
// the frame-rate table. A section that throws is returned as failed and named in `failed`.
std::vector<ReportSection> RunEndToEndSections(const ExperimentContext& ctx, const HandFitter& fitter,
                                               const GestureClassifier& classifier, std::vector<std::string>& failed);

}  // namespace handfit
