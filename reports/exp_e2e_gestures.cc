// End to end, gesture recognition: jittered gesture instances rendered by the report's rig and the
// default rig, detected, triangulated, fitted by every method and classified; refined_silhouette
// beside refined as an honesty check.

#include <algorithm>
#include <limits>

#include "core/stopwatch.h"
#include "core/units.h"
#include "hand/pose_io.h"
#include "reports/e2e_common.h"
#include "reports/experiments.h"
#include "reports/stats.h"

namespace handfit {
namespace {

constexpr size_t kRefined = 2;  // index of refined in kAllFitMethods

// refined_silhouette beside refined (docs/silhouette.md), on both rigs: an honesty check. Its start
// for a finger whose tip was seen in neither view is the posterior mean under a uniform prior
// within the joint limits, which is how e2e_accuracy draws its truth poses; the gestures are not
// uniform draws (fist, point, ...). Nothing here is tuned on gestures.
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

struct PerGesture {
  int frames = 0, complete = 0;
  std::array<int, kNumMarkers> missing{};
  std::vector<int> correct;  // per method
};

// Everything the section counts. Per method: the classifier on the measured fingers (the
// headline), on all 14 angles whatever was measured, and on the fit of the true markers (no
// vision: the fitter's and the classifier's share); and the true pose itself (the classifier's
// share alone).
struct GestureRun {
  std::vector<ConfusionMatrix> cms, cms_all, cms_true_markers, cms_default_rig;
  ConfusionMatrix cm_truth, cm_points_only;  // points only: refined on the triangulated markers alone
  int default_rig_complete = 0;
  MissingByCause causes, default_rig_causes;
  std::vector<PerGesture> per;
  SilhouetteCheck check_report_rig, check_default_rig;
  Json wrong = Json::array();  // every misrecognised instance of refined
  // The 3-D view: refined's worst instance from the report's rig (a failed fit, then a misrecognised
  // one, then the largest mean finger joint error) and its rank (ShownRank).
  std::optional<SkeletonCase> shown;
  std::pair<int, double> shown_rank{-1, 0.0};
  explicit GestureRun(const std::vector<std::string>& names)
      : cms(kAllFitMethods.size(), ConfusionMatrix(names)), cms_all(cms), cms_true_markers(cms), cms_default_rig(cms),
        cm_truth(names), cm_points_only(names), per(names.size()), check_report_rig(names), check_default_rig(names) {}
};

struct GestureStep {
  const HandFitter& fitter;
  const GestureClassifier& classifier;
  Renderer& renderer;
  const MarkerDetector& detector;
  const SilhouetteRefiner& refiner;
};

// The silhouette refinement of a refined fit (as in e2e_accuracy: segmented RGB images, the
// detector's outcome per view), both fits scored and classified.
void RunCheck(const GestureStep& st, SilhouetteCheck& c, const Rendered& r, const MarkerObservations& obs,
              const FitResult& fit, int g) {
  const FingerMask informed = InformedFingers(obs);
  FitResult sil = fit;
  const Stopwatch t0;
  if (fit.status != FitStatus::kFailed) {
    const SilhouetteFit sf = st.refiner.Refine(fit, obs, SilhouetteViewsOf(r));
    sil = sf.fit;
    c.renders += sf.evaluations;
  }
  c.seconds += t0.ElapsedS();
  c.refined.Add(r.scene.truth, fit, informed);
  c.silhouette.Add(r.scene.truth, sil, informed);
  const auto classify = [&](const FitResult& f, ConfusionMatrix& measured_cm, ConfusionMatrix& all_cm) {
    const bool failed = f.status == FitStatus::kFailed;
    measured_cm.Add(g, failed ? -1 : st.classifier.Classify(f.pose, informed).index);
    all_cm.Add(g, failed ? -1 : st.classifier.Classify(f.pose).index);
  };
  classify(fit, c.cm_refined, c.cm_refined_all);
  classify(sil, c.cm_silhouette, c.cm_silhouette_all);
}

// The same instance from the default rig, for comparison (headline: the report's rig).
void RunDefaultRig(const GestureStep& st, const ExperimentContext& ctx, const HandPose& truth, size_t g, int i,
                   GestureRun* run) {
  const Rendered d = RenderAndMeasure(st.renderer, st.detector,
                                      MakeReportScene(ctx.model, truth, ctx.options.seed + 31 * g + i, true));
  if (d.markers.markers_in_cam1.Complete()) ++run->default_rig_complete;
  run->default_rig_causes.Add(d.markers);
  const MarkerObservations dobs = d.markers.Observations();
  const std::vector<E2eVariant> variants = E2eVariants(false);
  for (size_t mi = 0; mi < kAllFitMethods.size(); ++mi) {
    FitOptions o;
    o.record_error_steps = false;
    const FitResult fit = FitVariant(st.fitter, variants[mi], dobs, o);
    run->cms_default_rig[mi].Add(static_cast<int>(g), ClassifyVariant(st.classifier, variants[mi], fit, dobs).index);
    if (mi == kRefined) RunCheck(st, run->check_default_rig, d, dobs, fit, static_cast<int>(g));
  }
}

// The markers of one instance that were not triangulated, counted per gesture and named.
std::string CountMissing(const MarkerSet& measured, PerGesture* per) {
  ++per->frames;
  if (measured.Complete()) ++per->complete;
  std::string missing;
  for (int m = 0; m < kNumMarkers; ++m) {
    if (measured.position_mm[m]) continue;
    ++per->missing[m];
    missing += (missing.empty() ? "" : " ") + MarkerNames()[m];
  }
  return missing;
}

// How bad refined's fit of an instance is, compared lexicographically: failed (2), misrecognised
// (1) or recognised (0), then the mean finger joint error.
std::pair<int, double> ShownRank(const FitResult& fit, bool recognised, double finger_mean_deg) {
  if (fit.status == FitStatus::kFailed) return {2, 0.0};
  return {recognised ? 0 : 1, finger_mean_deg};
}

void OfferShownInstance(const Rendered& r, const FitResult& fit, const GestureMatch& match, const std::string& truth,
                        int i, GestureRun* run) {
  const double error_deg = Score(r.scene.truth, fit, r.markers.markers_in_cam1).pose.finger_mean_deg;
  const std::pair<int, double> rank = ShownRank(fit, match.name == truth, error_deg);
  if (run->shown && !(rank > run->shown_rank)) return;
  run->shown_rank = rank;
  const std::string how =
      fit.status == FitStatus::kFailed
          ? std::string("the refined fit failed (only the truth is drawn)")
          : "refined, recognised as " + match.name + ", mean finger joint error " + FormatNumber(error_deg, 2) + " deg";
  run->shown = FitCase(ViewOf(r), fit, "e2e_gestures_worst",
                       "The worst instance end to end (report's rig; a failed fit first, then a misrecognised one, "
                       "then the largest finger error): " +
                           truth + ", instance " + std::to_string(i + 1) + ", " + how +
                           ". Green: the true skeleton; orange: the fit; spheres in the marker colours: the "
                           "triangulated markers. Camera-1 frame, seen first from camera 1.");
}

// Instance i of gesture g from the report's rig, fitted by every method.
void RunReportRig(const GestureStep& st, const ExperimentContext& ctx, const HandPose& truth, size_t g, int i,
                  GestureRun* run) {
  const int gi = static_cast<int>(g);
  const Rendered r =
      RenderAndMeasure(st.renderer, st.detector, MakeReportScene(ctx.model, truth, ctx.options.seed + 31 * g + i));
  const MarkerSet& measured = r.markers.markers_in_cam1;
  run->causes.Add(r.markers);
  const MarkerObservations obs = r.markers.Observations();
  FitOptions points_only;
  points_only.method = FitMethod::kRefined;
  points_only.record_error_steps = false;
  run->cm_points_only.Add(gi, ClassifyFit(st.classifier, st.fitter.Fit(measured, points_only), measured).index);
  MarkerSet true_markers;
  for (int m = 0; m < kNumMarkers; ++m) true_markers.position_mm[m] = r.scene.truth.markers_in_cam1[m];
  const std::string missing = CountMissing(measured, &run->per[g]);
  run->cm_truth.Add(gi, st.classifier.Classify(truth).index);
  const std::vector<E2eVariant> variants = E2eVariants(false);
  for (size_t mi = 0; mi < kAllFitMethods.size(); ++mi) {
    FitOptions o;
    o.method = kAllFitMethods[mi];
    o.record_error_steps = false;
    const FitResult fit = FitVariant(st.fitter, variants[mi], obs, o);
    const GestureMatch match = ClassifyVariant(st.classifier, variants[mi], fit, obs);
    const GestureMatch on_truth = st.classifier.Classify(st.fitter.Fit(true_markers, o).pose);
    run->cms[mi].Add(gi, match.index);
    run->cms_all[mi].Add(gi, fit.status == FitStatus::kFailed ? -1 : st.classifier.Classify(fit.pose).index);
    run->cms_true_markers[mi].Add(gi, on_truth.index);
    if (match.index == gi) ++run->per[g].correct[mi];
    if (mi != kRefined) continue;
    if (match.index != gi) {
      run->wrong.push_back({{"truth", st.classifier.names()[g]},
                            {"instance", i},
                            {"missing", missing},
                            {"status", FitStatusName(fit.status)},
                            {"recognised", match.name},
                            {"distance_deg", match.distance_deg},
                            {"on_true_markers", on_truth.name}});
    }
    RunCheck(st, run->check_report_rig, r, obs, fit, gi);
    OfferShownInstance(r, fit, match, st.classifier.names()[g], i, run);
  }
}

void RecordAccuracy(const GestureRun& run, Json& m) {
  for (size_t mi = 0; mi < kAllFitMethods.size(); ++mi) {
    const std::string k = "/" + FitMethodName(kAllFitMethods[mi]);
    m[Json::json_pointer(k + "/confusion")] = run.cms[mi].ToJson();
    m[Json::json_pointer(k + "/all_angles_confusion")] = run.cms_all[mi].ToJson();
    m[Json::json_pointer(k + "/true_markers_confusion")] = run.cms_true_markers[mi].ToJson();
    Record(m, k + "/accuracy_percent", 100.0 * run.cms[mi].Accuracy(), 2);
    Record(m, k + "/all_angles_accuracy_percent", 100.0 * run.cms_all[mi].Accuracy(), 2);
    Record(m, k + "/true_markers_accuracy_percent", 100.0 * run.cms_true_markers[mi].Accuracy(), 2);
    Record(m, "/default_rig" + k + "/accuracy_percent", 100.0 * run.cms_default_rig[mi].Accuracy(), 2);
    m[Json::json_pointer("/default_rig" + k + "/confusion")] = run.cms_default_rig[mi].ToJson();
  }
  Record(m, "/refined_points_only/accuracy_percent", 100.0 * run.cm_points_only.Accuracy(), 2);
  m[Json::json_pointer("/refined_points_only/confusion")] = run.cm_points_only.ToJson();
  for (const auto& [prefix, causes] :
       {std::pair{std::string(), &run.causes}, {"/default_rig", &run.default_rig_causes}}) {
    Record(m, prefix + "/not_found_by_cause/one_view", causes->one_view, 0);
    Record(m, prefix + "/not_found_by_cause/both_views", causes->both_views, 0);
    Record(m, prefix + "/not_found_by_cause/not_paired", causes->not_paired, 0);
  }
  Record(m, "/true_pose_accuracy_percent", 100.0 * run.cm_truth.Accuracy(), 2);
  int complete = 0;
  for (const PerGesture& p : run.per) complete += p.complete;
  Record(m, "/complete_frames", complete, 0);
  Record(m, "/default_rig/complete_frames", run.default_rig_complete, 0);
}

void RecordPerGesture(const GestureRun& run, const std::vector<std::string>& names, Json& m) {
  for (size_t g = 0; g < names.size(); ++g) {
    const std::string k = "/per_gesture/" + names[g];
    Record(m, k + "/complete_frames", run.per[g].complete, 0);
    for (int mk = 0; mk < kNumMarkers; ++mk) Record(m, k + "/missing/" + MarkerNames()[mk], run.per[g].missing[mk], 0);
    for (size_t mi = 0; mi < kAllFitMethods.size(); ++mi) {
      Record(m, k + "/correct/" + FitMethodName(kAllFitMethods[mi]), run.per[g].correct[mi], 0);
    }
  }
}

void RecordFingerErrors(const std::string& k, const FingerErrors& e, const ConfusionMatrix& cm,
                        const ConfusionMatrix& cm_all, Json& m) {
  m[Json::json_pointer(k + "/confusion")] = cm.ToJson();
  m[Json::json_pointer(k + "/fingers_tip_found")] = e.found.size();
  m[Json::json_pointer(k + "/fingers_tip_missing")] = e.missing.size();
  Record(m, k + "/accuracy_percent", 100.0 * cm.Accuracy(), 2);
  Record(m, k + "/all_angles_accuracy_percent", 100.0 * cm_all.Accuracy(), 2);
  Record(m, k + "/finger_mean_deg", MeanOrNan(e.finger_mean), 3);
  Record(m, k + "/tip_found_finger_mean_deg", MeanOrNan(e.found), 3);
  Record(m, k + "/tip_missing_finger_mean_deg", MeanOrNan(e.missing), 3);
  Record(m, k + "/E_mean", MeanOrNan(e.E), 5);
}

void RecordCheck(const std::string& rig_key, const SilhouetteCheck& c, Json& m) {
  const std::string base = "/silhouette_check/" + rig_key;
  RecordFingerErrors(base + "/refined", c.refined, c.cm_refined, c.cm_refined_all, m);
  RecordFingerErrors(base + "/refined_silhouette", c.silhouette, c.cm_silhouette, c.cm_silhouette_all, m);
  const double n = std::max<size_t>(1, c.silhouette.E.size());
  Record(m, base + "/refined_silhouette/ms_per_frame", 1e3 * c.seconds / n, 0);
  Record(m, base + "/refined_silhouette/renders_per_frame", c.renders / n, 0);
}

}  // namespace

ExperimentData ComputeE2eGestures(const ExperimentInputs& in) {
  const ExperimentContext& ctx = in.ctx;
  Renderer& renderer = in.RendererOrThrow();
  ExperimentData d;
  const int per_gesture = ctx.options.quick ? 2 : 10;
  const std::vector<std::string>& names = in.classifier.names();
  GestureRun run(names);
  Renderer silhouette_renderer;
  const SilhouetteRefiner refiner(in.fitter.model(), silhouette_renderer);
  const GestureStep step{in.fitter, in.classifier, renderer, *in.detector, refiner};
  for (size_t g = 0; g < names.size(); ++g) {
    ctx.log.Line("e2e gestures: " + names[g] + " (" + std::to_string(g + 1) + " / " + std::to_string(names.size()) +
                 "), " + std::to_string(per_gesture) + " instances, report's and default rig");
    const HandPose base = LoadGesture(ctx.model, names[g]);
    run.per[g].correct.assign(kAllFitMethods.size(), 0);
    for (int i = 0; i < per_gesture; ++i) {
      Rng rng = RngForItem(ctx.options.seed ^ 0x9e57, g * 1000 + i);
      const HandPose truth = JitterPose(ctx.model, base, DegToRad(5), DegToRad(15), rng);
      RunDefaultRig(step, ctx, truth, g, i, &run);
      RunReportRig(step, ctx, truth, g, i, &run);
    }
  }
  RecordAccuracy(run, d.metrics);
  RecordPerGesture(run, names, d.metrics);
  RecordCheck("report_rig", run.check_report_rig, d.metrics);
  RecordCheck("default_rig", run.check_default_rig, d.metrics);
  d.page["per_gesture"] = per_gesture;
  d.page["names"] = names;
  d.page["wrong"] = run.wrong;
  if (run.shown) d.models.push_back(*run.shown);
  return d;
}

namespace {

std::string Percent(const Json& m, const std::string& key) { return Cell(m, key, 2) + " %"; }

std::string Causes(const Json& m, const std::string& prefix) {
  return Cell(m, prefix + "/not_found_by_cause/one_view", 0) + " / " +
         Cell(m, prefix + "/not_found_by_cause/both_views", 0) + " / " +
         Cell(m, prefix + "/not_found_by_cause/not_paired", 0);
}

HtmlTable AccuracyTable(const Json& m, int per_gesture, int total) {
  HtmlTable acc;
  acc.caption = "Accuracy per method, " + std::to_string(per_gesture) +
                " rendered instances per gesture (angles "
                "jittered +-5 deg, wrist +-15 deg), noise-free rendering. Headline: the classifier on the fingers "
                "whose tip marker was found; beside it the same fits classified on all 14 angles, and the fit of the "
                "true markers (no rendering or detection)";
  acc.header = {"method", "accuracy (measured fingers)", "accuracy (all angles)", "accuracy on true markers",
                "default rig (elevation 0), measured fingers"};
  for (FitMethod method : kAllFitMethods) {
    const std::string k = "/" + FitMethodName(method);
    acc.rows.push_back(
        {FitMethodName(method), Percent(m, k + "/accuracy_percent"), Percent(m, k + "/all_angles_accuracy_percent"),
         Percent(m, k + "/true_markers_accuracy_percent"), Percent(m, "/default_rig" + k + "/accuracy_percent")});
  }
  acc.rows.push_back({"refined_points_only (triangulated markers only, no rays)",
                      Percent(m, "/refined_points_only/accuracy_percent"), "", "", ""});
  acc.rows.push_back({"(markers not triangulated: seen in one view / hidden in both / seen in both, not paired)",
                      Causes(m, ""), "", "", Causes(m, "/default_rig")});
  acc.rows.push_back({"(the true pose itself)", "", "", Percent(m, "/true_pose_accuracy_percent"), ""});
  acc.rows.push_back({"(frames with 7/7 markers)", Cell(m, "/complete_frames", 0) + " / " + std::to_string(total), "",
                      "", Cell(m, "/default_rig/complete_frames", 0) + " / " + std::to_string(total)});
  return acc;
}

HtmlTable SilhouetteTable(const Json& m) {
  HtmlTable t;
  t.caption =
      "refined_silhouette beside refined on the same rendered gesture instances (noise-free, both rigs): "
      "recognition and finger joint error (deg, mean over instances; by finger: tip found in at least one view "
      "vs in neither). The silhouette refinement starts a finger whose tip was seen in neither view from the "
      "posterior mean under a uniform prior within the joint limits, which matches e2e_accuracy's random poses "
      "but not the gestures; this table shows what that prior does on poses it was not drawn from";
  t.header = {"rig",
              "method",
              "accuracy (measured fingers)",
              "accuracy (all angles)",
              "finger joints, mean (deg)",
              "fingers with tip found (deg, count)",
              "fingers with tip in neither view (deg, count)",
              "E (Eq. 20), mean",
              "ms / frame (renders)"};
  for (const auto& [rig_key, rig_label] : {std::pair<std::string, std::string>{"report_rig", "report's rig"},
                                           {"default_rig", "default rig (elevation 0)"}}) {
    for (const std::string name : {"refined", "refined_silhouette"}) {
      const std::string k = "/silhouette_check/" + rig_key + "/" + name;
      const auto count = [&](const char* key) {
        return std::to_string(m.at(Json::json_pointer(k + "/" + key)).get<size_t>());
      };
      t.rows.push_back({rig_label, name, Percent(m, k + "/accuracy_percent"),
                        Percent(m, k + "/all_angles_accuracy_percent"), Cell(m, k + "/finger_mean_deg", 3),
                        Cell(m, k + "/tip_found_finger_mean_deg", 3) + " (" + count("fingers_tip_found") + ")",
                        Cell(m, k + "/tip_missing_finger_mean_deg", 3) + " (" + count("fingers_tip_missing") + ")",
                        Cell(m, k + "/E_mean", 5),
                        name == "refined"
                            ? "-"
                            : Cell(m, k + "/ms_per_frame", 0) + " (" + Cell(m, k + "/renders_per_frame", 0) + ")"});
    }
  }
  return t;
}

HtmlTable PerGestureTable(const Json& m, const std::vector<std::string>& names, int per_gesture) {
  HtmlTable pg;
  pg.caption =
      "Per gesture: frames with all 7 markers, how often each marker was not found, and correct "
      "recognitions per method (measured fingers)";
  pg.header = {"gesture", "frames", "7/7 markers"};
  for (int mk = 0; mk < kNumMarkers; ++mk) pg.header.push_back(MarkerNames()[mk] + " missing");
  for (FitMethod method : kAllFitMethods) pg.header.push_back(FitMethodName(method) + " correct");
  for (const std::string& g : names) {
    const std::string k = "/per_gesture/" + g;
    std::vector<std::string> row = {g, std::to_string(per_gesture), Cell(m, k + "/complete_frames", 0)};
    for (int mk = 0; mk < kNumMarkers; ++mk) row.push_back(Cell(m, k + "/missing/" + MarkerNames()[mk], 0));
    for (FitMethod method : kAllFitMethods) {
      row.push_back(Cell(m, k + "/correct/" + FitMethodName(method), 0) + " / " + std::to_string(per_gesture));
    }
    pg.rows.push_back(row);
  }
  return pg;
}

HtmlTable WrongTable(const Json& wrong) {
  HtmlTable t;
  t.caption = "Every misrecognised rendered instance, refined method";
  t.header = {"truth",         "instance",       "markers missing", "fit status",
              "recognised as", "distance (deg)", "on true markers"};
  for (const Json& w : wrong) {
    const std::string missing = w.at("missing").get<std::string>();
    t.rows.push_back({w.at("truth").get<std::string>(), std::to_string(w.at("instance").get<int>()),
                      missing.empty() ? "-" : missing, w.at("status").get<std::string>(),
                      w.at("recognised").get<std::string>(), FormatNumber(w.at("distance_deg").get<double>(), 1),
                      w.at("on_true_markers").get<std::string>()});
  }
  if (t.rows.empty()) t.rows.push_back({"(none)", "", "", "", "", "", ""});
  return t;
}

}  // namespace

ReportSection PresentE2eGestures(const ExperimentInputs& in, const ExperimentData& d) {
  ReportSection s;
  s.title = "End to end - gesture recognition on rendered images";
  PresentViews(in.ctx, d, &s);
  const Json& m = d.metrics;
  const int per_gesture = d.page.at("per_gesture").get<int>();
  const std::vector<std::string> names = d.page.at("names").get<std::vector<std::string>>();
  s.tables.push_back(AccuracyTable(m, per_gesture, static_cast<int>(names.size()) * per_gesture));
  s.tables.push_back(SilhouetteTable(m));
  s.tables.push_back(PerGestureTable(m, names, per_gesture));
  s.tables.push_back(ConfusionTable(ConfusionMatrix::FromJson(m.at("refined").at("confusion")),
                                    "Confusion matrix, refined method, end to end, measured fingers (rows: truth)"));
  s.tables.push_back(ConfusionTable(ConfusionMatrix::FromJson(m.at("refined").at("true_markers_confusion")),
                                    "Confusion matrix, refined method, fitted on the true markers (rows: truth)"));
  s.tables.push_back(WrongTable(d.page.at("wrong")));
  s.paragraphs.push_back(
      "Each instance is a gesture template with every finger angle jittered by up to +-5 deg and the wrist by up "
      "to +-15 deg, rendered by the report's rig (the default rig, which faces the palm, tilted " +
      FormatNumber(kReportRigElevationDeg, 0) +
      " deg towards the wrist) and detected, triangulated and fitted; the "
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

}  // namespace handfit
