// End to end, accuracy: random poses rendered under four conditions, detected, triangulated and
// fitted by every variant; the error of each stage and the fit's error split between the fitter,
// the markers vision missed and vision's position error.

#include <algorithm>
#include <cmath>
#include <limits>
#include <optional>

#include "core/stopwatch.h"
#include "core/units.h"
#include "reports/e2e_common.h"
#include "reports/experiments.h"
#include "reports/gnuplot.h"
#include "reports/stats.h"

namespace handfit {
namespace {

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
std::vector<Condition> Conditions() {
  return {{"noise_free", "noise-free rendering, default rig", 0.0, true},
          {"image_noise_5", "Gaussian image noise sigma = 5 (8-bit), default rig", 5.0, true},
          {"report_rig_noise_free",
           "noise-free rendering, report's rig (" + FormatNumber(kReportRigElevationDeg, 0) + " deg elevation)", 0.0,
           false, 4, true},
          {"report_rig_noise_free_msaa0",
           "noise-free rendering, report's rig, MSAA 0 (no multisampling: the real-time setting)", 0.0, false, 0}};
}

// Everything one condition measures, per variant (E2eVariants(true) order).
struct ConditionRun {
  std::vector<double> det_px, tri_mm;
  int complete = 0, not_found = 0;
  MissingByCause causes;
  std::vector<std::vector<E2eFrameErrors>> per_method, on_truth;
  std::vector<std::vector<double>> masked_fm, complete_fm, found_finger, missing_finger;
  std::vector<double> sil_seconds, sil_renders;
  explicit ConditionRun(size_t nv)
      : per_method(nv), on_truth(nv), masked_fm(nv), complete_fm(nv), found_finger(nv), missing_finger(nv),
        sil_seconds(nv, 0.0), sil_renders(nv, 0.0) {}
};

// The detection and triangulation errors of one frame (and the noise-free triangulation series).
void MeasureStages(const Rendered& r, const Condition& c, ConditionRun* run, DataBlock* tri_block) {
  run->causes.Add(r.markers);
  const SceneTruth& truth = r.scene.truth;
  const MarkerSet& measured = r.markers.markers_in_cam1;
  for (int m = 0; m < kNumMarkers; ++m) {
    const MarkerDiagnostics& d = r.markers.diagnostics[m];
    if (d.left_px && truth.left.marker_visible[m]) run->det_px.push_back((*d.left_px - truth.left.marker_px[m]).norm());
    if (d.right_px && truth.right.marker_visible[m]) {
      run->det_px.push_back((*d.right_px - truth.right.marker_px[m]).norm());
    }
    if (measured.position_mm[m]) {
      const double e = (*measured.position_mm[m] - truth.markers_in_cam1[m]).norm();
      run->tri_mm.push_back(e);
      if (c.key == "noise_free") tri_block->rows.push_back({static_cast<double>(m), e});
    } else {
      ++run->not_found;
    }
  }
  if (measured.Complete()) ++run->complete;
}

// The fits of one frame by every variant: on the measured markers, and (not the silhouette
// variant: its cost) on the true markers with and without the ones vision did not find.
void FitFrame(const HandFitter& fitter, const SilhouetteRefiner& refiner, const std::vector<E2eVariant>& variants,
              const Rendered& r, const Condition& c, ConditionRun* run) {
  const SceneTruth& truth = r.scene.truth;
  const MarkerSet& measured = r.markers.markers_in_cam1;
  MarkerObservations true_markers;
  for (int m = 0; m < kNumMarkers; ++m) true_markers.points.position_mm[m] = truth.markers_in_cam1[m];
  const MarkerObservations obs = r.markers.Observations();
  const MarkerObservations true_masked = TrueObservations(obs, truth.markers_in_cam1);
  const MarkerObservations true_masked_points{true_masked.points, {}};
  std::vector<SilhouetteView> views;
  for (size_t mi = 0; mi < variants.size(); ++mi) {
    const E2eVariant& v = variants[mi];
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
        run->sil_renders[mi] += sf.evaluations;
      }
      run->sil_seconds[mi] += t0.ElapsedS();
    } else {
      run->on_truth[mi].push_back(Score(truth, FitVariant(fitter, v, true_markers, o), true_markers.points));
      run->masked_fm[mi].push_back(
          Score(truth, FitVariant(fitter, v, v.rays ? true_masked : true_masked_points, o), true_masked.points)
              .pose.finger_mean_deg);
    }
    run->per_method[mi].push_back(Score(truth, fit, measured));
    if (measured.Complete()) run->complete_fm[mi].push_back(run->per_method[mi].back().pose.finger_mean_deg);
    const std::array<double, kNumFingers> pf = PerFingerErrorDeg(truth.pose, fit.pose);
    for (int f = 0; f < kNumFingers; ++f) (found[f] ? run->found_finger : run->missing_finger)[mi].push_back(pf[f]);
  }
}

