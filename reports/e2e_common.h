#pragma once
// What the end-to-end experiments share (reports/exp_fig14.cc, exp_e2e_*.cc): a rendered and
// measured stereo frame, the fitting variants run on it, and how a fit is scored and classified.

#include <array>
#include <string>
#include <vector>

#include "core/json_io.h"
#include "fitter/fitter.h"
#include "fitter/ray_refine.h"
#include "fitter/tracker.h"
#include "gestures/gesture_classifier.h"
#include "renderer/renderer.h"
#include "reports/e2e_experiments.h"
#include "reports/pose_errors.h"
#include "reports/skeleton_model.h"
#include "reports/skeleton_overlay.h"
#include "scenes/scene.h"
#include "scenes/stereo_pipeline.h"
#include "silhouette/silhouette_refine.h"
#include "vision/marker_detection.h"
#include "vision/stereo_markers.h"

namespace handfit {

// The report's rig: the default rig (scenes/rigs/default.json: 640x480, 120 mm baseline, 500 mm,
// facing the palm) tilted by kReportRigElevationDeg about the hand's radial axis, i.e. the camera
// sits on the palm side and a little towards the wrist, looking at the palm. From straight in
// front of the palm (elevation 0) a thumb or fingers folded over the palm hide the palm marker
// in a third of the thumbs_up / point / y instances, and the fit needs it; docs/reports.md has
// the viewpoint measurements. Sections that use it say so; e2e_gestures and e2e_accuracy also
// run the default rig for comparison.
constexpr double kReportRigElevationDeg = -20.0;

struct Rendered {
  StereoScene scene;
  StereoMarkers markers;
};

// Renders both views (one renderer: accuracy, not speed, matters here), then detects and
// triangulates.
Rendered RenderAndMeasure(Renderer& renderer, const MarkerDetector& detector, const SceneSpec& spec);

// What the page shows of one rendered frame (its overlay and its 3-D view), kept by a compute
// step for its present step: the left image and what is drawn over it.
struct FrameView {
  ImageRgb8 left;
  KeypointsPx truth_keypoints_px{};  // the true keypoints projected into the left image
  std::array<Eigen::Vector3d, kNumKeypoints> truth_keypoints_in_cam1{};  // mm
  std::array<std::optional<Eigen::Vector2d>, kNumMarkers> detected_left_px{};
  std::array<std::optional<Eigen::Vector3d>, kNumMarkers> measured_in_cam1{};  // triangulated, mm
  StereoCalibration calibration;
};
FrameView ViewOf(const Rendered& r);

// The overlay of `fit` (its skeleton over the truth's, thin and white, over the left image; the
// detected centroids as crosses), labelled `label` in the image; a failed fit draws the truth only.
OverlayFigure FitOverlay(const FrameView& view, const FitResult& fit, const std::string& png,
                         const std::string& caption, const std::string& label);
// The case for the 3-D view: the truth, `fit` (unless it failed) and the triangulated markers.
SkeletonCase FitCase(const FrameView& view, const FitResult& fit, const std::string& name, const std::string& caption);

// The silhouette refinement's views of a rendered frame: the hand segmented from the RGB images
// (background subtraction, never the renderer's mask) and, as visibility evidence, which markers
// the detector found in each view (its outcome only).
std::vector<SilhouetteView> SilhouetteViewsOf(const Rendered& r);

// The gesture of a fit of `measured`: a failed fit (no pose) is "none"; otherwise the classifier
// on the fingers whose tip marker was found.
GestureMatch ClassifyFit(const GestureClassifier& classifier, const FitResult& fit, const MarkerSet& measured);

// Fingers whose tip was triangulated or seen in one view (fitted to its ray).
FingerMask InformedFingers(const MarkerObservations& o);

// How one method is run on a frame. The refined method end to end uses the one-view rays
// (FitWithRays, fitter/ray_refine.h); "refined_points_only" is the refined fit of the
// triangulated markers alone (HandFitter::Fit, without the rays), kept for comparison. A finger
// whose tip was seen in neither view takes its measured neighbours' mean flexion
// (kNeighbourMean: lower error than the initial pose on every e2e_accuracy condition, full run);
// the hidden-finger variants show the alternatives.
struct E2eVariant {
  std::string name;
  FitMethod method = FitMethod::kRefined;
  bool rays = false;
  HiddenFingerDefault hidden = HiddenFingerDefault::kInitialPose;
  // Then the silhouette refinement (silhouette/silhouette_refine.h) on the segmented images.
  bool silhouette = false;
};
// The four methods; with the diagnostics also the refined variants above.
std::vector<E2eVariant> E2eVariants(bool with_diagnostics);

FitResult FitVariant(const HandFitter& fitter, const E2eVariant& v, const MarkerObservations& o, FitOptions options);
GestureMatch ClassifyVariant(const GestureClassifier& classifier, const E2eVariant& v, const FitResult& fit,
                             const MarkerObservations& o);

// Gesture `name` with the wrist at phi = (10, -15, 20) deg (Fig. 14).
HandPose PresentedGesture(const HandModel& model, const std::string& name);

// Metrics of one fitted frame against the truth.
struct E2eFrameErrors {
  PoseErrors pose;
  double E = 0;
  bool complete = false;  // all seven markers triangulated
};
E2eFrameErrors Score(const SceneTruth& truth, const FitResult& fit, const MarkerSet& measured);

// Mean absolute angle error of each finger's DOFs (thumb 5, others 4), degrees.
std::array<double, kNumFingers> PerFingerErrorDeg(const HandPose& truth, const HandPose& fit);

// The summary of `v` recorded at `key` (reports/stats.h SummaryToJson).
void RecordSummary(Json& metrics, const std::string& key, const std::vector<double>& v);
// The "mean / p95 / max" cell of the summary at `key` with `digits` decimals.
std::string MeanP95MaxCell(const Json& metrics, const std::string& key, int digits);
// The mean of `v`, NaN (recorded as null) when empty.
double MeanOrNan(const std::vector<double>& v);

}  // namespace handfit
