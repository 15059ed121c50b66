#include "fitter/fitter.h"

#include <map>
#include <string>
#include <vector>

#include <gtest/gtest.h>

#include "hand/pose_io.h"
#include "tests/fitter/fit_test_util.h"

namespace handfit {
namespace {

using testing::MarkersOf;
using testing::MaxFingerAngleErrorRad;
using testing::RandomPose;
using testing::WristRotationErrorRad;

constexpr double kAngleTolRad = DegToRad(0.1);
constexpr double kTranslationTolMm = 0.1;
constexpr double kErrorRateTol = 1e-4;
constexpr int kNumRandomPoses = 1000;

const HandFitter& DefaultFitter() {
  static const HandFitter* fitter = new HandFitter(HandModel());
  return *fitter;
}

void ExpectRecovers(FitMethod method, const HandPose& truth, const std::string& label) {
  const HandModel& model = DefaultFitter().model();
  FitOptions options;
  options.method = method;
  const FitResult r = DefaultFitter().Fit(MarkersOf(model, truth), options);
  ASSERT_TRUE(r.status == FitStatus::kOk || r.status == FitStatus::kClamped) << label << ": " << r.Summary();
  EXPECT_LT(r.error_rate, kErrorRateTol) << label << ": " << r.Summary();
  EXPECT_LT(WristRotationErrorRad(r.pose, truth), kAngleTolRad) << label;
  EXPECT_LT((r.pose.WorldFromWrist().translation() - truth.WorldFromWrist().translation()).norm(), kTranslationTolMm)
      << label;
  for (int dof = kThumbCmcRot; dof < kNumDofs; ++dof) {
    ASSERT_NEAR(r.pose[dof], truth[dof], kAngleTolRad) << label << " " << DofNames()[dof] << " " << r.Summary();
  }
}

TEST(HandFitter, ExactRecoversRandomPoses) {
  const HandModel& model = DefaultFitter().model();
  for (int i = 0; i < kNumRandomPoses; ++i) {
    Rng rng = RngForItem(101, static_cast<uint64_t>(i));
    ExpectRecovers(FitMethod::kExact, RandomPose(model, rng), "pose " + std::to_string(i));
    if (HasFatalFailure()) return;
  }
}

TEST(HandFitter, RefinedRecoversRandomPoses) {
  const HandModel& model = DefaultFitter().model();
  for (int i = 0; i < kNumRandomPoses; ++i) {
    Rng rng = RngForItem(101, static_cast<uint64_t>(i));
    ExpectRecovers(FitMethod::kRefined, RandomPose(model, rng), "pose " + std::to_string(i));
    if (HasFatalFailure()) return;
  }
}

TEST(HandFitter, ExactAndRefinedRecoverEveryGesture) {
  const HandModel& model = DefaultFitter().model();
  Rng rng(7);
  for (const std::string& name : GestureNames()) {
    HandPose pose = LoadGesture(model, name);
    pose.SetWorldFromWrist(testing::RandomWorldFromWrist(rng));
    ExpectRecovers(FitMethod::kExact, pose, name);
    ExpectRecovers(FitMethod::kRefined, pose, name);
  }
}

// The paper's method on noise-free random poses: approximate by design (its alignment measure
// leaves the wrist far off on spread fingers, docs/fitter.md "Phase 1: wrist"), so these are
// regression bounds, not accuracy claims. Measured over these 300 poses: mean wrist error
// 40.25 deg (max 168.5), mean of the largest finger joint error 42.32 deg, mean E 0.2468; each
// bound is the measured value + 10 %. Every fit must still succeed with finite angles.
TEST(HandFitter, PaperAccuracyOnNoiseFreePoses) {
  constexpr double kMaxMeanWristDeg = 44.3;
  constexpr double kMaxMeanFingerDeg = 46.6;
  constexpr double kMaxMeanErrorRate = 0.272;
  const HandModel& model = DefaultFitter().model();
  FitOptions options;
  options.method = FitMethod::kPaper;
  double sum_wrist = 0, sum_finger = 0, sum_e = 0;
  constexpr int kN = 300;
  for (int i = 0; i < kN; ++i) {
    Rng rng = RngForItem(101, static_cast<uint64_t>(i));
    const HandPose truth = RandomPose(model, rng);
    const FitResult r = DefaultFitter().Fit(MarkersOf(model, truth), options);
    ASSERT_NE(r.status, FitStatus::kFailed) << "pose " << i << ": " << r.Summary();
    ASSERT_TRUE(r.pose.AllFinite()) << "pose " << i;
    sum_wrist += RadToDeg(WristRotationErrorRad(r.pose, truth));
    sum_finger += RadToDeg(MaxFingerAngleErrorRad(r.pose, truth));
    sum_e += r.error_rate;
  }
  EXPECT_LT(sum_wrist / kN, kMaxMeanWristDeg);
  EXPECT_LT(sum_finger / kN, kMaxMeanFingerDeg);
  EXPECT_LT(sum_e / kN, kMaxMeanErrorRate);
}

// The paper's method on the nine gestures: E(j) after each of its eight steps, in order, and the
// properties the steps promise: the finger IK brings E down from the wrist's, each forward-
// kinematics fine adjustment never raises it (it keeps a step only when the tip comes closer),
// and the curled gestures fit best. Measured wrist errors (deg; the same at every orientation,
// "Frame independence"): fist 0.1, four 44.4, ok 0.1, open 48.4, point 0.1, three 47.8,
// thumbs_up 0.0, victory 0.1, y 0.1; bounds + 10 % + 0.5 deg. The three open-finger gestures are
// where the alignment measure itself prefers another orientation (docs/fitter.md, "Where the
// paper's wrist fails").
TEST(HandFitter, PaperOnGestures) {
  const std::map<std::string, double> max_wrist_deg = {{"fist", 0.6},      {"four", 49.3},   {"ok", 0.6},
                                                       {"open", 53.7},     {"point", 0.6},   {"three", 53.1},
                                                       {"thumbs_up", 0.5}, {"victory", 0.6}, {"y", 0.6}};
  const std::vector<std::string> kSteps = {"wrist_coarse", "wrist_fine_phi_z", "mp_abduction", "finger_ik",
                                           "finger_fk_adjust", "thumb_cmc", "thumb_ik", "thumb_fk_adjust"};
  constexpr double kTol = 1e-12;
  const HandModel& model = DefaultFitter().model();
  FitOptions options;
  options.method = FitMethod::kPaper;
  Rng rng(7);
  for (const std::string& name : GestureNames()) {
    HandPose pose = LoadGesture(model, name);
    pose.SetWorldFromWrist(testing::RandomWorldFromWrist(rng));
    const FitResult r = DefaultFitter().Fit(MarkersOf(model, pose), options);
    ASSERT_NE(r.status, FitStatus::kFailed) << name << ": " << r.Summary();
    ASSERT_EQ(r.step_names, kSteps) << name;
    const std::vector<double>& e = r.error_rate_per_step;
    EXPECT_LT(e[3], e[2]) << name << ": the finger IK lowers E";
    EXPECT_LE(e[4], e[3] + kTol) << name << ": finger fine adjustment";
    EXPECT_LE(e[7], e[6] + kTol) << name << ": thumb fine adjustment";
    EXPECT_LT(e[7], e[0]) << name;
    EXPECT_NEAR(e[7], r.error_rate, 1e-9) << name;  // the fitter's own tip chains against FK
    ASSERT_TRUE(max_wrist_deg.count(name)) << "no bound for gesture " << name;
    EXPECT_LT(RadToDeg(WristRotationErrorRad(r.pose, pose)), max_wrist_deg.at(name)) << name;
  }
}

}  // namespace
}  // namespace handfit

