#pragma once
// Summary statistics of error samples (degrees, mm, px: the caller's unit), as the report's
// tables quote them: mean, median, 95th percentile, maximum, RMS.

#include <vector>

#include "core/json_io.h"

namespace handfit {

struct SummaryStats {
  int count = 0;
  double mean = 0.0;
  double median = 0.0;
  double p95 = 0.0;
  double max = 0.0;
  double min = 0.0;
  double rms = 0.0;
};

// Percentiles use linear interpolation between order statistics (numpy's default). Non-finite
// samples are not allowed: throws std::invalid_argument naming the first one. An empty sample
// gives count 0 and zeros.
SummaryStats Summarize(const std::vector<double>& values);
// p in [0, 100] of an ascending sample; 0 for an empty one.
double PercentileOfSorted(const std::vector<double>& sorted, double p);
// {"count", "mean", "median", "p95", "max", "min", "rms"}.
Json SummaryToJson(const SummaryStats& stats);

}  // namespace handfit
