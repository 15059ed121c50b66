// Tracking over frames (beyond the paper): smooth motion sequences with fresh marker noise in every
// frame, fitted frame by frame by `refined` and by the tracker (fitter/tracker.h), on markers.

#include <algorithm>
#include <chrono>
#include <cmath>
#include <limits>
#include <optional>
#include <sstream>

#include "core/units.h"
#include "core/stopwatch.h"
#include "fitter/tracker.h"
#include "reports/experiments.h"
#include "reports/gnuplot.h"
#include "reports/stats.h"

namespace handfit {
namespace {

constexpr int kWarmUpFrames = 10;  // the frames after which "from frame 10" counts

// The errors of one method over every frame of every sequence, in frame order per sequence.
struct FrameErrors {
  std::vector<PoseErrors> errors;
  std::vector<int> frame;  // index within its sequence
  int rejected = 0;        // tracker only: frames whose prior the markers contradicted
  double total_us = 0;     // wall time of everything the row needs
  void Add(const HandPose& truth, const HandPose& pose, int f, double us) {
    errors.push_back(ComparePoses(truth, pose));
    frame.push_back(f);
    total_us += us;
  }
};

std::vector<double> Column(const FrameErrors& run, int first_frame, double (*get)(const PoseErrors&)) {
  std::vector<double> out;
  for (size_t i = 0; i < run.errors.size(); ++i) {
    if (run.frame[i] >= first_frame) out.push_back(get(run.errors[i]));
  }
  return out;
}

double WristMax(const PoseErrors& e) { return e.WristMaxDeg(); }
double LittleMax(const PoseErrors& e) { return e.LittleMaxDeg(); }
double FingerMean(const PoseErrors& e) { return e.finger_mean_deg; }


// One noise level's runs: refined per frame, each tracker, each smoothed variant.
struct LevelRuns {
  FrameErrors refined;
  std::vector<FrameErrors> tracked, smoothed;
};

// The frame the page shows in 3-D: at 7.5 mm and from frame kWarmUpFrames on (before it the prior
// has not settled: frame 0 has none), the one whose fit by the default motion model's tracker
// (constant velocity for the wrist) is worst (largest mean finger joint error; a failed fit is
// worst of all), with that tracker's smoothed pose of the same frame.
constexpr size_t kShownSmoother = 3;  // ReportSmoothers(): tracked_constant_velocity_wrist_smoothed
struct ShownFrame {
  int sequence = -1, frame = -1;
  double finger_mean_deg = 0;
  HandPose truth;
  MarkerSet markers;
  std::optional<Keypoints3d> filtered, smoothed;
};

// Keeps frame `f` of sequence `q` in `shown` when its filtered fit is worse than the kept one's.
void OfferShownFrame(const HandPose& truth, const MarkerSet& markers, const FitResult& filtered, int q, int f,
                     ShownFrame* shown) {
  const double error =
      filtered.status == FitStatus::kFailed ? INFINITY : ComparePoses(truth, filtered.pose).finger_mean_deg;
  if (shown->frame >= 0 && !(error > shown->finger_mean_deg)) return;
  *shown = {q, f, error, truth, markers, KeypointsOf(filtered), std::nullopt};
}

// Fits one sequence at one level and appends every method's errors to `runs`; the first sequence
// at 7.5 mm also fills `series`; with `shown`, its frames are offered to it as sequence `q`.
void RunSequence(const HandFitter& fitter, const std::vector<TrackerVariant>& trackers,
                 const std::vector<HandPose>& truth, double level, NoiseDistribution noise, Rng& rng, LevelRuns* runs,
                 DataBlock* series, ShownFrame* shown = nullptr, int q = 0) {
  const HandModel& model = fitter.model();
  std::vector<HandTracker> running;
  running.reserve(trackers.size());
  for (const TrackerVariant& v : trackers) running.emplace_back(fitter, v.options);
  std::vector<TrackedRun> tracked(trackers.size());
  for (size_t f = 0; f < truth.size(); ++f) {
    const MarkerSet markers = PerturbMarkers(MarkersOf(model, truth[f]), level, noise, rng);
    const FitResult plain = fitter.Fit(markers, trackers[0].options.fit);
    runs->refined.Add(truth[f], plain.pose, static_cast<int>(f), plain.time.total_us);
    for (size_t k = 0; k < running.size(); ++k) {
      TrackedFrame frame;
      const Stopwatch start;
      const FitResult fit = running[k].Track(markers, &frame);
      const double us = start.ElapsedUs();
      runs->tracked[k].Add(truth[f], fit.pose, static_cast<int>(f), us);
      runs->tracked[k].rejected += fit.pose_prior_rejected ? 1 : 0;
      tracked[k].Add(fit, frame, us);
      if (shown != nullptr && k == ReportSmoothers()[kShownSmoother].tracker && static_cast<int>(f) >= kWarmUpFrames) {
        OfferShownFrame(truth[f], markers, fit, q, static_cast<int>(f), shown);
      }
    }
    if (series != nullptr) {
      const PoseErrors& r = runs->refined.errors.back();
      const PoseErrors& t = runs->tracked[0].errors.back();
      series->rows.push_back(
          {static_cast<double>(f), r.WristMaxDeg(), t.WristMaxDeg(), r.LittleMaxDeg(), t.LittleMaxDeg()});
    }
  }
  for (size_t v = 0; v < ReportSmoothers().size(); ++v) {
    const TrackedRun& run = tracked[ReportSmoothers()[v].tracker];
    const Stopwatch start;
    const std::vector<HandPose> poses = Smooth(model, run, ReportSmoothers()[v].lag);
    const double smoother_us = start.ElapsedUs() / static_cast<double>(truth.size());
    for (size_t f = 0; f < truth.size(); ++f) {
      runs->smoothed[v].Add(truth[f], poses[f], static_cast<int>(f), run.us[f] + smoother_us);
    }
    if (shown != nullptr && v == kShownSmoother && shown->sequence == q && shown->filtered) {
      shown->smoothed = KeypointsOf(model, poses[static_cast<size_t>(shown->frame)]);
    }
  }
}

// A table row per method (errors from `first_frame` on), its numbers recorded at /name/level/.
struct Row {
  std::string name;
  const FrameErrors* run;
  int first_frame;
};
// Records every row's numbers at <prefix>/<name>/<level>/ in `metrics`.
void RecordRows(double level, const std::vector<Row>& rows, Json& metrics, const std::string& prefix = "") {
  for (const Row& row : rows) {
    const std::string key = prefix + "/" + row.name + "/" + LevelKey(level);
    const std::vector<double> wrist = Column(*row.run, row.first_frame, WristMax);
    metrics[Json::json_pointer(key + "/frames")] = wrist.size();
    const double n = static_cast<double>(row.run->errors.size());
    RecordStats(metrics, key + "/wrist_max_deg", wrist);
    RecordStats(metrics, key + "/little_max_deg", Column(*row.run, row.first_frame, LittleMax));
    RecordStats(metrics, key + "/finger_mean_deg", Column(*row.run, row.first_frame, FingerMean));
    if (row.name != "refined") Record(metrics, key + "/prior_rejected", row.run->rejected, 0);
    Record(metrics, key + "/mean_total_us", row.run->total_us / n, 1);
  }
}

// The largest per-frame changes of the sequences' truth: any finger parameter (deg), the wrist's
// rotation (geodesic, deg) and translation (mm).
struct MotionSpeeds {
  double finger_deg = 0, rotation_deg = 0, translation_mm = 0;
  void Add(const HandModel& model, const HandPose& a, const HandPose& b) {
    const ReducedPose ra = ToReduced(model, a, 1e-6), rb = ToReduced(model, b, 1e-6);
    for (int i = kRThumbCmcRot; i < kNumReduced; ++i) {
      finger_deg = std::max(finger_deg, RadToDeg(std::abs(rb[i] - ra[i])));
    }
    const Eigen::AngleAxisd step(a.WorldFromWrist().linear().transpose() * b.WorldFromWrist().linear());
    rotation_deg = std::max(rotation_deg, RadToDeg(step.angle()));
    const Eigen::Vector3d move = b.WorldFromWrist().translation() - a.WorldFromWrist().translation();
    translation_mm = std::max(translation_mm, move.norm());
  }
};

// The rows of one motion's runs: refined, each tracker over all frames, each smoothed variant.
std::vector<Row> MotionRows(const std::vector<TrackerVariant>& trackers, const LevelRuns& runs) {
  std::vector<Row> rows = {{"refined", &runs.refined, 0}};
  for (size_t k = 0; k < trackers.size(); ++k) rows.push_back({trackers[k].name, &runs.tracked[k], 0});
  for (size_t v = 0; v < ReportSmoothers().size(); ++v) {
    rows.push_back({ReportSmoothers()[v].name, &runs.smoothed[v], 0});
  }
  return rows;
}

// The other motion generators at `level` (the third table; the eased keys' runs are the first
// tables'): every method recorded at /motion/<kind>/<method>/<level>/, with /motion/<kind>/max_step.
void RunOtherMotions(const ExperimentContext& ctx, const HandFitter& fitter, const MotionSequenceSpec& spec,
                     int sequences, double level, Json& metrics) {
  const std::vector<TrackerVariant> trackers = ReportTrackers(NoiseSigmaMm(ctx.options.marker_noise, level));
  for (MotionKind kind : {MotionKind::kSplineKeys, MotionKind::kGestureHolds}) {
    MotionSequenceSpec other = spec;
    other.kind = kind;
    const std::string name = MotionKindName(kind);
    LevelRuns runs;
    runs.tracked.resize(trackers.size());
    runs.smoothed.resize(ReportSmoothers().size());
    MotionSpeeds speeds;
    for (int q = 0; q < sequences; ++q) {
      Rng rng = RngForItem(ctx.options.seed ^ 0x7ac4 ^ (static_cast<uint64_t>(kind) << 20), static_cast<uint64_t>(q));
      const std::vector<HandPose> truth = SampleMotionSequence(ctx.model, other, rng);
      for (size_t f = 1; f < truth.size(); ++f) speeds.Add(ctx.model, truth[f - 1], truth[f]);
      RunSequence(fitter, trackers, truth, level, ctx.options.marker_noise, rng, &runs, nullptr);
    }
    metrics["motion"][name]["max_step"] = {{"finger_deg", speeds.finger_deg},
                                           {"rotation_deg", speeds.rotation_deg},
                                           {"translation_mm", speeds.translation_mm}};
    RecordRows(level, MotionRows(trackers, runs), metrics, "/motion/" + name);
  }
}

// "eased_keys: filters, wrist X m, little Y m; smoothed, ..." naming, per motion, the tracker
// (ReportTrackers) and the smoothed variant (ReportSmoothers) with the lowest median wrist and
// little-finger errors at `level_mm` (read back from the recorded metrics).
std::string MotionWinners(const Json& metrics, double level_mm) {
  std::vector<std::string> filters, smoothed;
  for (const TrackerVariant& v : ReportTrackers(1.0)) filters.push_back(v.name);
  for (const SmoothedVariant& v : ReportSmoothers()) smoothed.push_back(v.name);
  const std::string level = LevelKey(level_mm);
  std::ostringstream out;
  for (MotionKind kind : {MotionKind::kEasedKeys, MotionKind::kSplineKeys, MotionKind::kGestureHolds}) {
    const std::string name = MotionKindName(kind);
    const Json& rows = kind == MotionKind::kEasedKeys ? metrics : metrics.at("motion").at(name);
    const auto best = [&](const std::string& error, const std::vector<std::string>& methods) {
      std::string winner;
      double lowest = std::numeric_limits<double>::infinity();
      for (const std::string& method : methods) {
        const double median = rows.at(method).at(level).at(error).at("median").get<double>();
        if (median < lowest) lowest = median, winner = method;
      }
      return winner + " " + FormatNumber(lowest, 2);
    };
    out << (kind == MotionKind::kEasedKeys ? "" : "; ") << name << ": filters, wrist " << best("wrist_max_deg", filters)
        << ", little " << best("little_max_deg", filters) << "; smoothed, wrist " << best("wrist_max_deg", smoothed)
        << ", little " << best("little_max_deg", smoothed);
  }
  return out.str();
}

}  // namespace

const std::vector<SmoothedVariant>& ReportSmoothers() {
  static const std::vector<SmoothedVariant> variants = {
      {"tracked_lag_5", 0, 5},
      {"tracked_smoothed", 0, kWholeSequence},
      {"tracked_constant_velocity_smoothed", 1, kWholeSequence},
      {"tracked_constant_velocity_wrist_smoothed", 2, kWholeSequence}};
  return variants;
}

void TrackedRun::Add(const FitResult& fit, const TrackedFrame& frame, double track_us) {
  frames.push_back(fit.status == FitStatus::kFailed ? std::nullopt : std::optional(frame));
  fitted.push_back(fit.pose);
  us.push_back(track_us);
}

std::vector<HandPose> Smooth(const HandModel& model, const TrackedRun& run, int lag) {
  FixedLagSmoother smoother(model, lag);
  std::vector<HandPose> out;
  const auto append = [&out](const std::vector<FixedLagSmoother::Released>& released) {
    for (const FixedLagSmoother::Released& r : released) out.push_back(r.pose);
  };
  for (size_t f = 0; f < run.frames.size(); ++f) {
    if (run.frames[f]) {
      append(smoother.Add(*run.frames[f]));
    } else {
      append(smoother.Flush());
      out.push_back(run.fitted[f]);
    }
  }
  append(smoother.Flush());
  return out;
}

std::vector<TrackerVariant> ReportTrackers(double marker_noise_mm) {
  TrackerOptions options;
  options.fit.method = FitMethod::kRefined;
  options.fit.record_error_steps = false;
  options.marker_noise_mm = marker_noise_mm;
  std::vector<TrackerVariant> out;
  for (const auto& [name, model] : {std::pair{"tracked", MotionModel::kRandomWalk},
                                    {"tracked_constant_velocity", MotionModel::kConstantVelocity},
                                    {"tracked_constant_velocity_wrist", MotionModel::kConstantVelocityWrist}}) {
    options.model = model;
    out.push_back({name, options});
  }
  return out;
}

namespace {

// The rows of the first table at one level: refined, then each tracker over all frames and from frame 10.
std::vector<Row> FilterRows(const std::vector<TrackerVariant>& trackers, const LevelRuns& runs) {
  std::vector<Row> rows = {{"refined", &runs.refined, 0}};
  for (size_t k = 0; k < trackers.size(); ++k) {
    rows.push_back({trackers[k].name, &runs.tracked[k], 0});
    rows.push_back({trackers[k].name + "_from_frame_10", &runs.tracked[k], kWarmUpFrames});
  }
  return rows;
}

std::vector<Row> SmoothedRows(const LevelRuns& runs) {
  std::vector<Row> rows;
  for (size_t v = 0; v < ReportSmoothers().size(); ++v)
    rows.push_back({ReportSmoothers()[v].name, &runs.smoothed[v], 0});
  return rows;
}

void RecordSettings(const MotionSequenceSpec& spec, int sequences, const MotionSpeeds& speeds, ExperimentData* d) {
  const TrackerOptions defaults;
  const MotionNoise& motion = defaults.motion;
  const MotionNoise& acceleration = defaults.acceleration;
  d->metrics["sequences"] = sequences;
  d->metrics["frames_per_sequence"] = spec.frames;
  d->metrics["frames_per_key"] = spec.frames_per_key;
  d->metrics["motion_noise"] = {{"translation_mm", motion.translation_mm},
                                {"rotation_deg", motion.rotation_deg},
                                {"finger_deg", motion.finger_deg}};
  d->metrics["acceleration_noise"] = {{"translation_mm", acceleration.translation_mm},
                                      {"rotation_deg", acceleration.rotation_deg},
                                      {"finger_deg", acceleration.finger_deg}};
  d->metrics["max_step"] = {{"finger_deg", speeds.finger_deg},
                            {"rotation_deg", speeds.rotation_deg},
                            {"translation_mm", speeds.translation_mm}};
  d->page["max_translation_mm"] = spec.max_translation_mm;
  d->page["hold_frames"] = spec.hold_frames;
}

constexpr std::array<double, 3> kTrackingLevelsMm = {2.5, 5.0, 7.5};

void AddShownCase(const ExperimentContext& ctx, const ShownFrame& shown, ExperimentData* d) {
  if (shown.frame < 0) return;
  SkeletonCase c;
  c.name = "tracking_worst";
  c.frame = CaseFrame::kWorld;
  c.truth_mm = KeypointsOf(ctx.model, shown.truth);
  c.fits_mm = {shown.filtered, shown.smoothed};
  c.markers_mm = shown.markers.position_mm;
  const std::string how = !shown.filtered
                              ? std::string("the filter's fit failed (only the truth is drawn)")
                              : "filtered, mean finger joint error " + FormatNumber(shown.finger_mean_deg, 2) + " deg";
  c.caption = "The worst frame at 7.5 mm marker noise from frame " + std::to_string(kWarmUpFrames + 1) +
              " on: sequence " + std::to_string(shown.sequence + 1) + ", frame " + std::to_string(shown.frame + 1) +
              ", tracked_constant_velocity_wrist (the default motion model), " + how +
              ". Green: the true skeleton; orange: the filter; grey: the same frame smoothed over the whole sequence "
              "(tracked_constant_velocity_wrist_smoothed); spheres in the marker colours: the noisy markers. The "
              "markers' world frame, seen first from the palm side of the unposed hand, fingers up.";
  d->models.push_back(c);
}

}  // namespace

ExperimentData ComputeTracking(const ExperimentInputs& in) {
  const ExperimentContext& ctx = in.ctx;
  ExperimentData d;
  const int sequences = ctx.options.quick ? 6 : 40;
  MotionSequenceSpec spec;
  spec.frames = ctx.options.quick ? 30 : 60;
  DataBlock series{"one sequence at 7.5 mm: per-frame errors (deg)",
                   {"frame", "refined_wrist", "tracked_wrist", "refined_little", "tracked_little"}, {}};
  MotionSpeeds speeds;  // the same sequences at every level: measured at the first
  ShownFrame shown;
  for (double level : kTrackingLevelsMm) {
    const std::vector<TrackerVariant> trackers = ReportTrackers(NoiseSigmaMm(ctx.options.marker_noise, level));
    LevelRuns runs;
    runs.tracked.resize(trackers.size());
    runs.smoothed.resize(ReportSmoothers().size());
    for (int q = 0; q < sequences; ++q) {
      Rng rng = RngForItem(ctx.options.seed ^ 0x7ac4, static_cast<uint64_t>(q));
      const std::vector<HandPose> truth = SampleMotionSequence(ctx.model, spec, rng);
      for (size_t f = 1; level == kTrackingLevelsMm[0] && f < truth.size(); ++f) {
        speeds.Add(ctx.model, truth[f - 1], truth[f]);
      }
      RunSequence(in.fitter, trackers, truth, level, ctx.options.marker_noise, rng, &runs,
                  level == 7.5 && q == 0 ? &series : nullptr, level == 7.5 ? &shown : nullptr, q);
    }
    RecordRows(level, FilterRows(trackers, runs), d.metrics);
    RecordRows(level, SmoothedRows(runs), d.metrics);
  }
  RunOtherMotions(ctx, in.fitter, spec, sequences, kTrackingLevelsMm.back(), d.metrics);
  d.series.push_back({"tracking_series.dat", {series}});
  RecordSettings(spec, sequences, speeds, &d);
  AddShownCase(ctx, shown, &d);
  return d;
}

namespace {

const std::vector<std::string> kTrackingHeader = {
    "noise (mm)",        "method",         "frames",        "wrist max-axis error", "little-finger max-joint error",
    "finger mean error", "prior rejected", "mean time (us)"};

// The row of method `name` recorded at <prefix>/<name>/<level>/ (RecordRows).
std::vector<std::string> TrackingRow(const Json& m, const std::string& prefix, const std::string& name, double level,
                                     const std::string& label) {
  const std::string key = prefix + "/" + name + "/" + LevelKey(level);
  return {label,
          name,
          std::to_string(m.at(Json::json_pointer(key + "/frames")).get<size_t>()),
          StatsCell(m, key + "/wrist_max_deg"),
          StatsCell(m, key + "/little_max_deg"),
          StatsCell(m, key + "/finger_mean_deg"),
          name == "refined" ? "-" : Cell(m, key + "/prior_rejected", 0),
          Cell(m, key + "/mean_total_us", 1)};
}

std::vector<std::string> FilterNames(bool from_frame_10) {
  std::vector<std::string> names = {"refined"};
  for (const TrackerVariant& v : ReportTrackers(1.0)) {
    names.push_back(v.name);
    if (from_frame_10) names.push_back(v.name + "_from_frame_10");
  }
  return names;
}

std::vector<std::string> SmootherNames() {
  std::vector<std::string> names;
  for (const SmoothedVariant& v : ReportSmoothers()) names.push_back(v.name);
  return names;
}

// The paper's per-frame maxima as the last row, for scale.
void AddPaperRow(HtmlTable* table) {
  table->rows.push_back({"7.5", "paper (per frame)", "-", "- / - / 12", "- / - / 18", "-", "-", "-"});
  table->row_classes.assign(table->rows.size() - 1, "");
  table->row_classes.push_back("note");
}

std::vector<HtmlTable> TrackingTables(const Json& m) {
  const int sequences = m.at("sequences").get<int>();
  HtmlTable t, smoothing, motions;
  t.caption = "Per-frame errors over " + std::to_string(sequences) + " sequences of " +
              std::to_string(m.at("frames_per_sequence").get<int>()) +
              " frames, median / p95 / max (deg); the paper's per-frame maxima at 7.5 mm: wrist about 12 deg, little "
              "finger about 18 deg; time: the fit (refined) or Track (the filter with the smoother's record)";
  smoothing.caption =
      "Smoothed: each frame given the frames after it too, 5 of them (fixed lag) or the whole "
      "sequence; the same frames as above, errors over all of them; time: Track and the smoother";
  const double level = kTrackingLevelsMm.back();
  motions.caption = "Other motions at " + FormatNumber(level, 1) + " mm: " + std::to_string(sequences) +
                    " sequences of each generator, every frame, median / p95 / max (deg); eased_keys is the "
                    "tables' above";
  t.header = smoothing.header = kTrackingHeader;
  motions.header = kTrackingHeader;
  motions.header[0] = "motion";
  for (double l : kTrackingLevelsMm) {
    for (const std::string& name : FilterNames(true)) t.rows.push_back(TrackingRow(m, "", name, l, FormatNumber(l, 1)));
    for (const std::string& name : SmootherNames())
      smoothing.rows.push_back(TrackingRow(m, "", name, l, FormatNumber(l, 1)));
  }
  std::vector<std::string> rows = FilterNames(false);
  for (const std::string& name : SmootherNames()) rows.push_back(name);
  for (MotionKind kind : {MotionKind::kEasedKeys, MotionKind::kSplineKeys, MotionKind::kGestureHolds}) {
    const std::string motion = MotionKindName(kind);
    const std::string prefix = kind == MotionKind::kEasedKeys ? "" : "/motion/" + motion;
    for (const std::string& name : rows) motions.rows.push_back(TrackingRow(m, prefix, name, level, motion));
  }
  std::vector<HtmlTable> out = {t, smoothing, motions};
  for (HtmlTable& table : out) AddPaperRow(&table);
  return out;
}

std::string TrackingSeriesScript() {
  std::ostringstream p;
  p << "set title 'One sequence at 7.5 mm: refined per frame against the tracker'\nset xlabel 'frame'\n"
    << "set ylabel 'error (deg)'\nset key below horizontal\nplot"
    << " 'data/tracking_series.dat' using 1:2 with lines lw 1.5 lc rgb '#d95f02' title 'refined wrist',"
    << " '' using 1:3 with lines lw 2 lc rgb '#1b9e77' title 'tracked wrist',"
    << " '' using 1:4 with lines dt 2 lc rgb '#d95f02' title 'refined little finger',"
    << " '' using 1:5 with lines dt 2 lw 2 lc rgb '#1b9e77' title 'tracked little finger'\n";
  return p.str();
}

std::vector<std::string> TrackingParagraphs(const ExperimentContext& ctx, const ExperimentData& d) {
  const Json& m = d.metrics;
  const double level = kTrackingLevelsMm.back();
  const auto step = [&m](const char* k) { return m.at("max_step").at(k).get<double>(); };
  std::vector<std::string> p;
  p.push_back(
      "Sequences (scenes/pose_sampling.h SampleMotionSequence): a key pose every " +
      std::to_string(m.at("frames_per_key").get<int>()) +
      " frames, each a noise-protocol pose (every finger parameter uniform within its limits, the wrist rotated by "
      "up to +-30 deg per Euler angle) moved by up to +-" +
      FormatNumber(d.page.at("max_translation_mm").get<double>(), 0) +
      " mm per axis, eased between keys. The largest change between two frames (measured): " +
      FormatNumber(step("finger_deg"), 1) + " deg for a finger parameter, " + FormatNumber(step("rotation_deg"), 1) +
      " deg of wrist rotation, " + FormatNumber(step("translation_mm"), 1) +
      " mm of wrist translation; at 30 frames/s a finger joint turns by up to " +
      FormatNumber(30 * step("finger_deg"), 0) +
      " deg/s. Every frame gets fresh marker noise of the report's reading (" +
      NoiseDistributionName(ctx.options.marker_noise) +
      "). refined fits each frame alone; the tracker (fitter/tracker.h, docs/fitter.md \"Tracking\") fits it under "
      "the previous frames' estimate as a Gaussian prior, an information filter with the reading's per-axis "
      "sigma as the marker noise and one of two motion models: a random walk of 5 mm, 3 deg and 5 deg per frame "
      "(tracked), or a constant velocity whose change per frame has sd 0.5 mm, 0.3 deg and 0.5 deg "
      "(tracked_constant_velocity; a white-noise acceleration), or the wrist so and the fingers on the random walk "
      "(tracked_constant_velocity_wrist). The noises are TrackerOptions' defaults, set from the sequences' "
      "speeds, not from the errors. The first frame of a sequence has no prior, so the "
      "tracked rows are given over all frames and from frame " +
      std::to_string(kWarmUpFrames) + ".");
  p.push_back(
      "Smoothed (second table): the filter's frames corrected backwards by a Rauch-Tung-Striebel pass "
      "(fitter/tracker.h SmoothTrack, FixedLagSmoother), so each frame also uses the frames after it: 5 of them "
      "(tracked_lag_5, a frame comes out 5 frames late: 1/6 s at 30 frames/s) or all of its sequence (offline, "
      "the *_smoothed rows). Its own cost is the gain each frame records and one matrix-vector product per frame "
      "and lag step.");
  p.push_back("Other motions (third table, " + FormatNumber(level, 1) + " mm only): the same methods on " +
              std::to_string(m.at("sequences").get<int>()) +
              " sequences of each of two more generators, so that the choice of a default "
              "motion model does not rest on the one above (eased_keys, which stops at every key): spline_keys passes "
              "through its keys on a Catmull-Rom spline and never stops; gesture_holds holds one of the nine gestures "
              "still for " +
              std::to_string(d.page.at("hold_frames").get<int>()) +
              " frames, then eases to another (wrist as above). "
              "Lowest median per motion (" +
              MotionWinners(m, level) +
              "). The tracker's default motion model, "
              "constant-velocity-wrist, was chosen from this table (docs/fitter.md, \"Which motion model\").");
  p.push_back(
      "This is not the paper's protocol, whose fits are per frame: it shows what the title's 'tracking' adds to "
      "seven markers. The paper's per-frame maxima are shown for scale.");
  return p;
}

}  // namespace

ReportSection PresentTracking(const ExperimentInputs& in, const ExperimentData& d) {
  ReportSection s;
  s.title = "Tracking - the previous frames as a prior (beyond the paper; markers)";
  s.tables = TrackingTables(d.metrics);
  WriteSeries(in.ctx, d);
  s.figures.push_back({RenderGnuplotFigure(in.ctx.Dir(), {"tracking_series", TrackingSeriesScript(), 900, 480}),
                       "Wrist (max-axis) and little-finger (max-joint) errors per frame of the first sequence, "
                       "7.5 mm",
                       kNothingClipped});
  PresentViews(in.ctx, d, &s);
  s.paragraphs = TrackingParagraphs(in.ctx, d);
  return s;
}

}  // namespace handfit
