// Figs. 9-11, compute: the paper's marker-noise protocol (§3.3) for every fitting method, the
// literal protocol (one fixed pose per gesture), the 0-10 mm sweep, the oracle fits, the four
// readings of the paper's noise and what sets the maxima. The page is reports/exp_noise_page.cc.

#include <algorithm>
#include <cmath>
#include <utility>

#include "core/check.h"
#include "core/units.h"
#include "hand/pose_io.h"
#include "reports/experiments.h"
#include "reports/noise_trials.h"
#include "reports/stats.h"

namespace handfit {
namespace {

// What every step of the section shares.
struct NoisePlan {
  const ExperimentContext& ctx;
  const HandFitter& fitter;
  std::vector<std::string> gesture_names;
  std::vector<HandPose> gestures;
  // The literal protocol's poses: gesture g with one wrist rotation drawn once (uniform within
  // +-30 deg per axis, as the mixed protocol's), so the pose is not aligned with the camera axes.
  std::vector<HandPose> fixed_poses;
  std::vector<MethodVariant> variants;
  int trials = 0, sweep_trials = 0, fixed_trials = 0;
};

// [variant][level]: the mixed protocol's runs; [variant][level][gesture]: the literal protocol's.
struct NoiseRuns {
  std::vector<std::array<LevelRun, 3>> mixed;
  std::vector<std::array<std::vector<LevelRun>, 3>> fixed;
};

NoisePlan MakePlan(const ExperimentInputs& in, ExperimentData* d) {
  const ExperimentContext& ctx = in.ctx;
  NoisePlan plan{ctx,
                 in.fitter,
                 GestureNames(),
                 {},
                 {},
                 {},
                 ctx.options.NoiseTrials(),
                 ctx.options.SweepTrials(),
                 ctx.options.FixedGestureTrials()};
  for (const std::string& name : plan.gesture_names) plan.gestures.push_back(LoadGesture(ctx.model, name));
  for (size_t g = 0; g < plan.gestures.size(); ++g) {
    Rng rng = RngForItem(ctx.options.seed ^ 0x5EEDF1C5ull, static_cast<uint64_t>(g));
    plan.fixed_poses.push_back(JitterPose(ctx.model, plan.gestures[g], 0.0, DegToRad(kMaxWristRotationDeg), rng));
    const HandPose& p = plan.fixed_poses.back();
    d->metrics["fixed_gesture"]["poses"][plan.gesture_names[g]]["wrist_deg"] = {
        RadToDeg(p[kWristRx]), RadToDeg(p[kWristRy]), RadToDeg(p[kWristRz])};
  }
  plan.variants = MethodVariants(plan.gestures, plan.gesture_names);
  return plan;
}

// Fig. 9: 500 draws of the 7.5 mm noise around the index tip of one random pose.
void ComputeNoiseCube(const ExperimentContext& ctx, ExperimentData* d) {
  Rng rng = RngForItem(ctx.options.seed, 9);
  const HandPose pose = SampleTestPose(ctx.model, rng, DegToRad(kMaxWristRotationDeg));
  const MarkerSet clean = MarkersOf(ctx.model, pose);
  const std::string reading = NoiseReadingText(ctx.options.marker_noise, 7.5);
  DataBlock cube{"index tip - true tip, mm, 7.5 mm noise: " + reading, {"dx_mm", "dy_mm", "dz_mm"}, {}};
  double extent = 0;
  for (int i = 0; i < 500; ++i) {
    const MarkerSet noisy = PerturbMarkers(clean, 7.5, ctx.options.marker_noise, rng);
    const Eigen::Vector3d e = *noisy.position_mm[kIndexTip] - *clean.position_mm[kIndexTip];
    cube.rows.push_back({e.x(), e.y(), e.z()});
    extent = std::max(extent, e.lpNorm<Eigen::Infinity>());
  }
  d->series.push_back({"fig9_cube.dat", {cube}});
  d->page["reading_7_5"] = reading;
  d->page["fig9_extent_mm"] = extent;
}

// The summaries of one mixed-protocol run at /<method>/<level>/ (per joint, per gesture).
void RecordMixedRun(const NoisePlan& plan, const std::string& base, const LevelRun& run, Json& m) {
  for (int a = 0; a < 3; ++a) {
    RecordStats(m, base + "/" + kWristNames[a] + "_deg",
                Column(run, [a](const PoseErrors& e) { return e.wrist_deg[a]; }));
  }
  for (int j = 0; j < 4; ++j) {
    RecordStats(m, base + "/" + kLittleNames[j] + "_deg",
                Column(run, [j](const PoseErrors& e) { return e.little_deg[j]; }));
  }
  RecordStats(m, base + "/wrist_max_deg", Column(run, [](const PoseErrors& e) { return e.WristMaxDeg(); }));
  RecordStats(m, base + "/little_max_deg", Column(run, [](const PoseErrors& e) { return e.LittleMaxDeg(); }));
  RecordStats(m, base + "/finger_mean_deg", Column(run, [](const PoseErrors& e) { return e.finger_mean_deg; }));
  Record(m, base + "/failed", run.failed, 0);
  Record(m, base + "/mean_fit_time_us", run.mean_total_us, 1);
  for (size_t g = 0; g < plan.gesture_names.size(); ++g) {
    m[Json::json_pointer(base + "/per_gesture/" + plan.gesture_names[g])] =
        GestureSummaryToJson(SummarizeGesture(run, static_cast<int>(g)));
  }
}

// The paper method's signed errors of a run (Figs. 10, 11: the first 300 trials).
DataBlock SignedErrors(double level, const LevelRun& run) {
  DataBlock b{"paper method, " + FormatNumber(level, 1) + " mm: signed errors per trial",
              {"trial", "phi_x", "phi_y", "phi_z", "abd", "mcp_flex", "pip", "dip"},
              {}};
  for (size_t i = 0; i < run.errors.size() && i < 300; ++i) {
    const PoseErrors& e = run.errors[i];
    b.rows.push_back({static_cast<double>(i), e.wrist_signed_deg[0], e.wrist_signed_deg[1], e.wrist_signed_deg[2],
                      e.little_signed_deg[0], e.little_signed_deg[1], e.little_signed_deg[2], e.little_signed_deg[3]});
  }
  return b;
}

// The cost split diagnoses the four methods' own costs (a MAP fit's cost is neither the residual
// nor E); the truth's basin is for the marker-residual methods.
bool Diagnosed(const MethodVariant& v) { return !v.options.finger_prior; }
bool TruthBasin(const MethodVariant& v) { return Diagnosed(v) && OwnCost(v.options.method) == Cost::kResidual; }

// The mixed protocol for variant `vi` at the three paper levels.
void RunMixed(const NoisePlan& plan, size_t vi, NoiseRuns* runs, ExperimentData* d,
              std::vector<DataBlock>* signed_errors) {
  const MethodVariant& variant = plan.variants[vi];
  for (int li = 0; li < 3; ++li) {
    const double level = kPaperLevelsMm[li];
    // The oracles depend on the trials only (the same for every method): computed once, with refined.
    const ExtraFits extra{li == 2 && TruthBasin(variant), variant.PlainRefined()};
    LevelRun run = RunLevel(plan.ctx, plan.fitter, variant.At(plan.ctx.options.marker_noise, level), level, plan.trials,
                            100 + li, plan.gestures, extra);
    const std::string base = "/" + variant.name + "/" + LevelKey(level);
    RecordMixedRun(plan, base, run, d->metrics);
    if (li == 2 && Diagnosed(variant)) {
      std::vector<const TrialRecord*> records;
      for (const TrialRecord& r : run.trials) records.push_back(&r);
      d->metrics[Json::json_pointer(base + "/cost_split")] =
          CostSplitToJson(SplitByCost(records, variant.options.method), variant.options.method);
    }
    if (variant.options.method == FitMethod::kPaper) signed_errors->push_back(SignedErrors(level, run));
    runs->mixed[vi][static_cast<size_t>(li)] = std::move(run);
  }
}

// The literal protocol for variant `vi`: each gesture's fixed pose, its own run per level.
void RunFixed(const NoisePlan& plan, size_t vi, NoiseRuns* runs, ExperimentData* d) {
  const MethodVariant& variant = plan.variants[vi];
  for (int li = 0; li < 3; ++li) {
    const double level = kPaperLevelsMm[li];
    std::vector<LevelRun>& at = runs->fixed[vi][static_cast<size_t>(li)];
    for (size_t g = 0; g < plan.gestures.size(); ++g) {
      const HandPose& pose = plan.fixed_poses[g];
      const int gi = static_cast<int>(g);
      at.push_back(RunTrials(
          plan.ctx, plan.fitter, variant.At(plan.ctx.options.marker_noise, level), level, plan.fixed_trials,
          300 + 16 * static_cast<uint64_t>(g) + li,
          [&pose, gi](int, Rng&) {
            return TrialPose{pose, gi};
          },
          kAllMarkersNoisy, ExtraFits{li == 2 && TruthBasin(variant), false}));
    }
    const std::string base = "/fixed_gesture/" + variant.name + "/" + LevelKey(level);
    std::vector<const TrialRecord*> pooled;
    for (size_t g = 0; g < plan.gestures.size(); ++g) {
      d->metrics[Json::json_pointer(base + "/" + plan.gesture_names[g])] =
          GestureSummaryToJson(SummarizeGesture(at[g], -1));
      d->metrics[Json::json_pointer(base + "/" + plan.gesture_names[g] + "/failed")] = at[g].failed;
      for (const TrialRecord& r : at[g].trials) pooled.push_back(&r);
    }
    d->metrics[Json::json_pointer(base + "/all")] = GestureSummaryToJson(SummarizeTrials(pooled));
    if (li == 2 && Diagnosed(variant)) {
      d->metrics[Json::json_pointer(base + "/all/cost_split")] =
          CostSplitToJson(SplitByCost(pooled, variant.options.method), variant.options.method);
    }
  }
}

// The 0-10 mm sweep of variant `vi` (mixed protocol), recorded at /sweep/<method>/<level>/.
DataBlock RunSweep(const NoisePlan& plan, size_t vi, ExperimentData* d) {
  const MethodVariant& variant = plan.variants[vi];
  DataBlock sweep{variant.name + " sweep",
                  {"noise_mm", "wrist_median", "wrist_p95", "wrist_max", "little_median", "little_p95", "little_max"},
                  {}};
  for (int l = 0; l <= 10; ++l) {
    const double level = l;
    const LevelRun run = RunLevel(plan.ctx, plan.fitter, variant.At(plan.ctx.options.marker_noise, level), level,
                                  plan.sweep_trials, 200 + static_cast<uint64_t>(level), plan.gestures);
    const SummaryStats w = Summarize(Column(run, [](const PoseErrors& e) { return e.WristMaxDeg(); }));
    const SummaryStats li = Summarize(Column(run, [](const PoseErrors& e) { return e.LittleMaxDeg(); }));
    const std::string base = "/sweep/" + variant.name + "/" + LevelKey(level);
    d->metrics[Json::json_pointer(base + "/wrist_max_deg")] = SummaryToJson(w);
    d->metrics[Json::json_pointer(base + "/little_max_deg")] = SummaryToJson(li);
    sweep.rows.push_back({level, w.median, w.p95, w.max, li.median, li.p95, li.max});
  }
  return sweep;
}

// Refined against the two oracle fits of the same trials (TrialRecord::fingers_given_errors,
// wrist_given_errors): trials, the errors of each and the shares of trials under the paper's maxima,
// recorded under `base`. False (nothing recorded) when the oracles did not run.
bool RecordGivenHalf(const LevelRun& refined_run, Json& metrics, const std::string& base) {
  std::vector<double> wrist, wrist_oracle, little, little_oracle;
  for (const TrialRecord& r : refined_run.trials) {
    if (!r.has_given_half) continue;
    wrist.push_back(r.errors.WristMaxDeg());
    wrist_oracle.push_back(r.fingers_given_errors.WristMaxDeg());
    little.push_back(r.errors.LittleMaxDeg());
    little_oracle.push_back(r.wrist_given_errors.LittleMaxDeg());
  }
  if (wrist.empty()) return false;
  metrics[Json::json_pointer(base + "/trials")] = wrist.size();
  metrics[Json::json_pointer(base + "/share_wrist_under_12/refined")] = Share(wrist, 12.0);
  metrics[Json::json_pointer(base + "/share_wrist_under_12/fingers_given")] = Share(wrist_oracle, 12.0);
  metrics[Json::json_pointer(base + "/share_little_under_18/refined")] = Share(little, 18.0);
  metrics[Json::json_pointer(base + "/share_little_under_18/wrist_given")] = Share(little_oracle, 18.0);
  RecordStats(metrics, base + "/wrist_max_deg/refined", wrist);
  RecordStats(metrics, base + "/wrist_max_deg/fingers_given", wrist_oracle);
  RecordStats(metrics, base + "/little_max_deg/refined", little);
  RecordStats(metrics, base + "/little_max_deg/wrist_given", little_oracle);
  return true;
}

size_t VariantIndex(const NoisePlan& plan, const std::function<bool(const MethodVariant&)>& is) {
  return static_cast<size_t>(std::find_if(plan.variants.begin(), plan.variants.end(), is) - plan.variants.begin());
}

// The paper's "within the ranges of 7.5 mm" read each way of NoiseDistribution: refined with the
// oracles and the finger-prior variant on the mixed protocol's 7.5 mm poses
// (/readings/<reading>/L7.5mm/...). The report's own reading reuses the headline's runs.
void RunReadings(const NoisePlan& plan, const NoiseRuns& runs, ExperimentData* d) {
  const size_t refined = VariantIndex(plan, [](const MethodVariant& v) { return v.PlainRefined(); });
  const size_t prior = VariantIndex(plan, [](const MethodVariant& v) { return v.name == kGesturePriorVariant; });
  const ExperimentContext& ctx = plan.ctx;
  for (const NoiseDistribution reading : kAllNoiseDistributions) {
    ExperimentContext reading_ctx{ctx.model, ctx.options, ctx.log};
    reading_ctx.options.marker_noise = reading;
    const bool current = reading == ctx.options.marker_noise;
    // Stream 102: the headline's 7.5 mm poses (RunLevel's 100 + level index).
    const LevelRun run = current ? runs.mixed[refined][2]
                                 : RunLevel(reading_ctx, plan.fitter, plan.variants[refined].options, 7.5, plan.trials,
                                            102, plan.gestures, ExtraFits{false, true});
    const LevelRun prior_run = current ? runs.mixed[prior][2]
                                       : RunLevel(reading_ctx, plan.fitter, plan.variants[prior].At(reading, 7.5), 7.5,
                                                  plan.trials, 102, plan.gestures);
    const std::string base = "/readings/" + NoiseDistributionName(reading) + "/L7.5mm";
    if (!RecordGivenHalf(run, d->metrics, base)) continue;
    const std::vector<double> wrist = Column(prior_run, [](const PoseErrors& e) { return e.WristMaxDeg(); });
    const std::vector<double> little = Column(prior_run, [](const PoseErrors& e) { return e.LittleMaxDeg(); });
    RecordStats(d->metrics, base + "/wrist_max_deg/gesture_prior", wrist);
    RecordStats(d->metrics, base + "/little_max_deg/gesture_prior", little);
    d->metrics[Json::json_pointer(base + "/share_wrist_under_12/gesture_prior")] = Share(wrist, 12.0);
    d->metrics[Json::json_pointer(base + "/share_little_under_18/gesture_prior")] = Share(little, 18.0);
  }
}

// The 3-D view of the trial that sets refined's wrist maximum at 7.5 mm (the mixed protocol, the
// targets' run), replayed from its seed.
void KeepWorstTrial(const NoisePlan& plan, size_t refined, const LevelRun& run, ExperimentData* d) {
  const int worst = WorstTrial(run, [](const PoseErrors& e) { return e.WristMaxDeg(); });
  if (worst < 0) return;
  const FitOptions options = plan.variants[refined].At(plan.ctx.options.marker_noise, 7.5);
  const TrialReplay r =
      ReplayTrial(plan.ctx, plan.fitter, options, 7.5, 102, MixedPoseOf(plan.ctx, plan.gestures), worst);
  const TrialRecord& record = run.trials[static_cast<size_t>(worst)];
  const double replayed_deg = ComparePoses(r.truth, r.fit.pose).WristMaxDeg();
  HANDFIT_CHECK(std::abs(replayed_deg - record.errors.WristMaxDeg()) < 1e-9,
                "noise: trial " << worst << " replayed gives wrist error " << replayed_deg << " deg, the run had "
                                << record.errors.WristMaxDeg() << " deg");
  SkeletonCase c;
  c.name = "noise_worst";
  c.frame = CaseFrame::kWorld;
  c.truth_mm = KeypointsOf(plan.ctx.model, r.truth);
  c.fits_mm.push_back(KeypointsOf(r.fit));
  c.markers_mm = r.markers.position_mm;
  const std::string how = r.fit.status == FitStatus::kFailed
                              ? std::string("the refined fit failed (only the truth is drawn)")
                              : "refined, wrist error " + FormatNumber(record.errors.WristMaxDeg(), 1) +
                                    " deg, little finger " + FormatNumber(record.errors.LittleMaxDeg(), 1) + " deg";
  c.caption =
      "The worst trial at 7.5 mm marker noise (mixed protocol: the one that sets refined's wrist maximum), trial " +
      std::to_string(worst + 1) + ", gesture " + plan.gesture_names[static_cast<size_t>(record.gesture)] + ": " + how +
      ". Green: the true skeleton; orange: the fit; spheres in the marker colours: the noisy markers it was "
      "given. The unposed hand's wrist frame, seen first from the palm side, fingers up.";
  d->models.push_back(c);
}

}  // namespace

FitOptions MethodVariant::At(NoiseDistribution distribution, double level_mm) const {
  FitOptions at = options;
  if (at.finger_prior) at.finger_prior->marker_noise_mm = std::max(NoiseSigmaMm(distribution, level_mm), 0.1);
  return at;
}

std::vector<MethodVariant> MethodVariants(const std::vector<HandPose>& templates,
                                          const std::vector<std::string>& names) {
  std::vector<MethodVariant> out;
  for (FitMethod method : kAllFitMethods) {
    FitOptions options;
    options.method = method;
    options.record_error_steps = false;
    out.push_back({FitMethodName(method), options});
  }
  FitOptions map;
  map.method = FitMethod::kRefined;
  map.record_error_steps = false;
  map.finger_prior = FingerPrior{templates, names, 10.0, 1.0, 0.5};  // the marker noise: At
  out.push_back({kGesturePriorVariant, map});
  return out;
}

ExperimentData ComputeNoise(const ExperimentInputs& in) {
  ExperimentData d;
  const ExperimentContext& ctx = in.ctx;
  ComputeNoiseCube(ctx, &d);
  const NoisePlan plan = MakePlan(in, &d);
  NoiseRuns runs{std::vector<std::array<LevelRun, 3>>(plan.variants.size()),
                 std::vector<std::array<std::vector<LevelRun>, 3>>(plan.variants.size())};
  std::vector<DataBlock> signed_errors, sweeps;
  for (size_t vi = 0; vi < plan.variants.size(); ++vi) {
    const std::string& name = plan.variants[vi].name;
    ctx.log.Line("noise: method " + name + ", " + std::to_string(plan.trials) + " trials at 2.5/5/7.5 mm, " +
                 std::to_string(plan.sweep_trials) + " per sweep level");
    RunMixed(plan, vi, &runs, &d, &signed_errors);
    ctx.log.Line("noise: method " + name + ", one fixed pose per gesture, " + std::to_string(plan.fixed_trials) +
                 " trials per gesture at 2.5/5/7.5 mm");
    RunFixed(plan, vi, &runs, &d);
    sweeps.push_back(RunSweep(plan, vi, &d));
    d.page["variants"].push_back({{"name", name}, {"diagnosed", Diagnosed(plan.variants[vi])}});
  }
  d.series.push_back({"fig10_11_paper_signed.dat", signed_errors});
  d.series.push_back({"noise_sweep.dat", sweeps});
  d.metrics["trials"] = plan.trials;
  d.metrics["sweep_trials"] = plan.sweep_trials;
  d.metrics["fixed_gesture"]["trials_per_gesture"] = plan.fixed_trials;
  d.page["gestures"] = plan.gesture_names;
  const size_t refined = VariantIndex(plan, [](const MethodVariant& v) { return v.name == "refined"; });
  ComputeNoiseMaxima(ctx, plan.fitter, plan.variants[refined], runs.mixed[refined][2], runs.fixed[refined][2],
                     plan.fixed_poses[0], &d);
  KeepWorstTrial(plan, refined, runs.mixed[refined][2], &d);
  for (int li = 0; li < 3; ++li) {
    RecordGivenHalf(runs.mixed[refined][static_cast<size_t>(li)], d.metrics,
                    "/given_half/" + LevelKey(kPaperLevelsMm[li]));
  }
  ctx.log.Line("noise: refined, with and without the gesture prior, at 7.5 mm under each reading of the paper's noise");
  RunReadings(plan, runs, &d);
  return d;
}

}  // namespace handfit
