#include "hand/hand_shape_sampler.h"

#include <algorithm>
#include <cmath>
#include <vector>

#include <gtest/gtest.h>

namespace handfit {
namespace {

constexpr int kDraws = 40000;

double NormalCdf(double z) { return 0.5 * std::erfc(-z / std::sqrt(2.0)); }

struct Moments {
  double mean = 0, sd = 0;
};
Moments MomentsOf(const std::vector<double>& x) {
  Moments m;
  for (double v : x) m.mean += v;
  m.mean /= x.size();
  for (double v : x) m.sd += (v - m.mean) * (v - m.mean);
  m.sd = std::sqrt(m.sd / (x.size() - 1));
  return m;
}
double Correlation(const std::vector<double>& a, const std::vector<double>& b) {
  const Moments ma = MomentsOf(a), mb = MomentsOf(b);
  double c = 0;
  for (size_t i = 0; i < a.size(); ++i) c += (a[i] - ma.mean) * (b[i] - mb.mean);
  return c / ((a.size() - 1) * ma.sd * mb.sd);
}

struct Draws {
  std::array<std::vector<double>, 2> length, breadth, index_length;
  std::vector<SampledHand> all;
};
const Draws& TheDraws() {
  static const Draws draws = [] {
    Draws d;
    Rng rng(2026);
    for (int i = 0; i < kDraws; ++i) {
      const SampledHand h = SampleHandShape(rng);
      const int s = h.sex == Sex::kFemale ? 0 : 1;
      d.length[s].push_back(h.hand_length_mm);
      d.breadth[s].push_back(h.hand_breadth_mm);
      d.index_length[s].push_back(h.shape.FingerLengthMm(Finger::kIndex));
      d.all.push_back(h);
    }
    return d;
  }();
  return draws;
}

TEST(HandShapeSampler, SameSeedSameHands) {
  Rng a(7), b(7);
  for (int i = 0; i < 20; ++i) EXPECT_TRUE(SampleHandShape(a).shape == SampleHandShape(b).shape);
}

TEST(HandShapeSampler, EveryDrawIsAValidShapeWithItsDrawnMeasurements) {
  for (const SampledHand& h : TheDraws().all) {
    ASSERT_NO_THROW(h.shape.Check());
    ASSERT_NEAR(HandLengthMm(h.shape), h.hand_length_mm, 1e-9);
    ASSERT_EQ(HandBreadthMm(h.shape), h.hand_breadth_mm);
  }
}

// Hand length per sex follows the source's normal truncated to [5th-percentile female, 95th-percentile
// male]: the empirical CDF within 0.01 of the truncated normal's everywhere (Kolmogorov distance; the
// 1 % critical value for 20 000 draws is 0.0115).
TEST(HandShapeSampler, HandLengthMatchesTheSourcesTruncatedNormal) {
  const Draws& d = TheDraws();
  for (Sex sex : {Sex::kFemale, Sex::kMale}) {
    const HandPopulation& pop = PopulationOf(sex);
    std::vector<double> x = d.length[sex == Sex::kFemale ? 0 : 1];
    std::sort(x.begin(), x.end());
    const double lo = NormalCdf((MinSampledHandLengthMm() - pop.length_mean_mm) / pop.length_sd_mm);
    const double hi = NormalCdf((MaxSampledHandLengthMm() - pop.length_mean_mm) / pop.length_sd_mm);
    double distance = 0.0;
    for (size_t i = 0; i < x.size(); ++i) {
      const double f = (NormalCdf((x[i] - pop.length_mean_mm) / pop.length_sd_mm) - lo) / (hi - lo);
      distance = std::max({distance, std::abs(f - double(i) / x.size()), std::abs(f - double(i + 1) / x.size())});
    }
    EXPECT_LT(distance, 0.01) << (sex == Sex::kFemale ? "female" : "male");
    EXPECT_GE(x.front(), MinSampledHandLengthMm());
    EXPECT_LE(x.back(), MaxSampledHandLengthMm());
  }
  // The span reaches from about the 5th-percentile female to the 95th-percentile male.
  EXPECT_NEAR(MinSampledHandLengthMm(), 174.0 - 1.645 * 9.0, 0.01);
  EXPECT_NEAR(MaxSampledHandLengthMm(), 189.0 + 1.645 * 10.0, 0.01);
  EXPECT_LT(*std::min_element(d.length[0].begin(), d.length[0].end()), MinSampledHandLengthMm() + 0.5);
  EXPECT_GT(*std::max_element(d.length[1].begin(), d.length[1].end()), MaxSampledHandLengthMm() - 0.5);
  EXPECT_NEAR(double(d.length[0].size()) / kDraws, 0.5, 0.01);
}

// Breadth: the source's mean and sd per sex, shifted only by the length truncation through the
// correlation (mean + rho * sd * E[z | truncated], about +0.3 mm for women, -0.5 mm for men).
TEST(HandShapeSampler, BreadthAndItsCorrelationWithLengthMatchTheSources) {
  const Draws& d = TheDraws();
  for (int s = 0; s < 2; ++s) {
    const HandPopulation& pop = PopulationOf(s == 0 ? Sex::kFemale : Sex::kMale);
    const Moments m = MomentsOf(d.breadth[s]);
    EXPECT_NEAR(m.mean, pop.breadth_mean_mm, 0.7) << s;
    EXPECT_NEAR(m.sd, pop.breadth_sd_mm, 0.05 * pop.breadth_sd_mm) << s;
    EXPECT_NEAR(Correlation(d.length[s], d.breadth[s]), kLengthBreadthCorrelation, 0.05) << s;
    // A long hand has long fingers (individual proportions vary about 3 % against a 5 % sd of size).
    EXPECT_GT(Correlation(d.length[s], d.index_length[s]), 0.8) << s;
  }
}

TEST(HandShapeSampler, ZeroIndividualVariationKeepsTheDefaultProportions) {
  Rng rng(9);
  HandShapeSamplerOptions options;
  options.individual_variation = 0.0;
  const SampledHand h = SampleHandShape(rng, options);
  const HandShape base = HandShape::Default();
  const double k = h.shape.FingerLengthMm(Finger::kIndex) / base.FingerLengthMm(Finger::kIndex);
  for (Finger f : kAllFingers) {
    EXPECT_NEAR(h.shape.FingerLengthMm(f) / base.FingerLengthMm(f), k, 1e-12) << FingerName(f);
  }
  options.female_fraction = 1.5;
  EXPECT_THROW(SampleHandShape(rng, options), std::invalid_argument);
}

}  // namespace
}  // namespace handfit
