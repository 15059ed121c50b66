#pragma once
// `handfit report`: runs every experiment and writes DIR/index.html, DIR/metrics.json, the PNG
// figures (gnuplot pngcairo), their data (DIR/data/*.dat) and scripts (DIR/plots/*.gp).
// docs/reports.md describes the sections, the metrics and how to regenerate a figure.

#include <optional>
#include <string>
#include <vector>

#include "reports/compare.h"
#include "reports/report_options.h"
#include "reports/targets.h"

namespace handfit {

struct ReportSummary {
  std::string index_html;  // path
  std::string metrics_json;
  int sections = 0;
  int unavailable_sections = 0;  // not selected (--only) or failed
  std::vector<std::string> failed_sections;  // an experiment threw: "fig13: <message>"
  std::vector<Target> targets;
  double run_time_s = 0.0;
  std::optional<Comparison> changes;  // against options.baseline, when given
};

// With options.baseline, the baseline and the bounds are read (and refused with an error naming
// them) before any experiment runs. Throws std::invalid_argument for bad options and std::runtime_error when the folder cannot be
// written or gnuplot is missing. An experiment that fails is shown as such on the page and
// listed in failed_sections; the others still run.
ReportSummary RunReport(const ReportOptions& options);

}  // namespace handfit
