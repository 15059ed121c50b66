// End to end through rendering: Fig. 14, accuracy with per-stage attribution, recognition, speed.

#include <algorithm>
#include <chrono>
#include <cmath>
#include <functional>
#include <limits>
#include <sstream>

#include "core/palette.h"
#include "core/stopwatch.h"
#include "core/units.h"
#include "hand/pose_io.h"
#include "reports/e2e_experiments.h"
#include "reports/experiments.h"
#include "reports/gnuplot.h"
#include "reports/skeleton_overlay.h"
#include "reports/stats.h"
#include "scenes/stereo_pipeline.h"
#include "silhouette/hand_segmentation.h"
#include "silhouette/silhouette_refine.h"

namespace handfit {
namespace {

struct Rendered {
  StereoScene scene;
  StereoMarkers markers;
};

// The silhouette refinement's views of a rendered frame: the hand segmented from the RGB images
// (background subtraction, never the renderer's mask) and, as visibility evidence, which markers
// the detector found in each view (its outcome only).
std::vector<SilhouetteView> SilhouetteViewsOf(const Rendered& r) {
  return {{r.scene.calibration.camera1, Eigen::Isometry3d::Identity(), SegmentHand(r.scene.left.rgb),
           MarkersDetected(r.markers.left)},
          {r.scene.calibration.camera2, r.scene.calibration.Cam2FromCam1(), SegmentHand(r.scene.right.rgb),
           MarkersDetected(r.markers.right)}};
}

// Renders both views (one renderer: accuracy, not speed, matters here), then detects and
// triangulates.
Rendered RenderAndMeasure(Renderer& renderer, const MarkerDetector& detector, const SceneSpec& spec) {
  Rendered r;
  r.scene = RenderStereoScene(renderer, spec);
  r.markers = DetectStereoMarkers(r.scene.left.rgb, r.scene.right.rgb, r.scene.calibration, detector);
  return r;
}

// The report's rig: the default rig (scenes/rigs/default.json: 640x480, 120 mm baseline, 500 mm,
// facing the palm) tilted by kReportRigElevationDeg about the hand's radial axis, i.e. the camera
// sits on the palm side and a little towards the wrist, looking at the palm. From straight in
// front of the palm (elevation 0) a thumb or fingers folded over the palm hide the palm marker
// in a third of the thumbs_up / point / y instances, and the fit needs it; docs/reports.md has
// the viewpoint measurements. Sections that use it say so; e2e_gestures and e2e_accuracy also
// run the default rig for comparison.
constexpr double kReportRigElevationDeg = -20.0;

// The gesture of a fit of `measured`: a failed fit (no pose) is "none"; otherwise the classifier
// on the fingers whose tip marker was found.
GestureMatch ClassifyFit(const GestureClassifier& classifier, const FitResult& fit, const MarkerSet& measured) {
  if (fit.status == FitStatus::kFailed) return GestureMatch{};
  return classifier.Classify(fit.pose, MeasuredFingers(measured));
}

// Fingers whose tip was triangulated or seen in one view (fitted to its ray).
FingerMask InformedFingers(const MarkerObservations& o) {
  FingerMask mask = MeasuredFingers(o.points);
  for (Finger f : kAllFingers) mask[FingerIndex(f)] = mask[FingerIndex(f)] || o.rays[kThumbTip + FingerIndex(f)].has_value();
  return mask;
}

// How one method is run on a frame. The refined method end to end uses the one-view rays
// (FitWithRays, fitter/ray_refine.h); "refined_points_only" is the refined fit of the
// triangulated markers alone (HandFitter::Fit, before the rays), kept for comparison. A finger
// whose tip was seen in neither view takes its measured neighbours' mean flexion
// (kNeighbourMean: lower error than the initial pose on every e2e_accuracy condition, full run);
// the hidden-finger variants show the alternatives.
struct Variant {
  std::string name;
  FitMethod method = FitMethod::kRefined;
  bool rays = false;
  HiddenFingerDefault hidden = HiddenFingerDefault::kInitialPose;
  // Then the silhouette refinement (silhouette/silhouette_refine.h) on the segmented images.
  bool silhouette = false;
};

std::vector<Variant> MethodVariants(bool with_diagnostics) {
  std::vector<Variant> v;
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

FitResult FitVariant(const HandFitter& fitter, const Variant& v, const MarkerObservations& o, FitOptions options) {
  options.method = v.method;
  if (!v.rays) return fitter.Fit(o.points, options);
  RayFitOptions ro;
  ro.fit = options;
  ro.hidden_finger = v.hidden;
  return FitWithRays(fitter, o, ro);
}

GestureMatch ClassifyVariant(const GestureClassifier& classifier, const Variant& v, const FitResult& fit,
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

// Metrics of one fitted frame against the truth.
struct FrameErrors {
  PoseErrors pose;
  double E = 0;
  bool complete = false;  // all seven markers triangulated
};

FrameErrors Score(const SceneTruth& truth, const FitResult& fit, const MarkerSet& measured) {
  FrameErrors e;
  e.pose = ComparePoses(truth.pose, fit.pose, truth.cam1_from_world);
  e.E = fit.error_rate;
  e.complete = measured.Complete();
  return e;
}

std::string RecordSummary(Json& metrics, const std::string& key, const std::vector<double>& v, int digits) {
  const SummaryStats st = Summarize(v);
  metrics[Json::json_pointer(key)] = SummaryToJson(st);
  return FormatNumber(st.mean, digits) + " / " + FormatNumber(st.p95, digits) + " / " + FormatNumber(st.max, digits);
}

}  // namespace

SceneSpec MakeReportScene(const HandModel& model, const HandPose& pose, uint64_t seed, bool default_rig) {
  SceneSpec spec = MakeScene(pose, seed);
  spec.hand_shape = model.shape();
  spec.hand_side = model.side();
  spec.hand_scale = model.scale().uniform;
  if (!default_rig) spec.rig.placement.elevation_rad = DegToRad(kReportRigElevationDeg);
  return spec;
}

ReportSection RunFig14(const ExperimentContext& ctx, const HandFitter& fitter, const GestureClassifier& classifier,
                       Renderer& renderer, const MarkerDetector& detector) {
  ReportSection s;
  s.id = "fig14";
  s.title = "Fig. 14 - the nine gestures rendered, fitted, skeleton over the left image (end to end)";
  const std::vector<std::string> gestures = GestureNames();
  HtmlTable t;
  t.caption = "Per gesture, end to end (noise-free rendering): E (Eq. 20) / mean finger joint error (deg) / "
              "recognised as, per method";
  t.header = {"gesture", "markers found"};
  for (FitMethod m : kAllFitMethods) t.header.push_back(FitMethodName(m));
  std::vector<DataBlock> steps;
  std::filesystem::create_directories(ctx.Dir() / "fig14");
  for (size_t g = 0; g < gestures.size(); ++g) {
    SceneSpec spec = MakeReportScene(ctx.model, PresentedGesture(ctx.model, gestures[g]), ctx.options.seed + g);
    const Rendered r = RenderAndMeasure(renderer, detector, spec);
    std::vector<std::string> row = {gestures[g], std::to_string(r.markers.markers_in_cam1.NumPresent()) + " / 7"};
    FitResult shown;
    const MarkerObservations obs = r.markers.Observations();
    for (const Variant& v : MethodVariants(false)) {
      const FitMethod m = v.method;
      const FitResult fit = FitVariant(fitter, v, obs, FitOptions());
      const FrameErrors e = Score(r.scene.truth, fit, r.markers.markers_in_cam1);
      const GestureMatch match = ClassifyVariant(classifier, v, fit, obs);
      const std::string key = "/" + gestures[g] + "/" + FitMethodName(m);
      row.push_back(Record(s.metrics, key + "/E", e.E, 4) + " / " +
                    Record(s.metrics, key + "/finger_mean_deg", e.pose.finger_mean_deg, 2) + " / " + match.name);
      s.metrics[Json::json_pointer(key + "/recognised")] = match.name;
      if (m == FitMethod::kRefined) shown = fit;
      if (m == FitMethod::kPaper || m == FitMethod::kExact) {
        DataBlock b{FitMethodName(m) + " " + gestures[g], {"step", "E"}, {}};
        for (size_t j = 0; j < fit.error_rate_per_step.size(); ++j) {
          b.rows.push_back({static_cast<double>(j + 1), std::max(fit.error_rate_per_step[j], 1e-9)});
        }
        if (b.rows.empty()) b.rows.push_back({1, std::max(fit.error_rate, 1e-9)});
        steps.push_back(b);
      }
    }
    t.rows.push_back(row);
    OverlayInputs overlay;
    overlay.image = &r.scene.left.rgb;
    overlay.fitted_keypoints_px = ProjectKeypointsLeft(r.scene.calibration, shown);
    for (int m = 0; m < kNumMarkers; ++m) overlay.detected_markers_px[m] = r.markers.diagnostics[m].left_px;
    overlay.label = "(" + std::string(1, static_cast<char>('a' + g)) + ") " + gestures[g] + ": refined fit, E = " +
                    FormatNumber(shown.error_rate, 4);
    const std::string png = "fig14/" + gestures[g] + ".png";
    WriteSkeletonOverlayPng((ctx.Dir() / png).string(), overlay);
    s.figures.push_back({png, "(" + std::string(1, static_cast<char>('a' + g)) + ") " + gestures[g] +
                                  ": fitted skeleton (refined method) over the rendered left image; crosses: detected "
                                  "marker centroids"});
  }
  // E(j) end to end for the phase methods: block index = g * 2 + (0 paper, 1 exact).
  WriteDataFile(ctx.DataPath("fig15_e2e_error_rate.dat"), steps);
  std::ostringstream p;
  p << "set multiplot layout 1,2 title 'Fig. 15 end to end: E(j) per adjustment step on rendered gestures'\n"
    << "set xlabel 'adjustment step j'\nset ylabel 'E(j)'\nset logscale y\nset format y '10^{%L}'\n"
    << "set key top right font ',8'\n";
  for (int m = 0; m < 2; ++m) {
    p << "set title " << GnuplotQuote(m == 0 ? "paper method" : "exact method") << "\nplot";
    for (size_t g = 0; g < gestures.size(); ++g) {
      p << (g ? "," : "") << " 'data/fig15_e2e_error_rate.dat' index " << 2 * g + m
        << " using 1:2 with linespoints pt 7 ps 0.5 title " << GnuplotQuote(gestures[g]);
    }
    p << ", 0.013 with lines dt 2 lc rgb '#555555' title 'paper 0.013'\n";
  }
  p << "unset multiplot\n";
  s.figures.push_back({RenderGnuplotFigure(ctx.Dir(), {"fig15_e2e_error_rate", p.str(), 1300, 520}),
                       "Fig. 15 end to end: E(j) per adjustment step on the rendered, detected and triangulated "
                       "markers of each gesture"});
  s.tables.push_back(t);
  s.paragraphs.push_back(
      "Each gesture is posed with the wrist at phi = (10, -15, 20) deg, rendered by the default stereo rig "
      "(scenes/rigs/default.json, 640x480) tilted by " + FormatNumber(kReportRigElevationDeg, 0) +
      " deg towards the wrist, its markers detected and triangulated (camera-1 frame), and fitted by "
      "every method. The overlay projects the fitted 21 keypoints with the calibration of camera 1.");
  return s;
}

namespace {

// Mean absolute angle error of each finger's DOFs (thumb 5, others 4), degrees.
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

}  // namespace

ReportSection RunAccuracy(const ExperimentContext& ctx, const HandFitter& fitter, Renderer& renderer,
                          const MarkerDetector& detector) {
  ReportSection s;
  s.id = "e2e_accuracy";
  s.title = "End to end - accuracy and the error attributed to each stage (detection px, triangulation mm, fit deg)";
  const int frames = ctx.options.E2eFrames();
  struct Condition {
    std::string key, label;
    double image_noise;
    bool default_rig;
    int msaa_samples = 4;
    // Also run refined_silhouette: the targets' condition only (its time; docs/reports.md has
    // the MSAA 0 numbers measured once).
    bool silhouette = false;
  };
  // "noise_free" and "image_noise_5" keep the default rig (the regression thresholds were set on
  // it); the report's rig is the third condition, which the targets read.
  const std::vector<Condition> conditions = {
      {"noise_free", "noise-free rendering, default rig", 0.0, true},
      {"image_noise_5", "Gaussian image noise sigma = 5 (8-bit), default rig", 5.0, true},
      {"report_rig_noise_free",
       "noise-free rendering, report's rig (" + FormatNumber(kReportRigElevationDeg, 0) + " deg elevation)", 0.0,
       false, 4, true},
      {"report_rig_noise_free_msaa0",
       "noise-free rendering, report's rig, MSAA 0 (no multisampling: the real-time setting)", 0.0, false, 0}};
  const std::vector<Variant> variants = MethodVariants(true);
  HtmlTable stage;
  stage.caption = "Error per stage, mean / p95 / max over " + std::to_string(frames) +
                  " random poses per condition (4x MSAA unless the condition says MSAA 0); markers not "
                  "triangulated by cause: detected in one image only (the refined fit uses its camera ray), "
                  "detected in neither, detected in both but not paired";
  stage.header = {"condition", "frames with 7/7 markers", "markers not found (of 7 x frames)",
                  "not found: seen in one view", "not found: hidden in both views", "not found: seen in both, not paired",
                  "detection error (px, vs projected sphere centre)", "triangulation error (mm)"};
  HtmlTable fit_table;
  fit_table.caption = "Fit error end to end vs on the true markers (the fitter's own share), mean / p95 / max";
  fit_table.header = {"condition", "method", "E (Eq. 20)", "finger joints, mean (deg)", "wrist geodesic (deg)",
                      "on true markers: finger joints, mean (deg)", "vision's share of the finger error (deg, mean)"};
  HtmlTable attribution;
  attribution.caption =
      "Where the mean finger joint error comes from (deg, mean over frames and all 21 finger angles): the fit of "
      "the true markers (the fitter's own error); the true markers with the markers vision did not find removed "
      "(+ occlusion: those fingers keep the initial pose); the measured markers (+ detection and triangulation "
      "error). Then the measured fit split by finger: fingers whose tip was found vs not found";
  attribution.header = {"condition", "method", "fitter (true markers)", "+ missing markers (true positions)",
                        "+ position error = end to end", "share: fitter", "share: missing markers",
                        "share: detection + triangulation", "end to end, frames with 7/7 markers",
                        "end to end, fingers with tip found", "end to end, fingers with tip missing"};
  DataBlock tri_block{"triangulation error per marker, noise-free", {"marker", "error_mm"}, {}};
  // The silhouette refinement renders label masks with its own renderer (its crop size differs
  // from the scenes': one context each keeps both sets of buffers).
  Renderer silhouette_renderer;
  const SilhouetteRefiner refiner(fitter.model(), silhouette_renderer);
  for (const Condition& c : conditions) {
    ctx.log.Line("e2e accuracy: " + c.label + ", " + std::to_string(frames) + " frames");
    std::vector<double> det_px, tri_mm;
    int complete = 0, not_found = 0;
    MissingByCause causes;
    const size_t nv = variants.size();
    std::vector<std::vector<FrameErrors>> per_method(nv);
    std::vector<std::vector<FrameErrors>> on_truth(nv);
    std::vector<std::vector<double>> masked_fm(nv), complete_fm(nv), found_finger(nv), missing_finger(nv);
    std::vector<double> sil_seconds(nv, 0.0), sil_renders(nv, 0.0);
    for (int i = 0; i < frames; ++i) {
      if (i > 0 && i % 30 == 0) ctx.log.Line("e2e accuracy: " + std::to_string(i) + " / " + std::to_string(frames));
      Rng rng = RngForItem(ctx.options.seed ^ 0xe2e, static_cast<uint64_t>(i));
      SceneSpec spec =
          MakeReportScene(ctx.model, SampleTestPose(ctx.model, rng, DegToRad(15)), ctx.options.seed + i, c.default_rig);
      spec.image_noise_sigma = c.image_noise;
      spec.msaa_samples = c.msaa_samples;
      const Rendered r = RenderAndMeasure(renderer, detector, spec);
      causes.Add(r.markers);
      const SceneTruth& truth = r.scene.truth;
      const MarkerSet& measured = r.markers.markers_in_cam1;
      for (int m = 0; m < kNumMarkers; ++m) {
        const MarkerDiagnostics& d = r.markers.diagnostics[m];
        if (d.left_px && truth.left.marker_visible[m]) det_px.push_back((*d.left_px - truth.left.marker_px[m]).norm());
        if (d.right_px && truth.right.marker_visible[m]) {
          det_px.push_back((*d.right_px - truth.right.marker_px[m]).norm());
        }
        if (measured.position_mm[m]) {
          const double e = (*measured.position_mm[m] - truth.markers_in_cam1[m]).norm();
          tri_mm.push_back(e);
          if (c.key == "noise_free") tri_block.rows.push_back({static_cast<double>(m), e});
        } else {
          ++not_found;
        }
      }
      if (measured.Complete()) ++complete;
      MarkerObservations true_markers;
      for (int m = 0; m < kNumMarkers; ++m) true_markers.points.position_mm[m] = truth.markers_in_cam1[m];
      const MarkerObservations obs = r.markers.Observations();
      const MarkerObservations true_masked = TrueObservations(obs, truth.markers_in_cam1);
      const MarkerObservations true_masked_points{true_masked.points, {}};
      std::vector<SilhouetteView> views;
      for (size_t mi = 0; mi < nv; ++mi) {
        const Variant& v = variants[mi];
        if (v.silhouette && !c.silhouette) continue;
        const FingerMask found = v.rays ? InformedFingers(obs) : MeasuredFingers(measured);
        FitOptions o;
        o.record_error_steps = false;
        FitResult fit = FitVariant(fitter, v, obs, o);
        if (v.silhouette) {
          const Stopwatch t0;
          if (views.empty()) views = SilhouetteViewsOf(r);
          if (fit.status != FitStatus::kFailed) {
            const SilhouetteFit sf = refiner.Refine(fit, obs, views);
            fit = sf.fit;
            sil_renders[mi] += sf.evaluations;
          }
          sil_seconds[mi] += t0.ElapsedS();
        } else {
          // The attribution's fits on the true markers (not silhouette-refined: their cost).
          on_truth[mi].push_back(Score(truth, FitVariant(fitter, v, true_markers, o), true_markers.points));
          masked_fm[mi].push_back(
              Score(truth, FitVariant(fitter, v, v.rays ? true_masked : true_masked_points, o), true_masked.points)
                  .pose.finger_mean_deg);
        }
        per_method[mi].push_back(Score(truth, fit, measured));
        if (measured.Complete()) complete_fm[mi].push_back(per_method[mi].back().pose.finger_mean_deg);
        const std::array<double, kNumFingers> pf = PerFingerErrorDeg(truth.pose, fit.pose);
        for (int f = 0; f < kNumFingers; ++f) (found[f] ? found_finger : missing_finger)[mi].push_back(pf[f]);
      }
    }
    const std::string base = "/" + c.key;
    s.metrics[Json::json_pointer(base + "/frames")] = frames;
    stage.rows.push_back({c.label, Record(s.metrics, base + "/complete_frames", complete, 0) + " / " +
                                       std::to_string(frames),
                          Record(s.metrics, base + "/markers_not_found", not_found, 0) + " / " +
                              std::to_string(kNumMarkers * frames),
                          Record(s.metrics, base + "/not_found_by_cause/one_view", causes.one_view, 0),
                          Record(s.metrics, base + "/not_found_by_cause/both_views", causes.both_views, 0),
                          Record(s.metrics, base + "/not_found_by_cause/not_paired", causes.not_paired, 0),
                          RecordSummary(s.metrics, base + "/detection_px", det_px, 3),
                          RecordSummary(s.metrics, base + "/triangulation_mm", tri_mm, 3)});
    const auto mean_or_nan = [](const std::vector<double>& v) {
      return v.empty() ? std::numeric_limits<double>::quiet_NaN() : Summarize(v).mean;
    };
    for (size_t mi = 0; mi < nv; ++mi) {
      const std::string& vname = variants[mi].name;
      const std::string mk = base + "/" + vname;
      if (variants[mi].silhouette) {
        if (!c.silhouette) continue;
        // End to end only: the attribution's true-marker fits are not refined by the silhouette
        // (their cost), so the share columns are left empty.
        std::vector<double> E, fm, wg;
        for (const FrameErrors& e : per_method[mi]) {
          E.push_back(e.E);
          fm.push_back(e.pose.finger_mean_deg);
          wg.push_back(e.pose.wrist_geodesic_deg);
        }
        fit_table.rows.push_back({c.label, vname, RecordSummary(s.metrics, mk + "/E", E, 5),
                                  RecordSummary(s.metrics, mk + "/finger_mean_deg", fm, 3),
                                  RecordSummary(s.metrics, mk + "/wrist_geodesic_deg", wg, 3), "-", "-"});
        const std::string ak = mk + "/attribution";
        attribution.rows.push_back(
            {c.label, vname + " (" + Record(s.metrics, mk + "/ms_per_frame", 1e3 * sil_seconds[mi] / frames, 0) +
                          " ms, " + Record(s.metrics, mk + "/renders_per_frame", sil_renders[mi] / frames, 0) +
                          " renders of both views per frame)",
             "-", "-", FormatNumber(Summarize(fm).mean, 3), "-", "-", "-",
             Record(s.metrics, ak + "/complete_frames_finger_mean_deg", mean_or_nan(complete_fm[mi]), 3),
             Record(s.metrics, ak + "/tip_found_finger_mean_deg", mean_or_nan(found_finger[mi]), 3),
             Record(s.metrics, ak + "/tip_missing_finger_mean_deg", mean_or_nan(missing_finger[mi]), 3)});
        continue;
      }
      std::vector<double> E, fm, wg, tfm;
      for (const FrameErrors& e : per_method[mi]) {
        E.push_back(e.E);
        fm.push_back(e.pose.finger_mean_deg);
        wg.push_back(e.pose.wrist_geodesic_deg);
      }
      for (const FrameErrors& e : on_truth[mi]) tfm.push_back(e.pose.finger_mean_deg);
      const double end_to_end = Summarize(fm).mean, fitter_only = Summarize(tfm).mean;
      const double masked = Summarize(masked_fm[mi]).mean;
      const double share = end_to_end - fitter_only;
      fit_table.rows.push_back({c.label, vname, RecordSummary(s.metrics, mk + "/E", E, 5),
                                RecordSummary(s.metrics, mk + "/finger_mean_deg", fm, 3),
                                RecordSummary(s.metrics, mk + "/wrist_geodesic_deg", wg, 3),
                                RecordSummary(s.metrics, mk + "/truth_markers_finger_mean_deg", tfm, 3),
                                Record(s.metrics, mk + "/vision_share_finger_mean_deg", share, 3)});
      const std::string ak = mk + "/attribution";
      attribution.rows.push_back(
          {c.label, vname, FormatNumber(fitter_only, 3),
           Record(s.metrics, ak + "/true_markers_missing_removed_deg", masked, 3), FormatNumber(end_to_end, 3),
           Record(s.metrics, ak + "/fitter_deg", fitter_only, 3),
           Record(s.metrics, ak + "/missing_markers_deg", masked - fitter_only, 3),
           Record(s.metrics, ak + "/position_error_deg", end_to_end - masked, 3),
           Record(s.metrics, ak + "/complete_frames_finger_mean_deg", mean_or_nan(complete_fm[mi]), 3),
           Record(s.metrics, ak + "/tip_found_finger_mean_deg", mean_or_nan(found_finger[mi]), 3),
           Record(s.metrics, ak + "/tip_missing_finger_mean_deg", mean_or_nan(missing_finger[mi]), 3)});
    }
  }
  WriteDataFile(ctx.DataPath("e2e_triangulation.dat"), {tri_block});
  const std::string script =
      "set title 'Triangulation error per marker, end to end, noise-free rendering'\n"
      "set xlabel 'marker'\nset ylabel 'error (mm)'\nset xtics ('wrist' 0, 'palm' 1, 'thumb' 2, 'index' 3, 'middle' 4, "
      "'ring' 5, 'little' 6)\nset xrange [-0.5:6.5]\nset yrange [0:*]\nunset key\n"
      "plot 'data/e2e_triangulation.dat' using ($1 + 0.3 * (rand(0) - 0.5)):2 with points pt 7 ps 0.4 lc rgb '#1f77b4'\n";
  s.figures.push_back({RenderGnuplotFigure(ctx.Dir(), {"e2e_triangulation", script, 900, 480}),
                       "Triangulation error of each marker (camera-1 frame) against the true sphere centre"});
  s.tables.push_back(stage);
  s.tables.push_back(fit_table);
  s.tables.push_back(attribution);
  s.paragraphs.push_back(
      "Random poses (finger parameters uniform within limits, wrist rotated up to +-15 deg per axis) rendered by the "
      "default rig (the first two conditions) and by the report's rig (the default rig tilted " +
      FormatNumber(kReportRigElevationDeg, 0) + " deg towards the wrist, which the targets use) with 4x MSAA. "
      "Detection error: the detected centroid against the projection of the true sphere "
      "centre, for markers visible in that view. Triangulation error: the 3-D marker against the true centre. Fit "
      "error: the fitted pose against the true pose. Three fits of every frame split the finger error: on the true "
      "markers (the fitter's own error), on the true markers without the ones vision did not find (what occlusion "
      "costs: a finger without its tip keeps the fitter's initial pose), and on the measured markers (adds the "
      "detection + triangulation error of the markers that were found). The refined method end to end also fits "
      "every marker detected in one image only to its camera ray (fitter/ray_refine.h, FitWithRays: the residual is "
      "the marker site's distance to the ray; without the palm or middle marker the wrist is fitted from several "
      "starts); its 'true markers minus missing' fit uses the rays through the true centres. refined_points_only "
      "is the refined fit of the triangulated markers alone (before the rays). A finger whose tip was seen in "
      "neither view takes the mean flexion and PIP of the measured fingers II-V (abduction 0; hand synergy) in "
      "refined; refined_hidden_initial_pose leaves it at the fitter's initial pose (30/45 deg) and "
      "refined_hidden_mid_range at the middle of its ranges (diagnostics).");
  return s;
}


ReportSection RunE2eGestures(const ExperimentContext& ctx, const HandFitter& fitter, const GestureClassifier& classifier,
                             Renderer& renderer, const MarkerDetector& detector) {
  ReportSection s;
  s.id = "e2e_gestures";
  s.title = "End to end - gesture recognition on rendered images";
  const int per_gesture = ctx.options.quick ? 2 : 10;
  const std::vector<std::string>& names = classifier.names();
  const size_t num_methods = kAllFitMethods.size();
  // Per method: the classifier on the measured fingers (the headline), on all 14 angles
  // whatever was measured, and on the fit of the true markers (no vision: the fitter's and the
  // classifier's share); and the true pose itself (the classifier's share alone).
  std::vector<ConfusionMatrix> cms(num_methods, ConfusionMatrix(names));
  std::vector<ConfusionMatrix> cms_all(num_methods, ConfusionMatrix(names));
  std::vector<ConfusionMatrix> cms_true_markers(num_methods, ConfusionMatrix(names));
  ConfusionMatrix cm_truth(names);
  std::vector<ConfusionMatrix> cms_default_rig(num_methods, ConfusionMatrix(names));
  ConfusionMatrix cm_points_only(names);  // refined on the triangulated markers alone (no rays)
  const std::vector<Variant> variants = MethodVariants(false);
  int default_rig_complete = 0;
  MissingByCause causes, default_rig_causes;
  struct PerGesture {
    int frames = 0, complete = 0;
    std::array<int, kNumMarkers> missing{};
    std::vector<int> correct;  // per method
  };
  std::vector<PerGesture> per(names.size());
  HtmlTable wrong;
  wrong.caption = "Every misrecognised rendered instance, refined method";
  wrong.header = {"truth", "instance", "markers missing", "fit status", "recognised as", "distance (deg)",
                  "on true markers"};
  const size_t refined = 2;
  // refined_silhouette beside refined (docs/silhouette.md), on both rigs: an honesty check.
  // Its start for a finger whose tip was seen in neither view is the posterior mean under a
  // uniform prior within the joint limits, which is how e2e_accuracy draws its truth poses; the
  // gestures are not uniform draws (fist, point, ...). Nothing here is tuned on gestures.
  struct FingerErrors {
    std::vector<double> finger_mean, found, missing, E;
    void Add(const SceneTruth& truth, const FitResult& fit, const FingerMask& informed) {
      finger_mean.push_back(ComparePoses(truth.pose, fit.pose, truth.cam1_from_world).finger_mean_deg);
      E.push_back(fit.error_rate);
      const std::array<double, kNumFingers> pf = PerFingerErrorDeg(truth.pose, fit.pose);
      for (int f = 0; f < kNumFingers; ++f) (informed[f] ? found : missing).push_back(pf[f]);
    }
  };
  // One rig's refined and refined_silhouette fits of the same instances.
  struct SilhouetteCheck {
    FingerErrors refined, silhouette;
    ConfusionMatrix cm_refined, cm_refined_all, cm_silhouette, cm_silhouette_all;
    double seconds = 0, renders = 0;
    explicit SilhouetteCheck(const std::vector<std::string>& n)
        : cm_refined(n), cm_refined_all(n), cm_silhouette(n), cm_silhouette_all(n) {}
  };
  SilhouetteCheck check_report_rig(names), check_default_rig(names);
  Renderer silhouette_renderer;
  const SilhouetteRefiner refiner(fitter.model(), silhouette_renderer);
  // The silhouette refinement of a refined fit (as in e2e_accuracy: segmented RGB images, the
  // detector's outcome per view), both fits scored and classified.
  const auto run_check = [&](SilhouetteCheck& c, const Rendered& r, const MarkerObservations& obs,
                             const FitResult& fit, int g) {
    const FingerMask informed = InformedFingers(obs);
    FitResult sil = fit;
    const Stopwatch t0;
    if (fit.status != FitStatus::kFailed) {
      const SilhouetteFit sf = refiner.Refine(fit, obs, SilhouetteViewsOf(r));
      sil = sf.fit;
      c.renders += sf.evaluations;
    }
    c.seconds += t0.ElapsedS();
    c.refined.Add(r.scene.truth, fit, informed);
    c.silhouette.Add(r.scene.truth, sil, informed);
    const auto classify = [&](const FitResult& f, ConfusionMatrix& measured_cm, ConfusionMatrix& all_cm) {
      const bool failed = f.status == FitStatus::kFailed;
      measured_cm.Add(g, failed ? -1 : classifier.Classify(f.pose, informed).index);
      all_cm.Add(g, failed ? -1 : classifier.Classify(f.pose).index);
    };
    classify(fit, c.cm_refined, c.cm_refined_all);
    classify(sil, c.cm_silhouette, c.cm_silhouette_all);
  };
  for (size_t g = 0; g < names.size(); ++g) {
    ctx.log.Line("e2e gestures: " + names[g] + " (" + std::to_string(g + 1) + " / " + std::to_string(names.size()) +
                 "), " + std::to_string(per_gesture) + " instances, report's and default rig");
    const HandPose base = LoadGesture(ctx.model, names[g]);
    per[g].correct.assign(num_methods, 0);
    for (int i = 0; i < per_gesture; ++i) {
      Rng rng = RngForItem(ctx.options.seed ^ 0x9e57, g * 1000 + i);
      const HandPose truth = JitterPose(ctx.model, base, DegToRad(5), DegToRad(15), rng);
      // The same instance from the default rig, for comparison (headline: the report's rig).
      {
        const Rendered d = RenderAndMeasure(
            renderer, detector, MakeReportScene(ctx.model, truth, ctx.options.seed + 31 * g + i, /*default_rig=*/true));
        if (d.markers.markers_in_cam1.Complete()) ++default_rig_complete;
        default_rig_causes.Add(d.markers);
        const MarkerObservations dobs = d.markers.Observations();
        for (size_t mi = 0; mi < num_methods; ++mi) {
          FitOptions o;
          o.record_error_steps = false;
          const FitResult fit = FitVariant(fitter, variants[mi], dobs, o);
          cms_default_rig[mi].Add(static_cast<int>(g), ClassifyVariant(classifier, variants[mi], fit, dobs).index);
          if (mi == refined) run_check(check_default_rig, d, dobs, fit, static_cast<int>(g));
        }
      }
      const Rendered r =
          RenderAndMeasure(renderer, detector, MakeReportScene(ctx.model, truth, ctx.options.seed + 31 * g + i));
      const MarkerSet& measured = r.markers.markers_in_cam1;
      causes.Add(r.markers);
      const MarkerObservations obs = r.markers.Observations();
      {
        FitOptions o;
        o.method = FitMethod::kRefined;
        o.record_error_steps = false;
        cm_points_only.Add(static_cast<int>(g), ClassifyFit(classifier, fitter.Fit(measured, o), measured).index);
      }
      MarkerSet true_markers;
      for (int m = 0; m < kNumMarkers; ++m) true_markers.position_mm[m] = r.scene.truth.markers_in_cam1[m];
      ++per[g].frames;
      if (measured.Complete()) ++per[g].complete;
      std::string missing;
      for (int m = 0; m < kNumMarkers; ++m) {
        if (!measured.position_mm[m]) {
          ++per[g].missing[m];
          missing += (missing.empty() ? "" : " ") + MarkerNames()[m];
        }
      }
      cm_truth.Add(static_cast<int>(g), classifier.Classify(truth).index);
      for (size_t mi = 0; mi < num_methods; ++mi) {
        FitOptions o;
        o.method = kAllFitMethods[mi];
        o.record_error_steps = false;
        const FitResult fit = FitVariant(fitter, variants[mi], obs, o);
        const GestureMatch match = ClassifyVariant(classifier, variants[mi], fit, obs);
        const GestureMatch on_truth = classifier.Classify(fitter.Fit(true_markers, o).pose);
        cms[mi].Add(static_cast<int>(g), match.index);
        cms_all[mi].Add(static_cast<int>(g),
                        fit.status == FitStatus::kFailed ? -1 : classifier.Classify(fit.pose).index);
        cms_true_markers[mi].Add(static_cast<int>(g), on_truth.index);
        if (match.index == static_cast<int>(g)) ++per[g].correct[mi];
        if (mi == refined && match.index != static_cast<int>(g)) {
          wrong.rows.push_back({names[g], std::to_string(i), missing.empty() ? "-" : missing,
                                FitStatusName(fit.status), match.name, FormatNumber(match.distance_deg, 1),
                                on_truth.name});
        }
        if (mi == refined) run_check(check_report_rig, r, obs, fit, static_cast<int>(g));
      }
    }
  }
  HtmlTable acc;
  acc.caption = "Accuracy per method, " + std::to_string(per_gesture) + " rendered instances per gesture (angles "
                "jittered +-5 deg, wrist +-15 deg), noise-free rendering. Headline: the classifier on the fingers "
                "whose tip marker was found; beside it the same fits classified on all 14 angles, and the fit of the "
                "true markers (no rendering or detection)";
  acc.header = {"method", "accuracy (measured fingers)", "accuracy (all angles)", "accuracy on true markers",
                "default rig (elevation 0), measured fingers"};
  for (size_t mi = 0; mi < num_methods; ++mi) {
    const std::string k = "/" + FitMethodName(kAllFitMethods[mi]);
    s.metrics[Json::json_pointer(k + "/confusion")] = cms[mi].ToJson();
    s.metrics[Json::json_pointer(k + "/all_angles_confusion")] = cms_all[mi].ToJson();
    s.metrics[Json::json_pointer(k + "/true_markers_confusion")] = cms_true_markers[mi].ToJson();
    acc.rows.push_back({FitMethodName(kAllFitMethods[mi]),
                        Record(s.metrics, k + "/accuracy_percent", 100.0 * cms[mi].Accuracy(), 2) + " %",
                        Record(s.metrics, k + "/all_angles_accuracy_percent", 100.0 * cms_all[mi].Accuracy(), 2) +
                            " %",
                        Record(s.metrics, k + "/true_markers_accuracy_percent",
                               100.0 * cms_true_markers[mi].Accuracy(), 2) +
                            " %",
                        Record(s.metrics, "/default_rig" + k + "/accuracy_percent",
                               100.0 * cms_default_rig[mi].Accuracy(), 2) +
                            " %"});
    s.metrics[Json::json_pointer("/default_rig" + k + "/confusion")] = cms_default_rig[mi].ToJson();
  }
  int complete = 0;
  for (const PerGesture& p : per) complete += p.complete;
  const int total = static_cast<int>(names.size()) * per_gesture;
  acc.rows.push_back({"refined_points_only (triangulated markers only, no rays)",
                      Record(s.metrics, "/refined_points_only/accuracy_percent", 100.0 * cm_points_only.Accuracy(), 2) +
                          " %",
                      "", "", ""});
  s.metrics[Json::json_pointer("/refined_points_only/confusion")] = cm_points_only.ToJson();
  acc.rows.push_back({"(markers not triangulated: seen in one view / hidden in both / seen in both, not paired)",
                      Record(s.metrics, "/not_found_by_cause/one_view", causes.one_view, 0) + " / " +
                          Record(s.metrics, "/not_found_by_cause/both_views", causes.both_views, 0) + " / " +
                          Record(s.metrics, "/not_found_by_cause/not_paired", causes.not_paired, 0),
                      "", "",
                      Record(s.metrics, "/default_rig/not_found_by_cause/one_view", default_rig_causes.one_view, 0) +
                          " / " +
                          Record(s.metrics, "/default_rig/not_found_by_cause/both_views", default_rig_causes.both_views,
                                 0) +
                          " / " +
                          Record(s.metrics, "/default_rig/not_found_by_cause/not_paired", default_rig_causes.not_paired,
                                 0)});
  acc.rows.push_back({"(the true pose itself)", "", "",
                      Record(s.metrics, "/true_pose_accuracy_percent", 100.0 * cm_truth.Accuracy(), 2) + " %", ""});
  acc.rows.push_back({"(frames with 7/7 markers)", Record(s.metrics, "/complete_frames", complete, 0) + " / " +
                      std::to_string(total), "", "",
                      Record(s.metrics, "/default_rig/complete_frames", default_rig_complete, 0) + " / " +
                          std::to_string(total)});
  HtmlTable pg;
  pg.caption = "Per gesture: frames with all 7 markers, how often each marker was not found, and correct "
               "recognitions per method (measured fingers)";
  pg.header = {"gesture", "frames", "7/7 markers"};
  for (int m = 0; m < kNumMarkers; ++m) pg.header.push_back(MarkerNames()[m] + " missing");
  for (FitMethod m : kAllFitMethods) pg.header.push_back(FitMethodName(m) + " correct");
  for (size_t g = 0; g < names.size(); ++g) {
    const std::string k = "/per_gesture/" + names[g];
    std::vector<std::string> row = {names[g], std::to_string(per[g].frames),
                                    Record(s.metrics, k + "/complete_frames", per[g].complete, 0)};
    for (int m = 0; m < kNumMarkers; ++m) {
      row.push_back(Record(s.metrics, k + "/missing/" + MarkerNames()[m], per[g].missing[m], 0));
    }
    for (size_t mi = 0; mi < num_methods; ++mi) {
      row.push_back(Record(s.metrics, k + "/correct/" + FitMethodName(kAllFitMethods[mi]), per[g].correct[mi], 0) +
                    " / " + std::to_string(per[g].frames));
    }
    pg.rows.push_back(row);
  }
  HtmlTable sil_table;
  sil_table.caption =
      "refined_silhouette beside refined on the same rendered gesture instances (noise-free, both rigs): "
      "recognition and finger joint error (deg, mean over instances; by finger: tip found in at least one view "
      "vs in neither). The silhouette refinement starts a finger whose tip was seen in neither view from the "
      "posterior mean under a uniform prior within the joint limits, which matches e2e_accuracy's random poses "
      "but not the gestures; this table shows what that prior does on poses it was not drawn from";
  sil_table.header = {"rig",
                      "method",
                      "accuracy (measured fingers)",
                      "accuracy (all angles)",
                      "finger joints, mean (deg)",
                      "fingers with tip found (deg, count)",
                      "fingers with tip in neither view (deg, count)",
                      "E (Eq. 20), mean",
                      "ms / frame (renders)"};
  const auto mean_or_nan = [](const std::vector<double>& v) {
    return v.empty() ? std::numeric_limits<double>::quiet_NaN() : Summarize(v).mean;
  };
  const auto check_rows = [&](const std::string& rig_key, const std::string& rig_label, const SilhouetteCheck& c) {
    const auto row = [&](const std::string& name, const FingerErrors& e, const ConfusionMatrix& cm,
                         const ConfusionMatrix& cm_all, const std::string& time_cell) {
      const std::string k = "/silhouette_check/" + rig_key + "/" + name;
      s.metrics[Json::json_pointer(k + "/confusion")] = cm.ToJson();
      s.metrics[Json::json_pointer(k + "/fingers_tip_found")] = e.found.size();
      s.metrics[Json::json_pointer(k + "/fingers_tip_missing")] = e.missing.size();
      sil_table.rows.push_back(
          {rig_label, name, Record(s.metrics, k + "/accuracy_percent", 100.0 * cm.Accuracy(), 2) + " %",
           Record(s.metrics, k + "/all_angles_accuracy_percent", 100.0 * cm_all.Accuracy(), 2) + " %",
           Record(s.metrics, k + "/finger_mean_deg", mean_or_nan(e.finger_mean), 3),
           Record(s.metrics, k + "/tip_found_finger_mean_deg", mean_or_nan(e.found), 3) + " (" +
               std::to_string(e.found.size()) + ")",
           Record(s.metrics, k + "/tip_missing_finger_mean_deg", mean_or_nan(e.missing), 3) + " (" +
               std::to_string(e.missing.size()) + ")",
           Record(s.metrics, k + "/E_mean", mean_or_nan(e.E), 5), time_cell});
    };
    const double n = std::max<size_t>(1, c.silhouette.E.size());
    const std::string k = "/silhouette_check/" + rig_key + "/refined_silhouette";
    row("refined", c.refined, c.cm_refined, c.cm_refined_all, "-");
    row("refined_silhouette", c.silhouette, c.cm_silhouette, c.cm_silhouette_all,
        Record(s.metrics, k + "/ms_per_frame", 1e3 * c.seconds / n, 0) + " (" +
            Record(s.metrics, k + "/renders_per_frame", c.renders / n, 0) + ")");
  };
  check_rows("report_rig", "report's rig", check_report_rig);
  check_rows("default_rig", "default rig (elevation 0)", check_default_rig);
  s.tables.push_back(acc);
  s.tables.push_back(sil_table);
  s.tables.push_back(pg);
  s.tables.push_back(
      ConfusionTable(cms[refined], "Confusion matrix, refined method, end to end, measured fingers (rows: truth)"));
  s.tables.push_back(
      ConfusionTable(cms_true_markers[refined], "Confusion matrix, refined method, fitted on the true markers (rows: truth)"));
  if (wrong.rows.empty()) wrong.rows.push_back({"(none)", "", "", "", "", "", ""});
  s.tables.push_back(wrong);
  s.paragraphs.push_back(
      "Each instance is a gesture template with every finger angle jittered by up to +-5 deg and the wrist by up "
      "to +-15 deg, rendered by the report's rig (the default rig, which faces the palm, tilted " +
      FormatNumber(kReportRigElevationDeg, 0) + " deg towards the wrist) and detected, triangulated and fitted; the "
      "same instance is also rendered by the default rig itself (last column). A failed fit (the wrist, palm or "
      "middle marker not found) counts as 'none'. The refined method fits markers seen in one image to their camera "
      "ray and orients the wrist without the palm marker from several starts (FitWithRays); refined_points_only is "
      "the refined fit of the triangulated markers alone. A finger whose tip marker was not found (in neither view, "
      "for refined) keeps the fitter's initial pose, so the classifier compares only the fingers whose tip was "
      "measured (at least " +
      std::to_string(kMinGestureFingers) +
      "; otherwise 'none'). Nothing is relabelled or dropped: every rendered instance is counted.");
  return s;
}


ReportSection RunSpeed(const ExperimentContext& ctx, const HandFitter& fitter) {
  ReportSection s;
  s.id = "e2e_speed";
  s.title = "End to end - whole stereo frames per second (render both views, detect, triangulate, fit)";
  const int frames = ctx.options.quick ? 20 : 100;
  constexpr double kTargetFps = 60.0;
  HtmlTable t;
  t.caption = "Mean wall time per stage (ms) and frames per second, 640x480, the report's rig (the default scene "
              "seen from " + FormatNumber(kReportRigElevationDeg, 0) + " deg elevation), refined fit, " +
              std::to_string(frames) + " frames per row; target >= 60 frames/s. The accuracy and recognition "
              "sections render with 4x MSAA (the default scene)";
  t.header = {"MSAA samples", "render workers", "lighting", "marker spheres", "pose mesh", "render (both views)",
              "detect (both views)", "triangulate", "fit", "total", "frames/s", "frames with 7/7 markers",
              "target 60 frames/s"};
  struct Config {
    int msaa, workers;
    bool per_pixel_lighting;  // the per-pixel lighting baseline (RendererOptions::lighting_per_pixel)
    bool triangle_spheres;    // the icosphere-marker baseline (RendererOptions::spheres_as_triangles)
  };
  for (const Config& config : {Config{0, 1, false, false}, Config{0, 2, false, false}, Config{4, 1, false, false},
                               Config{4, 2, false, false}, Config{4, 2, false, true}, Config{4, 2, true, true}}) {
    const int msaa = config.msaa;
    const int workers = config.workers;
    ctx.log.Line("e2e speed: msaa " + std::to_string(msaa) + ", " + std::to_string(workers) + " render worker(s)" +
                 (config.per_pixel_lighting ? ", lit per pixel" : "") +
                 (config.triangle_spheres ? ", icosphere markers" : ""));
    PipelineOptions po;
    po.render_workers = workers;
    po.renderer.lighting_per_pixel = config.per_pixel_lighting;
    po.renderer.spheres_as_triangles = config.triangle_spheres;
    StereoPipeline pipeline(po);
    FitOptions o;
    o.method = FitMethod::kRefined;
    o.record_error_steps = false;
    StageTimes sum;
    int complete = 0;
    const auto run_frame = [&](int i, bool record) {
      Rng rng = RngForItem(ctx.options.seed ^ 0x5eed, static_cast<uint64_t>(i));
      SceneSpec spec = MakeReportScene(ctx.model, SampleTestPose(ctx.model, rng, DegToRad(15)), i);
      spec.msaa_samples = msaa;
      const StereoFrame f = pipeline.Run(spec, fitter, o);
      if (!record) return;
      if (f.markers.markers_in_cam1.Complete()) ++complete;
      sum += f.times;
    };
    for (int i = 0; i < 3; ++i) run_frame(i, false);  // warm-up (mesh cache, GL buffers)
    for (int i = 0; i < frames; ++i) run_frame(i, true);
    const std::string k = "/msaa" + std::to_string(msaa) + (workers == 1 ? "/one_worker" : "/two_workers") +
                          (config.per_pixel_lighting ? "_lit_per_pixel" : "") +
                          (config.triangle_spheres ? "_icosphere_markers" : "");
    const double n = frames;
    const double fps = n / sum.total_s;
    s.metrics[Json::json_pointer(k + "/target_met")] = fps >= kTargetFps;
    t.rows.push_back({std::to_string(msaa), std::to_string(workers),
                      config.per_pixel_lighting ? "per pixel (before)" : "per vertex",
                      config.triangle_spheres ? "icospheres (before)" : "exact",
                      Record(s.metrics, k + "/pose_ms", 1e3 * sum.pose_s / n, 2),
                      Record(s.metrics, k + "/render_ms", 1e3 * sum.render_s / n, 2),
                      Record(s.metrics, k + "/detect_ms", 1e3 * sum.detect_s / n, 2),
                      Record(s.metrics, k + "/triangulate_ms", 1e3 * sum.triangulate_s / n, 3),
                      Record(s.metrics, k + "/fit_ms", 1e3 * sum.fit_s / n, 3),
                      Record(s.metrics, k + "/total_ms", 1e3 * sum.total_s / n, 2),
                      Record(s.metrics, k + "/frames_per_s", fps, 1),
                      Record(s.metrics, k + "/complete_fraction", complete / n, 2),
                      fps >= kTargetFps ? "met" : "missed"});
    t.row_classes.push_back(fps >= kTargetFps ? "met" : "missed");
  }
  s.tables.push_back(t);
  s.paragraphs.push_back(
      "Sequential frames on this machine (see the header; the machine is shared, so these are measured under "
      "whatever load it had), measured while nothing else of the report runs. With two workers the right view is "
      "rendered and detected on a second thread with its own OSMesa context; both contexts share llvmpipe's "
      "rasteriser threads, which already use both cores, so the two renders overlap only partly. MSAA 0 renders without multisampling (what a "
      "real-time user would pick); MSAA 4 is the default scene that the accuracy sections use. The lighting is "
      "evaluated per vertex and the marker spheres are ray-cast exactly (docs/renderer.md); the last two rows draw "
      "the markers as 1280-triangle icospheres, the last one also lit per pixel: baselines measured in the same "
      "run. "
      "bench/reports/e2e_bench.cc measures the same pipeline with Google Benchmark.");
  return s;
}


// How a frame saw each fingertip: triangulated (both views), one view only (a ray), or neither.
enum class TipView { kPoint, kRay, kHidden };
std::array<TipView, kNumFingers> TipViews(const MarkerObservations& o) {
  std::array<TipView, kNumFingers> out{};
  for (Finger f : kAllFingers) {
    const int m = kThumbTip + FingerIndex(f);
    out[FingerIndex(f)] = o.points.position_mm[m] ? TipView::kPoint : o.rays[m] ? TipView::kRay : TipView::kHidden;
  }
  return out;
}

// One row of the e2e_tracking table: a method's errors over the frames every method fitted.
struct E2eTrackingRun {
  std::string name;
  std::vector<double> finger_mean, wrist;
  std::array<std::vector<double>, 3> finger_by_view;  // TipView order
  int rejected = 0;
  void Add(const SceneTruth& truth, const FitResult& fit, const MarkerSet& measured,
           const std::array<TipView, kNumFingers>& views) {
    const FrameErrors e = Score(truth, fit, measured);
    finger_mean.push_back(e.pose.finger_mean_deg);
    wrist.push_back(e.pose.wrist_geodesic_deg);
    const std::array<double, kNumFingers> pf = PerFingerErrorDeg(truth.pose, fit.pose);
    for (int k = 0; k < kNumFingers; ++k) finger_by_view[static_cast<int>(views[k])].push_back(pf[k]);
    rejected += fit.pose_prior_rejected ? 1 : 0;
  }
};

// The e2e_tracking methods, in the order of the fits of each frame: refined per frame, the report's
// trackers, their smoothed rows (ReportSmoothers), then with the one-view rays: refined per frame
// (FitWithRays, as e2e_accuracy), the random walk on the observations, and it smoothed.
struct E2eTrackingMethods {
  std::vector<TrackerVariant> trackers;
  TrackerVariant ray_tracker;
  RayFitOptions ray_fit;
  std::vector<std::string> Names() const {
    std::vector<std::string> names = {"refined"};
    for (const TrackerVariant& t : trackers) names.push_back(t.name);
    for (const SmoothedVariant& v : ReportSmoothers()) names.push_back(v.name);
    for (const char* n : {"refined_rays", "tracked_rays", "tracked_rays_smoothed"}) names.push_back(n);
    return names;
  }
};

E2eTrackingMethods MakeE2eTrackingMethods(double stated_noise_mm) {
  E2eTrackingMethods m;
  m.trackers = ReportTrackers(stated_noise_mm);
  m.ray_tracker = {"tracked_rays", m.trackers[0].options};
  m.ray_tracker.options.hidden_finger = HiddenFingerDefault::kNeighbourMean;  // as refined_rays on a restart
  m.ray_fit.fit = m.trackers[0].options.fit;
  m.ray_fit.hidden_finger = HiddenFingerDefault::kNeighbourMean;
  return m;
}

// One rendered sequence: per frame, its truth, its observations and every method's fit (Names' order).
struct RenderedSequence {
  std::vector<SceneTruth> truth;
  std::vector<MarkerObservations> observations;
  std::vector<std::vector<FitResult>> fits;
};

RenderedSequence TrackRenderedSequence(const HandFitter& fitter, Renderer& renderer, const MarkerDetector& detector,
                                       const E2eTrackingMethods& methods, const std::vector<HandPose>& poses,
                                       uint64_t scene_seed) {
  std::vector<HandTracker> running;
  running.reserve(methods.trackers.size());
  for (const TrackerVariant& v : methods.trackers) running.emplace_back(fitter, v.options);
  HandTracker ray_tracker(fitter, methods.ray_tracker.options);
  std::vector<TrackedRun> tracked(methods.trackers.size());
  TrackedRun ray_run;
  RenderedSequence out;
  for (const HandPose& pose : poses) {
    const Rendered r = RenderAndMeasure(renderer, detector, MakeReportScene(fitter.model(), pose, scene_seed));
    out.truth.push_back(r.scene.truth);
    out.observations.push_back(r.markers.Observations());
    const MarkerObservations& obs = out.observations.back();
    std::vector<FitResult>& fits = out.fits.emplace_back();
    fits.push_back(fitter.Fit(obs.points, methods.trackers[0].options.fit));
    for (size_t k = 0; k < running.size(); ++k) {
      TrackedFrame frame;
      fits.push_back(running[k].Track(obs.points, &frame));
      tracked[k].Add(fits.back(), frame, fits.back().time.total_us);
    }
    TrackedFrame frame;
    fits.push_back(FitWithRays(fitter, obs, methods.ray_fit));
    fits.push_back(ray_tracker.Track(obs, &frame));
    ray_run.Add(fits.back(), frame, fits.back().time.total_us);
  }
  // The smoothed rows: a tracker's fit of frame f with its smoothed pose (a failed fit as it is).
  const auto smoothed = [&](size_t f, size_t fit_index, const std::vector<HandPose>& smoothed_poses) {
    const FitResult& fit = out.fits[f][fit_index];
    if (fit.status == FitStatus::kFailed) return fit;
    return WithSmoothedPose(fitter.model(), fit, smoothed_poses[f], out.observations[f].points);
  };
  // ReportSmoothers' rows go after the trackers' (before refined_rays), the ray tracker's last.
  const size_t first_ray_row = 1 + methods.trackers.size();
  std::vector<std::vector<FitResult>> smoothed_rows(poses.size());
  for (const SmoothedVariant& v : ReportSmoothers()) {
    const std::vector<HandPose> p = Smooth(fitter.model(), tracked[v.tracker], v.lag);
    for (size_t f = 0; f < poses.size(); ++f) smoothed_rows[f].push_back(smoothed(f, 1 + v.tracker, p));
  }
  const std::vector<HandPose> ray_smoothed = Smooth(fitter.model(), ray_run, kWholeSequence);
  for (size_t f = 0; f < poses.size(); ++f) {
    std::vector<FitResult>& fits = out.fits[f];
    fits.push_back(smoothed(f, fits.size() - 1, ray_smoothed));
    fits.insert(fits.begin() + static_cast<long>(first_ray_row), smoothed_rows[f].begin(), smoothed_rows[f].end());
  }
  return out;
}

// Tracking end to end (beyond the paper): motion sequences rendered frame by frame from the report's
// rig, detected and triangulated; refined per frame against the trackers (fitter/tracker.h) on the
// same triangulated markers, and with the one-view rays. A fingertip hidden in both views leaves its
// finger at the initial pose in a per-frame fit; the tracker carries it from the frames where it was seen.
ReportSection RunE2eTracking(const ExperimentContext& ctx, const HandFitter& fitter, Renderer& renderer,
                             const MarkerDetector& detector) {
  ReportSection s;
  s.id = "e2e_tracking";
  s.title = "End to end - tracking over rendered frames (beyond the paper)";
  const int sequences = ctx.options.quick ? 2 : 10;
  MotionSequenceSpec spec;
  spec.frames = ctx.options.quick ? 12 : 40;
  spec.max_wrist_rotation_rad = DegToRad(15);  // as e2e_accuracy
  spec.max_translation_mm = 30;
  // Rendering is noise-free, so the stated marker noise is the triangulation's: 0.14 mm mean 3-D
  // error in e2e_accuracy, a per-axis sigma of about 0.09 mm, stated as 0.15. (The first run stated
  // 0.5 mm, "rounded up": the prior then outweighed the markers and the wrist error rose from 0.17
  // to 0.26 deg; docs/fitter.md, "Tracking".)
  constexpr double kStatedNoiseMm = 0.15;
  const E2eTrackingMethods methods = MakeE2eTrackingMethods(kStatedNoiseMm);
  std::vector<E2eTrackingRun> runs;
  for (const std::string& name : methods.Names()) runs.push_back({name, {}, {}, {}, 0});
  int frames = 0, frames_with_hidden_tip = 0, failed = 0;
  std::array<int, 3> tips_by_view{};
  for (int q = 0; q < sequences; ++q) {
    ctx.log.Line("e2e tracking: sequence " + std::to_string(q + 1) + " / " + std::to_string(sequences));
    Rng rng = RngForItem(ctx.options.seed ^ 0xe2e7, static_cast<uint64_t>(q));
    const std::vector<HandPose> truth = SampleMotionSequence(ctx.model, spec, rng);
    const RenderedSequence seq =
        TrackRenderedSequence(fitter, renderer, detector, methods, truth, ctx.options.seed + q);
    for (size_t f = 0; f < truth.size(); ++f) {
      ++frames;
      const auto failed_fit = [](const FitResult& fit) { return fit.status == FitStatus::kFailed; };
      if (std::any_of(seq.fits[f].begin(), seq.fits[f].end(), failed_fit)) {
        ++failed;
        continue;
      }
      const std::array<TipView, kNumFingers> views = TipViews(seq.observations[f]);
      for (TipView v : views) ++tips_by_view[static_cast<int>(v)];
      if (std::count(views.begin(), views.end(), TipView::kPoint) < kNumFingers) ++frames_with_hidden_tip;
      for (size_t i = 0; i < runs.size(); ++i) {
        runs[i].Add(seq.truth[f], seq.fits[f][i], seq.observations[f].points, views);
      }
    }
  }
  HtmlTable t;
  t.caption = "Noise-free rendering, report's rig, " + std::to_string(sequences) + " sequences of " +
              std::to_string(spec.frames) + " frames: mean / p95 / max (deg) over the frames every fit produced; "
              "target for a single frame (e2e_accuracy): mean finger joint error <= 0.5 deg";
  t.header = {"method", "finger mean error", "wrist rotation error", "finger, tip triangulated",
              "finger, tip in one view", "finger, tip in neither view", "prior rejected"};
  const auto summary = [&](const std::string& key, const std::vector<double>& v) {
    return v.empty() ? std::string("n/a") : RecordSummary(s.metrics, key, v, 3);
  };
  for (const E2eTrackingRun& run : runs) {
    const std::string k = "/" + run.name;
    const bool per_frame = run.name == "refined" || run.name == "refined_rays";
    t.rows.push_back({run.name, RecordSummary(s.metrics, k + "/finger_mean_deg", run.finger_mean, 3),
                      RecordSummary(s.metrics, k + "/wrist_deg", run.wrist, 3),
                      summary(k + "/tip_seen_finger_deg", run.finger_by_view[0]),
                      summary(k + "/tip_one_view_finger_deg", run.finger_by_view[1]),
                      summary(k + "/tip_hidden_finger_deg", run.finger_by_view[2]),
                      per_frame ? "-" : Record(s.metrics, k + "/prior_rejected", run.rejected, 0)});
  }
  s.tables.push_back(t);
  s.metrics["sequences"] = sequences;
  s.metrics["frames"] = frames;
  s.metrics["frames_failed"] = failed;
  s.metrics["frames_with_a_tip_not_triangulated"] = frames_with_hidden_tip;
  s.metrics["fingers_tip_one_view"] = tips_by_view[1];
  s.metrics["fingers_tip_hidden"] = tips_by_view[2];
  s.metrics["stated_marker_noise_mm"] = kStatedNoiseMm;
  s.paragraphs.push_back(
      "Sequences as in the tracking section (SampleMotionSequence, a key every " + std::to_string(spec.frames_per_key) +
      " frames) with the wrist within +-15 deg and +-30 mm, rendered from the report's rig (noise-free, 4x MSAA), "
      "detected and triangulated; " + std::to_string(frames_with_hidden_tip) + " of " + std::to_string(frames) +
      " frames have a fingertip that was not triangulated (" + std::to_string(tips_by_view[1]) +
      " fingers with their tip in one view, " + std::to_string(tips_by_view[2]) + " in neither), " +
      std::to_string(failed) + " frames gave no fit. refined fits each frame's triangulated markers alone; the "
      "trackers fit them under the previous frames' estimate (random walk, constant velocity, or the wrist with a "
      "constant velocity and the fingers on the random walk; TrackerOptions' defaults) with the marker noise "
      "stated as " + FormatNumber(kStatedNoiseMm, 2) +
      " mm, about the triangulation's error (e2e_accuracy). A tip hidden from the start of its sequence gives the "
      "tracker nothing to carry; one hidden after being seen keeps its tracked angles, which lag the motion by "
      "more each frame. The smoothed rows (as in the tracking section: 5 frames of lag, or the whole sequence) "
      "also carry a finger back from the frames after its tip reappears. The *_rays rows add the camera ray of "
      "each marker seen in one view only (fitter/ray_refine.h): refined_rays per frame as in e2e_accuracy (a "
      "finger with neither takes its neighbours' mean flexion), tracked_rays the random walk on those "
      "observations (a ray informs the two directions across it), and it smoothed over the whole sequence.");
  return s;
}

}  // namespace handfit
