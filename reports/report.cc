#include "reports/report.h"

#include <functional>
#include <stdexcept>

#include "core/json_io.h"
#include "reports/gesture_classifier.h"
#include "reports/gnuplot.h"
#include "reports/html_writer.h"
#include "reports/machine_info.h"

#ifdef HANDFIT_REPORTS_HAVE_FITTER
#include "reports/experiments.h"
#endif
#ifdef HANDFIT_REPORTS_HAVE_E2E
#include "reports/e2e_experiments.h"
#endif

namespace handfit {
namespace {

ReportSection Unavailable(const std::string& id, const std::string& title, const std::string& why) {
  ReportSection s;
  s.id = id;
  s.title = title;
  s.unavailable = why;
  return s;
}

// Runs one experiment; a throw becomes a failed section (the page says what failed).
ReportSection Guarded(const ProgressLog& log, const std::string& id, const std::string& title,
                      const std::function<ReportSection()>& run, std::vector<std::string>& failed) {
  log.Line(id + ": start");
  try {
    ReportSection s = run();
    log.Line(id + ": done");
    return s;
  } catch (const std::exception& e) {
    log.Line(id + ": FAILED: " + e.what());
    failed.push_back(id + ": " + e.what());
    return Unavailable(id, title, std::string("the experiment failed: ") + e.what());
  }
}

}  // namespace

bool ReportHasFitter() {
#ifdef HANDFIT_REPORTS_HAVE_FITTER
  return true;
#else
  return false;
#endif
}

bool ReportHasEndToEnd() {
#ifdef HANDFIT_REPORTS_HAVE_E2E
  return true;
#else
  return false;
#endif
}

ReportSummary RunReport(const ReportOptions& options) {
  options.Check();
  if (!GnuplotAvailable()) {
    throw std::runtime_error(
        "report: gnuplot with the pngcairo terminal is not installed; run scripts/install-deps.sh (gnuplot-nox)");
  }
  const ProgressLog log;
  std::filesystem::create_directories(options.out_dir / "data");
  log.Line("writing the report to " + options.out_dir.string() + (options.quick ? " (quick)" : " (full)") +
           ", seed " + std::to_string(options.seed));
  const HandModel model;
  const ExperimentContext ctx{model, options, log};
  std::vector<ReportSection> sections;
  ReportSummary summary;
#ifdef HANDFIT_REPORTS_HAVE_FITTER
  const HandFitter fitter(model);
  const GestureClassifier classifier = GestureClassifier::FromGestureFiles(model, kDefaultGestureRejectionDeg);
  auto run = [&](const std::string& id, const std::string& title, const std::function<ReportSection()>& f) {
    if (!options.Selected(id)) {
      sections.push_back(Unavailable(id, title, "not selected (--only)"));
      return;
    }
    sections.push_back(Guarded(log, id, title, f, summary.failed_sections));
  };
  run("fig3", "Fig. 3", [&] { return RunSolutionFunctionFigures(ctx, fitter); });
  run("fig12", "Fig. 12", [&] { return RunReachableRegionFigure(ctx, fitter); });
  run("fig13", "Fig. 13", [&] { return RunIkAccuracyFigure(ctx, fitter); });
  run("noise", "Figs. 9-11", [&] { return RunMarkerNoiseFigures(ctx, fitter); });
  run("fig15", "Fig. 15", [&] { return RunErrorRateFigure(ctx, fitter); });
  run("timing", "Timing", [&] { return RunTimingTable(ctx, fitter); });
  run("gestures", "Gesture recognition", [&] { return RunGestureRecognition(ctx, fitter, classifier); });
  run("tracking", "Tracking", [&] { return RunTrackingExperiment(ctx, fitter); });
#ifdef HANDFIT_REPORTS_HAVE_E2E
  for (ReportSection& s : RunEndToEndSections(ctx, fitter, classifier, summary.failed_sections)) {
    sections.push_back(std::move(s));
  }
#else
  sections.push_back(Unavailable("e2e", "End to end (render, detect, triangulate, fit)",
                                 "end-to-end sections unavailable: the renderer, vision or scenes stage was not built "
                                 "when this binary was compiled"));
#endif
#else
  sections.push_back(Unavailable("experiments", "Experiments",
                                 "every experiment needs the fitter stage (fitter/), which was not built when this "
                                 "binary was compiled"));
#endif
  Json metrics = Json::object();
  for (const ReportSection& s : sections) {
    if (!s.metrics.empty()) metrics[s.id] = s.metrics;
    if (!s.unavailable.empty()) ++summary.unavailable_sections;
  }
  summary.targets = CollectTargets(metrics);
  ReportSection targets;
  targets.id = "targets";
  targets.title = "Where the numbers should land";
  targets.tables.push_back(TargetsTable(summary.targets));
  const Json noise_per_gesture = NoiseGestureTargets(metrics);
  if (!noise_per_gesture.empty()) targets.tables.push_back(NoiseGestureTargetsTable(noise_per_gesture));
  targets.paragraphs.push_back(
      "The issue's list of expected results, each with the number measured in this run and how far it is from its "
      "target. Rows marked MISSED are reported as measured, not hidden.");
  sections.insert(sections.begin(), targets);

  const MachineInfo machine = ReadMachineInfo();
  ReportMeta meta;
  meta.seed = options.seed;
  meta.quick = options.quick;
  meta.version = HandfitVersion();
  meta.cpu_model = machine.cpu_model;
  meta.cores = machine.cores;
  meta.date_utc = IsoDateUtcNow();
  meta.command = options.command;
  summary.run_time_s = log.ElapsedS();
  meta.run_time_s = summary.run_time_s;

  Json out = Json::object();
  out["format"] = "handfit.report_metrics/1";
  out["seed"] = options.seed;
  out["quick"] = options.quick;
  out["marker_noise"] = NoiseDistributionName(options.marker_noise);
  out["version"] = meta.version;
  out["machine"] = {{"cpu_model", machine.cpu_model}, {"cores", machine.cores}};
  out["date_utc"] = meta.date_utc;
  out["run_time_s"] = summary.run_time_s;
  out["targets"] = TargetsToJson(summary.targets);
  out["targets_per_gesture"] = noise_per_gesture;
  out["failed_sections"] = summary.failed_sections;
  out["sections"] = metrics;
  summary.metrics_json = (options.out_dir / "metrics.json").string();
  WriteJsonFile(summary.metrics_json, out);
  summary.index_html = (options.out_dir / "index.html").string();
  WriteTextFile(summary.index_html, RenderReportHtml(meta, sections));
  summary.sections = static_cast<int>(sections.size());
  log.Line("wrote " + summary.index_html + " and " + summary.metrics_json);
  return summary;
}

}  // namespace handfit