// One variant's numbers of a condition at <condition>/<variant>/.
void RecordVariant(const ConditionRun& run, size_t mi, const E2eVariant& v, int frames, const std::string& mk,
                   Json& m) {
  std::vector<double> E, fm, wg, tfm;
  for (const E2eFrameErrors& e : run.per_method[mi]) {
    E.push_back(e.E);
    fm.push_back(e.pose.finger_mean_deg);
    wg.push_back(e.pose.wrist_geodesic_deg);
  }
  RecordSummary(m, mk + "/E", E);
  RecordSummary(m, mk + "/finger_mean_deg", fm);
  RecordSummary(m, mk + "/wrist_geodesic_deg", wg);
  const std::string ak = mk + "/attribution";
  if (v.silhouette) {
    // End to end only: the attribution's true-marker fits are not refined by the silhouette.
    Record(m, mk + "/ms_per_frame", 1e3 * run.sil_seconds[mi] / frames, 0);
    Record(m, mk + "/renders_per_frame", run.sil_renders[mi] / frames, 0);
  } else {
    for (const E2eFrameErrors& e : run.on_truth[mi]) tfm.push_back(e.pose.finger_mean_deg);
    const double end_to_end = Summarize(fm).mean, fitter_only = Summarize(tfm).mean;
    const double masked = Summarize(run.masked_fm[mi]).mean;
    RecordSummary(m, mk + "/truth_markers_finger_mean_deg", tfm);
    Record(m, mk + "/vision_share_finger_mean_deg", end_to_end - fitter_only, 3);
    Record(m, ak + "/true_markers_missing_removed_deg", masked, 3);
    Record(m, ak + "/fitter_deg", fitter_only, 3);
    Record(m, ak + "/missing_markers_deg", masked - fitter_only, 3);
    Record(m, ak + "/position_error_deg", end_to_end - masked, 3);
  }
  Record(m, ak + "/complete_frames_finger_mean_deg", MeanOrNan(run.complete_fm[mi]), 3);
  Record(m, ak + "/tip_found_finger_mean_deg", MeanOrNan(run.found_finger[mi]), 3);
  Record(m, ak + "/tip_missing_finger_mean_deg", MeanOrNan(run.missing_finger[mi]), 3);
}

void RecordCondition(const ConditionRun& run, const Condition& c, const std::vector<E2eVariant>& variants, int frames,
                     Json& m) {
  const std::string base = "/" + c.key;
  m[Json::json_pointer(base + "/frames")] = frames;
  Record(m, base + "/complete_frames", run.complete, 0);
  Record(m, base + "/markers_not_found", run.not_found, 0);
  Record(m, base + "/not_found_by_cause/one_view", run.causes.one_view, 0);
  Record(m, base + "/not_found_by_cause/both_views", run.causes.both_views, 0);
  Record(m, base + "/not_found_by_cause/not_paired", run.causes.not_paired, 0);
  RecordSummary(m, base + "/detection_px", run.det_px);
  RecordSummary(m, base + "/triangulation_mm", run.tri_mm);
  for (size_t mi = 0; mi < variants.size(); ++mi) {
    if (variants[mi].silhouette && !c.silhouette) continue;
    RecordVariant(run, mi, variants[mi], frames, base + "/" + variants[mi].name, m);
  }
}

