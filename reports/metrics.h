#pragma once
// Numbers into metrics.json and into table cells: a compute step records a number at a JSON
// pointer, a present step formats the cell from the same place, so a table and metrics.json
// cannot disagree.

#include <string>
#include <vector>

#include "core/json_io.h"
#include "gestures/gesture_classifier.h"
#include "reports/html_writer.h"

namespace handfit {

// Short noise-level key for metrics.json ("L7.5mm"; a bare number would become an array index).
std::string LevelKey(double level_mm);

// A number formatted for a table and recorded in `metrics` at the JSON pointer `key`
// ("/noise/exact/7.5/wrist_max_deg"): the table and metrics.json cannot disagree.
std::string Record(Json& metrics, const std::string& key, double value, int digits);
// A table cell "median / p95 / max" with two decimals.
struct SummaryStats;  // reports/stats.h
std::string MedianP95Max(const SummaryStats& st);
// The summary statistics of `values` recorded at `key` (reports/stats.h SummaryToJson), and their
// MedianP95Max cell.
std::string RecordStats(Json& metrics, const std::string& key, const std::vector<double>& values);

// The value at JSON pointer `key` of `metrics` (throws Json::out_of_range when it is missing).
const Json& MetricAt(const Json& metrics, const std::string& key);

// A table cell: the number at JSON pointer `key` of `metrics` with `digits` decimals ("n/a" for
// null, which is how metrics.json stores a non-finite value). Throws std::out_of_range naming a
// missing key.
std::string Cell(const Json& metrics, const std::string& key, int digits);

// The "median / p95 / max" cell (MedianP95Max) of the summary statistics at `key`.
std::string StatsCell(const Json& metrics, const std::string& key);

// A confusion matrix as a table: a row per true label, the counts and the recall.
HtmlTable ConfusionTable(const ConfusionMatrix& matrix, const std::string& caption);

}  // namespace handfit
