// handfit compare: a report's metrics against the regression bounds and a baseline run.

#include <iostream>
#include <memory>
#include <optional>
#include <string>
#include <vector>

#include "apps/commands.h"
#include "core/check.h"
#include "core/json_io.h"
#include "reports/compare.h"

namespace handfit::cli {
namespace {

// The exit codes: scripts tell a regression from a comparison that could not be made.
constexpr int kExitBoundCrossed = 1;
constexpr int kExitBadInput = 2;

struct CompareArgs {
  std::vector<std::string> runs;  // [OLD] NEW
  std::string thresholds = DefaultThresholdsFile();
  bool all = false;
  double rel_tol = CompareOptions{}.same_rel_tol;
};

// Prints the comparison; returns whether a bound was crossed or a bounded metric is missing.
bool RunCompare(const CompareArgs& args) {
  HANDFIT_CHECK(args.runs.size() == 1 || args.runs.size() == 2,
                "compare: expected [OLD] NEW (one or two report folders or metrics.json files), got "
                    << args.runs.size());
  CompareOptions options;
  options.same_rel_tol = args.rel_tol;
  options.Check();
  const Thresholds thresholds = ReadThresholds(args.thresholds);
  const Json current = ReadReportMetrics(args.runs.back());
  std::optional<Json> baseline;
  if (args.runs.size() == 2) baseline = ReadReportMetrics(args.runs.front());
  const Comparison comparison =
      CompareMetrics(baseline ? &*baseline : nullptr, current, thresholds, options);
  std::cout << "bounds: " << thresholds.path << "; baseline: "
            << (baseline ? args.runs.front() : std::string("the values the bounds were set from")) << "; current: "
            << args.runs.back() << "\n"
            << FormatComparison(comparison, args.all);
  return comparison.Failed();
}

}  // namespace

void RegisterCompareCommand(CLI::App& app) {
  auto args = std::make_shared<CompareArgs>();
  CLI::App* cmd = app.add_subcommand(
      "compare",
      "Compare a report's metrics (NEW: a report folder or its metrics.json) with the regression bounds and with "
      "a baseline run (OLD; without it, the values the bounds were set from): every bounded metric beside its "
      "baseline and bound, marked same / better / WORSE / CROSSED / MISSING. Exit 0 when every bound holds, 1 "
      "when one is crossed or a bounded metric is missing, 2 when an input cannot be read");
  cmd->add_option("runs", args->runs, "[OLD] NEW: report folders or metrics.json files")->required()->expected(1, 2);
  cmd->add_option("--thresholds", args->thresholds, "the regression bounds (handfit.report_thresholds/1)")
      ->capture_default_str();
  cmd->add_flag("--all", args->all, "list every bound, also those unchanged from the baseline");
  cmd->add_option("--rel-tol", args->rel_tol,
                  "values closer than this share of their magnitude are the same")
      ->capture_default_str();
  cmd->callback([args] {
    bool failed = false;
    try {
      failed = RunCompare(*args);
    } catch (const std::exception& e) {
      std::cerr << "handfit: error: " << e.what() << "\n";
      throw CLI::RuntimeError(kExitBadInput);
    }
    if (failed) throw CLI::RuntimeError(kExitBoundCrossed);
  });
}

}  // namespace handfit::cli
