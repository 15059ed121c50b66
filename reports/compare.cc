#include "reports/compare.h"

#include <algorithm>
#include <cmath>
#include <cstdio>
#include <filesystem>
#include <set>
#include <sstream>

#include "core/check.h"

namespace handfit {
namespace {

constexpr const char* kThresholdsFormat = "handfit.report_thresholds/1";
constexpr const char* kMetricsFormat = "handfit.report_metrics/1";

std::optional<double> OptionalBound(const Json& row, const char* key, const std::string& context) {
  if (!row.contains(key)) return std::nullopt;
  const Json& v = row.at(key);
  HANDFIT_CHECK(v.is_number(), context << ": '" << key << "' must be a number, got " << v.dump());
  const double bound = v.get<double>();
  HANDFIT_CHECK(std::isfinite(bound), context << ": '" << key << "' must be finite, got " << v.dump());
  return bound;
}

ThresholdRow ParseRow(const Json& row, const std::string& context) {
  CheckKnownKeys(row, {"pointer", "measured", "max", "min", "e2e"}, context);
  HANDFIT_CHECK(row.contains("pointer") && row.at("pointer").is_string(),
                context << ": 'pointer' (a JSON pointer string into metrics.json) is missing");
  ThresholdRow out;
  out.pointer = row.at("pointer").get<std::string>();
  try {
    (void)Json::json_pointer(out.pointer);
  } catch (const Json::exception& e) {
    HANDFIT_CHECK(false, context << ": pointer '" << out.pointer << "' is not a JSON pointer: " << e.what());
  }
  out.max = OptionalBound(row, "max", context);
  out.min = OptionalBound(row, "min", context);
  out.measured = OptionalBound(row, "measured", context);
  HANDFIT_CHECK(out.max.has_value() != out.min.has_value(),
                context << " (" << out.pointer << "): needs exactly one of 'max' and 'min'");
  return out;
}

// The number at `pointer`, if `document` has one there.
std::optional<double> NumberAt(const Json& document, const std::string& pointer) {
  const Json::json_pointer p(pointer);
  if (!document.contains(p)) return std::nullopt;
  const Json& v = document.at(p);
  if (!v.is_number()) return std::nullopt;
  const double value = v.get<double>();
  if (!std::isfinite(value)) return std::nullopt;
  return value;
}

std::string Describe(const Json& metrics, const char* who) {
  std::string out = std::string(who) + ": ";
  out += metrics.contains("version") && metrics["version"].is_string() ? metrics["version"].get<std::string>() : "?";
  out += metrics.value("quick", false) ? ", quick" : ", full";
  if (metrics.contains("seed") && metrics["seed"].is_number()) out += ", seed " + metrics["seed"].dump();
  return out;
}

// Notes on runs the bounds were not set on: their numbers are not comparable with the bounds.
void AddRunNotes(const Json& metrics, const char* who, const Thresholds& t, std::vector<std::string>& notes) {
  const bool quick = metrics.value("quick", false);
  const bool same_seed = metrics.contains("seed") && metrics["seed"].is_number() &&
                         metrics["seed"].get<long long>() == t.seed;
  if ((t.mode == "quick") != quick || !same_seed) {
    notes.push_back(Describe(metrics, who) + " run; the bounds were set on " + t.mode + " runs with seed " +
                    std::to_string(t.seed) + ", so against them its numbers are indicative only");
  }
  if (metrics.contains("failed_sections") && metrics["failed_sections"].is_array() &&
      !metrics["failed_sections"].empty()) {
    notes.push_back(std::string(who) + ": failed sections " + metrics["failed_sections"].dump());
  }
}

Change ChangeOf(const ThresholdRow& row, std::optional<double> baseline, std::optional<double> current,
                double rel_tol) {
  if (!current) return Change::kNoValue;
  if (!baseline) return Change::kNoBaseline;
  const double scale = std::max(std::abs(*baseline), std::abs(*current));
  if (std::abs(*current - *baseline) <= rel_tol * scale) return Change::kSame;
  const bool lower_is_better = row.max.has_value();
  return (*current < *baseline) == lower_is_better ? Change::kBetter : Change::kWorse;
}

std::string Number(std::optional<double> v) {
  if (!v) return "-";
  char buffer[32];
  std::snprintf(buffer, sizeof(buffer), "%.6g", *v);
  return buffer;
}

std::string SignedNumber(double v) {
  char buffer[32];
  std::snprintf(buffer, sizeof(buffer), "%+.4g", v);
  return buffer;
}

}  // namespace

Thresholds ParseThresholds(const Json& document, const std::string& path) {
  HANDFIT_CHECK(document.is_object(), path << ": expected a " << kThresholdsFormat << " object, got "
                                          << document.type_name());
  HANDFIT_CHECK(document.value("format", std::string()) == kThresholdsFormat,
                path << ": not a " << kThresholdsFormat << " file (format "
                     << (document.contains("format") ? document["format"].dump() : "missing") << ")");
  HANDFIT_CHECK(document.contains("thresholds") && document["thresholds"].is_array(),
                path << ": 'thresholds' (the list of bounds) is missing or not a list");
  Thresholds out;
  out.path = path;
  out.mode = document.value("mode", std::string("quick"));
  if (document.contains("seed")) {
    HANDFIT_CHECK(document["seed"].is_number_integer(), path << ": 'seed' must be an integer, got "
                                                             << document["seed"].dump());
    out.seed = document["seed"].get<long long>();
  }
  std::set<std::string> seen;
  const Json& rows = document["thresholds"];
  for (size_t i = 0; i < rows.size(); ++i) {
    out.rows.push_back(ParseRow(rows[i], path + ": thresholds[" + std::to_string(i) + "]"));
    HANDFIT_CHECK(seen.insert(out.rows.back().pointer).second,
                  path << ": thresholds[" << i << "]: pointer " << out.rows.back().pointer << " is listed twice");
  }
  HANDFIT_CHECK(!out.rows.empty(), path << ": 'thresholds' is empty");
  return out;
}

Thresholds ReadThresholds(const std::string& path) { return ParseThresholds(ReadJsonFile(path), path); }

Json ReadReportMetrics(const std::string& path) {
  std::string file = path;
  if (std::filesystem::is_directory(path)) {
    file = (std::filesystem::path(path) / "metrics.json").string();
    HANDFIT_CHECK(std::filesystem::exists(file),
                  "report folder '" << path << "' has no metrics.json (is it the --out of a handfit report?)");
  }
  const Json metrics = ReadJsonFile(file);
  HANDFIT_CHECK(metrics.is_object() && metrics.value("format", std::string()) == kMetricsFormat,
                "'" << file << "' is not a " << kMetricsFormat << " file (format "
                    << (metrics.is_object() && metrics.contains("format") ? metrics["format"].dump() : "missing")
                    << ")");
  HANDFIT_CHECK(metrics.contains("sections") && metrics["sections"].is_object(),
                "'" << file << "' has no 'sections' object");
  return metrics;
}

std::vector<BoundCheck> CheckThresholds(const Json& metrics, const Thresholds& thresholds) {
  std::vector<BoundCheck> out;
  for (const ThresholdRow& row : thresholds.rows) {
    BoundCheck check;
    check.row = row;
    const Json::json_pointer p(row.pointer);
    if (!metrics.contains(p)) {
      check.status = BoundStatus::kMissing;
    } else if (!(check.value = NumberAt(metrics, row.pointer))) {
      check.status = BoundStatus::kNotANumber;
    } else {
      check.margin = row.max ? *row.max - *check.value : *check.value - *row.min;
      check.status = *check.margin >= 0.0 ? BoundStatus::kWithin : BoundStatus::kCrossed;
    }
    out.push_back(check);
  }
  return out;
}

void CompareOptions::Check() const {
  HANDFIT_CHECK(std::isfinite(same_rel_tol) && same_rel_tol >= 0.0 && same_rel_tol < 1.0,
                "compare: relative tolerance " << ExactNumber(same_rel_tol) << " outside [0, 1)");
}

Comparison CompareMetrics(const Json* baseline, const Json& current, const Thresholds& thresholds,
                          const CompareOptions& options) {
  options.Check();
  Comparison out;
  out.path = thresholds.path;
  if (baseline != nullptr) AddRunNotes(*baseline, "baseline", thresholds, out.notes);
  AddRunNotes(current, "current", thresholds, out.notes);
  for (const BoundCheck& check : CheckThresholds(current, thresholds)) {
    MetricComparison row;
    row.check = check;
    row.baseline = baseline != nullptr ? NumberAt(*baseline, check.row.pointer) : check.row.measured;
    row.change = ChangeOf(check.row, row.baseline, check.value, options.same_rel_tol);
    out.within += check.status == BoundStatus::kWithin;
    out.crossed += check.status == BoundStatus::kCrossed;
    out.missing += check.status == BoundStatus::kMissing || check.status == BoundStatus::kNotANumber;
    out.worse += row.change == Change::kWorse;
    out.better += row.change == Change::kBetter;
    out.rows.push_back(row);
  }
  return out;
}

std::string ComparisonSummary(const Comparison& c) {
  return StrCat(c.rows.size(), " bounds: ", c.within, " within, ", c.crossed, " crossed, ", c.missing,
                " missing or not a number; against the baseline ", c.worse, " worse, ", c.better, " better");
}

ReportSection ChangesSection(const Comparison& comparison, const std::string& baseline_name) {
  ReportSection s;
  s.id = "changes";
  s.title = "Changes since the baseline";
  s.paragraphs.push_back("This run against " + baseline_name + " and the regression bounds (" +
                         comparison.path + "): " + ComparisonSummary(comparison) + ".");
  for (const std::string& note : comparison.notes) s.paragraphs.push_back("Note: " + note + ".");
  HtmlTable table;
  table.caption = "Bounded metrics that are not the same as in the baseline (margin: how far inside its bound, in "
                  "the metric's unit; negative when crossed)";
  table.header = {"mark", "metric", "baseline", "this run", "change", "bound", "margin"};
  for (const MetricComparison& row : comparison.rows) {
    const std::string mark = ComparisonMark(row);
    if (mark == "same") continue;
    const ThresholdRow& t = row.check.row;
    table.rows.push_back({mark, t.pointer, Number(row.baseline), Number(row.check.value),
                          row.baseline && row.check.value ? SignedNumber(*row.check.value - *row.baseline) : "-",
                          (t.max ? "<= " : ">= ") + Number(t.max ? t.max : t.min), Number(row.check.margin)});
    table.row_classes.push_back(mark == "better" ? "met" : (mark == "no-baseline" ? "note" : "missed"));
  }
  if (table.rows.empty()) s.paragraphs.push_back("Every bounded metric is the same as in the baseline.");
  else s.tables.push_back(table);
  return s;
}

std::string ComparisonMark(const MetricComparison& row) {
  switch (row.check.status) {
    case BoundStatus::kMissing: return "MISSING";
    case BoundStatus::kNotANumber: return "NOT-A-NUMBER";
    case BoundStatus::kCrossed: return "CROSSED";
    case BoundStatus::kWithin: break;
  }
  switch (row.change) {
    case Change::kSame: return "same";
    case Change::kBetter: return "better";
    case Change::kWorse: return "WORSE";
    case Change::kNoBaseline: return "no-baseline";
    case Change::kNoValue: break;
  }
  return "?";
}

std::string FormatComparison(const Comparison& comparison, bool all) {
  std::ostringstream out;
  char line[512];
  std::snprintf(line, sizeof(line), "%-12s %-72s %12s %12s %10s %14s %10s\n", "mark", "metric", "baseline", "current",
                "change", "bound", "margin");
  out << line;
  int hidden = 0;
  for (const MetricComparison& row : comparison.rows) {
    const std::string mark = ComparisonMark(row);
    if (!all && mark == "same") {
      ++hidden;
      continue;
    }
    const ThresholdRow& t = row.check.row;
    const std::string bound = (t.max ? "<= " : ">= ") + Number(t.max ? t.max : t.min);
    const std::string change = row.baseline && row.check.value ? SignedNumber(*row.check.value - *row.baseline) : "-";
    std::snprintf(line, sizeof(line), "%-12s %-72s %12s %12s %10s %14s %10s\n", mark.c_str(), t.pointer.c_str(),
                  Number(row.baseline).c_str(), Number(row.check.value).c_str(), change.c_str(), bound.c_str(),
                  Number(row.check.margin).c_str());
    out << line;
  }
  if (hidden > 0) out << "(" << hidden << " rows unchanged from the baseline not shown; --all lists them)\n";
  for (const std::string& note : comparison.notes) out << "note: " << note << "\n";
  out << ComparisonSummary(comparison) << "\n";
  return out.str();
}

}  // namespace handfit