namespace handfit {
namespace {

MarkerSet VictoryMarkers(double scale = 1.0) {
  HandScale hs;
  hs.uniform = scale;
  const HandModel model(hs);
  Rng rng(21);
  HandPose pose = LoadGesture(model, "victory");
  pose.SetWorldFromWrist(testing::RandomWorldFromWrist(rng));
  return MarkersOf(model, pose);
}

TEST(HandFitter, MissingTipFitsTheRestAndSaysSo) {
  MarkerSet m = VictoryMarkers();
  m.position_mm[kRingTip].reset();
  for (FitMethod method : kAllFitMethods) {
    FitOptions o;
    o.method = method;
    const FitResult r = DefaultFitter().Fit(m, o);
    EXPECT_EQ(r.status, FitStatus::kPartial) << r.Summary();
    EXPECT_NE(r.message.find("ring"), std::string::npos) << r.message;
    EXPECT_TRUE(r.pose.AllFinite());
    if (method == FitMethod::kExact || method == FitMethod::kRefined) {
      EXPECT_LT(r.error_rate, kErrorRateTol);
    }
  }
}

// partial says which fingers were guessed and how: the initial pose's angles (§4.3).
TEST(HandFitter, PartialNamesTheGuessedFingersAndHowTheyWerePlaced) {
  MarkerSet m = VictoryMarkers();
  m.position_mm[kRingTip].reset();
  m.position_mm[kLittleTip].reset();
  for (FitMethod method : kAllFitMethods) {
    FitOptions o;
    o.method = method;
    const FitResult r = DefaultFitter().Fit(m, o);
    ASSERT_EQ(r.status, FitStatus::kPartial) << r.Summary();
    EXPECT_TRUE(r.finger_guessed[FingerIndex(Finger::kRing)]);
    EXPECT_TRUE(r.finger_guessed[FingerIndex(Finger::kLittle)]);
    EXPECT_FALSE(r.finger_guessed[FingerIndex(Finger::kIndex)]);
    EXPECT_NE(r.message.find("ring MP 30 deg, PIP 45 deg"), std::string::npos) << r.message;
    EXPECT_NE(r.message.find("little straight"), std::string::npos) << r.message;
    const Json j = FitResultToJson(r);
    EXPECT_EQ(j["guessed_fingers"], Json::array({"ring", "little"}));
  }
}

// A tip beyond reach by less than the reach tolerance is measurement error (status ok); by more,
// status clamped names the tip, by how many mm, and what to try.
TEST(HandFitter, ClampedSaysWhichTipByHowMuchAndWhatToTry) {
  const HandModel& model = DefaultFitter().model();
  const HandPose open = LoadGesture(model, "open");
  const HandKinematics kin = ForwardKinematics(model, open);
  const int tip = TipKeypoint(Finger::kIndex);
  const Eigen::Vector3d along_index = (kin.keypoints[tip] - kin.keypoints[tip - 1]).normalized();
  // exact and refined reach the open hand's tips (paper's own wrist does not, "Phase 1: wrist";
  // generic ends where its fixed start leads).
  for (FitMethod method : {FitMethod::kExact, FitMethod::kRefined}) {
    FitOptions o;
    o.method = method;
    MarkerSet m = MarkersOf(model, open);
    *m.position_mm[kIndexTip] += 1.5 * along_index;  // a straight finger measured 1.5 mm too long
    FitResult r = DefaultFitter().Fit(m, o);
    EXPECT_EQ(r.status, FitStatus::kOk) << FitMethodName(method) << ": " << r.Summary();
    *m.position_mm[kIndexTip] += 10.0 * along_index;
    r = DefaultFitter().Fit(m, o);
    ASSERT_EQ(r.status, FitStatus::kClamped) << FitMethodName(method) << ": " << r.Summary();
    EXPECT_TRUE(r.tip_clamped[FingerIndex(Finger::kIndex)]) << FitMethodName(method);
    EXPECT_NE(r.message.find("clamped: index "), std::string::npos) << r.message;
    EXPECT_NE(r.message.find("--hand-scale auto"), std::string::npos) << r.message;
    const Json j = FitResultToJson(r);
    ASSERT_TRUE(j["clamped_tips_mm"].contains("index")) << j["clamped_tips_mm"].dump();
    EXPECT_GT(j["clamped_tips_mm"]["index"].get<double>(), 3.0);
  }
}

// A hand 15 % larger than the model: the model's size cannot reach its tips (clamped, pointing to
// the fitted scale); the scale fitted to the markers fits it (ok).
TEST(HandFitter, ALargerHandIsClampedAtTheModelsSizeAndOkWithTheFittedScale) {
  const MarkerSet m = VictoryMarkers(1.15);
  FitOptions o;
  o.method = FitMethod::kRefined;
  FitResult r = DefaultFitter().Fit(m, o);
  EXPECT_EQ(r.status, FitStatus::kClamped) << r.Summary();
  EXPECT_NE(r.message.find("--hand-scale auto"), std::string::npos) << r.message;
  o.auto_hand_scale = true;
  r = DefaultFitter().Fit(m, o);
  EXPECT_EQ(r.status, FitStatus::kOk) << r.Summary();
}

TEST(HandFitter, NonFiniteMarkerIsTreatedAsMissing) {
  MarkerSet m = VictoryMarkers();
  m.position_mm[kThumbTip] = Eigen::Vector3d(std::nan(""), 0, 0);
  const FitResult r = DefaultFitter().Fit(m, FitOptions());
  EXPECT_EQ(r.status, FitStatus::kPartial);
  EXPECT_NE(r.message.find("thumb"), std::string::npos);
  EXPECT_TRUE(r.pose.AllFinite());
}

TEST(HandFitter, RefusesWithoutWristPalmOrMiddle) {
  for (int id : {kWristMarker, kPalmMarker, kMiddleTip}) {
    MarkerSet m = VictoryMarkers();
    m.position_mm[id].reset();
    const FitResult r = DefaultFitter().Fit(m, FitOptions());
    EXPECT_EQ(r.status, FitStatus::kFailed);
    EXPECT_NE(r.message.find(MarkerNames()[id]), std::string::npos) << r.message;
    EXPECT_TRUE(r.pose.AllFinite());
    const Json j = FitResultToJson(r);
    EXPECT_EQ(j.dump().find("NaN"), std::string::npos);
  }
}

TEST(HandFitter, DegenerateMarkersFail) {
  MarkerSet m = VictoryMarkers();
  m.position_mm[kPalmMarker] = m.position_mm[kWristMarker];
  EXPECT_EQ(DefaultFitter().Fit(m, FitOptions()).status, FitStatus::kFailed);
  MarkerSet c = VictoryMarkers();
  const Eigen::Vector3d a = *c.position_mm[kWristMarker], b = *c.position_mm[kPalmMarker];
  // Every fingertip on the wrist-palm line: the roll is undefined.
  for (int tip = kThumbTip; tip <= kLittleTip; ++tip) c.position_mm[tip] = a + (3.0 + 0.1 * tip) * (b - a);
  const FitResult r = DefaultFitter().Fit(c, FitOptions());
  EXPECT_EQ(r.status, FitStatus::kFailed);
  EXPECT_NE(r.message.find("collinear"), std::string::npos) << r.message;
}

// A straight middle finger whose (noisy) tip lies on the wrist-palm line: the exact wrist's roll is
// undefined, so it comes from the other tips (RollScanWrist) instead of failing the fit (before:
// kFailed, a zero pose, 90 deg little-finger errors in the noise report's 'three').
TEST(HandFitter, MiddleTipOnTheWristPalmLineTakesTheRollFromTheOtherTips) {
  // The middle tip is moved onto the line (~10 mm): refined spreads that over the wrist (3.2 deg), exact
  // takes the roll from the other tips (< 3 deg). Before: the fit failed.
  constexpr double kWristTolDeg = 5.0;
  const HandModel model;
  HandPose truth = LoadGesture(model, "three");
  truth[kWristRx] = DegToRad(20);
  truth[kWristRy] = DegToRad(-15);
  truth[kWristRz] = DegToRad(10);
  const HandKinematics kin = ForwardKinematics(model, truth);
  MarkerSet m;
  for (int i = 0; i < kNumMarkers; ++i) m.position_mm[i] = kin.markers[i];
  const Eigen::Vector3d a = kin.markers[kWristMarker], b = kin.markers[kPalmMarker];
  const Eigen::Vector3d u = (b - a).normalized();
  m.position_mm[kMiddleTip] = a + (kin.markers[kMiddleTip] - a).dot(u) * u;  // projected onto the line
  for (FitMethod method : {FitMethod::kExact, FitMethod::kRefined}) {
    FitOptions o;
    o.method = method;
    const FitResult r = DefaultFitter().Fit(m, o);
    ASSERT_NE(r.status, FitStatus::kFailed) << FitMethodName(method) << ": " << r.message;
    EXPECT_NE(r.message.find("wrist roll from the other fingertips"), std::string::npos) << r.message;
    const Eigen::AngleAxisd err(truth.WorldFromWrist().linear().transpose() * r.pose.WorldFromWrist().linear());
    EXPECT_LT(RadToDeg(err.angle()), kWristTolDeg) << FitMethodName(method);
    EXPECT_NEAR(RadToDeg(r.pose[kLittleMcpFlex]), RadToDeg(truth[kLittleMcpFlex]), 10.0) << FitMethodName(method);
  }
}

// The noise report's worst refined trial before the multi-start (mixed protocol, seed 1, 7.5 mm, trial
// 412): 'victory' with the wrist at (-18.0, -16.6, 16.4) deg and these noisy markers. The least squares
// from the exact fit ends in a basin rolled ~108 deg about the a-b line whose marker cost (~860 mm^2)
// is higher than the truth's (~190 mm^2): an optimiser failure. The multi-start finds the truth's
// basin (cost ~27 mm^2, the local minimum reached from the truth itself).
TEST(HandFitter, RefinedMultiStartLeavesAWrongBasin) {
  constexpr double kWrongBasinDeg = 60.0;   // single start: the wrist error is about 108 deg
  constexpr double kRightBasinDeg = 15.0;   // multi-start: about 7 deg (the truth's basin)
  const HandModel& model = DefaultFitter().model();
  HandPose truth = LoadGesture(model, "victory");
  truth[kWristRx] = DegToRad(-17.988217793255703);
  truth[kWristRy] = DegToRad(-16.609384631243643);
  truth[kWristRz] = DegToRad(16.377260721803658);
  const std::array<Eigen::Vector3d, kNumMarkers> noisy = {
      Eigen::Vector3d(0.54531214709425679, 10.397499542964482, -12.553425235668055),
      Eigen::Vector3d(42.647757211229724, 28.02987738243198, 3.1808609876500968),
      Eigen::Vector3d(59.408984836024061, 92.85127341476651, -16.549826679844642),
      Eigen::Vector3d(147.9346609524097, 92.396149393416962, 74.187147952580887),
      Eigen::Vector3d(180.569900832428, 82.204610984216799, 34.541126322398796),
      Eigen::Vector3d(43.900427639847827, 34.13487606720691, -9.2096162351444129),
      Eigen::Vector3d(49.143672854694998, 31.098004977398801, -22.315570231351657)};
  MarkerSet markers;
  const MarkerSet clean = MarkersOf(model, truth);
  double truth_cost = 0.0;
  for (int i = 0; i < kNumMarkers; ++i) {
    markers.position_mm[i] = noisy[i];
    truth_cost += 0.5 * (*clean.position_mm[i] - noisy[i]).squaredNorm();
  }
  auto cost_of = [&](const FitResult& r) {
    double c = 0.0;
    for (int i = 0; i < kNumMarkers; ++i) c += 0.5 * (r.fitted_markers[i] - noisy[i]).squaredNorm();
    return c;
  };
  FitOptions single;
  single.method = FitMethod::kRefined;
  single.refine_starts = 1;
  const FitResult one = DefaultFitter().Fit(markers, single);
  EXPECT_GT(RadToDeg(WristRotationErrorRad(truth, one.pose)), kWrongBasinDeg);
  EXPECT_GT(cost_of(one), truth_cost);  // a better explanation of the markers existed
  FitOptions multi = single;
  multi.refine_starts = FitOptions().refine_starts;
  const FitResult many = DefaultFitter().Fit(markers, multi);
  EXPECT_LT(RadToDeg(WristRotationErrorRad(truth, many.pose)), kRightBasinDeg);
  EXPECT_LT(cost_of(many), truth_cost);
  EXPECT_LT(cost_of(many), cost_of(one));
  // Below the retry residual nothing changes: noise-free markers give the single start's fit.
  const MarkerSet exact_markers = MarkersOf(model, truth);
  EXPECT_EQ(DefaultFitter().Fit(exact_markers, single).pose.q, DefaultFitter().Fit(exact_markers, multi).pose.q);
}

TEST(HandFitter, UnreachableTipsAreClampedNeverNaN) {
  MarkerSet m = VictoryMarkers();
  *m.position_mm[kIndexTip] += Eigen::Vector3d(400, -300, 250);
  for (FitMethod method : kAllFitMethods) {
    FitOptions o;
    o.method = method;
    const FitResult r = DefaultFitter().Fit(m, o);
    EXPECT_EQ(r.status, FitStatus::kClamped) << FitMethodName(method) << " " << r.Summary();
    EXPECT_TRUE(r.pose.AllFinite());
    EXPECT_TRUE(IsWithinLimits(DefaultFitter().model(), r.pose, 1e-6)) << FitMethodName(method);
  }
}

TEST(HandFitter, HandScaleExplicitAndAuto) {
  const MarkerSet m = VictoryMarkers(1.15);
  FitOptions o;
  o.hand_scale = 1.15;
  FitResult r = DefaultFitter().Fit(m, o);
  EXPECT_LT(r.error_rate, kErrorRateTol) << r.Summary();
  EXPECT_DOUBLE_EQ(r.hand_scale, 1.15);
  o.hand_scale.reset();
  o.auto_hand_scale = true;
  r = DefaultFitter().Fit(m, o);
  EXPECT_NEAR(r.hand_scale, 1.15, 1e-9);
  EXPECT_LT(r.error_rate, kErrorRateTol) << r.Summary();
  FitOptions bad;
  bad.hand_scale = 3.0;
  EXPECT_THROW(DefaultFitter().Fit(m, bad), std::invalid_argument);
  bad.hand_scale = std::nan("");
  EXPECT_THROW(DefaultFitter().Fit(m, bad), std::invalid_argument);
}

TEST(HandFitter, ErrorRateIsRecordedPerStepAndReachesZero) {
  const FitResult r = DefaultFitter().Fit(VictoryMarkers(), FitOptions());
  ASSERT_EQ(r.error_rate_per_step.size(), r.step_names.size());
  ASSERT_GE(r.error_rate_per_step.size(), 4u);
  EXPECT_EQ(r.step_names.front(), "wrist");
  EXPECT_LT(r.error_rate_per_step.back(), kErrorRateTol);
  EXPECT_GT(r.error_rate_per_step.front(), r.error_rate_per_step.back());
  const Json j = FitResultToJson(r);
  EXPECT_EQ(j["angles_deg"].size(), 24u);
  EXPECT_EQ(j["status"], "ok");
}

// E(j) is computed through the fitter's own tip-marker chains (not a full forward kinematics
// per step): the last step's pose is the result, so its E must equal the result's E, which
// comes from ForwardKinematics' marker sites.
TEST(HandFitter, StepErrorRatesAgreeWithForwardKinematics) {
  constexpr double kAgreementTol = 1e-12;
  const HandFitter& fitter = DefaultFitter();
  Rng rng(77);
  for (int trial = 0; trial < 50; ++trial) {
    const HandPose truth = testing::RandomPose(fitter.model(), rng);
    const MarkerSet noisy = testing::AddUniformNoise(testing::MarkersOf(fitter.model(), truth), 5.0, rng);
    for (FitMethod method : {FitMethod::kPaper, FitMethod::kExact, FitMethod::kRefined}) {
      FitOptions options;
      options.method = method;
      const FitResult r = fitter.Fit(noisy, options);
      ASSERT_FALSE(r.error_rate_per_step.empty());
      EXPECT_NEAR(r.error_rate_per_step.back(), r.error_rate, kAgreementTol) << FitMethodName(method) << " " << trial;
    }
  }
}

TEST(FitMethod, Names) {
  for (FitMethod m : kAllFitMethods) EXPECT_EQ(FitMethodFromName(FitMethodName(m)), m);
  EXPECT_THROW(FitMethodFromName("magic"), std::invalid_argument);
}

}  // namespace
}  // namespace handfit