// The frames the page shows (report's rig, noise-free: what the targets read): the first and the
// one whose refined fit is worst (largest mean finger joint error; a failed fit is worst of all).
constexpr const char* kShownCondition = "report_rig_noise_free";
struct ShownFrame {
  FrameView view;
  FitResult fit;
  int frame = 0;
  double finger_mean_deg = 0;
};
struct ShownFrames {
  std::optional<ShownFrame> first, worst;
};

void KeepShownFrame(const HandFitter& fitter, const std::vector<E2eVariant>& variants, const Rendered& r, int frame,
                    const ConditionRun& run, ShownFrames* shown) {
  const auto refined =
      std::find_if(variants.begin(), variants.end(), [](const E2eVariant& v) { return v.name == "refined"; });
  const size_t mi = static_cast<size_t>(refined - variants.begin());
  FitOptions o;
  o.record_error_steps = false;
  const FitResult fit = FitVariant(fitter, *refined, r.markers.Observations(), o);  // as FitFrame fitted it
  const double error_deg = fit.status == FitStatus::kFailed ? INFINITY : run.per_method[mi].back().pose.finger_mean_deg;
  const bool worst = !shown->worst || error_deg > shown->worst->finger_mean_deg;
  if (frame != 0 && !worst) return;
  const ShownFrame s{ViewOf(r), fit, frame, error_deg};
  if (frame == 0) shown->first = s;
  if (worst) shown->worst = s;
}

std::string ShownLabel(const ShownFrame& s) {
  return "pose " + std::to_string(s.frame + 1) + ": " +
         (s.fit.status == FitStatus::kFailed ? std::string("the refined fit failed")
                                             : "refined, finger error " + FormatNumber(s.finger_mean_deg, 2) + " deg");
}

void AddShownFrames(const ShownFrames& shown, ExperimentData* d) {
  if (!shown.first || !shown.worst) return;
  const std::string what =
      ": the refined fit (in colour) over the true skeleton (thin, white) on the left image of the report's rig, "
      "noise-free; crosses: detected marker centroids";
  d->overlays.push_back(FitOverlay(shown.first->view, shown.first->fit, "e2e_accuracy/first.png",
                                   "The first random pose" + what, ShownLabel(*shown.first)));
  if (shown.worst->frame != shown.first->frame) {
    d->overlays.push_back(FitOverlay(shown.worst->view, shown.worst->fit, "e2e_accuracy/worst.png",
                                     "The pose whose refined fit is worst" + what, ShownLabel(*shown.worst)));
  }
  d->models.push_back(FitCase(shown.worst->view, shown.worst->fit, "e2e_accuracy_worst",
                              "The worst random pose end to end (report's rig, noise-free), " +
                                  ShownLabel(*shown.worst) +
                                  ". Green: the true skeleton; orange: the fit; spheres in the marker colours: the "
                                  "triangulated markers. Camera-1 frame, seen first from camera 1."));
}

}  // namespace

ExperimentData ComputeE2eAccuracy(const ExperimentInputs& in) {
  const ExperimentContext& ctx = in.ctx;
  Renderer& renderer = in.RendererOrThrow();
  ExperimentData d;
  const int frames = ctx.options.E2eFrames();
  const std::vector<E2eVariant> variants = E2eVariants(true);
  DataBlock tri_block{"triangulation error per marker, noise-free", {"marker", "error_mm"}, {}};
  // The silhouette refinement renders label masks with its own renderer (its crop size differs
  // from the scenes': one context each keeps both sets of buffers).
  Renderer silhouette_renderer;
  const SilhouetteRefiner refiner(in.fitter.model(), silhouette_renderer);
  ShownFrames shown;
  for (const Condition& c : Conditions()) {
    ctx.log.Line("e2e accuracy: " + c.label + ", " + std::to_string(frames) + " frames");
    ConditionRun run(variants.size());
    for (int i = 0; i < frames; ++i) {
      if (i > 0 && i % 30 == 0) ctx.log.Line("e2e accuracy: " + std::to_string(i) + " / " + std::to_string(frames));
      Rng rng = RngForItem(ctx.options.seed ^ 0xe2e, static_cast<uint64_t>(i));
      SceneSpec spec =
          MakeReportScene(ctx.model, SampleTestPose(ctx.model, rng, DegToRad(15)), ctx.options.seed + i, c.default_rig);
      spec.image_noise_sigma = c.image_noise;
      spec.msaa_samples = c.msaa_samples;
      const Rendered r = RenderAndMeasure(renderer, *in.detector, spec);
      MeasureStages(r, c, &run, &tri_block);
      FitFrame(in.fitter, refiner, variants, r, c, &run);
      if (c.key == kShownCondition) KeepShownFrame(in.fitter, variants, r, i, run, &shown);
    }
    RecordCondition(run, c, variants, frames, d.metrics);
  }
  d.series.push_back({"e2e_triangulation.dat", {tri_block}});
  AddShownFrames(shown, &d);
  return d;
}

