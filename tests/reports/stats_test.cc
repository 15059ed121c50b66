#include "reports/stats.h"

#include <limits>

#include <gtest/gtest.h>

namespace handfit {
namespace {

constexpr double kTol = 1e-12;

TEST(Summarize, EmptyGivesZeros) {
  const SummaryStats s = Summarize({});
  EXPECT_EQ(s.count, 0);
  EXPECT_EQ(s.max, 0.0);
}

TEST(Summarize, KnownSample) {
  const SummaryStats s = Summarize({4, 1, 3, 2, 5});
  EXPECT_EQ(s.count, 5);
  EXPECT_NEAR(s.mean, 3.0, kTol);
  EXPECT_NEAR(s.median, 3.0, kTol);
  EXPECT_NEAR(s.p95, 4.8, kTol);  // linear interpolation: position 0.95 * 4 = 3.8
  EXPECT_NEAR(s.max, 5.0, kTol);
  EXPECT_NEAR(s.min, 1.0, kTol);
  EXPECT_NEAR(s.rms, std::sqrt(11.0), kTol);
}

TEST(Summarize, NonFiniteThrowsNamingTheSample) {
  try {
    Summarize({1.0, std::numeric_limits<double>::quiet_NaN()});
    FAIL() << "expected a throw";
  } catch (const std::invalid_argument& e) {
    EXPECT_NE(std::string(e.what()).find("sample 1"), std::string::npos) << e.what();
  }
}

TEST(PercentileOfSorted, EndsAndOutOfRange) {
  const std::vector<double> v = {1, 2, 3};
  EXPECT_NEAR(PercentileOfSorted(v, 0), 1.0, kTol);
  EXPECT_NEAR(PercentileOfSorted(v, 100), 3.0, kTol);
  EXPECT_THROW(PercentileOfSorted(v, 101), std::invalid_argument);
}

}  // namespace
}  // namespace handfit
