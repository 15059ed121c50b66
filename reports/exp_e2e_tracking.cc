// End to end over sequences: tracking over rendered frames (beyond the paper) and the frame rate
// of the whole pipeline.

#include <algorithm>

#include "core/units.h"
#include "reports/e2e_common.h"
#include "reports/experiments.h"
#include "reports/stats.h"

namespace handfit {
namespace {

// How a frame saw each fingertip: triangulated (both views), one view only (a ray), or neither.
enum class TipView { kPoint, kRay, kHidden };
std::array<TipView, kNumFingers> TipViews(const MarkerObservations& o) {
  std::array<TipView, kNumFingers> out{};
  for (Finger f : kAllFingers) {
    const int m = kThumbTip + FingerIndex(f);
    out[FingerIndex(f)] = o.points.position_mm[m] ? TipView::kPoint : o.rays[m] ? TipView::kRay : TipView::kHidden;
  }
  return out;
}

// One row of the e2e_tracking table: a method's errors over the frames every method fitted.
struct E2eTrackingRun {
  std::string name;
  std::vector<double> finger_mean, wrist;
  std::array<std::vector<double>, 3> finger_by_view;  // TipView order
  int rejected = 0;
  void Add(const SceneTruth& truth, const FitResult& fit, const MarkerSet& measured,
           const std::array<TipView, kNumFingers>& views) {
    const E2eFrameErrors e = Score(truth, fit, measured);
    finger_mean.push_back(e.pose.finger_mean_deg);
    wrist.push_back(e.pose.wrist_geodesic_deg);
    const std::array<double, kNumFingers> pf = PerFingerErrorDeg(truth.pose, fit.pose);
    for (int k = 0; k < kNumFingers; ++k) finger_by_view[static_cast<int>(views[k])].push_back(pf[k]);
    rejected += fit.pose_prior_rejected ? 1 : 0;
  }
};

// The e2e_tracking methods, in the order of the fits of each frame: refined per frame, the report's
// trackers, their smoothed rows (ReportSmoothers), then with the one-view rays: refined per frame
// (FitWithRays, as e2e_accuracy), the random walk on the observations, and it smoothed.
struct E2eTrackingMethods {
  std::vector<TrackerVariant> trackers;
  TrackerVariant ray_tracker;
  RayFitOptions ray_fit;
  std::vector<std::string> Names() const {
    std::vector<std::string> names = {"refined"};
    for (const TrackerVariant& t : trackers) names.push_back(t.name);
    for (const SmoothedVariant& v : ReportSmoothers()) names.push_back(v.name);
    for (const char* n : {"refined_rays", "tracked_rays", "tracked_rays_smoothed"}) names.push_back(n);
    return names;
  }
};

E2eTrackingMethods MakeE2eTrackingMethods(double stated_noise_mm) {
  E2eTrackingMethods m;
  m.trackers = ReportTrackers(stated_noise_mm);
  m.ray_tracker = {"tracked_rays", m.trackers[0].options};
  m.ray_tracker.options.hidden_finger = HiddenFingerDefault::kNeighbourMean;  // as refined_rays on a restart
  m.ray_fit.fit = m.trackers[0].options.fit;
  m.ray_fit.hidden_finger = HiddenFingerDefault::kNeighbourMean;
  return m;
}

// One rendered sequence: per frame, its truth, its observations and every method's fit (Names' order).
struct RenderedSequence {
  std::vector<FrameView> views;
  std::vector<SceneTruth> truth;
  std::vector<MarkerObservations> observations;
  std::vector<std::vector<FitResult>> fits;
};

RenderedSequence TrackRenderedSequence(const HandFitter& fitter, Renderer& renderer, const MarkerDetector& detector,
                                       const E2eTrackingMethods& methods, const std::vector<HandPose>& poses,
                                       uint64_t scene_seed) {
  std::vector<HandTracker> running;
  running.reserve(methods.trackers.size());
  for (const TrackerVariant& v : methods.trackers) running.emplace_back(fitter, v.options);
  HandTracker ray_tracker(fitter, methods.ray_tracker.options);
  std::vector<TrackedRun> tracked(methods.trackers.size());
  TrackedRun ray_run;
  RenderedSequence out;
  for (const HandPose& pose : poses) {
    const Rendered r = RenderAndMeasure(renderer, detector, MakeReportScene(fitter.model(), pose, scene_seed));
    out.views.push_back(ViewOf(r));
    out.truth.push_back(r.scene.truth);
    out.observations.push_back(r.markers.Observations());
    const MarkerObservations& obs = out.observations.back();
    std::vector<FitResult>& fits = out.fits.emplace_back();
    fits.push_back(fitter.Fit(obs.points, methods.trackers[0].options.fit));
    for (size_t k = 0; k < running.size(); ++k) {
      TrackedFrame frame;
      fits.push_back(running[k].Track(obs.points, &frame));
      tracked[k].Add(fits.back(), frame, fits.back().time.total_us);
    }
    TrackedFrame frame;
    fits.push_back(FitWithRays(fitter, obs, methods.ray_fit));
    fits.push_back(ray_tracker.Track(obs, &frame));
    ray_run.Add(fits.back(), frame, fits.back().time.total_us);
  }
  // The smoothed rows: a tracker's fit of frame f with its smoothed pose (a failed fit as it is).
  const auto smoothed = [&](size_t f, size_t fit_index, const std::vector<HandPose>& smoothed_poses) {
    const FitResult& fit = out.fits[f][fit_index];
    if (fit.status == FitStatus::kFailed) return fit;
    return WithSmoothedPose(fitter.model(), fit, smoothed_poses[f], out.observations[f].points);
  };
  // ReportSmoothers' rows go after the trackers' (before refined_rays), the ray tracker's last.
  const size_t first_ray_row = 1 + methods.trackers.size();
  std::vector<std::vector<FitResult>> smoothed_rows(poses.size());
  for (const SmoothedVariant& v : ReportSmoothers()) {
    const std::vector<HandPose> p = Smooth(fitter.model(), tracked[v.tracker], v.lag);
    for (size_t f = 0; f < poses.size(); ++f) smoothed_rows[f].push_back(smoothed(f, 1 + v.tracker, p));
  }
  const std::vector<HandPose> ray_smoothed = Smooth(fitter.model(), ray_run, kWholeSequence);
  for (size_t f = 0; f < poses.size(); ++f) {
    std::vector<FitResult>& fits = out.fits[f];
    fits.push_back(smoothed(f, fits.size() - 1, ray_smoothed));
    fits.insert(fits.begin() + static_cast<long>(first_ray_row), smoothed_rows[f].begin(), smoothed_rows[f].end());
  }
  return out;
}

// Rendering is noise-free, so the stated marker noise is the triangulation's: 0.14 mm mean 3-D
// error in e2e_accuracy, a per-axis sigma of about 0.09 mm, stated as 0.15 (docs/fitter.md,
// "Tracking", has what a larger stated noise costs).
constexpr double kStatedNoiseMm = 0.15;

// The counts of the frames of every sequence.
struct E2eTrackingCounts {
  int frames = 0, frames_with_hidden_tip = 0, failed = 0;
  std::array<int, 3> tips_by_view{};
};

// Scores one tracked sequence: a frame where any method failed is counted and left out of every row.
void ScoreSequence(const RenderedSequence& seq, std::vector<E2eTrackingRun>* runs, E2eTrackingCounts* counts) {
  for (size_t f = 0; f < seq.truth.size(); ++f) {
    ++counts->frames;
    const auto failed_fit = [](const FitResult& fit) { return fit.status == FitStatus::kFailed; };
    if (std::any_of(seq.fits[f].begin(), seq.fits[f].end(), failed_fit)) {
      ++counts->failed;
      continue;
    }
    const std::array<TipView, kNumFingers> views = TipViews(seq.observations[f]);
    for (TipView v : views) ++counts->tips_by_view[static_cast<int>(v)];
    if (std::count(views.begin(), views.end(), TipView::kPoint) < kNumFingers) ++counts->frames_with_hidden_tip;
    for (size_t i = 0; i < runs->size(); ++i)
      (*runs)[i].Add(seq.truth[f], seq.fits[f][i], seq.observations[f].points, views);
  }
}

// What the page shows: the first sequence as an animation and the frame whose filtered fit (the
// ray tracker, tracked_rays) is worst, as overlays and in the 3-D view; beside the filter, its
// smoother over the whole sequence (tracked_rays_smoothed).
constexpr const char* kShownFilter = "tracked_rays";
constexpr const char* kShownSmoother = "tracked_rays_smoothed";
struct WorstFrame {
  FrameView view;
  FitResult filter, smoother;
  int sequence = 0, frame = 0;
  double finger_mean_deg = -1;
};

// A panel's label, short enough for a panel cropped to the hand: the method and its mean finger
// joint error.
std::string FitLabel(const char* method, const FitResult& fit, const SceneTruth& truth, const MarkerSet& measured) {
  if (fit.status == FitStatus::kFailed) return std::string(method) + ": failed";
  return std::string(method) + " " + FormatNumber(Score(truth, fit, measured).pose.finger_mean_deg, 2) + " deg";
}

AnimationFigure SequenceAnimation(const RenderedSequence& seq, size_t filter, size_t smoother) {
  AnimationFigure a;
  a.webp = "e2e_tracking/sequence.webp";
  a.caption = "The first sequence, frame by frame (" + std::to_string(seq.views.size()) +
              " frames, looping): left, the ray tracker's filtered fit (" + kShownFilter +
              ", the frames up to this one); right, the same smoothed over the whole sequence (" + kShownSmoother +
              "); in colour over the true skeleton (thin, white) on the rendered left image, each panel labelled "
              "with its mean finger joint error; crosses: detected marker centroids";
  a.frame_ms = 250;
  for (size_t f = 0; f < seq.views.size(); ++f) {
    AnimationFigure::Frame frame;
    frame.title = "frame " + std::to_string(f + 1) + " / " + std::to_string(seq.views.size());
    const MarkerSet& measured = seq.observations[f].points;
    frame.panels.push_back(FitOverlay(seq.views[f], seq.fits[f][filter], "", "",
                                      FitLabel("filter", seq.fits[f][filter], seq.truth[f], measured)));
    frame.panels.push_back(FitOverlay(seq.views[f], seq.fits[f][smoother], "", "",
                                      FitLabel("smoother", seq.fits[f][smoother], seq.truth[f], measured)));
    a.frames.push_back(std::move(frame));
  }
  return a;
}

void KeepWorstFrame(const RenderedSequence& seq, int sequence, size_t filter, size_t smoother, WorstFrame* worst) {
  for (size_t f = 0; f < seq.views.size(); ++f) {
    const FitResult& fit = seq.fits[f][filter];
    if (fit.status == FitStatus::kFailed) continue;  // counted as a failed frame, not scored
    const double e = Score(seq.truth[f], fit, seq.observations[f].points).pose.finger_mean_deg;
    if (e <= worst->finger_mean_deg) continue;
    *worst = {seq.views[f], fit, seq.fits[f][smoother], sequence, static_cast<int>(f), e};
  }
}

void AddWorstFrame(const WorstFrame& w, ExperimentData* d) {
  if (w.finger_mean_deg < 0) return;
  const std::string where = "sequence " + std::to_string(w.sequence + 1) + ", frame " + std::to_string(w.frame + 1);
  const std::string what =
      " (in colour) over the true skeleton (thin, white) on the left image; crosses: detected "
      "marker centroids";
  const std::string error = FormatNumber(w.finger_mean_deg, 2);
  d->overlays.push_back(FitOverlay(w.view, w.filter, "e2e_tracking/worst_filter.png",
                                   "The frame whose filtered fit is worst, " + where + ": " + kShownFilter + what,
                                   "filter (" + std::string(kShownFilter) + "), finger error " + error + " deg"));
  d->overlays.push_back(
      FitOverlay(w.view, w.smoother, "e2e_tracking/worst_smoother.png",
                 "The same frame smoothed over the whole sequence: " + std::string(kShownSmoother) + what,
                 "smoother (" + std::string(kShownSmoother) + ")"));
  d->models.push_back(FitCase(w.view, w.filter, "e2e_tracking_worst",
                              "The frame whose filtered fit (" + std::string(kShownFilter) + ") is worst, " + where +
                                  ", mean finger joint error " + error +
                                  " deg. Green: the true skeleton; orange: the filtered fit; spheres in the marker "
                                  "colours: the triangulated markers. Camera-1 frame, seen first from camera 1."));
}

void RecordE2eTracking(const std::vector<E2eTrackingRun>& runs, const E2eTrackingCounts& c, int sequences, Json& m) {
  for (const E2eTrackingRun& run : runs) {
    const std::string k = "/" + run.name;
    RecordSummary(m, k + "/finger_mean_deg", run.finger_mean);
    RecordSummary(m, k + "/wrist_deg", run.wrist);
    const std::array<const char*, 3> by_view = {"/tip_seen_finger_deg", "/tip_one_view_finger_deg",
                                                "/tip_hidden_finger_deg"};
    for (int v = 0; v < 3; ++v) {
      if (!run.finger_by_view[v].empty()) RecordSummary(m, k + by_view[v], run.finger_by_view[v]);
    }
    if (run.name != "refined" && run.name != "refined_rays") Record(m, k + "/prior_rejected", run.rejected, 0);
  }
  m["sequences"] = sequences;
  m["frames"] = c.frames;
  m["frames_failed"] = c.failed;
  m["frames_with_a_tip_not_triangulated"] = c.frames_with_hidden_tip;
  m["fingers_tip_one_view"] = c.tips_by_view[1];
  m["fingers_tip_hidden"] = c.tips_by_view[2];
  m["stated_marker_noise_mm"] = kStatedNoiseMm;
}

}  // namespace

// Tracking end to end (beyond the paper): motion sequences rendered frame by frame from the report's
// rig, detected and triangulated; refined per frame against the trackers (fitter/tracker.h) on the
// same triangulated markers, and with the one-view rays. A fingertip hidden in both views leaves its
// finger at the initial pose in a per-frame fit; the tracker carries it from the frames where it was seen.
ExperimentData ComputeE2eTracking(const ExperimentInputs& in) {
  const ExperimentContext& ctx = in.ctx;
  Renderer& renderer = in.RendererOrThrow();
  ExperimentData d;
  const int sequences = ctx.options.quick ? 2 : 10;
  MotionSequenceSpec spec;
  spec.frames = ctx.options.quick ? 12 : 40;
  spec.max_wrist_rotation_rad = DegToRad(15);  // as e2e_accuracy
  spec.max_translation_mm = 30;
  const E2eTrackingMethods methods = MakeE2eTrackingMethods(kStatedNoiseMm);
  std::vector<E2eTrackingRun> runs;
  for (const std::string& name : methods.Names()) runs.push_back({name, {}, {}, {}, 0});
  E2eTrackingCounts counts;
  const std::vector<std::string> names = methods.Names();
  const auto index = [&names](const char* name) {
    return static_cast<size_t>(std::find(names.begin(), names.end(), name) - names.begin());
  };
  WorstFrame worst;
  for (int q = 0; q < sequences; ++q) {
    ctx.log.Line("e2e tracking: sequence " + std::to_string(q + 1) + " / " + std::to_string(sequences));
    Rng rng = RngForItem(ctx.options.seed ^ 0xe2e7, static_cast<uint64_t>(q));
    const std::vector<HandPose> truth = SampleMotionSequence(ctx.model, spec, rng);
    const RenderedSequence seq =
        TrackRenderedSequence(in.fitter, renderer, *in.detector, methods, truth, ctx.options.seed + q);
    ScoreSequence(seq, &runs, &counts);
    if (q == 0) d.animations.push_back(SequenceAnimation(seq, index(kShownFilter), index(kShownSmoother)));
    KeepWorstFrame(seq, q, index(kShownFilter), index(kShownSmoother), &worst);
  }
  AddWorstFrame(worst, &d);
  RecordE2eTracking(runs, counts, sequences, d.metrics);
  d.page["methods"] = methods.Names();
  d.page["frames_per_sequence"] = spec.frames;
  d.page["frames_per_key"] = spec.frames_per_key;
  return d;
}

namespace {

HtmlTable E2eTrackingTable(const ExperimentData& d) {
  const Json& m = d.metrics;
  HtmlTable t;
  t.caption = "Noise-free rendering, report's rig, " + std::to_string(m.at("sequences").get<int>()) + " sequences of " +
              std::to_string(d.page.at("frames_per_sequence").get<int>()) +
              " frames: mean / p95 / max (deg) over the frames every fit produced; target for a single frame "
              "(e2e_accuracy): mean finger joint error <= 0.5 deg";
  t.header = {"method",
              "finger mean error",
              "wrist rotation error",
              "finger, tip triangulated",
              "finger, tip in one view",
              "finger, tip in neither view",
              "prior rejected"};
  const auto summary = [&m](const std::string& key) {
    return m.contains(Json::json_pointer(key)) ? MeanP95MaxCell(m, key, 3) : std::string("n/a");
  };
  for (const std::string& name : d.page.at("methods").get<std::vector<std::string>>()) {
    const std::string k = "/" + name;
    const bool per_frame = name == "refined" || name == "refined_rays";
    t.rows.push_back({name, MeanP95MaxCell(m, k + "/finger_mean_deg", 3), MeanP95MaxCell(m, k + "/wrist_deg", 3),
                      summary(k + "/tip_seen_finger_deg"), summary(k + "/tip_one_view_finger_deg"),
                      summary(k + "/tip_hidden_finger_deg"), per_frame ? "-" : Cell(m, k + "/prior_rejected", 0)});
  }
  return t;
}

}  // namespace

ReportSection PresentE2eTracking(const ExperimentInputs& in, const ExperimentData& d) {
  ReportSection s;
  s.title = "End to end - tracking over rendered frames (beyond the paper)";
  PresentViews(in.ctx, d, &s);
  const Json& m = d.metrics;
  const auto count = [&m](const char* key) { return std::to_string(m.at(key).get<int>()); };
  s.tables.push_back(E2eTrackingTable(d));
  s.paragraphs.push_back(
      "Sequences as in the tracking section (SampleMotionSequence, a key every " +
      std::to_string(d.page.at("frames_per_key").get<int>()) +
      " frames) with the wrist within +-15 deg and +-30 mm, rendered from the report's rig (noise-free, 4x MSAA), "
      "detected and triangulated; " +
      count("frames_with_a_tip_not_triangulated") + " of " + count("frames") +
      " frames have a fingertip that was not triangulated (" + count("fingers_tip_one_view") +
      " fingers with their tip in one view, " + count("fingers_tip_hidden") + " in neither), " +
      count("frames_failed") +
      " frames gave no fit. refined fits each frame's triangulated markers alone; the "
      "trackers fit them under the previous frames' estimate (random walk, constant velocity, or the wrist with a "
      "constant velocity and the fingers on the random walk; TrackerOptions' defaults) with the marker noise "
      "stated as " +
      FormatNumber(kStatedNoiseMm, 2) +
      " mm, about the triangulation's error (e2e_accuracy). A tip hidden from the start of its sequence gives the "
      "tracker nothing to carry; one hidden after being seen keeps its tracked angles, which lag the motion by "
      "more each frame. The smoothed rows (as in the tracking section: 5 frames of lag, or the whole sequence) "
      "also carry a finger back from the frames after its tip reappears. The *_rays rows add the camera ray of "
      "each marker seen in one view only (fitter/ray_refine.h): refined_rays per frame as in e2e_accuracy (a "
      "finger with neither takes its neighbours' mean flexion), tracked_rays the random walk on those "
      "observations (a ray informs the two directions across it), and it smoothed over the whole sequence.");
  return s;
}

}  // namespace handfit