namespace {

HtmlTable StageTable(const Json& m, int frames) {
  HtmlTable stage;
  stage.caption = "Error per stage, mean / p95 / max over " + std::to_string(frames) +
                  " random poses per condition (4x MSAA unless the condition says MSAA 0); markers not "
                  "triangulated by cause: detected in one image only (the refined fit uses its camera ray), "
                  "detected in neither, detected in both but not paired";
  stage.header = {"condition",
                  "frames with 7/7 markers",
                  "markers not found (of 7 x frames)",
                  "not found: seen in one view",
                  "not found: hidden in both views",
                  "not found: seen in both, not paired",
                  "detection error (px, vs projected sphere centre)",
                  "triangulation error (mm)"};
  for (const Condition& c : Conditions()) {
    const std::string base = "/" + c.key;
    stage.rows.push_back(
        {c.label, Cell(m, base + "/complete_frames", 0) + " / " + std::to_string(frames),
         Cell(m, base + "/markers_not_found", 0) + " / " + std::to_string(kNumMarkers * frames),
         Cell(m, base + "/not_found_by_cause/one_view", 0), Cell(m, base + "/not_found_by_cause/both_views", 0),
         Cell(m, base + "/not_found_by_cause/not_paired", 0), MeanP95MaxCell(m, base + "/detection_px", 3),
         MeanP95MaxCell(m, base + "/triangulation_mm", 3)});
  }
  return stage;
}

// The fit table's and the attribution table's rows of one variant under one condition.
void AddVariantRows(const Json& m, const Condition& c, const E2eVariant& v, HtmlTable* fit, HtmlTable* attribution) {
  const std::string mk = "/" + c.key + "/" + v.name;
  const std::string ak = mk + "/attribution";
  const bool sil = v.silhouette;
  fit->rows.push_back({c.label, v.name, MeanP95MaxCell(m, mk + "/E", 5), MeanP95MaxCell(m, mk + "/finger_mean_deg", 3),
                       MeanP95MaxCell(m, mk + "/wrist_geodesic_deg", 3),
                       sil ? "-" : MeanP95MaxCell(m, mk + "/truth_markers_finger_mean_deg", 3),
                       sil ? "-" : Cell(m, mk + "/vision_share_finger_mean_deg", 3)});
  const std::string name = sil ? v.name + " (" + Cell(m, mk + "/ms_per_frame", 0) + " ms, " +
                                     Cell(m, mk + "/renders_per_frame", 0) + " renders of both views per frame)"
                               : v.name;
  const auto share = [&](const std::string& k) { return sil ? std::string("-") : Cell(m, ak + "/" + k, 3); };
  attribution->rows.push_back(
      {c.label, name, share("fitter_deg"), share("true_markers_missing_removed_deg"),
       Cell(m, mk + "/finger_mean_deg/mean", 3), share("fitter_deg"), share("missing_markers_deg"),
       share("position_error_deg"), Cell(m, ak + "/complete_frames_finger_mean_deg", 3),
       Cell(m, ak + "/tip_found_finger_mean_deg", 3), Cell(m, ak + "/tip_missing_finger_mean_deg", 3)});
}

std::vector<HtmlTable> FitTables(const Json& m) {
  HtmlTable fit;
  fit.caption = "Fit error end to end vs on the true markers (the fitter's own share), mean / p95 / max";
  fit.header = {"condition",
                "method",
                "E (Eq. 20)",
                "finger joints, mean (deg)",
                "wrist geodesic (deg)",
                "on true markers: finger joints, mean (deg)",
                "vision's share of the finger error (deg, mean)"};
  HtmlTable attribution;
  attribution.caption =
      "Where the mean finger joint error comes from (deg, mean over frames and all 21 finger angles): the fit of "
      "the true markers (the fitter's own error); the true markers with the markers vision did not find removed "
      "(+ occlusion: those fingers keep the initial pose); the measured markers (+ detection and triangulation "
      "error). Then the measured fit split by finger: fingers whose tip was found vs not found";
  attribution.header = {"condition",
                        "method",
                        "fitter (true markers)",
                        "+ missing markers (true positions)",
                        "+ position error = end to end",
                        "share: fitter",
                        "share: missing markers",
                        "share: detection + triangulation",
                        "end to end, frames with 7/7 markers",
                        "end to end, fingers with tip found",
                        "end to end, fingers with tip missing"};
  for (const Condition& c : Conditions()) {
    for (const E2eVariant& v : E2eVariants(true)) {
      if (v.silhouette && !c.silhouette) continue;
      AddVariantRows(m, c, v, &fit, &attribution);
    }
  }
  return {fit, attribution};
}

const char* const kTriangulationScript =
    "set title 'Triangulation error per marker, end to end, noise-free rendering'\n"
    "set xlabel 'marker'\nset ylabel 'error (mm)'\nset xtics ('wrist' 0, 'palm' 1, 'thumb' 2, 'index' 3, 'middle' 4, "
    "'ring' 5, 'little' 6)\nset xrange [-0.5:6.5]\nset yrange [0:*]\nunset key\n"
    "plot 'data/e2e_triangulation.dat' using ($1 + 0.3 * (rand(0) - 0.5)):2 with points pt 7 ps 0.4 lc rgb '#1f77b4'\n";

}  // namespace

