#include "reports/noise_trials.h"

#include <algorithm>
#include <cmath>
#include <cstdio>
#include <tuple>
#include <utility>

#include "core/units.h"
#include "fitter/refine.h"

namespace handfit {
namespace {

TrialRecord MakeRecord(const MarkerSet& clean, const HandPose& truth, const HandPose& fit, int gesture) {
  TrialRecord r;
  r.gesture = gesture;
  r.errors = ComparePoses(truth, fit);
  const Eigen::Vector3d a = *clean.position_mm[kWristMarker];
  const Eigen::Vector3d b = *clean.position_mm[kPalmMarker];
  const Eigen::Vector3d m = *clean.position_mm[kMiddleTip];
  const Eigen::Vector3d axis_world = (b - a).normalized();
  const Eigen::Vector3d am = m - a;
  r.lever_mm = (am - am.dot(axis_world) * axis_world).norm();
  const double twice_area = (b - a).cross(am).norm();
  const double longest = std::max({(b - a).norm(), am.norm(), (m - b).norm()});
  r.triangle_height_mm = longest > 0 ? twice_area / longest : 0.0;
  const Eigen::Matrix3d r_truth = truth.WorldFromWrist().linear();
  const Eigen::AngleAxisd relative(r_truth.transpose() * fit.WorldFromWrist().linear());
  const Eigen::Vector3d w_world = r_truth * (relative.angle() * relative.axis());  // error rotation vector
  const double roll = w_world.dot(axis_world);
  r.roll_deg = RadToDeg(std::abs(roll));
  r.tilt_deg = RadToDeg((w_world - roll * axis_world).norm());
  r.middle_flex_deg = RadToDeg(truth[kMiddleMcpFlex] + truth[kMiddlePip] + truth[kMiddleDip]);
  return r;
}

// The two costs of the fit and of the truth (TrialRecord) against the noisy markers.
void SetCosts(const HandModel& model, const MarkerSet& clean, const MarkerSet& noisy, const FitResult& fit,
              TrialRecord* r) {
  r->fit_failed = fit.status == FitStatus::kFailed;
  double fit_res = 0, truth_res = 0, truth_num = 0, den = 0;
  for (int k = 0; k < kNumMarkers; ++k) {
    const Eigen::Vector3d& measured = *noisy.position_mm[static_cast<size_t>(k)];
    const Eigen::Vector3d& truth = *clean.position_mm[static_cast<size_t>(k)];
    fit_res += 0.5 * (fit.fitted_markers[static_cast<size_t>(k)] - measured).squaredNorm();
    truth_res += 0.5 * (truth - measured).squaredNorm();
    if (k >= kThumbTip) {
      truth_num += (truth - measured).norm();
      den += model.FingerLengthMm(static_cast<Finger>(k - kThumbTip));
    }
  }
  r->fit_residual_mm2 = fit_res;
  r->truth_residual_mm2 = truth_res;
  r->fit_e = fit.error_rate;
  r->truth_e = den > 0 ? truth_num / den : 0.0;
}

// The least squares from the true pose that `extra` asks for (TrialRecord::truth_basin_*, given half).
void RunExtraFits(const HandModel& model, const MarkerSet& markers, const HandPose& truth, int max_iterations,
                  const ExtraFits& extra, TrialRecord* r) {
  std::array<Eigen::Vector3d, kNumMarkers> measured;
  std::array<bool, kNumMarkers> present{};
  for (int k = 0; k < kNumMarkers; ++k) {
    measured[static_cast<size_t>(k)] = *markers.position_mm[static_cast<size_t>(k)];
    present[static_cast<size_t>(k)] = true;
  }
  const ReducedPose start = ToReduced(model, truth, 1e-6);
  auto solve = [&](const ReducedMask& frozen) {
    const LeastSquaresFit ls = RefineLeastSquares(model, measured, present, start, max_iterations, RefineTerms{frozen});
    return std::make_pair(ls.final_cost, ComparePoses(truth, ToFull(model, ls.pose)));
  };
  if (extra.truth_basin) {
    r->has_truth_basin = true;
    std::tie(r->truth_basin_residual_mm2, r->truth_basin_errors) = solve(ReducedMask{});
  }
  if (extra.given_half) {
    ReducedMask fingers{}, wrist{};
    for (int i = 0; i < kNumReduced; ++i) (i < kRThumbCmcRot ? wrist : fingers)[static_cast<size_t>(i)] = true;
    r->has_given_half = true;
    r->fingers_given_errors = solve(fingers).second;
    r->wrist_given_errors = solve(wrist).second;
  }
}

}  // namespace

bool OptimiserFailure(const TrialRecord& r, Cost cost) {
  if (r.fit_failed) return false;  // counted as failed fits
  const double fit = cost == Cost::kResidual ? r.fit_residual_mm2 : r.fit_e;
  const double truth = cost == Cost::kResidual ? r.truth_residual_mm2 : r.truth_e;
  return fit > truth * (1 + 1e-9) + 1e-12;
}
Cost OwnCost(FitMethod method) {
  return method == FitMethod::kRefined || method == FitMethod::kGeneric ? Cost::kResidual : Cost::kE;
}

namespace {

// Trial i's truth and the markers the fitter is given.
std::pair<TrialPose, MarkerSet> DrawTrial(const ExperimentContext& ctx, double level_mm, uint64_t stream,
                                          const PoseOfTrial& pose_of, int i, const MarkerMask& noisy,
                                          MarkerSet* clean) {
  Rng rng = RngForItem(ctx.options.seed ^ (stream * 0x9E3779B97F4A7C15ull), static_cast<uint64_t>(i));
  const TrialPose truth = pose_of(i, rng);
  *clean = MarkersOf(ctx.model, truth.pose);
  MarkerSet markers = PerturbMarkers(*clean, level_mm, ctx.options.marker_noise, rng);
  for (int k = 0; k < kNumMarkers; ++k) {
    if (!noisy[static_cast<size_t>(k)])
      markers.position_mm[static_cast<size_t>(k)] = clean->position_mm[static_cast<size_t>(k)];
  }
  return {truth, markers};
}

}  // namespace

LevelRun RunTrials(const ExperimentContext& ctx, const HandFitter& fitter, const FitOptions& options, double level_mm,
                   int trials, uint64_t stream, const PoseOfTrial& pose_of, const MarkerMask& noisy,
                   const ExtraFits& extra) {
  LevelRun run;
  run.level_mm = level_mm;
  double total_us = 0;
  for (int i = 0; i < trials; ++i) {
    MarkerSet clean;
    const auto [truth, markers] = DrawTrial(ctx, level_mm, stream, pose_of, i, noisy, &clean);
    const FitResult fit = fitter.Fit(markers, options);
    if (fit.status == FitStatus::kFailed) ++run.failed;
    run.trials.push_back(MakeRecord(clean, truth.pose, fit.pose, truth.gesture));
    SetCosts(ctx.model, clean, markers, fit, &run.trials.back());
    RunExtraFits(ctx.model, markers, truth.pose, options.max_solver_iterations, extra, &run.trials.back());
    run.errors.push_back(run.trials.back().errors);
    total_us += fit.time.total_us;
  }
  run.mean_total_us = trials > 0 ? total_us / trials : 0;
  return run;
}

TrialReplay ReplayTrial(const ExperimentContext& ctx, const HandFitter& fitter, const FitOptions& options,
                        double level_mm, uint64_t stream, const PoseOfTrial& pose_of, int i, const MarkerMask& noisy) {
  MarkerSet clean;
  const auto [truth, markers] = DrawTrial(ctx, level_mm, stream, pose_of, i, noisy, &clean);
  return {truth.pose, markers, fitter.Fit(markers, options)};
}

int WorstTrial(const LevelRun& run, const std::function<double(const PoseErrors&)>& error) {
  int worst = -1;
  double worst_error = -INFINITY;
  for (size_t i = 0; i < run.trials.size(); ++i) {
    const double e = run.trials[i].fit_failed ? INFINITY : error(run.trials[i].errors);
    if (worst < 0 || e > worst_error) worst = static_cast<int>(i), worst_error = e;
  }
  return worst;
}

PoseOfTrial MixedPoseOf(const ExperimentContext& ctx, const std::vector<HandPose>& gestures) {
  return [&ctx, &gestures](int i, Rng& rng) {
    const size_t g = static_cast<size_t>(i) % gestures.size();
    return TrialPose{JitterPose(ctx.model, gestures[g], 0.0, DegToRad(kMaxWristRotationDeg), rng), static_cast<int>(g)};
  };
}

LevelRun RunLevel(const ExperimentContext& ctx, const HandFitter& fitter, const FitOptions& options, double level_mm,
                  int trials, uint64_t stream, const std::vector<HandPose>& gestures, const ExtraFits& extra) {
  return RunTrials(ctx, fitter, options, level_mm, trials, stream, MixedPoseOf(ctx, gestures), kAllMarkersNoisy, extra);
}

std::vector<double> Column(const LevelRun& run, const std::function<double(const PoseErrors&)>& get) {
  std::vector<double> out;
  out.reserve(run.errors.size());
  for (const PoseErrors& e : run.errors) out.push_back(get(e));
  return out;
}

std::string NoiseReadingText(NoiseDistribution distribution, double level_mm) {
  const auto mm = [](double v) {
    char buffer[32];
    std::snprintf(buffer, sizeof(buffer), "%g", v);
    return std::string(buffer);
  };
  switch (distribution) {
    case NoiseDistribution::kUniformCube: return "uniform, +-" + mm(level_mm) + " mm per axis";
    case NoiseDistribution::kUniformHalfCube: return "uniform, +-" + mm(level_mm / 2) + " mm per axis";
    case NoiseDistribution::kUniformBall: return "uniform in a ball of radius " + mm(level_mm) + " mm";
    case NoiseDistribution::kGaussian: return "Gaussian, sigma " + mm(level_mm) + " mm per axis";
  }
  return "";
}

double Share(const std::vector<double>& values, double bound) {
  if (values.empty()) return 0.0;
  const auto n = std::count_if(values.begin(), values.end(), [bound](double x) { return x < bound; });
  return static_cast<double>(n) / static_cast<double>(values.size());
}

GestureSummary SummarizeTrials(const std::vector<const TrialRecord*>& records) {
  GestureSummary out;
  out.trials = static_cast<int>(records.size());
  auto column = [&](const std::function<double(const TrialRecord&)>& get) {
    std::vector<double> v;
    v.reserve(records.size());
    for (const TrialRecord* r : records) v.push_back(get(*r));
    return Summarize(v);
  };
  for (int a = 0; a < 3; ++a) out.phi[a] = column([a](const TrialRecord& r) { return r.errors.wrist_deg[a]; });
  out.wrist_max = column([](const TrialRecord& r) { return r.errors.WristMaxDeg(); });
  out.little_max = column([](const TrialRecord& r) { return r.errors.LittleMaxDeg(); });
  out.roll = column([](const TrialRecord& r) { return r.roll_deg; });
  for (int j = 0; j < 4; ++j) out.little[j] = column([j](const TrialRecord& r) { return r.errors.little_deg[j]; });
  out.tilt = column([](const TrialRecord& r) { return r.tilt_deg; });
  return out;
}

GestureSummary SummarizeGesture(const LevelRun& run, int g) {
  std::vector<const TrialRecord*> records;
  for (const TrialRecord& r : run.trials) {
    if (g < 0 || r.gesture == g) records.push_back(&r);
  }
  return SummarizeTrials(records);
}

Json GestureSummaryToJson(const GestureSummary& g) {
  Json j = Json::object();
  j["trials"] = g.trials;
  for (int a = 0; a < 3; ++a) j[std::string(kWristNames[a]) + "_deg"] = SummaryToJson(g.phi[a]);
  j["wrist_max_deg"] = SummaryToJson(g.wrist_max);
  j["little_max_deg"] = SummaryToJson(g.little_max);
  j["roll_about_ab_deg"] = SummaryToJson(g.roll);
  j["tilt_deg"] = SummaryToJson(g.tilt);
  for (int k = 0; k < 4; ++k) j[std::string(kLittleNames[k]) + "_deg"] = SummaryToJson(g.little[k]);
  return j;
}

CostSplit SplitByCost(const std::vector<const TrialRecord*>& records, FitMethod method) {
  CostSplit out;
  std::vector<const TrialRecord*> intrinsic, failures;
  for (const TrialRecord* r : records) {
    if (r->fit_failed) continue;
    ++out.trials;
    out.residual_failures += OptimiserFailure(*r, Cost::kResidual) ? 1 : 0;
    out.e_failures += OptimiserFailure(*r, Cost::kE) ? 1 : 0;
    (OptimiserFailure(*r, OwnCost(method)) ? failures : intrinsic).push_back(r);
  }
  out.failures = static_cast<int>(failures.size());
  const GestureSummary all = SummarizeTrials(records), in = SummarizeTrials(intrinsic), fa = SummarizeTrials(failures);
  out.wrist_all = all.wrist_max;
  out.little_all = all.little_max;
  out.wrist_intrinsic = in.wrist_max;
  out.little_intrinsic = in.little_max;
  out.wrist_failures = fa.wrist_max;
  out.little_failures = fa.little_max;
  std::vector<double> wrist_lowest, little_lowest;
  for (const TrialRecord* r : records) {
    if (r->fit_failed || !r->has_truth_basin) continue;
    out.has_truth_basin = true;
    const bool basin_lower = r->truth_basin_residual_mm2 < r->fit_residual_mm2 * (1 - 1e-6);
    out.basin_failures += basin_lower ? 1 : 0;
    const PoseErrors& e = basin_lower ? r->truth_basin_errors : r->errors;
    wrist_lowest.push_back(e.WristMaxDeg());
    little_lowest.push_back(e.LittleMaxDeg());
  }
  out.wrist_lowest = Summarize(wrist_lowest);
  out.little_lowest = Summarize(little_lowest);
  return out;
}

Json CostSplitToJson(const CostSplit& c, FitMethod method) {
  Json j = Json::object();
  j["own_cost"] = OwnCost(method) == Cost::kResidual ? "marker_residual" : "E";
  j["trials"] = c.trials;
  j["optimiser_failures"] = c.failures;
  j["residual_failures"] = c.residual_failures;
  j["e_failures"] = c.e_failures;
  j["intrinsic_trials"] = c.trials - c.failures;
  j["wrist_max_deg_all"] = SummaryToJson(c.wrist_all);
  j["little_max_deg_all"] = SummaryToJson(c.little_all);
  j["wrist_max_deg_intrinsic"] = SummaryToJson(c.wrist_intrinsic);
  j["little_max_deg_intrinsic"] = SummaryToJson(c.little_intrinsic);
  j["wrist_max_deg_failures"] = SummaryToJson(c.wrist_failures);
  j["little_max_deg_failures"] = SummaryToJson(c.little_failures);
  if (c.has_truth_basin) {
    j["truth_basin_lower"] = c.basin_failures;
    j["wrist_max_deg_lowest_cost"] = SummaryToJson(c.wrist_lowest);
    j["little_max_deg_lowest_cost"] = SummaryToJson(c.little_lowest);
  }
  return j;
}

}  // namespace handfit
