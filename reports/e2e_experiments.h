#pragma once
// The end-to-end sections: render -> detect -> triangulate -> fit (scenes/stereo_pipeline.h).

#include <string>
#include <vector>

#include "fitter/fitter.h"
#include "gestures/gesture_classifier.h"
#include "renderer/renderer.h"
#include "reports/metrics.h"
#include "reports/pose_errors.h"
#include "reports/report_options.h"
#include "scenes/marker_noise.h"
#include "scenes/pose_sampling.h"
#include "scenes/scene.h"
#include "vision/marker_detection.h"

namespace handfit {

// A scene of the report's hand (`model`: its shape, side and scale) at `pose`, seen by the report's
// rig: the default rig tilted by -20 deg of elevation (the camera on the palm side and a little
// towards the wrist; exp_e2e.cc says why); `default_rig` keeps the default rig.
SceneSpec MakeReportScene(const HandModel& model, const HandPose& pose, uint64_t seed, bool default_rig = false);

// The end-to-end sections, each on the shared OSMesa renderer and marker detector:
// Fig. 14 (gestures rendered, fitted, skeleton over the left image; with E(j) end to end);
ReportSection RunFig14(const ExperimentContext& ctx, const HandFitter& fitter, const GestureClassifier& classifier,
                       Renderer& renderer, const MarkerDetector& detector);
// the accuracy run with per-stage error attribution;
ReportSection RunAccuracy(const ExperimentContext& ctx, const HandFitter& fitter, Renderer& renderer,
                          const MarkerDetector& detector);
// gesture recognition on rendered images;
ReportSection RunE2eGestures(const ExperimentContext& ctx, const HandFitter& fitter, const GestureClassifier& classifier,
                             Renderer& renderer, const MarkerDetector& detector);
// tracking over rendered sequences;
ReportSection RunE2eTracking(const ExperimentContext& ctx, const HandFitter& fitter, Renderer& renderer,
                             const MarkerDetector& detector);
// and the frame-rate table (its own renderers, one per worker).
ReportSection RunSpeed(const ExperimentContext& ctx, const HandFitter& fitter);

}  // namespace handfit
