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
// towards the wrist; reports/e2e_common.h says why); `default_rig` keeps the default rig.
SceneSpec MakeReportScene(const HandModel& model, const HandPose& pose, uint64_t seed, bool default_rig = false);

// The end-to-end sections (reports/registry.h), each on the shared OSMesa renderer and marker
// detector: Fig. 14 (gestures rendered, fitted, skeleton over the left image; with E(j) end to end);
struct ExperimentInputs;
struct ExperimentData;
ExperimentData ComputeFig14(const ExperimentInputs& in);
ReportSection PresentFig14(const ExperimentInputs& in, const ExperimentData& data);
// the accuracy run with per-stage error attribution;
ExperimentData ComputeE2eAccuracy(const ExperimentInputs& in);
ReportSection PresentE2eAccuracy(const ExperimentInputs& in, const ExperimentData& data);
// gesture recognition on rendered images;
ExperimentData ComputeE2eGestures(const ExperimentInputs& in);
ReportSection PresentE2eGestures(const ExperimentInputs& in, const ExperimentData& data);
// tracking over rendered sequences;
ExperimentData ComputeE2eTracking(const ExperimentInputs& in);
ReportSection PresentE2eTracking(const ExperimentInputs& in, const ExperimentData& data);
// and the frame-rate table (its own renderers, one per worker).
ExperimentData ComputeE2eSpeed(const ExperimentInputs& in);
ReportSection PresentE2eSpeed(const ExperimentInputs& in, const ExperimentData& data);

}  // namespace handfit
