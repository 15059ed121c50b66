// Fig. 15 (E(j) per adjustment step), timing per phase, and gesture recognition, on markers.

#include <algorithm>
#include <cmath>
#include <sstream>

#include "core/units.h"
#include "hand/pose_io.h"
#include "reports/experiments.h"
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

ReportSection RunErrorRateFigure(const ExperimentContext& ctx, const HandFitter& fitter) {
  ReportSection s;
  s.id = "fig15";
  s.title = "Fig. 15 - fitting error rate E(j) per adjustment step, every gesture (markers)";
  const std::vector<std::string> gestures = GestureNames();
  HtmlTable table;
  table.caption = "Final E (Eq. 20) per gesture; paper: E converges to 0.013 (Fig. 15, real images of Fig. 14(e))";
  table.header = {"gesture"};
  const std::array<double, 2> levels = {0.0, 5.0};
  for (FitMethod m : kAllFitMethods) {
    for (double level : levels) {
      table.header.push_back(FitMethodName(m) + (level > 0 ? ", 5 mm noise" : ", noise-free"));
    }
  }
  table.header.push_back("steps (paper / exact)");
  std::vector<DataBlock> blocks;  // [method][gesture] E(j), noise-free
  std::vector<std::vector<std::string>> rows(gestures.size());
  std::vector<std::vector<std::string>> step_names(kPhaseMethods.size());
  for (size_t g = 0; g < gestures.size(); ++g) rows[g] = {gestures[g]};
  std::vector<std::string> steps_col(gestures.size());
  for (FitMethod m : kAllFitMethods) {
    FitOptions options;
    options.method = m;
    options.record_error_steps = true;
    for (double level : levels) {
      std::vector<double> finals;
      for (size_t g = 0; g < gestures.size(); ++g) {
        const HandPose truth = Presented(LoadGesture(ctx.model, gestures[g]));
        Rng rng = RngForItem(ctx.options.seed ^ 0x15, g);
        const MarkerSet markers =
            PerturbMarkers(MarkersOf(ctx.model, truth), level, ctx.options.marker_noise, rng);
        const FitResult fit = fitter.Fit(markers, options);
        const std::string key = "/" + FitMethodName(m) + "/" + LevelKey(level) + "/" + gestures[g];
        rows[g].push_back(Record(s.metrics, key + "/final_E", fit.error_rate, 5));
        finals.push_back(fit.error_rate);
        s.metrics[Json::json_pointer(key + "/E_per_step")] = fit.error_rate_per_step;
        const auto pm = std::find(kPhaseMethods.begin(), kPhaseMethods.end(), m);
        if (level == 0.0 && pm != kPhaseMethods.end()) {
          DataBlock b{FitMethodName(m) + " " + gestures[g], {"step", "E"}, {}};
          for (size_t j = 0; j < fit.error_rate_per_step.size(); ++j) {
            // Log axis: an exact fit reaches E = 0, which is drawn at 1e-9.
            b.rows.push_back({static_cast<double>(j + 1), std::max(fit.error_rate_per_step[j], 1e-9)});
          }
          if (b.rows.empty()) b.rows.push_back({1, std::max(fit.error_rate, 1e-9)});
          blocks.push_back(b);
          steps_col[g] += (steps_col[g].empty() ? "" : " / ") + std::to_string(fit.error_rate_per_step.size());
          if (step_names[pm - kPhaseMethods.begin()].size() < fit.step_names.size()) {
            step_names[pm - kPhaseMethods.begin()] = fit.step_names;
          }
        }
      }
      const std::string key = "/" + FitMethodName(m) + "/" + LevelKey(level);
      s.metrics[Json::json_pointer(key + "/final_E_summary")] = SummaryToJson(Summarize(finals));
    }
  }
  for (size_t g = 0; g < gestures.size(); ++g) {
    rows[g].push_back(steps_col[g]);
    table.rows.push_back(rows[g]);
  }
  std::vector<std::string> paper_row = {"paper (Fig. 15)"};
  for (size_t i = 0; i + 2 < table.header.size(); ++i) paper_row.push_back(i == 0 ? "0.013 (real images)" : "-");
  paper_row.push_back("-");
  table.rows.push_back(paper_row);
  table.row_classes.assign(gestures.size(), "");
  table.row_classes.push_back("note");
  WriteDataFile(ctx.DataPath("fig15_error_rate.dat"), blocks);
  std::ostringstream p;
  p << "set multiplot layout 1,2 title 'Fig. 15: error rate E(j) (Eq. 20) after each adjustment step, noise-free "
       "markers'\nset xlabel 'adjustment step j'\nset ylabel 'E(j)'\nset logscale y\nset format y '10^{%L}'\n"
       "set key top right font ',8'\n";
  for (size_t m = 0; m < kPhaseMethods.size(); ++m) {
    p << "set title " << GnuplotQuote(FitMethodName(kPhaseMethods[m]) + " method") << "\nplot";
    for (size_t g = 0; g < gestures.size(); ++g) {
      p << (g ? "," : "") << " 'data/fig15_error_rate.dat' index " << m * gestures.size() + g
        << " using 1:2 with linespoints pt 7 ps 0.5 title " << GnuplotQuote(gestures[g]);
    }
    p << ", 0.013 with lines dt 2 lc rgb '#555555' title 'paper 0.013'\n";
  }
  p << "unset multiplot\n";
  s.figures.push_back({RenderGnuplotFigure(ctx.Dir(), {"fig15_error_rate", p.str(), 1300, 520}),
                       "Fig. 15: E(j) per adjustment step for the nine gestures (paper and exact methods); the "
                       "refined and generic methods are solvers without the paper's steps, so only their final E is "
                       "tabulated. E = 0 is drawn at 1e-9."});
  s.tables.push_back(table);
  for (size_t m = 0; m < kPhaseMethods.size(); ++m) {
    std::string names;
    for (const std::string& n : step_names[m]) names += (names.empty() ? "" : ", ") + n;
    s.paragraphs.push_back("Steps of the " + FitMethodName(kPhaseMethods[m]) + " method: " + names + ".");
  }
  s.paragraphs.push_back(
      "Each gesture is shown with the wrist at phi = (10, -15, 20) deg. The end-to-end variant (markers "
      "triangulated from rendered images) is in the end-to-end section.");
  return s;
}

