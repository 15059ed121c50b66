// Figs. 9-11, compute: what sets the maxima of refined at 7.5 mm (the wrist roll about the a-b line
// and the middle tip's lever arm), on the mixed and the literal trials pooled and on uniformly
// random poses. Recorded at /maxima/refined/L7.5mm/ in metrics.json.

#include <algorithm>
#include <utility>

#include "core/units.h"
#include "reports/experiments.h"
#include "reports/noise_trials.h"
#include "reports/stats.h"

namespace handfit {
namespace {

const std::string kMaximaKey = "/maxima/refined/L7.5mm";

struct Pooled {
  const TrialRecord* r;
  bool fixed;
};

// The uniformly random poses of the section's maxima analysis, with the markers in `noisy` disturbed.
LevelRun RunRandomPoses(const ExperimentContext& ctx, const HandFitter& fitter, const MethodVariant& refined,
                        int trials, const MarkerMask& noisy) {
  return RunTrials(
      ctx, fitter, refined.options, 7.5, trials, 400,
      [&](int, Rng& rng) {
        return TrialPose{SampleTestPose(ctx.model, rng, DegToRad(kMaxWristRotationDeg)), -1};
      },
      noisy);
}

// Which markers' noise reaches the roll: the same poses and noise with only some markers disturbed.
void RecordMarkerAttribution(const ExperimentContext& ctx, const HandFitter& fitter, const MethodVariant& refined,
                             const LevelRun& random_run, ExperimentData* d) {
  const std::array<std::pair<const char*, MarkerMask>, 4> masks = {
      std::pair<const char*, MarkerMask>{"all", kAllMarkersNoisy},
      {"a_b_middle", {true, true, false, false, true, false, false}},
      {"middle", {false, false, false, false, true, false, false}},
      {"other_tips", {false, false, true, true, false, true, true}}};
  const int trials = static_cast<int>(random_run.trials.size());
  for (size_t k = 0; k < masks.size(); ++k) {
    const LevelRun run = k == 0 ? random_run : RunRandomPoses(ctx, fitter, refined, trials, masks[k].second);
    d->metrics[Json::json_pointer(kMaximaKey + "/noisy_markers/" + masks[k].first)] =
        GestureSummaryToJson(SummarizeGesture(run, -1));
  }
}

// The per-trial series of the figure: random poses (block 0) and the gestures' trials (block 1).
DataSeries MaximaSeries(const LevelRun& random_run, const std::vector<Pooled>& pooled) {
  const std::vector<std::string> columns = {"lever_mm",      "middle_flex_deg", "roll_deg",          "tilt_deg",
                                            "wrist_max_deg", "little_max_deg",  "triangle_height_mm"};
  DataBlock random_block{"refined, 7.5 mm, uniformly random poses: per trial", columns, {}};
  DataBlock gesture_block{"refined, 7.5 mm, the nine gestures (both protocols): per trial", columns, {}};
  const auto row = [](const TrialRecord& r) {
    return std::vector<double>{r.lever_mm,          r.middle_flex_deg,      r.roll_deg,
                               r.tilt_deg,          r.errors.WristMaxDeg(), r.errors.LittleMaxDeg(),
                               r.triangle_height_mm};
  };
  for (const TrialRecord& r : random_run.trials) random_block.rows.push_back(row(r));
  for (const Pooled& p : pooled) gesture_block.rows.push_back(row(*p.r));
  return {"noise_maxima.dat", {random_block, gesture_block}};
}

// The random poses binned by the middle tip's distance from the a-b line, and the gestures' trials
// split by a straight or a curled middle finger: summaries in metrics, median flexions in the page.
void RecordLeverBins(const LevelRun& random_run, const std::vector<Pooled>& pooled, ExperimentData* d) {
  const std::array<double, 7> edges = {0, 10, 20, 40, 60, 80, 1e9};
  Json& page = d->page["maxima"];
  for (size_t b = 0; b + 1 < edges.size(); ++b) {
    std::vector<const TrialRecord*> in;
    std::vector<double> flex;
    for (const TrialRecord& r : random_run.trials) {
      if (r.lever_mm >= edges[b] && r.lever_mm < edges[b + 1]) {
        in.push_back(&r);
        flex.push_back(r.middle_flex_deg);
      }
    }
    const std::string key = kMaximaKey + "/lever_bins/" + std::to_string(b);
    d->metrics[Json::json_pointer(key)] = GestureSummaryToJson(SummarizeTrials(in));
    d->metrics[Json::json_pointer(key + "/lever_mm")] = {edges[b], b + 2 < edges.size() ? edges[b + 1] : -1.0};
    page["lever_flex_median_deg"].push_back(in.empty() ? Json(nullptr) : Json(Summarize(flex).median));
  }
  for (const bool bent : {false, true}) {
    std::vector<const TrialRecord*> in;
    std::vector<double> lever, flex;
    for (const Pooled& p : pooled) {
      if ((p.r->middle_flex_deg > 90.0) != bent) continue;
      in.push_back(p.r);
      lever.push_back(p.r->lever_mm);
      flex.push_back(p.r->middle_flex_deg);
    }
    if (in.empty()) continue;
    const std::string name = bent ? "bent" : "straight";
    const std::string key = kMaximaKey + "/gestures_middle_" + name;
    d->metrics[Json::json_pointer(key)] = GestureSummaryToJson(SummarizeTrials(in));
    d->metrics[Json::json_pointer(key + "/lever_mm")] = Summarize(lever).median;
    page["middle_flex_median_deg"][name] = Summarize(flex).median;
  }
}

// The 10 trials with the largest wrist error, for the page.
void RecordWorstTrials(const std::vector<Pooled>& pooled, const std::vector<std::string>& gesture_names,
                       ExperimentData* d) {
  std::vector<Pooled> sorted = pooled;
  std::sort(sorted.begin(), sorted.end(),
            [](const Pooled& x, const Pooled& y) { return x.r->errors.WristMaxDeg() > y.r->errors.WristMaxDeg(); });
  Json& worst = d->page["maxima"]["worst"];
  worst = Json::array();
  for (size_t i = 0; i < sorted.size() && i < 10; ++i) {
    const TrialRecord& r = *sorted[i].r;
    worst.push_back({{"fixed", sorted[i].fixed},
                     {"gesture", gesture_names[static_cast<size_t>(r.gesture)]},
                     {"wrist_deg", {r.errors.wrist_deg[0], r.errors.wrist_deg[1], r.errors.wrist_deg[2]}},
                     {"roll_deg", r.roll_deg},
                     {"tilt_deg", r.tilt_deg},
                     {"lever_mm", r.lever_mm},
                     {"middle_flex_deg", r.middle_flex_deg},
                     {"little_max_deg", r.errors.LittleMaxDeg()}});
  }
}

// The counts the page's paragraph quotes.
void RecordMaximaCounts(const LevelRun& random_run, const std::vector<Pooled>& pooled, const HandModel& model,
                        const HandPose& rest, ExperimentData* d) {
  int over12 = 0, over12_roll = 0, little_over18 = 0, little_over18_roll = 0;
  std::vector<double> lever_all;
  for (const Pooled& p : pooled) {
    lever_all.push_back(p.r->lever_mm);
    if (p.r->errors.WristMaxDeg() >= 12.0) {
      ++over12;
      if (p.r->roll_deg > p.r->tilt_deg) ++over12_roll;
    }
    if (p.r->errors.LittleMaxDeg() >= 18.0) {
      ++little_over18;
      if (p.r->roll_deg >= 6.0) ++little_over18_roll;
    }
  }
  std::vector<const TrialRecord*> near, far;
  for (const TrialRecord& r : random_run.trials) {
    if (r.lever_mm < 20.0) near.push_back(&r);
    if (r.lever_mm >= 40.0) far.push_back(&r);
  }
  Json& m = d->metrics;
  m[Json::json_pointer(kMaximaKey + "/trials")] = static_cast<int>(pooled.size());
  m[Json::json_pointer(kMaximaKey + "/wrist_over_12")] = over12;
  m[Json::json_pointer(kMaximaKey + "/wrist_over_12_roll_dominant")] = over12_roll;
  m[Json::json_pointer(kMaximaKey + "/lever_median_mm")] = Summarize(lever_all).median;
  m[Json::json_pointer(kMaximaKey + "/little_over_18")] = little_over18;
  m[Json::json_pointer(kMaximaKey + "/little_over_18_roll_over_6")] = little_over18_roll;
  m[Json::json_pointer(kMaximaKey + "/random_lever_under_20mm")] = GestureSummaryToJson(SummarizeTrials(near));
  m[Json::json_pointer(kMaximaKey + "/random_lever_over_40mm")] = GestureSummaryToJson(SummarizeTrials(far));
  const MarkerSet rest_markers = MarkersOf(model, rest);
  m[Json::json_pointer(kMaximaKey + "/a_b_distance_mm")] =
      (*rest_markers.position_mm[kPalmMarker] - *rest_markers.position_mm[kWristMarker]).norm();
}

}  // namespace

void ComputeNoiseMaxima(const ExperimentContext& ctx, const HandFitter& fitter, const MethodVariant& refined,
                        const LevelRun& mixed_run, const std::vector<LevelRun>& fixed_runs, const HandPose& rest,
                        ExperimentData* d) {
  std::vector<Pooled> pooled;
  for (const TrialRecord& r : mixed_run.trials) pooled.push_back({&r, false});
  for (const LevelRun& run : fixed_runs) {
    for (const TrialRecord& r : run.trials) pooled.push_back({&r, true});
  }
  // The nine gestures have only two middle fingers (straight, or curled back towards the palm), both with the
  // tip close to the a-b line; uniformly random poses cover every middle flexion and so every lever arm.
  const int random_trials = ctx.options.quick ? 300 : 3000;
  ctx.log.Line("noise: " + refined.name + ", " + std::to_string(random_trials) +
               " uniformly random poses at 7.5 mm (what sets the maxima)");
  const LevelRun random_run = RunRandomPoses(ctx, fitter, refined, random_trials, kAllMarkersNoisy);
  d->metrics[Json::json_pointer(kMaximaKey + "/random_poses")] = GestureSummaryToJson(SummarizeGesture(random_run, -1));
  d->page["maxima"]["random_trials"] = random_trials;
  RecordMarkerAttribution(ctx, fitter, refined, random_run, d);
  RecordLeverBins(random_run, pooled, d);
  d->series.push_back(MaximaSeries(random_run, pooled));
  RecordWorstTrials(pooled, d->page.at("gestures").get<std::vector<std::string>>(), d);
  RecordMaximaCounts(random_run, pooled, ctx.model, rest, d);
}

}  // namespace handfit
