#include "reports/metrics.h"

#include <cmath>
#include <limits>
#include <stdexcept>

#include "core/check.h"
#include "reports/stats.h"

namespace handfit {

std::string LevelKey(double level_mm) {
  // Appended piecewise: GCC 12 warns (-Wrestrict, a false positive) on "L" + std::string.
  std::string key = "L";
  key.append(FormatNumber(level_mm, 1));
  key.append("mm");
  return key;
}

std::string MedianP95Max(const SummaryStats& st) {
  return FormatNumber(st.median, 2) + " / " + FormatNumber(st.p95, 2) + " / " + FormatNumber(st.max, 2);
}

std::string RecordStats(Json& metrics, const std::string& key, const std::vector<double>& values) {
  const SummaryStats st = Summarize(values);
  metrics[Json::json_pointer(key)] = SummaryToJson(st);
  return MedianP95Max(st);
}

std::string Record(Json& metrics, const std::string& key, double value, int digits) {
  HANDFIT_CHECK(!key.empty() && key[0] == '/', "metrics key '" << key << "' must be a JSON pointer");
  metrics[Json::json_pointer(key)] = std::isfinite(value) ? Json(value) : Json(nullptr);
  return FormatNumber(value, digits);
}

const Json& MetricAt(const Json& metrics, const std::string& key) { return metrics.at(Json::json_pointer(key)); }

std::string Cell(const Json& metrics, const std::string& key, int digits) {
  const Json::json_pointer p(key);
  if (!metrics.contains(p)) throw std::out_of_range("metrics have no '" + key + "'");
  const Json& v = metrics.at(p);
  return FormatNumber(v.is_null() ? std::numeric_limits<double>::quiet_NaN() : v.get<double>(), digits);
}

std::string StatsCell(const Json& metrics, const std::string& key) {
  return Cell(metrics, key + "/median", 2) + " / " + Cell(metrics, key + "/p95", 2) + " / " +
         Cell(metrics, key + "/max", 2);
}

HtmlTable ConfusionTable(const ConfusionMatrix& matrix, const std::string& caption) {
  HtmlTable table;
  table.caption = caption;
  table.header = {"truth \\ predicted"};
  for (const std::string& l : matrix.labels) table.header.push_back(l);
  table.header.push_back("recall");
  for (size_t i = 0; i < matrix.labels.size(); ++i) {
    std::vector<std::string> row = {matrix.labels[i]};
    int total = 0;
    for (int c : matrix.counts[i]) {
      row.push_back(std::to_string(c));
      total += c;
    }
    row.push_back(total == 0 ? "n/a" : FormatNumber(100.0 * matrix.counts[i][i] / total, 1) + " %");
    table.rows.push_back(row);
  }
  return table;
}

}  // namespace handfit
