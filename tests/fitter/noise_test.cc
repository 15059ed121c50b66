// The marker-noise protocol of paper §3.3 for every method: random valid poses, each marker
// perturbed by independent uniform noise in [-L, L] mm per axis (L = 2.5, 5, 7.5), fitted, and
// compared with the truth. Statistics are checked against tests/fitter/noise_thresholds.json
// (versioned; thresholds = measured values x margin, see the file). Set
// HANDFIT_WRITE_NOISE_STATS=FILE to write the measured statistics (to regenerate the file).

#include <algorithm>
#include <cstdio>
#include <cstdlib>
#include <string>
#include <vector>

#include <gtest/gtest.h>

#include "core/check.h"
#include "core/json_io.h"
#include "fitter/fitter.h"
#include "tests/fitter/fit_test_util.h"

namespace handfit {
namespace {

constexpr int kTrials = 1000;
constexpr uint64_t kSeed = 33;
constexpr std::array<double, 3> kLevelsMm = {2.5, 5.0, 7.5};

struct Stats {
  double wrist_mean_deg = 0, wrist_p95_deg = 0, little_mean_deg = 0, little_p95_deg = 0, error_rate_mean = 0;
};

double Percentile(std::vector<double> v, double q) {
  std::sort(v.begin(), v.end());
  return v[static_cast<size_t>(q * static_cast<double>(v.size() - 1))];
}

Stats RunProtocol(const HandFitter& fitter, FitMethod method, int level_index) {
  const HandModel& model = fitter.model();
  FitOptions options;
  options.method = method;
  std::vector<double> wrist, little;
  double e_sum = 0;
  for (int i = 0; i < kTrials; ++i) {
    Rng rng = RngForItem(kSeed, static_cast<uint64_t>(level_index * 1000000 + i));
    const HandPose truth = testing::RandomPose(model, rng);
    const MarkerSet noisy = testing::AddUniformNoise(testing::MarkersOf(model, truth), kLevelsMm[level_index], rng);
    const FitResult r = fitter.Fit(noisy, options);
    EXPECT_NE(r.status, FitStatus::kFailed) << r.Summary();
    EXPECT_TRUE(r.pose.AllFinite());
    wrist.push_back(RadToDeg(testing::WristRotationErrorRad(r.pose, truth)));
    double l = 0;
    for (int dof : {kLittleMcpAbd, kLittleMcpFlex, kLittlePip}) l = std::max(l, std::abs(RadToDeg(r.pose[dof] - truth[dof])));
    little.push_back(l);
    e_sum += r.error_rate;
  }
  Stats s;
  for (double w : wrist) s.wrist_mean_deg += w / kTrials;
  for (double l : little) s.little_mean_deg += l / kTrials;
  s.wrist_p95_deg = Percentile(wrist, 0.95);
  s.little_p95_deg = Percentile(little, 0.95);
  s.error_rate_mean = e_sum / kTrials;
  return s;
}

TEST(NoiseProtocol, EveryMethodWithinVersionedThresholds) {
  const HandFitter fitter{HandModel()};
  const Json thresholds = ReadJsonFile(std::string(HANDFIT_SOURCE_DIR) + "/tests/fitter/noise_thresholds.json");
  Json measured = Json::object();
  for (FitMethod method : kAllFitMethods) {
    const std::string name = FitMethodName(method);
    for (int li = 0; li < static_cast<int>(kLevelsMm.size()); ++li) {
      const std::string level = StrCat(kLevelsMm[li]);
      const Stats s = RunProtocol(fitter, method, li);
      std::printf("%-8s noise +-%.1f mm: wrist mean %.2f p95 %.2f deg | little finger mean %.2f p95 %.2f deg | E %.4f\n",
                  name.c_str(), kLevelsMm[li], s.wrist_mean_deg, s.wrist_p95_deg, s.little_mean_deg, s.little_p95_deg,
                  s.error_rate_mean);
      measured[name][level] = {{"wrist_mean_deg", s.wrist_mean_deg},   {"wrist_p95_deg", s.wrist_p95_deg},
                               {"little_mean_deg", s.little_mean_deg}, {"little_p95_deg", s.little_p95_deg},
                               {"error_rate_mean", s.error_rate_mean}};
      if (!thresholds["thresholds"].contains(name) || !thresholds["thresholds"][name].contains(level)) {
        ADD_FAILURE() << "no thresholds for " << name << " at " << level << " mm";
        continue;
      }
      const Json& t = thresholds["thresholds"][name][level];
      EXPECT_LE(s.wrist_mean_deg, t["wrist_mean_deg"].get<double>()) << name << " " << level;
      EXPECT_LE(s.wrist_p95_deg, t["wrist_p95_deg"].get<double>()) << name << " " << level;
      EXPECT_LE(s.little_mean_deg, t["little_mean_deg"].get<double>()) << name << " " << level;
      EXPECT_LE(s.little_p95_deg, t["little_p95_deg"].get<double>()) << name << " " << level;
      EXPECT_LE(s.error_rate_mean, t["error_rate_mean"].get<double>()) << name << " " << level;
    }
  }
  if (const char* out = std::getenv("HANDFIT_WRITE_NOISE_STATS")) WriteJsonFile(out, measured);
}

}  // namespace
}  // namespace handfit
