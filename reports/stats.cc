#include "reports/stats.h"

#include <algorithm>
#include <cmath>

#include "core/check.h"

namespace handfit {

double PercentileOfSorted(const std::vector<double>& sorted, double p) {
  if (sorted.empty()) return 0.0;
  HANDFIT_CHECK(p >= 0.0 && p <= 100.0, "percentile " << p << " outside [0, 100]");
  const double pos = p / 100.0 * static_cast<double>(sorted.size() - 1);
  const auto lo = static_cast<size_t>(std::floor(pos));
  const size_t hi = std::min(lo + 1, sorted.size() - 1);
  const double t = pos - static_cast<double>(lo);
  return sorted[lo] + t * (sorted[hi] - sorted[lo]);
}

SummaryStats Summarize(const std::vector<double>& values) {
  SummaryStats s;
  if (values.empty()) return s;
  std::vector<double> sorted = values;
  double sum = 0.0, sum_sq = 0.0;
  for (size_t i = 0; i < sorted.size(); ++i) {
    HANDFIT_CHECK(std::isfinite(sorted[i]), "sample " << i << " is not finite (" << sorted[i] << ")");
    sum += sorted[i];
    sum_sq += sorted[i] * sorted[i];
  }
  std::sort(sorted.begin(), sorted.end());
  const auto n = static_cast<double>(sorted.size());
  s.count = static_cast<int>(sorted.size());
  s.mean = sum / n;
  s.rms = std::sqrt(sum_sq / n);
  s.median = PercentileOfSorted(sorted, 50.0);
  s.p95 = PercentileOfSorted(sorted, 95.0);
  s.min = sorted.front();
  s.max = sorted.back();
  return s;
}

Json SummaryToJson(const SummaryStats& s) {
  return Json{{"count", s.count}, {"mean", s.mean}, {"median", s.median}, {"p95", s.p95},
              {"max", s.max},     {"min", s.min},   {"rms", s.rms}};
}

}  // namespace handfit
