// `handfit fit` and `handfit solution-functions` end to end (runs the CLI).

#include <algorithm>
#include <cstdio>
#include <filesystem>
#include <fstream>
#include <vector>
#include <sstream>

#include <gtest/gtest.h>

#include "core/json_io.h"
#include "core/units.h"
#include "fitter/fitter.h"
#include "fitter/ray_refine.h"
#include "fitter/tracker.h"
#include "hand/pose_io.h"
#include "tests/fitter/fit_test_util.h"
#include "tests/test_util.h"

namespace handfit {
namespace {

using testing::CreateTestDir;
using testing::RunCli;

std::string ReadText(const std::filesystem::path& p) {
  std::ifstream in(p);
  std::stringstream s;
  s << in.rdbuf();
  return s.str();
}

TEST(CmdFit, ReturnsTheAnglesThePoseCommandWasGiven) {
  const auto dir = CreateTestDir();
  const auto markers = dir / "markers.json", out = dir / "fit.json";
  ASSERT_EQ(RunCli("pose --gesture victory --markers-out " + markers.string()).exit_code, 0);
  for (const std::string method : {"paper", "exact", "refined", "generic"}) {
    const auto r = RunCli("fit --markers " + markers.string() + " --method " + method + " --out " + out.string());
    ASSERT_EQ(r.exit_code, 0) << r.output;
    const Json fit = ReadJsonFile(out.string());
    const Json given = ReadJsonFile(markers.string())["pose"]["angles_deg"];
    EXPECT_EQ(fit["method"], method);
    // paper is approximate by design; generic may stop in a nearby local minimum.
    if (method == "paper" || method == "generic") continue;
    for (const auto& [name, value] : given.items()) {
      EXPECT_NEAR(fit["angles_deg"][name].get<double>(), value.get<double>(), 0.1) << method << " " << name;
    }
    EXPECT_LT(fit["error_rate"].get<double>(), 1e-4);
    EXPECT_EQ(fit["keypoints_mm"].size(), 21u);
  }
}

TEST(CmdFit, BatchWithOneBadLineFitsTheOthers) {
  const auto dir = CreateTestDir();
  const HandModel model;
  std::ofstream in(dir / "batch.jsonl");
  for (int i = 0; i < 50; ++i) {
    Rng rng = RngForItem(3, static_cast<uint64_t>(i));
    const MarkerSet m = testing::MarkersOf(model, testing::RandomPose(model, rng));
    if (i == 7) {
      in << "{\"units\": \"mm\", \"markers\": {\"wrist\": [1, 2\n";  // malformed
    } else if (i == 8) {
      in << "{\"units\": \"furlong\", \"markers\": {}}\n";
    } else if (i == 9) {
      Json j = MarkerSetToJson(m);
      j["markers"]["index"] = {1.0, "NaN", 3.0};
      in << j.dump() << "\n";
    } else {
      in << MarkerSetToJson(m).dump() << "\n";
    }
  }
  in.close();
  const auto r = RunCli("fit --markers " + (dir / "batch.jsonl").string() + " --out " + (dir / "out.jsonl").string());
  ASSERT_EQ(r.exit_code, 0) << r.output;
  std::istringstream lines(ReadText(dir / "out.jsonl"));
  std::string line;
  int n = 0;
  while (std::getline(lines, line)) {
    const Json j = Json::parse(line);
    ++n;
    EXPECT_EQ(j["line"].get<int>(), n);
    if (n >= 8 && n <= 10) {
      EXPECT_EQ(j["status"], "error") << line;
      EXPECT_FALSE(j["message"].get<std::string>().empty());
    } else {
      EXPECT_EQ(j["status"], "ok") << line.substr(0, 200);
      EXPECT_EQ(line.find("NaN"), std::string::npos);  // a fitted line never carries a NaN
    }
  }
  EXPECT_EQ(n, 50);
  EXPECT_NE(ReadText(dir / "out.jsonl").find("furlong"), std::string::npos);
}

// Robustness of `fit` on batches: thousands of marker sets from hands whose proportions differ from the
// model (uniform 0.8-1.25, each finger 0.85-1.15 on top), with +-3 mm noise and every 40th set missing
// its ring tip, fitted in one batch: every line a pose, no NaN, no null angle, and the fitted markers
// still near the measured ones (the model is the wrong hand, so not exact).
TEST(CmdFit, BatchOfThousandsOfHumanProportionedHandsNeverCrashesOrNaNs) {
  constexpr int kLines = 3000;
  constexpr double kNoiseMm = 3.0;
  // The model cannot match a +-15 %-per-finger hand exactly; refined's least squares keeps the
  // per-set marker residual at the noise level's order (measured: median 1.22 mm, p95 4.38 mm;
  // exact, which reaches every tip and lets a and b absorb the misfit: 3.39 / 12.9 mm).
  constexpr double kRefinedMedianResidualBoundMm = 2.0;
  constexpr double kRefinedP95ResidualBoundMm = 6.0;
  double exact_median = 0.0;
  const auto dir = CreateTestDir();
  std::ofstream in(dir / "humans.jsonl");
  std::vector<MarkerSet> measured;
  for (int i = 0; i < kLines; ++i) {
    Rng rng = RngForItem(11, static_cast<uint64_t>(i));
    HandScale scale;
    scale.uniform = UniformReal(rng, 0.8, 1.25);
    for (double& f : scale.finger) f = UniformReal(rng, 0.85, 1.15);
    const HandModel human(scale);
    MarkerSet m = testing::AddUniformNoise(testing::MarkersOf(human, testing::RandomPose(human, rng)), kNoiseMm, rng);
    if (i % 40 == 0) m.position_mm[kThumbTip + FingerIndex(Finger::kRing)].reset();
    in << MarkerSetToJson(m).dump() << "\n";
    measured.push_back(m);
  }
  in.close();
  for (const std::string method : {"exact", "refined"}) {
    const auto out = dir / ("out_" + method + ".jsonl");
    const auto r = RunCli("fit --markers " + (dir / "humans.jsonl").string() + " --method " + method +
                          " --hand-scale auto --out " + out.string());
    ASSERT_EQ(r.exit_code, 0) << r.output;
    std::istringstream lines(ReadText(out));
    std::string line;
    int n = 0;
    std::vector<double> residuals;  // per line: RMS fitted-to-measured marker distance, mm
    while (std::getline(lines, line)) {
      ++n;
      ASSERT_LE(n, kLines) << method << ": more result lines than input lines";
      EXPECT_EQ(line.find("NaN"), std::string::npos) << method << " line " << n;
      const Json j = Json::parse(line);
      const std::string status = j["status"];
      ASSERT_TRUE(status == "ok" || status == "clamped" || status == "partial") << method << " line " << n << ": " << line.substr(0, 300);
      for (const auto& [name, value] : j["angles_deg"].items()) {
        ASSERT_TRUE(value.is_number()) << method << " " << name;
      }
      if (status == "partial") {
        EXPECT_TRUE(j["tip_distance_mm"]["ring"].is_null()) << "missing tip, line " << n;
      }
      // Residual of every measured marker (the tips alone are reached exactly by the finger IK).
      double sum_sq = 0.0;
      int present = 0;
      for (int k = 0; k < kNumMarkers; ++k) {
        const auto& p = measured[static_cast<size_t>(n - 1)].position_mm[k];
        if (!p) continue;
        const Json& f = j["fitted_markers_mm"][MarkerNames()[k]];
        sum_sq += (Eigen::Vector3d(f[0].get<double>(), f[1].get<double>(), f[2].get<double>()) - *p).squaredNorm();
        ++present;
      }
      residuals.push_back(std::sqrt(sum_sq / present));
    }
    EXPECT_EQ(n, kLines) << method;
    ASSERT_EQ(residuals.size(), static_cast<size_t>(kLines));
    std::sort(residuals.begin(), residuals.end());
    const double median = residuals[residuals.size() / 2];
    std::printf("%s: RMS marker residual per set: median %.2f mm, p95 %.2f mm, max %.2f mm\n", method.c_str(), median,
                residuals[residuals.size() * 95 / 100], residuals.back());
    if (method == "exact") exact_median = median;
    if (method == "refined") {
      EXPECT_LT(median, kRefinedMedianResidualBoundMm);
      EXPECT_LT(residuals[residuals.size() * 95 / 100], kRefinedP95ResidualBoundMm);
      EXPECT_LT(median, exact_median);  // refining the exact fit must not make it worse
    }
  }
}

TEST(CmdFit, BadInputsFailClearly) {
  const auto dir = CreateTestDir();
  const auto out = (dir / "out.json").string();
  auto r = RunCli("fit --markers " + (dir / "missing.json").string() + " --out " + out);
  EXPECT_NE(r.exit_code, 0);
  EXPECT_NE(r.output.find("missing.json"), std::string::npos) << r.output;
  std::ofstream(dir / "bad.json") << "{not json";
  r = RunCli("fit --markers " + (dir / "bad.json").string() + " --out " + out);
  EXPECT_NE(r.exit_code, 0);
  std::ofstream(dir / "units.json") << R"({"units": "inch", "markers": {}})";
  r = RunCli("fit --markers " + (dir / "units.json").string() + " --out " + out);
  EXPECT_NE(r.exit_code, 0);
  EXPECT_NE(r.output.find("inch"), std::string::npos) << r.output;
  ASSERT_EQ(RunCli("pose --gesture fist --markers-out " + (dir / "m.json").string()).exit_code, 0);
  r = RunCli("fit --markers " + (dir / "m.json").string() + " --method magic --out " + out);
  EXPECT_NE(r.exit_code, 0);
  EXPECT_NE(r.output.find("magic"), std::string::npos) << r.output;
  r = RunCli("fit --markers " + (dir / "m.json").string() + " --hand-scale big --out " + out);
  EXPECT_NE(r.exit_code, 0);
  EXPECT_NE(r.output.find("big"), std::string::npos) << r.output;
  // Coincident wrist and palm markers: a failed fit, reported, non-zero exit, no NaN.
  std::ofstream(dir / "coincident.json")
      << R"({"units":"mm","markers":{"wrist":[0,0,0],"palm":[0,0,0],"thumb":[1,2,3],"index":[100,0,0],"middle":[100,10,0],"ring":[100,20,0],"little":[90,30,0]}})";
  r = RunCli("fit --markers " + (dir / "coincident.json").string() + " --out " + out);
  EXPECT_NE(r.exit_code, 0);
  EXPECT_NE(r.output.find("coincident"), std::string::npos) << r.output;
  EXPECT_EQ(ReadText(out).find("NaN"), std::string::npos);
}

TEST(CmdFit, HandScaleAutoRecoversAScaledHand) {
  const auto dir = CreateTestDir();
  ASSERT_EQ(RunCli("pose --gesture point --hand-scale 1.2 --markers-out " + (dir / "m.json").string()).exit_code, 0);
  const auto r = RunCli("fit --markers " + (dir / "m.json").string() + " --hand-scale auto --out " + (dir / "f.json").string());
  ASSERT_EQ(r.exit_code, 0) << r.output;
  const Json fit = ReadJsonFile((dir / "f.json").string());
  EXPECT_NEAR(fit["hand_scale"].get<double>(), 1.2, 1e-6);
  EXPECT_LT(fit["error_rate"].get<double>(), 1e-4);
}

TEST(CmdFit, FingerPriorFromGesturesOrAFolderNamesItsTemplateAndBadUseFailsClearly) {
  const auto dir = CreateTestDir();
  const std::string m = (dir / "m.json").string(), out = (dir / "f.json").string();
  ASSERT_EQ(RunCli("pose --gesture victory --markers-out " + m).exit_code, 0);
  auto r = RunCli("fit --markers " + m + " --method refined --finger-prior gestures --marker-noise-mm 2 --out " + out);
  ASSERT_EQ(r.exit_code, 0) << r.output;
  EXPECT_NE(r.output.find("finger prior: template victory"), std::string::npos) << r.output;
  EXPECT_EQ(ReadJsonFile(out)["finger_prior"]["template"], 7);
  // A folder of pose files: the templates are named by their file stems.
  std::filesystem::create_directories(dir / "poses");
  for (const char* g : {"fist", "victory"}) {
    ASSERT_EQ(RunCli(std::string("pose --gesture ") + g + " --markers-out " + (dir / "tmp.json").string()).exit_code, 0);
    std::ofstream(dir / "poses" / (std::string(g) + ".json")) << ReadJsonFile((dir / "tmp.json").string())["pose"].dump();
  }
  r = RunCli("fit --markers " + m + " --method refined --finger-prior " + (dir / "poses").string() +
             " --marker-noise-mm 2 --out " + out);
  ASSERT_EQ(r.exit_code, 0) << r.output;
  EXPECT_NE(r.output.find("finger prior: template victory"), std::string::npos) << r.output;
  EXPECT_EQ(ReadJsonFile(out)["finger_prior"]["template"], 1);
  const std::vector<std::pair<std::string, std::string>> bad = {
      {"--method exact --finger-prior gestures --marker-noise-mm 2", "needs method 'refined', not 'exact'"},
      {"--method refined --finger-prior gestures", "needs --marker-noise-mm"},
      {"--method refined --finger-prior " + (dir / "nope").string() + " --marker-noise-mm 2",
       "neither 'gestures' nor a folder"},
      {"--method refined --marker-noise-mm 2", "only used with --finger-prior"},
      {"--method refined --finger-prior gestures --marker-noise-mm -1", "marker noise -1 mm"},
      {"--method refined --finger-prior gestures --marker-noise-mm 2 --prior-sigma-deg 0", "sigma 0 deg"}};
  for (const auto& [args, message] : bad) {
    r = RunCli("fit --markers " + m + " " + args + " --out " + out);
    EXPECT_NE(r.exit_code, 0) << args;
    EXPECT_NE(r.output.find(message), std::string::npos) << args << ": " << r.output;
  }
}

// --track: the lines are frames; each gets the previous frames' prior (JSON "pose_prior"), the same
// fit as the library's HandTracker; a bad line restarts the track; bad uses fail clearly.
// 20 frames of a smooth motion with 5 mm noise, written to DIR/frames.jsonl with line 11 (frame 10)
// malformed.
constexpr int kTrackFrames = 20, kBadFrame = 10;
std::vector<MarkerSet> WriteTrackFrames(const HandModel& model, const std::filesystem::path& dir) {
  Rng rng(5);
  const ReducedPose a = ToReduced(model, testing::RandomPose(model, rng));
  ReducedPose b = a;
  b[kRIndexMcpFlex] = 0.2, b[kRIndexPip] = 1.2, b[kRWristTx] += 40;
  std::vector<MarkerSet> frames;
  for (int f = 0; f < kTrackFrames; ++f) {
    ReducedPose p;
    for (int i = 0; i < kNumReduced; ++i) p[i] = a[i] + (b[i] - a[i]) * f / (kTrackFrames - 1.0);
    frames.push_back(testing::AddUniformNoise(testing::MarkersOf(model, ToFull(model, p)), 5.0, rng));
  }
  std::ofstream in(dir / "frames.jsonl");
  for (int f = 0; f < kTrackFrames; ++f) {
    in << (f == kBadFrame ? std::string("{\"units\": ") : MarkerSetToJson(frames[f]).dump()) << "\n";
  }
  return frames;
}

TEST(CmdFit, TrackFitsJsonLinesAsFramesAndABadLineRestartsTheTrack) {
  const auto dir = CreateTestDir();
  const HandModel model;
  const std::vector<MarkerSet> frames = WriteTrackFrames(model, dir);
  const std::string in = (dir / "frames.jsonl").string(), out = (dir / "track.jsonl").string();
  auto r = RunCli("fit --markers " + in + " --method refined --track --marker-noise-mm 2.9 --out " + out);
  ASSERT_EQ(r.exit_code, 0) << r.output;
  TrackerOptions options;
  options.fit.method = FitMethod::kRefined;
  options.marker_noise_mm = 2.9;
  const HandFitter fitter(model);
  HandTracker tracker(fitter, options);
  std::istringstream lines(ReadText(out));
  std::string line;
  for (int f = 0; f < 20 && std::getline(lines, line); ++f) {
    const Json j = Json::parse(line);
    if (f == 10) {
      EXPECT_EQ(j["status"], "error");
      tracker.Reset();
      continue;
    }
    const bool has_prior = f != 0 && f != 11;
    EXPECT_EQ(j.contains("pose_prior"), has_prior) << "frame " << f << ": " << line.substr(0, 200);
    if (has_prior) {
      EXPECT_EQ(j["pose_prior"]["rejected"], false) << "frame " << f;
    }
    const FitResult expected = tracker.Track(frames[f]);
    EXPECT_NEAR(j["angles_deg"]["index_pip"].get<double>(), RadToDeg(expected.pose[kIndexPip]), 1e-9) << "frame " << f;
    // The filter's standard deviations (PoseSdToJson of its covariance).
    const Json sd = PoseSdToJson(tracker.PoseCovariance());
    EXPECT_NEAR(j["sd"]["angles_deg"]["index_pip"].get<double>(), sd["angles_deg"]["index_pip"].get<double>(), 1e-12);
    EXPECT_NEAR(j["sd"]["wrist_translation_mm"][2].get<double>(), sd["wrist_translation_mm"][2].get<double>(), 1e-12);
    EXPECT_GT(j["sd"]["angles_deg"]["index_pip"].get<double>(), 0.0);
  }
  for (const std::string& bad : {"--method refined --track --out " + out,
                                "--method exact --track --marker-noise-mm 2 --out " + out,
                                "--method refined --track --marker-noise-mm 2 --finger-prior gestures --out " + out,
                                "--method refined --motion-mm 3 --out " + out,
                                "--method refined --track --marker-noise-mm 2 --motion-finger-deg 0 --out " + out,
                                "--method refined --track --marker-noise-mm 2 --motion-model jerk --out " + out}) {
    r = RunCli("fit --markers " + in + " " + bad);
    EXPECT_NE(r.exit_code, 0) << bad;
    EXPECT_FALSE(r.output.empty()) << bad;
  }
  // --motion-model constant-velocity with its noise options: the library's tracker with those options.
  r = RunCli("fit --markers " + in + " --method refined --track --marker-noise-mm 2.9 --motion-model constant-velocity "
             "--motion-finger-deg 0.7 --out " + out);
  ASSERT_EQ(r.exit_code, 0) << r.output;
  // The first ten output lines against the library's tracker with `expected` options.
  const auto expect_library_fits = [&](const TrackerOptions& expected, const std::string& label) {
    HandTracker library(fitter, expected);
    std::istringstream out_lines(ReadText(out));
    std::string out_line;
    for (int f = 0; f < 10 && std::getline(out_lines, out_line); ++f) {
      const FitResult fit = library.Track(frames[f]);
      EXPECT_NEAR(Json::parse(out_line)["angles_deg"]["index_pip"].get<double>(), RadToDeg(fit.pose[kIndexPip]), 1e-9)
          << label << ", frame " << f;
    }
  };
  options.model = MotionModel::kConstantVelocity;
  options.acceleration.finger_deg = 0.7;
  expect_library_fits(options, "constant velocity");
  // constant-velocity-wrist: --motion-mm sets the wrist's acceleration, --motion-finger-deg the
  // fingers' random walk.
  r = RunCli("fit --markers " + in + " --method refined --track --marker-noise-mm 2.9 --motion-model "
             "constant-velocity-wrist --motion-mm 0.7 --motion-finger-deg 4 --out " + out);
  ASSERT_EQ(r.exit_code, 0) << r.output;
  TrackerOptions hybrid = options;
  hybrid.model = MotionModel::kConstantVelocityWrist;
  hybrid.acceleration = TrackerOptions().acceleration;
  hybrid.acceleration.translation_mm = 0.7;
  hybrid.motion.finger_deg = 4;
  expect_library_fits(hybrid, "constant velocity for the wrist");
  ASSERT_EQ(RunCli("pose --gesture fist --markers-out " + (dir / "one.json").string()).exit_code, 0);
  r = RunCli("fit --markers " + (dir / "one.json").string() +
             " --method refined --track --marker-noise-mm 2 --out " + out);
  EXPECT_NE(r.exit_code, 0);
  EXPECT_NE(r.output.find("--track needs JSON Lines"), std::string::npos) << r.output;
}

// --smooth-lag: every line in input order, each fitted frame the library's FixedLagSmoother over the
// library tracker's frames (the bad line ends the first track, so its last frames get fewer later
// frames), with the pose's markers and E recomputed; bad uses fail clearly.
TEST(CmdFit, SmoothLagWritesEachFrameSmoothedInInputOrder) {
  const auto dir = CreateTestDir();
  const HandModel model;
  const std::vector<MarkerSet> frames = WriteTrackFrames(model, dir);
  const std::string in = (dir / "frames.jsonl").string(), out = (dir / "smoothed.jsonl").string();
  auto r =
      RunCli("fit --markers " + in + " --method refined --track --marker-noise-mm 2.9 --smooth-lag 3 --out " + out);
  ASSERT_EQ(r.exit_code, 0) << r.output;
  EXPECT_NE(r.output.find("smoothed over up to 3 later frames"), std::string::npos) << r.output;
  TrackerOptions options;
  options.fit.method = FitMethod::kRefined;
  options.marker_noise_mm = 2.9;
  const HandFitter fitter(model);
  HandTracker tracker(fitter, options);
  FixedLagSmoother smoother(model, 3, /*with_covariance=*/true);
  std::vector<FitResult> expected(kTrackFrames);
  std::vector<int> later(kTrackFrames, -1);
  std::vector<double> index_pip_sd(kTrackFrames, -1);
  std::vector<int> waiting;
  const auto take = [&](const std::vector<FixedLagSmoother::Released>& released) {
    for (const FixedLagSmoother::Released& x : released) {
      expected[waiting.front()] = WithSmoothedPose(model, expected[waiting.front()], x.pose, frames[waiting.front()]);
      later[waiting.front()] = x.later_frames;
      index_pip_sd[waiting.front()] = PoseSdToJson(x.pose_covariance)["angles_deg"]["index_pip"].get<double>();
      waiting.erase(waiting.begin());
    }
  };
  for (int f = 0; f < kTrackFrames; ++f) {
    if (f == kBadFrame) {
      take(smoother.Flush());
      tracker.Reset();
      continue;
    }
    TrackedFrame frame;
    expected[f] = tracker.Track(frames[f], &frame);
    waiting.push_back(f);
    take(smoother.Add(frame));
  }
  take(smoother.Flush());
  std::istringstream lines(ReadText(out));
  std::string line;
  int f = 0;
  for (; std::getline(lines, line); ++f) {
    const Json j = Json::parse(line);
    ASSERT_EQ(j["line"], f + 1) << "the lines are out of order";
    if (f == kBadFrame) {
      EXPECT_EQ(j["status"], "error");
      EXPECT_FALSE(j.contains("smoothed"));
      continue;
    }
    EXPECT_EQ(j["smoothed"]["later_frames"], later[f]) << "frame " << f;
    EXPECT_NEAR(j["angles_deg"]["index_pip"].get<double>(), RadToDeg(expected[f].pose[kIndexPip]), 1e-9) << f;
    EXPECT_NEAR(j["error_rate"].get<double>(), expected[f].error_rate, 1e-12) << "frame " << f;
    EXPECT_NEAR(j["sd"]["angles_deg"]["index_pip"].get<double>(), index_pip_sd[f], 1e-12) << "frame " << f;
  }
  EXPECT_EQ(f, kTrackFrames);
  EXPECT_EQ(later[kBadFrame - 1], 0);  // the last frame before the bad line: nothing after it in its track
  EXPECT_EQ(later[0], 3);
  for (const std::string& bad : {"--method refined --track --marker-noise-mm 2 --smooth-lag 0 --out " + out,
                                "--method refined --smooth-lag 3 --out " + out}) {
    r = RunCli("fit --markers " + in + " " + bad);
    EXPECT_NE(r.exit_code, 0) << bad;
    EXPECT_NE(r.output.find("smooth-lag"), std::string::npos) << bad << ": " << r.output;
  }
}

// A marker seen in one view only arrives as a camera ray ("rays"); refined fits it, --ignore-rays
// and the other methods fit the points alone (and say so), tracking uses it too.
MarkerObservations RingTipAsRay(const MarkerSet& markers) {
  MarkerObservations o;
  o.points = markers;
  o.points.position_mm[kRingTip].reset();
  const Eigen::Vector3d d = Eigen::Vector3d(0.1, -0.2, 1.0).normalized();
  o.rays[kRingTip] = MarkerRay{*markers.position_mm[kRingTip] - 480.0 * d, d};
  return o;
}

double RingErrorDeg(const Json& fit, const HandPose& truth) {
  double worst = 0;
  for (int dof : {kRingMcpFlex, kRingMcpAbd, kRingPip}) {
    worst = std::max(worst, std::fabs(fit["angles_deg"][DofNames()[dof]].get<double>() - RadToDeg(truth[dof])));
  }
  return worst;
}

TEST(CmdFit, OneViewRaysAreFittedByRefinedAndLeftOutOnRequest) {
  const auto dir = CreateTestDir();
  const HandModel model;
  const HandFitter fitter(model);
  HandPose truth = LoadGesture(model, "open");
  truth[kRingMcpFlex] = DegToRad(55), truth[kRingPip] = DegToRad(70), truth[kRingDip] = DegToRad(70 * 2.0 / 3.0);
  const MarkerObservations obs = RingTipAsRay(testing::MarkersOf(model, truth));
  const std::string in = (dir / "rays.json").string(), out = (dir / "fit.json").string();
  WriteJsonFile(in, MarkerObservationsToJson(obs));

  auto r = RunCli("fit --markers " + in + " --method refined --out " + out);
  ASSERT_EQ(r.exit_code, 0) << r.output;
  const Json with_ray = ReadJsonFile(out);
  EXPECT_EQ(with_ray["fitted_to_ray"], Json::array({"ring"}));
  RayFitOptions ray_options;
  ray_options.fit.method = FitMethod::kRefined;
  const FitResult expected = FitWithRays(fitter, obs, ray_options);
  EXPECT_NEAR(with_ray["angles_deg"]["ring_pip"].get<double>(), RadToDeg(expected.pose[kRingPip]), 1e-9);
  // The fitted ring marker lies on its ray; the ray leaves one direction free (along it), here
  // mostly the abduction (8.2 deg off when measured), so the finger is near the truth, not on it.
  const Json& site = with_ray["fitted_markers_mm"]["ring"];
  const Eigen::Vector3d v = Eigen::Vector3d(site[0], site[1], site[2]) - obs.rays[kRingTip]->origin_mm;
  const Eigen::Vector3d d = obs.rays[kRingTip]->direction;
  EXPECT_LT((v - v.dot(d) * d).norm(), 0.01);
  EXPECT_LT(RingErrorDeg(with_ray, truth), 10.0) << with_ray["angles_deg"].dump();

  r = RunCli("fit --markers " + in + " --method refined --ignore-rays --out " + out);
  ASSERT_EQ(r.exit_code, 0) << r.output;
  const Json points_only = ReadJsonFile(out);
  EXPECT_FALSE(points_only.contains("fitted_to_ray"));
  const FitResult plain = fitter.Fit(obs.points, ray_options.fit);
  EXPECT_NEAR(points_only["angles_deg"]["ring_pip"].get<double>(), RadToDeg(plain.pose[kRingPip]), 1e-9);
  EXPECT_GT(RingErrorDeg(points_only, truth), 20.0);  // the ring finger keeps the initial pose

  r = RunCli("fit --markers " + in + " --method exact --out " + out);
  ASSERT_EQ(r.exit_code, 0) << r.output;
  EXPECT_NE(ReadJsonFile(out)["message"].get<std::string>().find("the one-view rays of ring are not used"),
            std::string::npos);

  // Frames: the tracker takes the rays (the library's Track(MarkerObservations), line for line).
  const std::string frames = (dir / "rays.jsonl").string(), tracked = (dir / "tracked.jsonl").string();
  std::vector<MarkerObservations> sequence;
  Rng rng(9);
  for (int f = 0; f < 6; ++f) {
    HandPose p = truth;
    p[kWristTx] += 2.0 * f;
    sequence.push_back(RingTipAsRay(testing::AddUniformNoise(testing::MarkersOf(model, p), 2.0, rng)));
  }
  {
    std::ofstream lines(frames);
    for (const MarkerObservations& o : sequence) lines << MarkerObservationsToJson(o).dump() << "\n";
  }
  r = RunCli("fit --markers " + frames + " --method refined --track --marker-noise-mm 1.2 --out " + tracked);
  ASSERT_EQ(r.exit_code, 0) << r.output;
  TrackerOptions options;
  options.fit.method = FitMethod::kRefined;
  options.marker_noise_mm = 1.2;
  HandTracker tracker(fitter, options);
  std::istringstream lines(ReadText(tracked));
  std::string line;
  int f = 0;
  for (; std::getline(lines, line); ++f) {
    const Json j = Json::parse(line);
    const FitResult track = tracker.Track(sequence[f]);
    EXPECT_EQ(j["fitted_to_ray"], Json::array({"ring"})) << "frame " << f;
    EXPECT_NEAR(j["angles_deg"]["ring_pip"].get<double>(), RadToDeg(track.pose[kRingPip]), 1e-9) << "frame " << f;
  }
  EXPECT_EQ(f, 6);

  // A ray beside a point is ambiguous: refused, naming the marker.
  Json both = MarkerObservationsToJson(obs);
  both["rays"]["index"] = both["rays"]["ring"];
  WriteJsonFile(in, both);
  r = RunCli("fit --markers " + in + " --method refined --out " + out);
  EXPECT_NE(r.exit_code, 0);
  EXPECT_NE(r.output.find("marker 'index' has both a point and a ray"), std::string::npos) << r.output;
}

TEST(CmdSolutionFunctions, RegeneratesTheShippedCoefficients) {
  const auto dir = CreateTestDir();
  const auto r = RunCli("solution-functions --out " + (dir / "sf.json").string());
  ASSERT_EQ(r.exit_code, 0) << r.output;
  const Json fresh = ReadJsonFile((dir / "sf.json").string());
  const Json shipped = ReadJsonFile(std::string(HANDFIT_ASSETS_DIR) + "/solution_functions.json");
  for (const auto& [finger, coeffs] : shipped["fingers"].items()) {
    for (const auto& [key, value] : coeffs.items()) {
      if (!value.is_array()) continue;
      for (size_t i = 0; i < value.size(); ++i) {
        EXPECT_NEAR(fresh["fingers"][finger][key][i].get<double>(), value[i].get<double>(),
                    1e-9 * (1 + std::abs(value[i].get<double>())))
            << finger << " " << key;
      }
    }
  }
}

}  // namespace
}  // namespace handfit
