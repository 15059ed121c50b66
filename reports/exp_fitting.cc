// Fig. 15 (E(j) per adjustment step), timing per phase, and gesture recognition, on markers.

#include <algorithm>
#include <cmath>
#include <sstream>

#include "core/units.h"
#include "hand/pose_io.h"
#include "reports/experiments.h"
#include "reports/registry.h"
#include "reports/gnuplot.h"
#include "reports/stats.h"

namespace handfit {
namespace {

// The wrist pose the gestures are shown in: turned a little, as a hand held before a camera.
HandPose Presented(HandPose pose) {
  pose[kWristRx] = DegToRad(10);
  pose[kWristRy] = DegToRad(-15);
  pose[kWristRz] = DegToRad(20);
  return pose;
}

constexpr std::array<FitMethod, 2> kPhaseMethods = {FitMethod::kPaper, FitMethod::kExact};

}  // namespace

// ---- Fig. 15 ----------------------------------------------------------------------------------

namespace {

const std::array<double, 2> kErrorRateLevels = {0.0, 5.0};

// The 3-D view: at 5 mm, the method and gesture whose final E is largest (a failed fit is worst).
struct ShownFit {
  double e = -INFINITY;
  SkeletonCase c;
};
void OfferShownFit(const HandModel& model, const HandPose& truth, const MarkerSet& markers, const FitResult& fit,
                   const std::string& what, ShownFit* shown) {
  const double e = fit.status == FitStatus::kFailed ? INFINITY : fit.error_rate;
  if (!shown->c.name.empty() && !(e > shown->e)) return;
  shown->e = e;
  shown->c = {"fig15_worst", "", CaseFrame::kWorld, KeypointsOf(model, truth), {KeypointsOf(fit)}, markers.position_mm};
  shown->c.caption =
      "The largest final E at 5 mm marker noise over every method and gesture: " + what +
      (fit.status == FitStatus::kFailed ? std::string(", the fit failed (only the truth is drawn)")
                                        : ", E = " + FormatNumber(fit.error_rate, 4) +
                                              ", mean finger "
                                              "joint error " +
                                              FormatNumber(ComparePoses(truth, fit.pose).finger_mean_deg, 2) + " deg") +
      ". Green: the true skeleton; orange: the fit; spheres in the marker colours: the noisy markers. "
      "The unposed hand's wrist frame, seen first from the palm side, fingers up.";
}

// One method's fits of the nine gestures at one noise level: final E and E(j) recorded under
// /<method>/<level>/<gesture>, and for the phase methods noise-free the E(j) curve (series) and
// the steps' names (page).
void ErrorRateRun(const ExperimentInputs& in, FitMethod m, double level, const std::vector<std::string>& gestures,
                  std::vector<DataBlock>* blocks, ExperimentData* d, ShownFit* shown) {
  FitOptions options;
  options.method = m;
  options.record_error_steps = true;
  const bool phase_method = std::find(kPhaseMethods.begin(), kPhaseMethods.end(), m) != kPhaseMethods.end();
  std::vector<double> finals;
  for (size_t g = 0; g < gestures.size(); ++g) {
    const HandPose truth = Presented(LoadGesture(in.ctx.model, gestures[g]));
    Rng rng = RngForItem(in.ctx.options.seed ^ 0x15, g);
    const MarkerSet markers = PerturbMarkers(MarkersOf(in.ctx.model, truth), level, in.ctx.options.marker_noise, rng);
    const FitResult fit = in.fitter.Fit(markers, options);
    const std::string key = "/" + FitMethodName(m) + "/" + LevelKey(level) + "/" + gestures[g];
    d->metrics[Json::json_pointer(key + "/final_E")] = fit.error_rate;
    finals.push_back(fit.error_rate);
    d->metrics[Json::json_pointer(key + "/E_per_step")] = fit.error_rate_per_step;
    if (level == 5.0) OfferShownFit(in.ctx.model, truth, markers, fit, FitMethodName(m) + ", " + gestures[g], shown);
    if (level != 0.0 || !phase_method) continue;
    DataBlock b{FitMethodName(m) + " " + gestures[g], {"step", "E"}, {}};
    for (size_t j = 0; j < fit.error_rate_per_step.size(); ++j) {
      // Log axis: an exact fit reaches E = 0, which is drawn at 1e-9.
      b.rows.push_back({static_cast<double>(j + 1), std::max(fit.error_rate_per_step[j], 1e-9)});
    }
    if (b.rows.empty()) b.rows.push_back({1, std::max(fit.error_rate, 1e-9)});
    blocks->push_back(b);
    Json& names = d->page["step_names"][FitMethodName(m)];
    if (names.size() < fit.step_names.size()) names = fit.step_names;
  }
  const std::string key = "/" + FitMethodName(m) + "/" + LevelKey(level);
  d->metrics[Json::json_pointer(key + "/final_E_summary")] = SummaryToJson(Summarize(finals));
}

}  // namespace

ExperimentData ComputeErrorRate(const ExperimentInputs& in) {
  const std::vector<std::string> gestures = GestureNames();
  ExperimentData d;
  std::vector<DataBlock> blocks;  // [method][gesture] E(j), noise-free
  ShownFit shown;
  for (FitMethod m : kAllFitMethods) {
    for (double level : kErrorRateLevels) ErrorRateRun(in, m, level, gestures, &blocks, &d, &shown);
  }
  if (!shown.c.name.empty()) d.models.push_back(shown.c);
  d.page["gestures"] = gestures;
  d.series = {{"fig15_error_rate.dat", blocks}};
  return d;
}

namespace {

// Final E per gesture, method and level, and the number of steps of the phase methods.
HtmlTable ErrorRateTable(const ExperimentData& d, const std::vector<std::string>& gestures) {
  HtmlTable table;
  table.caption = "Final E (Eq. 20) per gesture; paper: E converges to 0.013 (Fig. 15, real images of Fig. 14(e))";
  table.header = {"gesture"};
  for (FitMethod m : kAllFitMethods) {
    for (double level : kErrorRateLevels) {
      table.header.push_back(FitMethodName(m) + (level > 0 ? ", 5 mm noise" : ", noise-free"));
    }
  }
  table.header.push_back("steps (paper / exact)");
  for (const std::string& g : gestures) {
    std::vector<std::string> row = {g};
    for (FitMethod m : kAllFitMethods) {
      for (double level : kErrorRateLevels) {
        row.push_back(Cell(d.metrics, "/" + FitMethodName(m) + "/" + LevelKey(level) + "/" + g + "/final_E", 5));
      }
    }
    std::string steps;
    for (FitMethod m : kPhaseMethods) {
      const size_t n = d.metrics.at(FitMethodName(m)).at(LevelKey(0.0)).at(g).at("E_per_step").size();
      steps += (steps.empty() ? "" : " / ") + std::to_string(n);
    }
    row.push_back(steps);
    table.rows.push_back(row);
  }
  std::vector<std::string> paper_row = {"paper (Fig. 15)"};
  for (size_t i = 0; i + 2 < table.header.size(); ++i) paper_row.push_back(i == 0 ? "0.013 (real images)" : "-");
  paper_row.push_back("-");
  table.rows.push_back(paper_row);
  table.row_classes.assign(gestures.size(), "");
  table.row_classes.push_back("note");
  return table;
}

std::string ErrorRateScript(const std::vector<std::string>& gestures) {
  std::ostringstream p;
  p << "set multiplot layout 1,2 title 'Fig. 15: error rate E(j) (Eq. 20) after each adjustment step, noise-free "
       "markers'\nset xlabel 'adjustment step j'\nset ylabel 'E(j)'\nset logscale y\nset format y '10^{%L}'\n"
       "set key outside right top font ',8'\n";
  for (size_t m = 0; m < kPhaseMethods.size(); ++m) {
    p << "set title " << GnuplotQuote(FitMethodName(kPhaseMethods[m]) + " method") << "\nplot";
    for (size_t g = 0; g < gestures.size(); ++g) {
      p << (g ? "," : "") << " 'data/fig15_error_rate.dat' index " << m * gestures.size() + g
        << " using 1:2 with linespoints pt 7 ps 0.5 title " << GnuplotQuote(gestures[g]);
    }
    p << ", 0.013 with lines dt 2 lc rgb '#555555' title 'paper 0.013'\n";
  }
  p << "unset multiplot\n";
  return p.str();
}

}  // namespace

ReportSection PresentErrorRate(const ExperimentInputs& in, const ExperimentData& d) {
  ReportSection s;
  s.title = "Fig. 15 - fitting error rate E(j) per adjustment step, every gesture (markers)";
  const std::vector<std::string> gestures = d.page.at("gestures").get<std::vector<std::string>>();
  WriteSeries(in.ctx, d);
  s.figures.push_back({RenderGnuplotFigure(in.ctx.Dir(), {"fig15_error_rate", ErrorRateScript(gestures), 1300, 520}),
                       "Fig. 15: E(j) per adjustment step for the nine gestures (paper and exact methods); the "
                       "refined and generic methods are solvers without the paper's steps, so only their final E is "
                       "tabulated. E = 0 is drawn at 1e-9.",
                       "Nothing clipped: the log axis covers every E above 1e-9."});
  PresentViews(in.ctx, d, &s);
  s.tables.push_back(ErrorRateTable(d, gestures));
  for (FitMethod m : kPhaseMethods) {
    std::string names;
    for (const Json& n : d.page.at("step_names").at(FitMethodName(m))) {
      names += (names.empty() ? "" : ", ") + n.get<std::string>();
    }
    s.paragraphs.push_back("Steps of the " + FitMethodName(m) + " method: " + names + ".");
  }
  s.paragraphs.push_back(
      "Each gesture is shown with the wrist at phi = (10, -15, 20) deg. The end-to-end variant (markers "
      "triangulated from rendered images) is in the end-to-end section.");
  return s;
}

// ---- timing -----------------------------------------------------------------------------------

ExperimentData ComputeTiming(const ExperimentInputs& in) {
  const int n = in.ctx.options.quick ? 200 : 2000;
  ExperimentData d;
  for (FitMethod m : kAllFitMethods) {
    FitOptions options;
    options.method = m;
    options.record_error_steps = false;
    double w = 0, f = 0, th = 0, r = 0;
    std::vector<double> totals;
    for (int i = 0; i < n; ++i) {
      Rng rng = RngForItem(in.ctx.options.seed ^ 0x7137, static_cast<uint64_t>(i));
      const HandPose truth = SampleTestPose(in.ctx.model, rng, DegToRad(30));
      const MarkerSet markers = PerturbMarkers(MarkersOf(in.ctx.model, truth), 5.0, in.ctx.options.marker_noise, rng);
      const FitResult fit = in.fitter.Fit(markers, options);
      w += fit.time.wrist_us;
      f += fit.time.fingers_us;
      th += fit.time.thumb_us;
      r += fit.time.refine_us;
      totals.push_back(fit.time.total_us);
    }
    const SummaryStats st = Summarize(totals);
    d.metrics[FitMethodName(m)] = {{"wrist_us", w / n},
                                   {"fingers_us", f / n},
                                   {"thumb_us", th / n},
                                   {"refine_us", r / n},
                                   {"total_mean_us", st.mean},
                                   {"total_median_us", st.median},
                                   {"total_p95_us", st.p95},
                                   {"speedup_vs_paper", 12e6 / std::max(st.mean, 1e-3)},
                                   {"speedup_vs_lee_kunii", 45 * 60e6 / std::max(st.mean, 1e-3)}};
  }
  d.metrics["fits_per_method"] = n;
  return d;
}

ReportSection PresentTiming(const ExperimentInputs&, const ExperimentData& d) {
  ReportSection s;
  s.title = "Timing - per phase and in total, per method (markers)";
  HtmlTable t;
  t.caption = "Mean time per fit (us) over " + std::to_string(d.metrics.at("fits_per_method").get<int>()) +
              " random poses with 5 mm uniform noise, one core; paper: about 12 s per fit on a Pentium-90, Lee & "
              "Kunii: about 45 min on an Iris workstation";
  t.header = {"method", "wrist", "fingers", "thumb", "refine", "total mean", "total median", "total p95",
              "speed-up over the paper's 12 s", "speed-up over Lee & Kunii's 45 min"};
  for (FitMethod m : kAllFitMethods) {
    const std::string k = "/" + FitMethodName(m);
    t.rows.push_back({FitMethodName(m), Cell(d.metrics, k + "/wrist_us", 2), Cell(d.metrics, k + "/fingers_us", 2),
                      Cell(d.metrics, k + "/thumb_us", 2), Cell(d.metrics, k + "/refine_us", 2),
                      Cell(d.metrics, k + "/total_mean_us", 2), Cell(d.metrics, k + "/total_median_us", 2),
                      Cell(d.metrics, k + "/total_p95_us", 2), Cell(d.metrics, k + "/speedup_vs_paper", 0) + "x",
                      Cell(d.metrics, k + "/speedup_vs_lee_kunii", 0) + "x"});
  }
  t.rows.push_back({"paper (Pentium-90)", "-", "-", "-", "-", "12000000", "-", "-", "1x", "225x"});
  t.rows.push_back({"Lee & Kunii (Iris)", "-", "-", "-", "-", "2700000000", "-", "-", "-", "1x"});
  t.row_classes = {"", "", "", "", "note", "note"};
  s.tables.push_back(t);
  s.paragraphs.push_back(
      "Times are the fitter's own per-phase wall-clock measurements (FitResult::time). The machine is named in the "
      "header; a Pentium-90 (1994) is roughly four orders of magnitude slower per core than this one, so most of the "
      "speed-up is hardware, the rest is the closed-form finger solution. End-to-end frame times (render, detect, "
      "triangulate, fit) are in the end-to-end section.");
  return s;
}

// ---- gesture recognition ----------------------------------------------------------------------

namespace {

constexpr std::array<double, 4> kGestureLevelsMm = {0.0, 2.5, 5.0, 7.5};
constexpr double kJitterDeg = 5.0;
constexpr double kWristDeg = 30.0;
constexpr double kNoneMinDistanceDeg = 35.0;

int PerGestureSamples(const ExperimentContext& ctx) { return ctx.options.quick ? 15 : 100; }
int NoneSamples(const ExperimentContext& ctx) { return ctx.options.quick ? 30 : 200; }

// The 3-D view: refined's worst instance at the highest noise level, ranked failed (2), then
// misrecognised (1), then recognised (0), then by the mean finger joint error.
struct ShownInstance {
  std::pair<int, double> rank{-1, 0.0};
  SkeletonCase c;
};
void OfferShownInstance(const ExperimentInputs& in, const HandPose& truth, const MarkerSet& markers,
                        const FitResult& fit, int g, int recognised, size_t li, ShownInstance* shown) {
  const bool failed = fit.status == FitStatus::kFailed;
  const double error_deg = failed ? 0.0 : ComparePoses(truth, fit.pose).finger_mean_deg;
  const std::pair<int, double> rank = failed ? std::pair(2, 0.0) : std::pair(recognised == g ? 0 : 1, error_deg);
  if (!(rank > shown->rank)) return;
  shown->rank = rank;
  const auto name = [&in](int i) {
    return i < 0 ? std::string("none") : in.classifier.names()[static_cast<size_t>(i)];
  };
  shown->c = {"gestures_worst",   "", CaseFrame::kWorld, KeypointsOf(in.ctx.model, truth), {KeypointsOf(fit)},
              markers.position_mm};
  shown->c.caption = "The worst instance at " + FormatNumber(kGestureLevelsMm[li], 1) +
                     " mm marker noise (refined; a failed fit first, then a misrecognised one, then the largest "
                     "finger error): truth " +
                     name(g) +
                     (failed ? std::string(", the fit failed (only the truth is drawn)")
                             : ", recognised as " + name(recognised) + ", mean finger joint error " +
                                   FormatNumber(error_deg, 2) + " deg") +
                     ". Green: the true skeleton; orange: the fit; spheres in the marker colours: the noisy markers. "
                     "The unposed hand's wrist frame, seen first from the palm side, fingers up.";
}

// The confusion matrix of one method variant at one noise level: per gesture jittered instances
// with a random wrist, and random "none" poses clearly away from every gesture; with `shown`, each
// instance is offered to it.
ConfusionMatrix ClassifyRun(const ExperimentInputs& in, const FitOptions& options, size_t li,
                            const std::vector<HandPose>& templates, ShownInstance* shown) {
  const ExperimentContext& ctx = in.ctx;
  const std::vector<std::string>& names = in.classifier.names();
  ConfusionMatrix cm(names);
  for (int g = -1; g < static_cast<int>(names.size()); ++g) {
    const int count = g < 0 ? NoneSamples(ctx) : PerGestureSamples(ctx);
    for (int i = 0; i < count; ++i) {
      Rng rng = RngForItem(ctx.options.seed ^ (0x6e57ull + 977 * li), static_cast<uint64_t>((g + 1) * 100000 + i));
      HandPose truth;
      if (g >= 0) {
        truth = JitterPose(ctx.model, templates[g], DegToRad(kJitterDeg), DegToRad(kWristDeg), rng);
      } else {
        do {
          truth = SampleTestPose(ctx.model, rng, DegToRad(kWristDeg));
        } while (in.classifier.Classify(truth).distance_deg < kNoneMinDistanceDeg);
      }
      const MarkerSet markers =
          PerturbMarkers(MarkersOf(ctx.model, truth), kGestureLevelsMm[li], ctx.options.marker_noise, rng);
      const FitResult fit = in.fitter.Fit(markers, options);
      const int recognised = in.classifier.Classify(fit.pose).index;
      cm.Add(g, recognised);
      if (shown != nullptr) OfferShownInstance(in, truth, markers, fit, g, recognised, li, shown);
    }
  }
  return cm;
}

// The four methods and the finger-prior variant: here the instances are jittered and the "none"
// poses are far from every template, so this is where a prior that snaps to the templates would
// show its cost.
std::vector<MethodVariant> GestureVariants(const ExperimentInputs& in) {
  std::vector<HandPose> templates;
  for (const std::string& n : in.classifier.names()) templates.push_back(LoadGesture(in.ctx.model, n));
  return MethodVariants(templates, in.classifier.names());
}

}  // namespace

ExperimentData ComputeGestureRecognition(const ExperimentInputs& in) {
  const std::vector<std::string>& names = in.classifier.names();
  std::vector<HandPose> templates;
  for (const std::string& n : names) templates.push_back(LoadGesture(in.ctx.model, n));
  const std::vector<MethodVariant> variants = GestureVariants(in);
  ExperimentData d;
  DataBlock plot{"accuracy (%) per noise level", {"noise_mm"}, {}};
  for (const MethodVariant& v : variants) plot.columns.push_back(v.name);
  plot.rows.assign(kGestureLevelsMm.size(), std::vector<double>(variants.size() + 1, 0.0));
  for (size_t li = 0; li < kGestureLevelsMm.size(); ++li) plot.rows[li][0] = kGestureLevelsMm[li];
  ShownInstance shown;
  for (size_t mi = 0; mi < variants.size(); ++mi) {
    for (size_t li = 0; li < kGestureLevelsMm.size(); ++li) {
      const bool shows = variants[mi].name == "refined" && li + 1 == kGestureLevelsMm.size();
      const ConfusionMatrix cm = ClassifyRun(in, variants[mi].At(in.ctx.options.marker_noise, kGestureLevelsMm[li]), li,
                                             templates, shows ? &shown : nullptr);
      const std::string key = "/" + variants[mi].name + "/" + LevelKey(kGestureLevelsMm[li]);
      d.metrics[Json::json_pointer(key + "/confusion")] = cm.ToJson();
      d.metrics[Json::json_pointer(key + "/accuracy_percent")] = 100.0 * cm.Accuracy();
      d.metrics[Json::json_pointer(key + "/gesture_accuracy_percent")] = 100.0 * cm.GestureAccuracy();
      plot.rows[li][mi + 1] = 100.0 * cm.Accuracy();
    }
  }
  d.metrics["per_gesture_samples"] = PerGestureSamples(in.ctx);
  d.metrics["none_samples"] = NoneSamples(in.ctx);
  d.metrics["rejection_threshold_deg"] = in.classifier.rejection_threshold_deg();
  d.metrics["min_template_distance_deg"] = in.classifier.MinTemplateDistanceDeg();
  d.series = {{"gesture_accuracy.dat", {plot}}};
  if (!shown.c.name.empty()) d.models.push_back(shown.c);
  return d;
}

namespace {

std::string GestureAccuracyScript(const std::vector<MethodVariant>& variants) {
  std::ostringstream p;
  p << "set title 'Gesture recognition accuracy against marker noise (markers)'\nset xlabel 'noise (mm)'\n"
    << "set ylabel 'accuracy (%)'\nset yrange [*:100.5]\nset key below\nplot";
  for (size_t m = 0; m < variants.size(); ++m) {
    p << (m ? "," : "") << " 'data/gesture_accuracy.dat' using 1:" << m + 2 << " with linespoints pt 7 title "
      << GnuplotQuote(variants[m].name);
  }
  p << ", 99 with lines dt 2 lc rgb '#555555' title 'target 99 %'\n";
  return p.str();
}

}  // namespace

ReportSection PresentGestureRecognition(const ExperimentInputs& in, const ExperimentData& d) {
  ReportSection s;
  s.title = "Gesture recognition - nine gestures or none, confusion matrix per noise level (markers)";
  const std::vector<MethodVariant> variants = GestureVariants(in);
  WriteSeries(in.ctx, d);
  s.figures.push_back(
      {RenderGnuplotFigure(in.ctx.Dir(), {"gesture_accuracy", GestureAccuracyScript(variants), 800, 480}),
       "Recognition accuracy per method and marker noise level", kNothingClipped});
  PresentViews(in.ctx, d, &s);
  HtmlTable acc;
  acc.caption = "Accuracy over all samples (gestures and none), per method and marker noise (uniform per axis); "
                "target: 100 % noise-free, >= 99 % at 5 mm";
  acc.header = {"method"};
  for (double l : kGestureLevelsMm) acc.header.push_back(FormatNumber(l, 1) + " mm");
  std::vector<HtmlTable> matrices;
  for (const MethodVariant& v : variants) {
    std::vector<std::string> row = {v.name};
    for (double level : kGestureLevelsMm) {
      const std::string key = "/" + v.name + "/" + LevelKey(level);
      row.push_back(Cell(d.metrics, key + "/accuracy_percent", 2) + " %");
      if (v.name == "refined" || v.name == "paper" || v.name == kGesturePriorVariant) {
        matrices.push_back(ConfusionTable(ConfusionMatrix::FromJson(d.metrics.at(Json::json_pointer(key + "/confusion"))),
                                          "Confusion matrix, " + v.name + " method, " + FormatNumber(level, 1) +
                                              " mm marker noise (rows: truth)"));
      }
    }
    acc.rows.push_back(row);
  }
  s.tables.push_back(acc);
  for (const HtmlTable& t : matrices) s.tables.push_back(t);
  s.paragraphs.push_back(
      "Classifier (gestures/gesture_classifier.h): nearest gesture template in the space of the 14 independent finger "
      "angles (RMS difference, with each finger's summed flexion counted once more), rejected as 'none' beyond " +
      FormatNumber(in.classifier.rejection_threshold_deg(), 1) + " deg (the closest two templates are " +
      FormatNumber(in.classifier.MinTemplateDistanceDeg(), 1) + " deg apart). Samples: per gesture " +
      std::to_string(PerGestureSamples(in.ctx)) + " instances with every finger angle jittered by up to +-" +
      FormatNumber(kJitterDeg, 0) + " deg and the wrist rotated by up to +-" + FormatNumber(kWristDeg, 0) +
      " deg, plus " + std::to_string(NoneSamples(in.ctx)) + " random valid poses at least " +
      FormatNumber(kNoneMinDistanceDeg, 0) + " deg from every template (truth 'none').");
  return s;
}

}  // namespace handfit
