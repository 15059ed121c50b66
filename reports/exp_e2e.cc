// End to end through rendering: Fig. 14, accuracy with per-stage attribution, recognition, speed.

#include <cmath>
#include <functional>
#include <sstream>

#include "core/units.h"
#include "hand/pose_io.h"
#include "reports/e2e_experiments.h"
#include "reports/gnuplot.h"
#include "reports/skeleton_overlay.h"
#include "reports/stats.h"
#include "reports/stereo_pipeline.h"

namespace handfit {
namespace {

struct Rendered {
  StereoScene scene;
  StereoMarkers markers;
};

// Renders both views (one renderer: accuracy, not speed, matters here), then detects and
// triangulates.
Rendered RenderAndMeasure(Renderer& renderer, const MarkerDetector& detector, const SceneSpec& spec) {
  Rendered r;
  r.scene = RenderStereoScene(renderer, spec);
  r.markers = DetectStereoMarkers(r.scene.left.rgb, r.scene.right.rgb, r.scene.calibration, detector);
  return r;
}

HandPose PresentedGesture(const HandModel& model, const std::string& name) {
  HandPose pose = LoadGesture(model, name);
  pose[kWristRx] = DegToRad(10);
  pose[kWristRy] = DegToRad(-15);
  pose[kWristRz] = DegToRad(20);
  return pose;
}

// Metrics of one fitted frame against the truth.
struct FrameErrors {
  PoseErrors pose;
  double E = 0;
  bool complete = false;  // all seven markers triangulated
};

FrameErrors Score(const SceneTruth& truth, const FitResult& fit, const MarkerSet& measured) {
  FrameErrors e;
  e.pose = ComparePoses(truth.pose, fit.pose, truth.cam1_from_world);
  e.E = fit.error_rate;
  e.complete = measured.Complete();
  return e;
}

std::string RecordSummary(Json& metrics, const std::string& key, const std::vector<double>& v, int digits) {
  const SummaryStats st = Summarize(v);
  metrics[Json::json_pointer(key)] = SummaryToJson(st);
  return FormatNumber(st.mean, digits) + " / " + FormatNumber(st.p95, digits) + " / " + FormatNumber(st.max, digits);
}

ReportSection RunFig14(const ExperimentContext& ctx, const HandFitter& fitter, const GestureClassifier& classifier,
                       Renderer& renderer, const MarkerDetector& detector) {
  ReportSection s;
  s.id = "fig14";
  s.title = "Fig. 14 - the nine gestures rendered, fitted, skeleton over the left image (end to end)";
  const std::vector<std::string> gestures = GestureNames();
  HtmlTable t;
  t.caption = "Per gesture, end to end (noise-free rendering): E (Eq. 20) / mean finger joint error (deg) / "
              "recognised as, per method";
  t.header = {"gesture", "markers found"};
  for (FitMethod m : kAllFitMethods) t.header.push_back(FitMethodName(m));
  std::vector<DataBlock> steps;
  std::filesystem::create_directories(ctx.Dir() / "fig14");
  for (size_t g = 0; g < gestures.size(); ++g) {
    SceneSpec spec = MakeScene(PresentedGesture(ctx.model, gestures[g]), ctx.options.seed + g);
    const Rendered r = RenderAndMeasure(renderer, detector, spec);
    std::vector<std::string> row = {gestures[g], std::to_string(r.markers.markers_in_cam1.NumPresent()) + " / 7"};
    FitResult shown;
    for (FitMethod m : kAllFitMethods) {
      FitOptions o;
      o.method = m;
      const FitResult fit = fitter.Fit(r.markers.markers_in_cam1, o);
      const FrameErrors e = Score(r.scene.truth, fit, r.markers.markers_in_cam1);
      const GestureMatch match = classifier.Classify(fit.pose);
      const std::string key = "/" + gestures[g] + "/" + FitMethodName(m);
      row.push_back(Record(s.metrics, key + "/E", e.E, 4) + " / " +
                    Record(s.metrics, key + "/finger_mean_deg", e.pose.finger_mean_deg, 2) + " / " + match.name);
      s.metrics[Json::json_pointer(key + "/recognised")] = match.name;
      if (m == FitMethod::kRefined) shown = fit;
      if (m == FitMethod::kPaper || m == FitMethod::kExact) {
        DataBlock b{FitMethodName(m) + " " + gestures[g], {"step", "E"}, {}};
        for (size_t j = 0; j < fit.error_rate_per_step.size(); ++j) {
          b.rows.push_back({static_cast<double>(j + 1), std::max(fit.error_rate_per_step[j], 1e-9)});
        }
        if (b.rows.empty()) b.rows.push_back({1, std::max(fit.error_rate, 1e-9)});
        steps.push_back(b);
      }
    }
    t.rows.push_back(row);
    OverlayInputs overlay;
    overlay.image = &r.scene.left.rgb;
    overlay.fitted_keypoints_px = ProjectKeypointsLeft(r.scene.calibration, shown);
    for (int m = 0; m < kNumMarkers; ++m) overlay.detected_markers_px[m] = r.markers.diagnostics[m].left_px;
    overlay.label = "(" + std::string(1, static_cast<char>('a' + g)) + ") " + gestures[g] + ": refined fit, E = " +
                    FormatNumber(shown.error_rate, 4);
    const std::string png = "fig14/" + gestures[g] + ".png";
    WriteSkeletonOverlayPng((ctx.Dir() / png).string(), overlay);
    s.figures.push_back({png, "(" + std::string(1, static_cast<char>('a' + g)) + ") " + gestures[g] +
                                  ": fitted skeleton (refined method) over the rendered left image; crosses: detected "
                                  "marker centroids"});
  }
  // E(j) end to end for the phase methods: block index = g * 2 + (0 paper, 1 exact).
  WriteDataFile(ctx.DataPath("fig15_e2e_error_rate.dat"), steps);
  std::ostringstream p;
  p << "set multiplot layout 1,2 title 'Fig. 15 end to end: E(j) per adjustment step on rendered gestures'\n"
    << "set xlabel 'adjustment step j'\nset ylabel 'E(j)'\nset logscale y\nset format y '10^{%L}'\n"
    << "set key top right font ',8'\n";
  for (int m = 0; m < 2; ++m) {
    p << "set title " << GnuplotQuote(m == 0 ? "paper method" : "exact method") << "\nplot";
    for (size_t g = 0; g < gestures.size(); ++g) {
      p << (g ? "," : "") << " 'data/fig15_e2e_error_rate.dat' index " << 2 * g + m
        << " using 1:2 with linespoints pt 7 ps 0.5 title " << GnuplotQuote(gestures[g]);
    }
    p << ", 0.013 with lines dt 2 lc rgb '#555555' title 'paper 0.013'\n";
  }
  p << "unset multiplot\n";
  s.figures.push_back({RenderGnuplotFigure(ctx.Dir(), {"fig15_e2e_error_rate", p.str(), 1300, 520}),
                       "Fig. 15 end to end: E(j) per adjustment step on the rendered, detected and triangulated "
                       "markers of each gesture"});
  s.tables.push_back(t);
  s.paragraphs.push_back(
      "Each gesture is posed with the wrist at phi = (10, -15, 20) deg, rendered by the default stereo rig "
      "(scenes/rigs/default.json, 640x480), its markers detected and triangulated (camera-1 frame), and fitted by "
      "every method. The overlay projects the fitted 21 keypoints with the calibration of camera 1.");
  return s;
}

ReportSection RunAccuracy(const ExperimentContext& ctx, const HandFitter& fitter, Renderer& renderer,
                          const MarkerDetector& detector) {
  ReportSection s;
  s.id = "e2e_accuracy";
  s.title = "End to end - accuracy and the error attributed to each stage (detection px, triangulation mm, fit deg)";
  const int frames = ctx.options.E2eFrames();
  struct Condition {
    std::string key, label;
    double image_noise;
  };
  const std::vector<Condition> conditions = {{"noise_free", "noise-free rendering", 0.0},
                                             {"image_noise_5", "Gaussian image noise sigma = 5 (8-bit)", 5.0}};
  HtmlTable stage;
  stage.caption = "Error per stage, mean / p95 / max over " + std::to_string(frames) + " random poses per condition";
  stage.header = {"condition", "frames with 7/7 markers", "detection error (px, vs projected sphere centre)",
                  "triangulation error (mm)"};
  HtmlTable fit_table;
  fit_table.caption = "Fit error end to end vs on the true markers (the fitter's own share), mean / p95 / max";
  fit_table.header = {"condition", "method", "E (Eq. 20)", "finger joints, mean (deg)", "wrist geodesic (deg)",
                      "on true markers: finger joints, mean (deg)", "vision's share of the finger error (deg, mean)"};
  DataBlock tri_block{"triangulation error per marker, noise-free", {"marker", "error_mm"}, {}};
  for (const Condition& c : conditions) {
    ctx.log.Line("e2e accuracy: " + c.label + ", " + std::to_string(frames) + " frames");
    std::vector<double> det_px, tri_mm;
    int complete = 0;
    std::vector<std::vector<FrameErrors>> per_method(kAllFitMethods.size());
    std::vector<std::vector<FrameErrors>> on_truth(kAllFitMethods.size());
    for (int i = 0; i < frames; ++i) {
      Rng rng = RngForItem(ctx.options.seed ^ 0xe2e, static_cast<uint64_t>(i));
      SceneSpec spec = MakeScene(SampleTestPose(ctx.model, rng, DegToRad(15)), ctx.options.seed + i);
      spec.image_noise_sigma = c.image_noise;
      const Rendered r = RenderAndMeasure(renderer, detector, spec);
      const SceneTruth& truth = r.scene.truth;
      for (int m = 0; m < kNumMarkers; ++m) {
        const MarkerDiagnostics& d = r.markers.diagnostics[m];
        if (d.left_px && truth.left.marker_visible[m]) det_px.push_back((*d.left_px - truth.left.marker_px[m]).norm());
        if (d.right_px && truth.right.marker_visible[m]) {
          det_px.push_back((*d.right_px - truth.right.marker_px[m]).norm());
        }
        if (r.markers.markers_in_cam1.position_mm[m]) {
          const double e = (*r.markers.markers_in_cam1.position_mm[m] - truth.markers_in_cam1[m]).norm();
          tri_mm.push_back(e);
          if (c.image_noise == 0) tri_block.rows.push_back({static_cast<double>(m), e});
        }
      }
      if (r.markers.markers_in_cam1.Complete()) ++complete;
      MarkerSet true_markers;
      for (int m = 0; m < kNumMarkers; ++m) true_markers.position_mm[m] = truth.markers_in_cam1[m];
      for (size_t mi = 0; mi < kAllFitMethods.size(); ++mi) {
        FitOptions o;
        o.method = kAllFitMethods[mi];
        o.record_error_steps = false;
        per_method[mi].push_back(Score(truth, fitter.Fit(r.markers.markers_in_cam1, o), r.markers.markers_in_cam1));
        on_truth[mi].push_back(Score(truth, fitter.Fit(true_markers, o), true_markers));
      }
    }
    const std::string base = "/" + c.key;
    s.metrics[Json::json_pointer(base + "/frames")] = frames;
    stage.rows.push_back({c.label, Record(s.metrics, base + "/complete_frames", complete, 0) + " / " +
                                       std::to_string(frames),
                          RecordSummary(s.metrics, base + "/detection_px", det_px, 3),
                          RecordSummary(s.metrics, base + "/triangulation_mm", tri_mm, 3)});
    for (size_t mi = 0; mi < kAllFitMethods.size(); ++mi) {
      const std::string mk = base + "/" + FitMethodName(kAllFitMethods[mi]);
      std::vector<double> E, fm, wg, tfm;
      for (const FrameErrors& e : per_method[mi]) {
        E.push_back(e.E);
        fm.push_back(e.pose.finger_mean_deg);
        wg.push_back(e.pose.wrist_geodesic_deg);
      }
      for (const FrameErrors& e : on_truth[mi]) tfm.push_back(e.pose.finger_mean_deg);
      const double share = Summarize(fm).mean - Summarize(tfm).mean;
      fit_table.rows.push_back({c.label, FitMethodName(kAllFitMethods[mi]), RecordSummary(s.metrics, mk + "/E", E, 5),
                                RecordSummary(s.metrics, mk + "/finger_mean_deg", fm, 3),
                                RecordSummary(s.metrics, mk + "/wrist_geodesic_deg", wg, 3),
                                RecordSummary(s.metrics, mk + "/truth_markers_finger_mean_deg", tfm, 3),
                                Record(s.metrics, mk + "/vision_share_finger_mean_deg", share, 3)});
    }
  }
  WriteDataFile(ctx.DataPath("e2e_triangulation.dat"), {tri_block});
  const std::string script =
      "set title 'Triangulation error per marker, end to end, noise-free rendering'\n"
      "set xlabel 'marker'\nset ylabel 'error (mm)'\nset xtics ('wrist' 0, 'palm' 1, 'thumb' 2, 'index' 3, 'middle' 4, "
      "'ring' 5, 'little' 6)\nset xrange [-0.5:6.5]\nset yrange [0:*]\nunset key\n"
      "plot 'data/e2e_triangulation.dat' using ($1 + 0.3 * (rand(0) - 0.5)):2 with points pt 7 ps 0.4 lc rgb '#1f77b4'\n";
  s.figures.push_back({RenderGnuplotFigure(ctx.Dir(), {"e2e_triangulation", script, 900, 480}),
                       "Triangulation error of each marker (camera-1 frame) against the true sphere centre"});
  s.tables.push_back(stage);
  s.tables.push_back(fit_table);
  s.paragraphs.push_back(
      "Random poses (finger parameters uniform within limits, wrist rotated up to +-15 deg per axis) rendered by the "
      "default rig. Detection error: the detected centroid against the projection of the true sphere centre, for "
      "markers visible in that view. Triangulation error: the 3-D marker against the true centre. Fit error: the "
      "fitted pose against the true pose; the same pose fitted on the true markers isolates the fitter's share, the "
      "difference is attributed to rendering + detection + triangulation.");
  return s;
}

ReportSection RunE2eGestures(const ExperimentContext& ctx, const HandFitter& fitter, const GestureClassifier& classifier,
                             Renderer& renderer, const MarkerDetector& detector) {
  ReportSection s;
  s.id = "e2e_gestures";
  s.title = "End to end - gesture recognition on rendered images";
  const int per_gesture = ctx.options.quick ? 2 : 10;
  const std::vector<std::string>& names = classifier.names();
  std::vector<ConfusionMatrix> cms(kAllFitMethods.size(), ConfusionMatrix(names));
  for (size_t g = 0; g < names.size(); ++g) {
    const HandPose base = LoadGesture(ctx.model, names[g]);
    for (int i = 0; i < per_gesture; ++i) {
      Rng rng = RngForItem(ctx.options.seed ^ 0x9e57, g * 1000 + i);
      const HandPose truth = JitterPose(ctx.model, base, DegToRad(5), DegToRad(15), rng);
      const Rendered r = RenderAndMeasure(renderer, detector, MakeScene(truth, ctx.options.seed + 31 * g + i));
      for (size_t mi = 0; mi < kAllFitMethods.size(); ++mi) {
        FitOptions o;
        o.method = kAllFitMethods[mi];
        o.record_error_steps = false;
        cms[mi].Add(static_cast<int>(g), classifier.Classify(fitter.Fit(r.markers.markers_in_cam1, o).pose).index);
      }
    }
  }
  HtmlTable acc;
  acc.caption = "Accuracy per method, " + std::to_string(per_gesture) + " rendered instances per gesture (angles "
                "jittered +-5 deg, wrist +-15 deg), noise-free rendering";
  acc.header = {"method", "accuracy"};
  for (size_t mi = 0; mi < kAllFitMethods.size(); ++mi) {
    const std::string k = "/" + FitMethodName(kAllFitMethods[mi]);
    s.metrics[Json::json_pointer(k + "/confusion")] = cms[mi].ToJson();
    acc.rows.push_back({FitMethodName(kAllFitMethods[mi]),
                        Record(s.metrics, k + "/accuracy_percent", 100.0 * cms[mi].Accuracy(), 2) + " %"});
  }
  s.tables.push_back(acc);
  s.tables.push_back(cms[2].ToTable("Confusion matrix, refined method, end to end (rows: truth)"));
  return s;
}

ReportSection RunSpeed(const ExperimentContext& ctx, const HandFitter& fitter) {
  ReportSection s;
  s.id = "e2e_speed";
  s.title = "End to end - whole stereo frames per second (render both views, detect, triangulate, fit)";
  const int frames = ctx.options.quick ? 20 : 100;
  HtmlTable t;
  t.caption = "Mean wall time per stage (ms) and frames per second, 640x480, default scene (4x MSAA), refined fit, " +
              std::to_string(frames) + " frames; target >= 60 frames/s";
  t.header = {"render workers", "pose mesh", "render (both views)", "detect (both views)", "triangulate", "fit",
              "total", "frames/s"};
  for (int workers : {1, 2}) {
    PipelineOptions po;
    po.render_workers = workers;
    StereoPipeline pipeline(po);
    FitOptions o;
    o.method = FitMethod::kRefined;
    o.record_error_steps = false;
    StageTimes sum;
    const auto run_frame = [&](int i, bool record) {
      Rng rng = RngForItem(ctx.options.seed ^ 0x5eed, static_cast<uint64_t>(i));
      const StereoFrame f = pipeline.Run(MakeScene(SampleTestPose(ctx.model, rng, DegToRad(15)), i), fitter, o);
      if (!record) return;
      sum.pose_s += f.times.pose_s;
      sum.render_s += f.times.render_s;
      sum.detect_s += f.times.detect_s;
      sum.triangulate_s += f.times.triangulate_s;
      sum.fit_s += f.times.fit_s;
      sum.total_s += f.times.total_s;
    };
    for (int i = 0; i < 3; ++i) run_frame(i, false);  // warm-up (mesh cache, GL buffers)
    for (int i = 0; i < frames; ++i) run_frame(i, true);
    const std::string k = workers == 1 ? "/one_worker" : "/two_workers";
    const double n = frames;
    t.rows.push_back({std::to_string(workers), Record(s.metrics, k + "/pose_ms", 1e3 * sum.pose_s / n, 2),
                      Record(s.metrics, k + "/render_ms", 1e3 * sum.render_s / n, 2),
                      Record(s.metrics, k + "/detect_ms", 1e3 * sum.detect_s / n, 2),
                      Record(s.metrics, k + "/triangulate_ms", 1e3 * sum.triangulate_s / n, 3),
                      Record(s.metrics, k + "/fit_ms", 1e3 * sum.fit_s / n, 3),
                      Record(s.metrics, k + "/total_ms", 1e3 * sum.total_s / n, 2),
                      Record(s.metrics, k + "/frames_per_s", n / sum.total_s, 1)});
  }
  s.tables.push_back(t);
  s.paragraphs.push_back(
      "Sequential frames on this machine (see the header), measured while nothing else of the report runs. With two "
      "workers the right view is rendered and detected on a second thread with its own OSMesa context. "
      "bench/reports/e2e_bench.cc measures the same pipeline with Google Benchmark.");
  return s;
}

ReportSection Failed(const std::string& id, const std::string& title, const std::string& why) {
  ReportSection s;
  s.id = id;
  s.title = title;
  s.unavailable = why;
  return s;
}

}  // namespace

std::vector<ReportSection> RunEndToEndSections(const ExperimentContext& ctx, const HandFitter& fitter,
                                               const GestureClassifier& classifier, std::vector<std::string>& failed) {
  std::vector<ReportSection> out;
  if (!OsMesaAvailable()) {
    for (const char* id : {"fig14", "e2e_accuracy", "e2e_gestures", "e2e_speed"}) {
      out.push_back(Failed(id, std::string("End to end: ") + id, "OSMesa is not available on this machine"));
    }
    return out;
  }
  Renderer renderer;
  const MarkerDetector detector(DefaultPalette());
  const auto guarded = [&](const std::string& id, const std::string& title, const std::function<ReportSection()>& f) {
    ctx.log.Line(id + ": start");
    try {
      out.push_back(f());
      ctx.log.Line(id + ": done");
    } catch (const std::exception& e) {
      ctx.log.Line(id + ": FAILED: " + e.what());
      failed.push_back(id + ": " + e.what());
      out.push_back(Failed(id, title, std::string("the experiment failed: ") + e.what()));
    }
  };
  guarded("fig14", "Fig. 14 (end to end)", [&] { return RunFig14(ctx, fitter, classifier, renderer, detector); });
  guarded("e2e_accuracy", "End to end - accuracy", [&] { return RunAccuracy(ctx, fitter, renderer, detector); });
  guarded("e2e_gestures", "End to end - gesture recognition",
          [&] { return RunE2eGestures(ctx, fitter, classifier, renderer, detector); });
  guarded("e2e_speed", "End to end - frames per second", [&] { return RunSpeed(ctx, fitter); });
  return out;
}

}  // namespace handfit