ReportSection PresentE2eAccuracy(const ExperimentInputs& in, const ExperimentData& d) {
  ReportSection s;
  s.title = "End to end - accuracy and the error attributed to each stage (detection px, triangulation mm, fit deg)";
  WriteSeries(in.ctx, d);
  s.figures.push_back(
      {RenderGnuplotFigure(in.ctx.Dir(), {"e2e_triangulation", kTriangulationScript, 900, 480}),
       "Triangulation error of each marker (camera-1 frame) against the true sphere centre; points spread "
       "sideways by up to 0.15 so they do not hide each other",
       kNothingClipped});
  PresentViews(in.ctx, d, &s);
  s.tables.push_back(StageTable(d.metrics, d.metrics.at("noise_free").at("frames").get<int>()));
  for (HtmlTable& t : FitTables(d.metrics)) s.tables.push_back(std::move(t));
  s.paragraphs.push_back(
      "Random poses (finger parameters uniform within limits, wrist rotated up to +-15 deg per axis) rendered by the "
      "default rig (the first two conditions) and by the report's rig (the default rig tilted " +
      FormatNumber(kReportRigElevationDeg, 0) +
      " deg towards the wrist, which the targets use) with 4x MSAA. "
      "Detection error: the detected centroid against the projection of the true sphere "
      "centre, for markers visible in that view. Triangulation error: the 3-D marker against the true centre. Fit "
      "error: the fitted pose against the true pose. Three fits of every frame split the finger error: on the true "
      "markers (the fitter's own error), on the true markers without the ones vision did not find (what occlusion "
      "costs: a finger without its tip keeps the fitter's initial pose), and on the measured markers (adds the "
      "detection + triangulation error of the markers that were found). The refined method end to end also fits "
      "every marker detected in one image only to its camera ray (fitter/ray_refine.h, FitWithRays: the residual is "
      "the marker site's distance to the ray; without the palm or middle marker the wrist is fitted from several "
      "starts); its 'true markers minus missing' fit uses the rays through the true centres. refined_points_only "
      "is the refined fit of the triangulated markers alone (without the rays). A finger whose tip was seen in "
      "neither view takes the mean flexion and PIP of the measured fingers II-V (abduction 0; hand synergy) in "
      "refined; refined_hidden_initial_pose leaves it at the fitter's initial pose (30/45 deg) and "
      "refined_hidden_mid_range at the middle of its ranges (diagnostics).");
  return s;
}

}  // namespace handfit