ReportSection RunTimingTable(const ExperimentContext& ctx, const HandFitter& fitter) {
  ReportSection s;
  s.id = "timing";
  s.title = "Timing - per phase and in total, per method (markers)";
  const int n = ctx.options.quick ? 200 : 2000;
  HtmlTable t;
  t.caption = "Mean time per fit (us) over " + std::to_string(n) +
              " random poses with 5 mm uniform noise, one core; paper: about 12 s per fit on a Pentium-90, Lee & "
              "Kunii: about 45 min on an Iris workstation";
  t.header = {"method", "wrist", "fingers", "thumb", "refine", "total mean", "total median", "total p95",
              "speed-up over the paper's 12 s", "speed-up over Lee & Kunii's 45 min"};
  for (FitMethod m : kAllFitMethods) {
    FitOptions options;
    options.method = m;
    options.record_error_steps = false;
    double w = 0, f = 0, th = 0, r = 0;
    std::vector<double> totals;
    for (int i = 0; i < n; ++i) {
      Rng rng = RngForItem(ctx.options.seed ^ 0x7137, static_cast<uint64_t>(i));
      const HandPose truth = SampleTestPose(ctx.model, rng, DegToRad(30));
      const MarkerSet markers = PerturbMarkers(MarkersOf(ctx.model, truth), 5.0, ctx.options.marker_noise, rng);
      const FitResult fit = fitter.Fit(markers, options);
      w += fit.time.wrist_us;
      f += fit.time.fingers_us;
      th += fit.time.thumb_us;
      r += fit.time.refine_us;
      totals.push_back(fit.time.total_us);
    }
    const SummaryStats st = Summarize(totals);
    const std::string k = "/" + FitMethodName(m);
    t.rows.push_back({FitMethodName(m), Record(s.metrics, k + "/wrist_us", w / n, 2),
                      Record(s.metrics, k + "/fingers_us", f / n, 2), Record(s.metrics, k + "/thumb_us", th / n, 2),
                      Record(s.metrics, k + "/refine_us", r / n, 2), Record(s.metrics, k + "/total_mean_us", st.mean, 2),
                      Record(s.metrics, k + "/total_median_us", st.median, 2),
                      Record(s.metrics, k + "/total_p95_us", st.p95, 2),
                      Record(s.metrics, k + "/speedup_vs_paper", 12e6 / std::max(st.mean, 1e-3), 0) + "x",
                      Record(s.metrics, k + "/speedup_vs_lee_kunii", 45 * 60e6 / std::max(st.mean, 1e-3), 0) + "x"});
  }
  t.rows.push_back({"paper (Pentium-90)", "-", "-", "-", "-", "12000000", "-", "-", "1x", "225x"});
  t.rows.push_back({"Lee & Kunii (Iris)", "-", "-", "-", "-", "2700000000", "-", "-", "-", "1x"});
  t.row_classes = {"", "", "", "", "note", "note"};
  s.tables.push_back(t);
  s.metrics["fits_per_method"] = n;
  s.paragraphs.push_back(
      "Times are the fitter's own per-phase wall-clock measurements (FitResult::time). The machine is named in the "
      "header; a Pentium-90 (1994) is roughly four orders of magnitude slower per core than this one, so most of the "
      "speed-up is hardware, the rest is the closed-form finger solution. End-to-end frame times (render, detect, "
      "triangulate, fit) are in the end-to-end section.");
  return s;
}

