#pragma once
// The regression check: a report's metrics.json against the versioned regression bounds
// (tests/reports/report_thresholds.json, format handfit.report_thresholds/1) and against a
// baseline run. `handfit compare` and the quick-report test both use it (docs/reports.md,
// "Regression check").
//
// A bound row names one metric by JSON pointer and gives `max` (an error: lower is better) or
// `min` (an accuracy: higher is better), with the value it was set from (`measured`). The bounds
// were set on the quick run with seed 1; on other runs they are indicative only.

#include <optional>
#include <string>
#include <vector>

#include "core/json_io.h"
#include "reports/html_writer.h"

namespace handfit {

struct ThresholdRow {
  std::string pointer;            // into metrics.json, e.g. "/sections/fig13/all/paper_mean_deg"
  std::optional<double> max;      // the metric must stay <= max
  std::optional<double> min;      // ... or >= min
  std::optional<double> measured; // the value the bound was set from
};

struct Thresholds {
  std::string path;     // where they were read from, for messages
  std::string mode;     // "quick"
  long long seed = -1;  // the seed the bounds were measured with
  std::vector<ThresholdRow> rows;
};

// The versioned bounds of the source tree the library was built from.
inline std::string DefaultThresholdsFile() { return HANDFIT_SOURCE_DIR "/tests/reports/report_thresholds.json"; }

// Parses a handfit.report_thresholds/1 document. Throws std::invalid_argument naming `path`, the
// row and the key for anything malformed (no pointer, neither max nor min, a non-number bound,
// a pointer JSON cannot parse, a pointer listed twice).
Thresholds ParseThresholds(const Json& document, const std::string& path);
Thresholds ReadThresholds(const std::string& path);

// Reads a report's metrics: `path` is a metrics.json file or a report folder holding one.
// Throws std::runtime_error / std::invalid_argument naming the path when it is missing, not JSON
// or not a handfit.report_metrics/1 document.
Json ReadReportMetrics(const std::string& path);

enum class BoundStatus { kWithin, kCrossed, kMissing, kNotANumber };

struct BoundCheck {
  ThresholdRow row;
  std::optional<double> value;  // the metric, when present and a number
  BoundStatus status = BoundStatus::kMissing;
  // How far the value is inside its bound, in the metric's unit (max - value, or value - min):
  // negative when crossed. Only with a value.
  std::optional<double> margin;
};

// Every row of `thresholds` against `metrics`. A metric that is absent is kMissing; null, a string or
// an object is kNotANumber; NaN is kNotANumber too (it meets no bound).
std::vector<BoundCheck> CheckThresholds(const Json& metrics, const Thresholds& thresholds);

// How the current value moved from the baseline, in the bound's sense of better.
enum class Change { kSame, kBetter, kWorse, kNoBaseline, kNoValue };

struct MetricComparison {
  BoundCheck check;
  std::optional<double> baseline;
  Change change = Change::kNoValue;
};

struct CompareOptions {
  // Values whose difference is at most this share of the larger magnitude count as the same
  // (the report is deterministic: 0 would do on one machine; rounding differs across compilers).
  double same_rel_tol = 1e-9;
  void Check() const;
};

struct Comparison {
  std::string path;  // of the thresholds
  std::vector<MetricComparison> rows;  // in the thresholds' order
  int within = 0, crossed = 0, missing = 0, worse = 0, better = 0;
  std::vector<std::string> notes;  // e.g. "current: a full run; the bounds were set on quick runs"
  // True when a bound is crossed or a bounded metric is missing or not a number.
  bool Failed() const { return crossed + missing > 0; }
};

// `current` against the bounds and against `baseline` (a metrics document; nullptr: the values the
// bounds were set from).
Comparison CompareMetrics(const Json* baseline, const Json& current, const Thresholds& thresholds,
                          const CompareOptions& options = {});

// The comparison as a plain-text table (one row per bound: mark, metric, baseline, current, change,
// bound, margin) with a summary line. `all` lists the unchanged rows too.
std::string FormatComparison(const Comparison& comparison, bool all);

// The page's "changes since the baseline" section: the summary, the notes, and a table of every
// row that is not the same as in the baseline (`baseline_name` names the baseline run).
ReportSection ChangesSection(const Comparison& comparison, const std::string& baseline_name);

// "N bounds: W within, C crossed, ...": one line.
std::string ComparisonSummary(const Comparison& comparison);

// "same", "better", "WORSE", "CROSSED", "MISSING", ...: the mark a row gets in the table.
std::string ComparisonMark(const MetricComparison& row);

}  // namespace handfit
