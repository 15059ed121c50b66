#include "reports/report.h"

#include <algorithm>
#include <filesystem>
#include <memory>
#include <stdexcept>

#include "core/json_io.h"
#include "core/palette.h"
#include "reports/gnuplot.h"
#include "reports/html_writer.h"
#include "reports/machine_info.h"
#include "reports/registry.h"
#include "reports/section_leads.h"

namespace handfit {
namespace {

ReportSection Unavailable(const std::string& id, const std::string& title, const std::string& why) {
  ReportSection s;
  s.id = id;
  s.title = title;
  s.unavailable = why;
  return s;
}

// Runs one experiment of the registry: compute, then present. A throw in either becomes a failed
// section (the page says what failed); the others still run.
ReportSection RunExperiment(const ProgressLog& log, const Experiment& e, const ExperimentInputs& in,
                            std::vector<std::string>& failed) {
  log.Line(e.id + ": start");
  try {
    const ExperimentData data = e.compute(in);
    ReportSection s = e.present(in, data);
    s.id = e.id;
    s.metrics = data.metrics;
    if (s.lead.empty()) s.lead = SectionLead(e.id, data.metrics);
    log.Line(e.id + ": done");
    return s;
  } catch (const std::exception& ex) {
    log.Line(e.id + ": FAILED: " + ex.what());
    failed.push_back(e.id + ": " + ex.what());
    return Unavailable(e.id, e.title, std::string("the experiment failed: ") + ex.what());
  }
}

// Every experiment of the registry in page order (the unselected ones as "not selected").
std::vector<ReportSection> RunExperiments(const ExperimentInputs& in, std::vector<std::string>& failed) {
  std::vector<ReportSection> sections;
  for (const Experiment& e : ReportExperiments()) {
    if (!in.ctx.options.Selected(e.id)) {
      sections.push_back(Unavailable(e.id, e.title, "not selected (--only)"));
      continue;
    }
    sections.push_back(RunExperiment(in.ctx.log, e, in, failed));
  }
  return sections;
}

// The five figures shown near the top: the paper's Fig. 10 and the noise sweep (what the markers
// allow), one Fig. 14 overlay (the fit end to end), the tracking series (what frames add) and the
// hands section's unmarked joints (what a calibrated hand gives). Those of sections that ran.
std::vector<HeadlineFigure> HeadlineFigures(const std::vector<ReportSection>& sections) {
  const std::vector<std::pair<std::string, std::string>> wanted = {{"noise", "fig10_wrist_errors.png"},
                                                                   {"noise", "noise_sweep.png"},
                                                                   {"fig14", "fig14/"},
                                                                   {"tracking", "tracking_series.png"},
                                                                   {"hands", "hands_unmarked.png"}};
  std::vector<HeadlineFigure> out;
  for (const auto& want : wanted) {
    const std::string& prefix = want.second;
    for (const ReportSection& s : sections) {
      if (s.id != want.first) continue;
      const auto starts = [&prefix](const HtmlFigure& fig) { return fig.src.rfind(prefix, 0) == 0; };
      const auto f = std::find_if(s.figures.begin(), s.figures.end(), starts);
      const auto v = std::find_if(s.views.begin(), s.views.end(), starts);
      if (f != s.figures.end()) {
        out.push_back({want.first, *f});
      } else if (v != s.views.end()) {
        out.push_back({want.first, *v});
      }
    }
  }
  return out;
}

// Copies the 3-D viewer (assets/fetch-model-viewer.sh) next to the page when a section has a 3-D
// view; without it the page's views say how to get it.
void CopyViewer(const ProgressLog& log, const std::filesystem::path& out_dir,
                const std::vector<ReportSection>& sections) {
  const bool has_models =
      std::any_of(sections.begin(), sections.end(), [](const ReportSection& s) { return !s.models.empty(); });
  if (!has_models) return;
  const std::filesystem::path fetched = std::filesystem::path(HANDFIT_ASSETS_DIR) / "external" / "model-viewer";
  if (!std::filesystem::exists(fetched / kModelViewerScript)) {
    log.Line("3-D views: the viewer was not fetched (assets/fetch-model-viewer.sh); the page says so");
    return;
  }
  const auto overwrite = std::filesystem::copy_options::overwrite_existing;
  std::filesystem::copy_file(fetched / kModelViewerScript, out_dir / kModelViewerScript, overwrite);
  std::filesystem::copy_file(fetched / "LICENSE", out_dir / "model-viewer-LICENSE.txt", overwrite);
}

}  // namespace

ReportSummary RunReport(const ReportOptions& options) {
  options.Check();
  if (!GnuplotAvailable()) {
    throw std::runtime_error(
        "report: gnuplot with the pngcairo terminal is not installed; run scripts/install-deps.sh (gnuplot-nox)");
  }
  std::optional<Json> baseline;
  std::optional<Thresholds> thresholds;
  if (!options.baseline.empty()) {  // read first: a bad path should not cost a whole run
    baseline = ReadReportMetrics(options.baseline);
    thresholds = ReadThresholds(options.thresholds_file.empty() ? DefaultThresholdsFile() : options.thresholds_file);
  }
  const ProgressLog log;
  std::filesystem::create_directories(options.out_dir / "data");
  log.Line("writing the report to " + options.out_dir.string() + (options.quick ? " (quick)" : " (full)") +
           ", seed " + std::to_string(options.seed));
  const HandModel model(options.hand_shape, HandScale(), options.hand_side);
  const ExperimentContext ctx{model, options, log};
  ReportSummary summary;
  const HandFitter fitter(model);
  const GestureClassifier classifier = GestureClassifier::FromGestureFiles(model, kDefaultGestureRejectionDeg);
  // One renderer and detector for the end-to-end experiments, when OSMesa can make a context.
  std::unique_ptr<Renderer> renderer = OsMesaAvailable() ? std::make_unique<Renderer>() : nullptr;
  const MarkerDetector detector(DefaultPalette());
  const ExperimentInputs inputs{ctx, fitter, classifier, renderer.get(), &detector};
  std::vector<ReportSection> sections = RunExperiments(inputs, summary.failed_sections);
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
  targets.front = true;
  targets.paragraphs.push_back(
      "Each target with the number measured in this run and its margin. Rows marked MISSED are reported as "
      "measured, not hidden; 'not measured in this mode' marks a target that this run's smaller sample (--quick) "
      "cannot judge, with the measurement shown (a run without --quick judges it).");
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
  meta.targets_counts = TargetCounts(summary.targets);
  meta.headline = HeadlineFigures(sections);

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
  if (baseline) {
    summary.changes = CompareMetrics(&*baseline, out, *thresholds);
    sections.insert(sections.begin(), ChangesSection(*summary.changes, options.baseline));
    sections.front().front = true;
  }
  CopyViewer(log, options.out_dir, sections);
  summary.index_html = (options.out_dir / "index.html").string();
  WriteTextFile(summary.index_html, RenderReportHtml(meta, sections));
  summary.sections = static_cast<int>(sections.size());
  log.Line("wrote " + summary.index_html + " and " + summary.metrics_json);
  return summary;
}

}  // namespace handfit
