// "Hands that are not the model": hands drawn from the anthropometric sampler (both sides), their
// markers and rendered stereo pairs fitted with (a) the default hand, (b) the default hand at the
// scale fitted with the pose, (c) the shape calibrated from a range of motion of the same hand,
// (d) the true shape. docs/reports.md, "Hands that are not the model".

#include <algorithm>
#include <chrono>
#include <cmath>
#include <memory>
#include <string>
#include <vector>

#include "core/check.h"
#include "core/units.h"
#include "fitter/calibration.h"
#include "fitter/ray_refine.h"
#include "hand/hand_shape_sampler.h"
#include "hand/kinematics.h"
#include "hand/range_of_motion.h"
#include "reports/e2e_experiments.h"
#include "reports/experiments.h"
#include "reports/stats.h"
#include "scenes/render_scene.h"
#include "scenes/stereo_pipeline.h"
#include "vision/stereo_markers.h"

namespace handfit {
namespace {

using Clock = std::chrono::steady_clock;

// The four hand models, in the page's order.
constexpr std::array<const char*, 4> kConditions = {"default", "auto_scale", "calibrated", "oracle"};
constexpr std::array<const char*, 4> kConditionLabels = {
    "(a) default hand", "(b) default hand, scale fitted with the pose", "(c) calibrated from a range of motion",
    "(d) true shape (oracle)"};
// The 14 joints no marker sits on: the finger joints (MCP, PIP, DIP of II-V; MCP, IP of the thumb).
constexpr std::array<int, 14> kUnmarkedJoints = {2, 3, 5, 6, 7, 9, 10, 11, 13, 14, 15, 17, 18, 19};
constexpr double kTestWristDeg = 30.0;  // the noise protocol's wrist range
constexpr double kE2eWristDeg = 15.0;   // the end-to-end sections' (markers stay in view)

struct Plan {
  int hands, rom_frames, test_poses;
  std::vector<double> levels_mm;
  int e2e_hands, e2e_rom_frames, e2e_test_frames;
};
Plan PlanOf(const ExperimentContext& ctx) {
  if (ctx.options.quick) return {2, 100, 10, {0.0, 5.0}, 2, 40, 6};
  return {12, 200, 30, {0.0, 2.5, 5.0, 7.5}, 4, 120, 20};
}

// Hand h of the section: a sampled shape, right hands at even h, left at odd.
struct TestHand {
  HandShape shape;
  Side side;
};
TestHand HandOf(const ExperimentContext& ctx, int h) {
  Rng rng = RngForItem(ctx.options.seed ^ 0x4a4d5ull, static_cast<uint64_t>(h));
  return {SampleHandShape(rng).shape, h % 2 == 0 ? Side::kRight : Side::kLeft};
}

// The errors of one condition, pooled over hands and poses.
struct ErrorPool {
  std::vector<double> keypoints_mm, unmarked_mm, palm_deg, finger_deg;
  int failed = 0;
  double fit_us = 0.0;
  int fits = 0;
  void Add(const FitResult& fit, const HandPose& truth, const HandKinematics& kin) {
    ++fits;
    fit_us += fit.time.total_us;
    if (fit.status == FitStatus::kFailed) {
      ++failed;
      return;
    }
    for (int k = 0; k < kNumKeypoints; ++k) keypoints_mm.push_back((fit.keypoints[k] - kin.keypoints[k]).norm());
    for (int k : kUnmarkedJoints) unmarked_mm.push_back((fit.keypoints[k] - kin.keypoints[k]).norm());
    const PoseErrors e = ComparePoses(truth, fit.pose);
    palm_deg.push_back(e.wrist_geodesic_deg);
    finger_deg.push_back(e.finger_mean_deg);
  }
  Json ToJson() const {
    return {{"keypoints_mm", SummaryToJson(Summarize(keypoints_mm))},
            {"unmarked_joints_mm", SummaryToJson(Summarize(unmarked_mm))},
            {"palm_orientation_deg", SummaryToJson(Summarize(palm_deg))},
            {"finger_angles_deg", SummaryToJson(Summarize(finger_deg))},
            {"failed", failed},
            {"fits", fits},
            {"fit_mean_us", fits > 0 ? fit_us / fits : 0.0}};
  }
};

FitOptions RefinedOptions(bool auto_scale) {
  FitOptions o;
  o.method = FitMethod::kRefined;
  o.record_error_steps = false;
  o.auto_hand_scale = auto_scale;
  return o;
}

// The four fitters of one hand: default, default (the scale is an option), calibrated, true.
struct HandFitters {
  std::unique_ptr<HandFitter> default_hand, calibrated, oracle;
  const HandFitter& For(int condition) const {
    return condition <= 1 ? *default_hand : condition == 2 ? *calibrated : *oracle;
  }
};

// The calibration of one hand from its range of motion at one noise level, on markers.
struct CalibrationRun {
  CalibrationResult result;
  double dimension_error_mm = 0.0;  // mean |calibrated - true| over the calibrated dimensions
};
CalibrationRun CalibrateOnMarkers(const ExperimentContext& ctx, const TestHand& hand, const HandModel& model,
                                  double level_mm, int frames, Rng& rng) {
  RangeOfMotionOptions rom;
  rom.frames = frames;
  std::vector<MarkerSet> sequence;
  for (const HandPose& pose : RangeOfMotionSequence(model, rom, rng)) {
    sequence.push_back(PerturbMarkers(MarkersOf(model, pose), level_mm, ctx.options.marker_noise, rng));
  }
  CalibrationOptions options;
  options.side = hand.side;
  options.flat_frames = rom.flat_frames;
  options.marker_noise_mm = std::max(0.1, NoiseSigmaMm(ctx.options.marker_noise, level_mm));
  CalibrationRun run;
  run.result = CalibrateHandShape(sequence, options);
  const ShapeVector want = ShapeToVector(hand.shape);
  for (const CalibratedDimension& d : run.result.dimensions)
    run.dimension_error_mm += std::abs(d.value - want[d.index]);
  run.dimension_error_mm /= static_cast<double>(run.result.dimensions.size());
  return run;
}

double MeanKeypointErrorMm(const FitResult& fit, const HandKinematics& kin) {
  if (fit.status == FitStatus::kFailed) return INFINITY;
  double sum = 0.0;
  for (int k = 0; k < kNumKeypoints; ++k) sum += (fit.keypoints[k] - kin.keypoints[k]).norm();
  return sum / kNumKeypoints;
}

// The 3-D view: on noise-free markers (the shape's share alone, as the first targets read), the
// test pose whose calibrated-hand fit is worst (the largest mean keypoint error; a failed fit is
// worst of all), with the default hand's fit beside it.
struct ShownPose {
  double calibrated_mm = -INFINITY, default_mm = 0;
  SkeletonCase c;
};
void OfferShownPose(const HandKinematics& kin, const MarkerSet& markers, const std::array<FitResult, 4>& fits,
                    const std::string& what, ShownPose* shown) {
  const double calibrated = MeanKeypointErrorMm(fits[2], kin);
  if (!shown->c.name.empty() && !(calibrated > shown->calibrated_mm)) return;
  shown->calibrated_mm = calibrated;
  shown->default_mm = MeanKeypointErrorMm(fits[0], kin);
  shown->c.name = "hands_worst";
  shown->c.frame = CaseFrame::kWorld;
  shown->c.truth_mm = kin.keypoints;
  shown->c.fits_mm = {KeypointsOf(fits[0]), KeypointsOf(fits[2])};
  shown->c.markers_mm = markers.position_mm;
  shown->c.caption = what;
}

void AddShownPose(const ShownPose& shown, ExperimentData* d) {
  if (shown.c.name.empty()) return;
  SkeletonCase c = shown.c;
  const auto error = [](double mm) { return std::isfinite(mm) ? FormatNumber(mm, 1) + " mm" : std::string("failed"); };
  c.caption = "The worst test pose for the calibrated hand (markers, " + c.caption +
              "): mean error of the 21 keypoints, default hand " + error(shown.default_mm) + ", calibrated hand " +
              error(shown.calibrated_mm) +
              ". Green: the true hand's skeleton; orange: the fit with the default hand; grey: the fit with the "
              "calibrated hand (a failed fit is not drawn); spheres in the marker colours: the noisy markers. The "
              "markers' world frame, seen first from the palm side of the unposed hand, fingers up.";
  d->models.push_back(c);
}

// Markers: every hand, every noise level: calibrate, then fit the test poses four ways.
void RunOnMarkers(const ExperimentInputs& in, const Plan& plan, ExperimentData* d) {
  const ExperimentContext& ctx = in.ctx;
  ShownPose shown;
  for (size_t li = 0; li < plan.levels_mm.size(); ++li) {
    const double level = plan.levels_mm[li];
    std::array<ErrorPool, 4> pools;
    std::vector<double> calibration_s, dimension_error, residual;
    for (int h = 0; h < plan.hands; ++h) {
      const TestHand hand = HandOf(ctx, h);
      const HandModel model(hand.shape, HandScale(), hand.side);
      Rng rng = RngForItem(ctx.options.seed ^ (0x4a4d6ull + li), static_cast<uint64_t>(h));
      const CalibrationRun cal = CalibrateOnMarkers(ctx, hand, model, level, plan.rom_frames, rng);
      calibration_s.push_back(cal.result.time_s);
      dimension_error.push_back(cal.dimension_error_mm);
      residual.push_back(cal.result.rms_marker_residual_mm);
      HandFitters fitters{std::make_unique<HandFitter>(HandModel(HandShape::Default(), HandScale(), hand.side)),
                          std::make_unique<HandFitter>(HandModel(cal.result.shape, HandScale(), hand.side)),
                          std::make_unique<HandFitter>(model)};
      for (int t = 0; t < plan.test_poses; ++t) {
        const HandPose truth = SampleTestPose(model, rng, DegToRad(kTestWristDeg));
        const MarkerSet markers = PerturbMarkers(MarkersOf(model, truth), level, ctx.options.marker_noise, rng);
        const HandKinematics kin = ForwardKinematics(model, truth);
        std::array<FitResult, 4> fits;
        for (int c = 0; c < 4; ++c) {
          fits[c] = fitters.For(c).Fit(markers, RefinedOptions(c == 1));
          pools[c].Add(fits[c], truth, kin);
        }
        if (level == 0.0) {
          OfferShownPose(kin, markers, fits,
                         StrCat("noise-free, hand ", h + 1, " (", hand.side == Side::kRight ? "right" : "left",
                                "), test pose ", t + 1),
                         &shown);
        }
      }
    }
    Json& m = d->metrics["markers"][LevelKey(level)];
    for (int c = 0; c < 4; ++c) m[kConditions[c]] = pools[c].ToJson();
    // What the targets read: the calibrated hand against the true shape and against the default.
    m["calibrated_minus_oracle_keypoints_mm"] =
        m["calibrated"]["keypoints_mm"]["mean"].get<double>() - m["oracle"]["keypoints_mm"]["mean"].get<double>();
    m["calibrated_over_default_unmarked"] = m["calibrated"]["unmarked_joints_mm"]["mean"].get<double>() /
                                            std::max(1e-9, m["default"]["unmarked_joints_mm"]["mean"].get<double>());
    // The same ratio for the true shape: the best any calibration can do with these per-frame fits.
    m["oracle_over_default_unmarked"] = m["oracle"]["unmarked_joints_mm"]["mean"].get<double>() /
                                        std::max(1e-9, m["default"]["unmarked_joints_mm"]["mean"].get<double>());
    m["calibration"] = {{"time_s", SummaryToJson(Summarize(calibration_s))},
                        {"dimension_error_mm", SummaryToJson(Summarize(dimension_error))},
                        {"rms_marker_residual_mm", SummaryToJson(Summarize(residual))},
                        {"frames", plan.rom_frames}};
    ctx.log.Line(StrCat("hands: markers at ", level, " mm done"));
  }
  AddShownPose(shown, d);
}

// One rendered frame of hand `hand` at `pose` (the report's rig): its truth and what vision measured.
struct RenderedFrame {
  SceneTruth truth;
  MarkerObservations observations;  // camera 1
};
RenderedFrame RenderAndDetect(const ExperimentInputs& in, const TestHand& hand, const HandPose& pose, uint64_t seed) {
  const SceneSpec spec = MakeReportScene(HandModel(hand.shape, HandScale(), hand.side), pose, seed);
  const StereoScene scene = RenderStereoScene(in.RendererOrThrow(), spec);
  return {scene.truth,
          DetectStereoMarkers(scene.left.rgb, scene.right.rgb, scene.calibration, *in.detector).Observations()};
}

// The calibration of one hand from its rendered range of motion (the triangulated markers).
CalibrationResult CalibrateEndToEnd(const ExperimentInputs& in, const TestHand& hand, const HandModel& model,
                                    const Plan& plan, int h, Rng& rng) {
  RangeOfMotionOptions rom;
  rom.frames = plan.e2e_rom_frames;
  std::vector<MarkerSet> sequence;
  int k = 0;
  for (const HandPose& pose : RangeOfMotionSequence(model, rom, rng)) {
    sequence.push_back(RenderAndDetect(in, hand, pose, in.ctx.options.seed + 7919 * h + k++).observations.points);
  }
  CalibrationOptions options;
  options.side = hand.side;
  options.flat_frames = rom.flat_frames;
  options.min_frames = std::min(20, plan.e2e_rom_frames / 2);
  return CalibrateHandShape(sequence, options);
}

// End to end: the range of motion and the test poses rendered and detected; the calibration from
// the triangulated markers; the test frames fitted four ways (refined with the one-view rays), the
// errors taken in camera 1 where the fits are.
void RunEndToEnd(const ExperimentInputs& in, const Plan& plan, ExperimentData* d) {
  const ExperimentContext& ctx = in.ctx;
  std::array<ErrorPool, 4> pools;
  std::vector<double> dimension_error;
  for (int h = 0; h < plan.e2e_hands; ++h) {
    const TestHand hand = HandOf(ctx, 1000 + h);
    const HandModel model(hand.shape, HandScale(), hand.side);
    Rng rng = RngForItem(ctx.options.seed ^ 0x4a4e0ull, static_cast<uint64_t>(h));
    const CalibrationResult cal = CalibrateEndToEnd(in, hand, model, plan, h, rng);
    const ShapeVector want = ShapeToVector(hand.shape);
    double err = 0.0;
    for (const CalibratedDimension& dim : cal.dimensions) err += std::abs(dim.value - want[dim.index]);
    dimension_error.push_back(err / static_cast<double>(cal.dimensions.size()));
    HandFitters fitters{std::make_unique<HandFitter>(HandModel(HandShape::Default(), HandScale(), hand.side)),
                        std::make_unique<HandFitter>(HandModel(cal.shape, HandScale(), hand.side)),
                        std::make_unique<HandFitter>(model)};
    for (int t = 0; t < plan.e2e_test_frames; ++t) {
      const HandPose truth = SampleTestPose(model, rng, DegToRad(kE2eWristDeg));
      const RenderedFrame frame = RenderAndDetect(in, hand, truth, ctx.options.seed + 104729 * h + t);
      HandKinematics in_cam1;
      in_cam1.keypoints = frame.truth.keypoints_in_cam1;
      HandPose truth_in_cam1 = truth;
      truth_in_cam1.SetWorldFromWrist(frame.truth.cam1_from_world * truth.WorldFromWrist());
      for (int c = 0; c < 4; ++c) {
        pools[c].Add(FitObservations(fitters.For(c), frame.observations, RefinedOptions(c == 1)), truth_in_cam1,
                     in_cam1);
      }
    }
    ctx.log.Line(StrCat("hands: end to end, hand ", h + 1, " of ", plan.e2e_hands, " done"));
  }
  Json& m = d->metrics["e2e"];
  for (int c = 0; c < 4; ++c) m[kConditions[c]] = pools[c].ToJson();
  m["calibration"] = {{"dimension_error_mm", SummaryToJson(Summarize(dimension_error))},
                      {"frames", plan.e2e_rom_frames}};
}

}  // namespace

ExperimentData ComputeHands(const ExperimentInputs& in) {
  const Plan plan = PlanOf(in.ctx);
  ExperimentData d;
  d.metrics["hands"] = plan.hands;
  d.metrics["test_poses_per_hand"] = plan.test_poses;
  RunOnMarkers(in, plan, &d);
  if (in.renderer != nullptr) RunEndToEnd(in, plan, &d);
  // The speed rows: per-frame fit time with the calibrated hand against the default hand (same
  // markers), at 5 mm or the highest level run.
  const Json& at = d.metrics["markers"][LevelKey(plan.levels_mm.back() >= 5.0 ? 5.0 : plan.levels_mm.back())];
  const double ratio = at.at("calibrated").at("fit_mean_us").get<double>() /
                       std::max(1e-9, at.at("default").at("fit_mean_us").get<double>());
  d.metrics["speed"] = {{"fit_time_ratio_calibrated_to_default", ratio},
                        {"calibration_median_s", at.at("calibration").at("time_s").at("median")},
                        {"calibration_frames", plan.rom_frames}};
  return d;
}

namespace {

// "mean / p95" of the summary at `key`.
std::string MeanP95(const Json& metrics, const std::string& key) {
  return Cell(metrics, key + "/mean", 2) + " / " + Cell(metrics, key + "/p95", 2);
}

std::vector<std::string> ConditionRow(const Json& metrics, const std::string& base, int c, const std::string& first) {
  const std::string k = base + "/" + kConditions[c];
  return {first,
          kConditionLabels[c],
          MeanP95(metrics, k + "/keypoints_mm"),
          MeanP95(metrics, k + "/unmarked_joints_mm"),
          MeanP95(metrics, k + "/palm_orientation_deg"),
          MeanP95(metrics, k + "/finger_angles_deg"),
          std::to_string(metrics.at(Json::json_pointer(k + "/failed")).get<int>()) + " of " +
              std::to_string(metrics.at(Json::json_pointer(k + "/fits")).get<int>())};
}

const std::vector<std::string> kErrorHeader = {"noise",
                                               "hand model",
                                               "21 keypoints (mm)",
                                               "14 unmarked joints (mm)",
                                               "palm orientation (deg)",
                                               "finger angles (deg)",
                                               "failed fits"};

HtmlTable MarkersTable(const Json& metrics, const std::vector<std::string>& levels) {
  HtmlTable t;
  t.caption = "Markers: " + std::to_string(metrics.at("hands").get<int>()) + " sampled hands (right and left), " +
              std::to_string(metrics.at("test_poses_per_hand").get<int>()) +
              " random poses each per noise level (the report's marker noise), fitted by refined; mean / p95 over "
              "every keypoint, joint or fit. Failed fits are counted, not scored";
  t.header = kErrorHeader;
  for (const std::string& level : levels) {
    for (int c = 0; c < 4; ++c) t.rows.push_back(ConditionRow(metrics, "/markers/" + level, c, level));
  }
  return t;
}

HtmlTable CalibrationTable(const Json& metrics, const std::vector<std::string>& levels) {
  HtmlTable t;
  t.caption =
      "The calibrations behind (c): one per hand and noise level from a range of motion of " +
      std::to_string(metrics.at(Json::json_pointer("/markers/" + levels.front() + "/calibration/frames")).get<int>()) +
      " frames at that noise; median / max over the hands";
  t.header = {"noise", "mean |calibrated - true| over the 45 dimensions (mm)", "rms marker residual (mm)",
              "time (s, one core)"};
  for (const std::string& level : levels) {
    const std::string k = "/markers/" + level + "/calibration";
    t.rows.push_back(
        {level,
         Cell(metrics, k + "/dimension_error_mm/median", 2) + " / " + Cell(metrics, k + "/dimension_error_mm/max", 2),
         Cell(metrics, k + "/rms_marker_residual_mm/median", 3) + " / " +
             Cell(metrics, k + "/rms_marker_residual_mm/max", 3),
         Cell(metrics, k + "/time_s/median", 2) + " / " + Cell(metrics, k + "/time_s/max", 2)});
  }
  return t;
}

// `levels` are the metrics' level keys ("L0.0mm", "L2.5mm", ...), in order.
std::string UnmarkedScript(const std::vector<std::string>& levels) {
  std::string s =
      "set xlabel 'marker noise L (mm)'\nset ylabel '14 unmarked joints, mean error (mm)'\n"
      "set key below maxcols 2 spacing 1.2\nset grid\nset xtics (";
  for (size_t i = 0; i < levels.size(); ++i) {
    const double mm = std::stod(levels[i].substr(1));
    s += StrCat(i == 0 ? "" : ", ", GnuplotQuote(StrCat(mm)), " ", mm);
  }
  s += ")\nset yrange [0:*]\n";
  s += "plot";
  for (int c = 0; c < 4; ++c) {
    s += StrCat(c == 0 ? " " : ", ", "'data/hands_unmarked.dat' using 1:", c + 2, " with linespoints lw 2 title ",
                GnuplotQuote(kConditionLabels[c]));
  }
  return s + "\n";
}

}  // namespace

ReportSection PresentHands(const ExperimentInputs& in, const ExperimentData& d) {
  ReportSection s;
  s.title = "Hands that are not the model (beyond the paper)";
  std::vector<std::string> levels;
  DataBlock block{"mean error of the 14 unmarked joints per noise level and hand model",
                  {"level_mm", "default", "auto_scale", "calibrated", "oracle"},
                  {}};
  for (const auto& [key, value] : d.metrics.at("markers").items()) levels.push_back(key);
  std::sort(levels.begin(), levels.end(),
            [](const std::string& a, const std::string& b) { return std::stod(a.substr(1)) < std::stod(b.substr(1)); });
  for (const std::string& level : levels) {
    std::vector<double> row = {std::stod(level.substr(1))};
    for (const char* c : kConditions) {
      row.push_back(d.metrics.at("markers").at(level).at(c).at("unmarked_joints_mm").at("mean").get<double>());
    }
    block.rows.push_back(row);
  }
  WriteDataFile(in.ctx.DataPath("hands_unmarked.dat"), {block});
  s.paragraphs.push_back(
      "Every other section fits markers made by the fitter's own hand model. Real hands are not that model: other "
      "proportions, left hands. Here hands are drawn from published anthropometry (docs/hands.md, the shape sampler), "
      "half of them left hands, and fitted with the default hand, with the default hand at a scale fitted with the "
      "pose, with the hand's own shape calibrated from a range of motion (fitter/calibration.h), and with the true "
      "shape. The paper names hand size as its main open problem (§5) and has no numbers for it.");
  s.paragraphs.push_back(
      "Seven markers do not determine every dimension of a hand: a fingertip marker and three finger angles per frame "
      "leave the split between the phalanges to the joint limits and the population prior (docs/hands.md, 'What a "
      "range of motion determines'), so (c) stays short of (d) even on noise-free markers.");
  if (GnuplotAvailable()) {
    s.figures.push_back({RenderGnuplotFigure(in.ctx.Dir(), {"hands_unmarked", UnmarkedScript(levels), 900, 540}),
                         "Mean error of the 14 joints no marker sits on, per noise level and hand model (markers)",
                         kNothingClipped});
  }
  PresentViews(in.ctx, d, &s);
  s.tables.push_back(MarkersTable(d.metrics, levels));
  s.tables.push_back(CalibrationTable(d.metrics, levels));
  if (d.metrics.contains("e2e")) {
    HtmlTable t;
    t.caption =
        "End to end: rendered with the report's rig, detected, triangulated; the calibration from the "
        "triangulated markers of a rendered range of motion; refined with the one-view rays";
    t.header = kErrorHeader;
    for (int c = 0; c < 4; ++c) t.rows.push_back(ConditionRow(d.metrics, "/e2e", c, "rendered"));
    s.tables.push_back(t);
  }
  s.paragraphs.push_back("Fitting with a calibrated hand costs " +
                         Cell(d.metrics, "/speed/fit_time_ratio_calibrated_to_default", 2) +
                         "x the default hand's time per frame (the solution functions of a new shape are fitted once "
                         "per hand, when its fitter is made); a calibration from " +
                         std::to_string(d.metrics.at("speed").at("calibration_frames").get<int>()) + " frames took " +
                         Cell(d.metrics, "/speed/calibration_median_s", 2) + " s (median, one core).");
  return s;
}

}  // namespace handfit