ReportSection RunGestureRecognition(const ExperimentContext& ctx, const HandFitter& fitter,
                                    const GestureClassifier& classifier) {
  ReportSection s;
  s.id = "gestures";
  s.title = "Gesture recognition - nine gestures or none, confusion matrix per noise level (markers)";
  const int per_gesture = ctx.options.quick ? 15 : 100;
  const int none_samples = ctx.options.quick ? 30 : 200;
  constexpr double kJitterDeg = 5.0;
  constexpr double kWristDeg = 30.0;
  constexpr double kNoneMinDistanceDeg = 35.0;
  const std::array<double, 4> levels = {0.0, 2.5, 5.0, 7.5};
  const std::vector<std::string>& names = classifier.names();
  std::vector<HandPose> templates;
  for (const std::string& n : names) templates.push_back(LoadGesture(ctx.model, n));
  HtmlTable acc;
  acc.caption = "Accuracy over all samples (gestures and none), per method and marker noise (uniform per axis); "
                "target: 100 % noise-free, >= 99 % at 5 mm";
  acc.header = {"method"};
  for (double l : levels) acc.header.push_back(FormatNumber(l, 1) + " mm");
  std::vector<HtmlTable> matrices;
  // The four methods and the finger-prior variant: here the instances are jittered and the "none"
  // poses are far from every template, so this is where a prior that snaps to the templates would
  // show its cost.
  const std::vector<MethodVariant> variants = MethodVariants(templates, names);
  DataBlock plot{"accuracy (%) per noise level", {"noise_mm"}, {}};
  for (const MethodVariant& v : variants) plot.columns.push_back(v.name);
  std::vector<std::vector<double>> plot_rows(levels.size(), std::vector<double>(variants.size() + 1, 0.0));
  for (size_t li = 0; li < levels.size(); ++li) plot_rows[li][0] = levels[li];
  for (size_t mi = 0; mi < variants.size(); ++mi) {
    const std::string& method_name = variants[mi].name;
    std::vector<std::string> row = {method_name};
    for (size_t li = 0; li < levels.size(); ++li) {
      const FitOptions options = variants[mi].At(ctx.options.marker_noise, levels[li]);
      ConfusionMatrix cm(names);
      std::vector<double> none_distances;
      for (int g = -1; g < static_cast<int>(names.size()); ++g) {
        const int count = g < 0 ? none_samples : per_gesture;
        for (int i = 0; i < count; ++i) {
          Rng rng = RngForItem(ctx.options.seed ^ (0x6e57ull + 977 * li), static_cast<uint64_t>((g + 1) * 100000 + i));
          HandPose truth;
          if (g >= 0) {
            truth = JitterPose(ctx.model, templates[g], DegToRad(kJitterDeg), DegToRad(kWristDeg), rng);
          } else {
            // "none": a random valid pose clearly away from every gesture.
            do {
              truth = SampleTestPose(ctx.model, rng, DegToRad(kWristDeg));
            } while (classifier.Classify(truth).distance_deg < kNoneMinDistanceDeg);
          }
          const MarkerSet markers =
              PerturbMarkers(MarkersOf(ctx.model, truth), levels[li], ctx.options.marker_noise, rng);
          const FitResult fit = fitter.Fit(markers, options);
          cm.Add(g, classifier.Classify(fit.pose).index);
        }
      }
      const std::string key = "/" + method_name + "/" + LevelKey(levels[li]);
      s.metrics[Json::json_pointer(key + "/confusion")] = cm.ToJson();
      row.push_back(Record(s.metrics, key + "/accuracy_percent", 100.0 * cm.Accuracy(), 2) + " %");
      s.metrics[Json::json_pointer(key + "/gesture_accuracy_percent")] = 100.0 * cm.GestureAccuracy();
      plot_rows[li][mi + 1] = 100.0 * cm.Accuracy();
      if (method_name == "refined" || method_name == "paper" || method_name == kGesturePriorVariant) {
        matrices.push_back(cm.ToTable("Confusion matrix, " + method_name + " method, " +
                                      FormatNumber(levels[li], 1) + " mm marker noise (rows: truth)"));
      }
    }
    acc.rows.push_back(row);
  }
  plot.rows = plot_rows;
  WriteDataFile(ctx.DataPath("gesture_accuracy.dat"), {plot});
  std::ostringstream p;
  p << "set title 'Gesture recognition accuracy against marker noise (markers)'\nset xlabel 'noise (mm)'\n"
    << "set ylabel 'accuracy (%)'\nset yrange [*:100.5]\nset key bottom left\nplot";
  for (size_t m = 0; m < variants.size(); ++m) {
    p << (m ? "," : "") << " 'data/gesture_accuracy.dat' using 1:" << m + 2 << " with linespoints pt 7 title "
      << GnuplotQuote(variants[m].name);
  }
  p << ", 99 with lines dt 2 lc rgb '#555555' title 'target 99 %'\n";
  s.figures.push_back({RenderGnuplotFigure(ctx.Dir(), {"gesture_accuracy", p.str(), 800, 480}),
                       "Recognition accuracy per method and marker noise level"});
  s.tables.push_back(acc);
  for (const HtmlTable& t : matrices) s.tables.push_back(t);
  s.metrics["per_gesture_samples"] = per_gesture;
  s.metrics["none_samples"] = none_samples;
  s.metrics["rejection_threshold_deg"] = classifier.rejection_threshold_deg();
  s.metrics["min_template_distance_deg"] = classifier.MinTemplateDistanceDeg();
  s.paragraphs.push_back(
      "Classifier (reports/gesture_classifier.h): nearest gesture template in the space of the 14 independent finger "
      "angles (RMS difference, with each finger's summed flexion counted once more), rejected as 'none' beyond " +
      FormatNumber(classifier.rejection_threshold_deg(), 1) + " deg (the closest two templates are " +
      FormatNumber(classifier.MinTemplateDistanceDeg(), 1) + " deg apart). Samples: per gesture " +
      std::to_string(per_gesture) + " instances with every finger angle jittered by up to +-" +
      FormatNumber(kJitterDeg, 0) + " deg and the wrist rotated by up to +-" + FormatNumber(kWristDeg, 0) +
      " deg, plus " + std::to_string(none_samples) +
      " random valid poses at least " + FormatNumber(kNoneMinDistanceDeg, 0) +
      " deg from every template (truth 'none').");
  return s;
}

}  // namespace handfit
