#include "reports/e2e_common.h"

#include <cmath>
#include <limits>

#include "core/units.h"
#include "hand/pose_io.h"
#include "reports/e2e_experiments.h"
#include "reports/metrics.h"
#include "reports/stats.h"
#include "silhouette/hand_segmentation.h"

namespace handfit {

std::vector<SilhouetteView> SilhouetteViewsOf(const Rendered& r) {
  return {{r.scene.calibration.camera1, Eigen::Isometry3d::Identity(), SegmentHand(r.scene.left.rgb),
           MarkersDetected(r.markers.left)},
          {r.scene.calibration.camera2, r.scene.calibration.Cam2FromCam1(), SegmentHand(r.scene.right.rgb),
           MarkersDetected(r.markers.right)}};
}

Rendered RenderAndMeasure(Renderer& renderer, const MarkerDetector& detector, const SceneSpec& spec) {
  Rendered r;
  r.scene = RenderStereoScene(renderer, spec);
  r.markers = DetectStereoMarkers(r.scene.left.rgb, r.scene.right.rgb, r.scene.calibration, detector);
  return r;
}

FrameView ViewOf(const Rendered& r) {
  FrameView v;
  v.left = r.scene.left.rgb;
  v.calibration = r.scene.calibration;
  v.truth_keypoints_in_cam1 = r.scene.truth.keypoints_in_cam1;
  for (int k = 0; k < kNumKeypoints; ++k) {
    v.truth_keypoints_px[k] = ProjectToPixel(v.calibration.camera1, v.truth_keypoints_in_cam1[k]);
  }
  for (int m = 0; m < kNumMarkers; ++m) v.detected_left_px[m] = r.markers.diagnostics[m].left_px;
  v.measured_in_cam1 = r.markers.markers_in_cam1.position_mm;
  return v;
}

OverlayFigure FitOverlay(const FrameView& view, const FitResult& fit, const std::string& png,
                         const std::string& caption, const std::string& label) {
  OverlayFigure f;
  f.png = png;
  f.caption = caption;
  f.image = view.left;
  if (fit.status != FitStatus::kFailed) f.overlay.fitted_keypoints_px = ProjectKeypointsLeft(view.calibration, fit);
  f.overlay.truth_keypoints_px = view.truth_keypoints_px;
  f.overlay.detected_markers_px = view.detected_left_px;
  f.overlay.label = label;
  return f;
}

SkeletonCase FitCase(const FrameView& view, const FitResult& fit, const std::string& name, const std::string& caption) {
  SkeletonCase c;
  c.name = name;
  c.caption = caption;
  c.truth_mm = view.truth_keypoints_in_cam1;
  c.fits_mm.push_back(KeypointsOf(fit));
  c.markers_mm = view.measured_in_cam1;
  return c;
}

GestureMatch ClassifyFit(const GestureClassifier& classifier, const FitResult& fit, const MarkerSet& measured) {
  if (fit.status == FitStatus::kFailed) return GestureMatch{};
  return classifier.Classify(fit.pose, MeasuredFingers(measured));
}

FingerMask InformedFingers(const MarkerObservations& o) {
  FingerMask mask = MeasuredFingers(o.points);
  for (Finger f : kAllFingers)
    mask[FingerIndex(f)] = mask[FingerIndex(f)] || o.rays[kThumbTip + FingerIndex(f)].has_value();
  return mask;
}

std::vector<E2eVariant> E2eVariants(bool with_diagnostics) {
  std::vector<E2eVariant> v;
  for (FitMethod m : kAllFitMethods) {
    const bool refined = m == FitMethod::kRefined;
    v.push_back({FitMethodName(m), m, refined,
                 refined ? HiddenFingerDefault::kNeighbourMean : HiddenFingerDefault::kInitialPose});
  }
  if (with_diagnostics) {
    v.push_back({"refined_points_only", FitMethod::kRefined, false});
    v.push_back({"refined_hidden_initial_pose", FitMethod::kRefined, true, HiddenFingerDefault::kInitialPose});
    v.push_back({"refined_hidden_mid_range", FitMethod::kRefined, true, HiddenFingerDefault::kMidRange});
    v.push_back({"refined_silhouette", FitMethod::kRefined, true, HiddenFingerDefault::kNeighbourMean, true});
  }
  return v;
}

FitResult FitVariant(const HandFitter& fitter, const E2eVariant& v, const MarkerObservations& o, FitOptions options) {
  options.method = v.method;
  if (!v.rays) return fitter.Fit(o.points, options);
  RayFitOptions ro;
  ro.fit = options;
  ro.hidden_finger = v.hidden;
  return FitWithRays(fitter, o, ro);
}

GestureMatch ClassifyVariant(const GestureClassifier& classifier, const E2eVariant& v, const FitResult& fit,
                             const MarkerObservations& o) {
  if (fit.status == FitStatus::kFailed) return GestureMatch{};
  return classifier.Classify(fit.pose, v.rays ? InformedFingers(o) : MeasuredFingers(o.points));
}

HandPose PresentedGesture(const HandModel& model, const std::string& name) {
  HandPose pose = LoadGesture(model, name);
  pose[kWristRx] = DegToRad(10);
  pose[kWristRy] = DegToRad(-15);
  pose[kWristRz] = DegToRad(20);
  return pose;
}

E2eFrameErrors Score(const SceneTruth& truth, const FitResult& fit, const MarkerSet& measured) {
  E2eFrameErrors e;
  e.pose = ComparePoses(truth.pose, fit.pose, truth.cam1_from_world);
  e.E = fit.error_rate;
  e.complete = measured.Complete();
  return e;
}

std::array<double, kNumFingers> PerFingerErrorDeg(const HandPose& truth, const HandPose& fit) {
  std::array<double, kNumFingers> out{};
  for (Finger f : kAllFingers) {
    const int first = FirstDof(f);
    const int count = f == Finger::kThumb ? 5 : 4;
    double sum = 0.0;
    for (int d = first; d < first + count; ++d) sum += RadToDeg(std::abs(WrapAngle(fit[d] - truth[d])));
    out[FingerIndex(f)] = sum / count;
  }
  return out;
}

void RecordSummary(Json& metrics, const std::string& key, const std::vector<double>& v) {
  metrics[Json::json_pointer(key)] = SummaryToJson(Summarize(v));
}

std::string MeanP95MaxCell(const Json& metrics, const std::string& key, int digits) {
  return Cell(metrics, key + "/mean", digits) + " / " + Cell(metrics, key + "/p95", digits) + " / " +
         Cell(metrics, key + "/max", digits);
}

double MeanOrNan(const std::vector<double>& v) {
  return v.empty() ? std::numeric_limits<double>::quiet_NaN() : Summarize(v).mean;
}

SceneSpec MakeReportScene(const HandModel& model, const HandPose& pose, uint64_t seed, bool default_rig) {
  SceneSpec spec = MakeScene(pose, seed);
  spec.hand_shape = model.shape();
  spec.hand_side = model.side();
  spec.hand_scale = model.scale().uniform;
  if (!default_rig) spec.rig.placement.elevation_rad = DegToRad(kReportRigElevationDeg);
  return spec;
}

}  // namespace handfit
