#include "fitter/calibration.h"

#include <algorithm>
#include <array>
#include <cmath>
#include <memory>
#include <string>
#include <vector>

#include <ceres/autodiff_cost_function.h>
#include <ceres/rotation.h>
#include <gmock/gmock.h>
#include <gtest/gtest.h>

#include "core/units.h"
#include "fitter/calibration_costs.h"
#include "fitter/fitter.h"
#include "hand/hand_shape_sampler.h"
#include "hand/kinematics.h"
#include "hand/range_of_motion.h"
#include "tests/matchers.h"

namespace handfit {
namespace {

using ::testing::HasSubstr;

constexpr double kTolMm = 1e-9;

std::vector<MarkerSet> MarkersOf(const HandModel& model, const std::vector<HandPose>& poses) {
  std::vector<MarkerSet> frames;
  for (const HandPose& pose : poses) {
    const HandKinematics kin = ForwardKinematics(model, pose);
    MarkerSet m;
    for (int i = 0; i < kNumMarkers; ++i) m.position_mm[i] = kin.markers[i];
    frames.push_back(m);
  }
  return frames;
}

std::vector<HandPose> RangeOfMotion(const HandModel& model, int frames, uint64_t seed) {
  RangeOfMotionOptions options;
  options.frames = frames;
  options.world_from_start.translation() = Eigen::Vector3d(20, -10, 450);
  Rng rng(seed);
  return RangeOfMotionSequence(model, options, rng);
}

// A right hand's 200-frame range of motion (seeded by sequence_seed), Gaussian noise of sd noise_mm
// on every marker coordinate drawn from noise_rng.
std::vector<MarkerSet> NoisyRangeOfMotion(const HandShape& shape, uint64_t sequence_seed, double noise_mm,
                                          Rng& noise_rng) {
  const HandModel model(shape);
  std::vector<MarkerSet> frames = MarkersOf(model, RangeOfMotion(model, 200, sequence_seed));
  for (MarkerSet& m : frames) {
    for (auto& p : m.position_mm) {
      *p += Eigen::Vector3d(StandardNormal(noise_rng), StandardNormal(noise_rng), StandardNormal(noise_rng)) * noise_mm;
    }
  }
  return frames;
}

// The templated chains of fitter/shape_kinematics.h are the model's forward kinematics.
TEST(ShapeMarkerSites, AgreeWithForwardKinematicsForSampledShapes) {
  Rng rng(1);
  for (int trial = 0; trial < 50; ++trial) {
    const HandShape shape = SampleHandShape(rng).shape;
    const HandModel model(shape);
    HandPose pose = SampleFingerPose(model, rng);
    pose[kWristTx] = UniformReal(rng, -100, 100);
    pose[kWristRx] = UniformReal(rng, -kPi, kPi);
    pose[kWristRy] = UniformReal(rng, -1.5, 1.5);
    pose[kWristRz] = UniformReal(rng, -kPi, kPi);
    const HandKinematics kin = ForwardKinematics(model, pose);
    const std::array<Eigen::Vector3d, kNumMarkers> sites = ShapeMarkerSites(shape, ToReduced(model, pose));
    for (int m = 0; m < kNumMarkers; ++m) ASSERT_THAT(sites[m], EigenNear(kin.markers[m], kTolMm)) << m;
  }
}

// The hand-written Jacobians of fitter/calibration_costs.h against autodiff of the whole chain:
// the site mapped to the world by rotation0 R(omega) + t, every parameter a Jet.
template <Finger F>
struct WholeChainTip {
  Eigen::Matrix3d rotation0;
  Eigen::Vector3d measured;
  double inv_sigma, tip_offset_mm;
  HandConstraints constraints;
  template <typename T>
  bool operator()(const T* frame, const T* block, T* residual) const {
    constexpr std::array<int, 3> kAngleIndex = ReducedParamsOf(F).Present();
    const T angles[3] = {frame[kAngleIndex[0]], frame[kAngleIndex[1]],
                         kAngleIndex[2] >= 0 ? frame[kAngleIndex[2]] : T(0)};
    const Vec3<T> tip = calibration_internal::TipSiteInWrist<F, T>(block, angles, tip_offset_mm, constraints);
    return ToWorldResidual(frame, tip, residual);
  }
  template <typename T>
  bool ToWorldResidual(const T* frame, const Vec3<T>& p_in_wrist, T* residual) const {
    const T p[3] = {p_in_wrist.x(), p_in_wrist.y(), p_in_wrist.z()};
    T rotated[3];
    ceres::AngleAxisRotatePoint(frame, p, rotated);
    for (int r = 0; r < 3; ++r) {
      T world = frame[3 + r];
      for (int c = 0; c < 3; ++c) world += rotation0(r, c) * rotated[c];
      residual[r] = (world - measured[r]) * inv_sigma;
    }
    return true;
  }
};
struct WholeChainPalmSite {
  bool wrist_marker;
  Eigen::Matrix3d rotation0;
  Eigen::Vector3d measured;
  double inv_sigma;
  template <typename T>
  bool operator()(const T* frame, const T* palm, T* residual) const {
    const Vec3<T> p = wrist_marker ? Vec3<T>(T(0), palm[0], palm[1]) : Vec3<T>(palm[2], palm[3], palm[4]);
    return WholeChainTip<Finger::kIndex>{rotation0, measured, inv_sigma, 0.0, {}}.ToWorldResidual(frame, p, residual);
  }
};

// Residuals and Jacobians of `got` and `want` at the same parameters agree to `tol` (relative to the
// largest Jacobian entry).
void ExpectSameCost(const ceres::CostFunction& got, const ceres::CostFunction& want, const double* frame,
                    const double* block, int block_size) {
  constexpr double kTol = 1e-10;
  using calibration_internal::kFrameBlockSize;
  const double* params[2] = {frame, block};
  std::vector<double> jg0(3 * kFrameBlockSize), jg1(3 * block_size), jw0(jg0.size()), jw1(jg1.size());
  double rg[3], rw[3];
  double* jg[2] = {jg0.data(), jg1.data()};
  double* jw[2] = {jw0.data(), jw1.data()};
  ASSERT_TRUE(got.Evaluate(params, rg, jg));
  ASSERT_TRUE(want.Evaluate(params, rw, jw));
  for (int i = 0; i < 3; ++i) EXPECT_NEAR(rg[i], rw[i], kTol * (1 + std::abs(rw[i]))) << "residual " << i;
  double scale = 1.0;
  for (double v : jw0) scale = std::max(scale, std::abs(v));
  for (double v : jw1) scale = std::max(scale, std::abs(v));
  for (size_t i = 0; i < jw0.size(); ++i) EXPECT_NEAR(jg0[i], jw0[i], kTol * scale) << "frame Jacobian " << i;
  for (size_t i = 0; i < jw1.size(); ++i) EXPECT_NEAR(jg1[i], jw1[i], kTol * scale) << "block Jacobian " << i;
  // Without Jacobians: the same residual.
  double r_only[3];
  ASSERT_TRUE(got.Evaluate(params, r_only, nullptr));
  for (int i = 0; i < 3; ++i) EXPECT_NEAR(r_only[i], rg[i], kTol * (1 + std::abs(rg[i])));
}

template <Finger F>
void CheckTipJacobians(Rng& rng, const Eigen::Matrix3d& rotation0, const double* frame) {
  constexpr int kBlock = calibration_internal::ShapeBlockSize(F);
  const HandShape shape = SampleHandShape(rng).shape;
  const int i = FingerIndex(F);
  std::array<double, kBlock> block{};
  for (int j = 0; j < 3; ++j) block[j] = shape.phalanx_mm[i][j];
  for (int a = 0; a < 3; ++a) block[3 + a] = shape.cmc_in_wrist[i][a];
  if constexpr (F == Finger::kThumb) {
    block[6] = shape.thumb_base_yaw_deg;
  } else if constexpr (F == Finger::kIndex) {
    block[6] = shape.mcp_in_wrist[i].x(), block[7] = shape.mcp_in_wrist[i].z();
  } else if constexpr (F == Finger::kMiddle) {
    block[6] = shape.mcp_in_wrist[i].x();
  } else {
    for (int a = 0; a < 3; ++a) block[6 + a] = shape.mcp_in_wrist[i][a];
  }
  const Eigen::Vector3d measured(UniformReal(rng, -100, 100), UniformReal(rng, -100, 100), 450);
  const HandModel model(shape);
  const std::unique_ptr<ceres::CostFunction> got(
      calibration_internal::NewTipMarkerCost(F, rotation0, measured, 0.7, 5.0, model.constraints()));
  ceres::AutoDiffCostFunction<WholeChainTip<F>, 3, calibration_internal::kFrameBlockSize, kBlock> want(
      new WholeChainTip<F>{rotation0, measured, 0.7, 5.0, model.constraints()});
  ExpectSameCost(*got, want, frame, block.data(), kBlock);
}

// Seeded random frames, and the rotation increment at zero and tiny (where the angle-axis map
// switches to its first-order form).
TEST(CalibrationCosts, JacobiansMatchAutodiffOfTheWholeChain) {
  Rng rng(3);
  for (int trial = 0; trial < 30; ++trial) {
    const Eigen::Vector3d axis(UniformReal(rng, -1, 1), UniformReal(rng, -1, 1), UniformReal(rng, -1, 1));
    const Eigen::Matrix3d rotation0 =
        Eigen::AngleAxisd(UniformReal(rng, -kPi, kPi), axis.normalized()).toRotationMatrix();
    std::array<double, calibration_internal::kFrameBlockSize> frame{};
    const double omega_scale = trial == 0 ? 0.0 : trial == 1 ? 1e-8 : 0.3;
    for (int a = 0; a < 3; ++a) frame[a] = omega_scale * UniformReal(rng, -1, 1);
    for (int a = 3; a < 6; ++a) frame[a] = UniformReal(rng, -100, 100);
    const HandPose pose = SampleFingerPose(HandModel(), rng);
    const ReducedPose reduced = ToReduced(HandModel(), pose);
    for (int r = kRThumbCmcRot; r < kNumReduced; ++r) frame[r] = reduced[r];
    SCOPED_TRACE(trial);
    CheckTipJacobians<Finger::kThumb>(rng, rotation0, frame.data());
    CheckTipJacobians<Finger::kIndex>(rng, rotation0, frame.data());
    CheckTipJacobians<Finger::kMiddle>(rng, rotation0, frame.data());
    CheckTipJacobians<Finger::kRing>(rng, rotation0, frame.data());
    CheckTipJacobians<Finger::kLittle>(rng, rotation0, frame.data());
    const double palm[5] = {UniformReal(rng, -10, 10), UniformReal(rng, -10, 10), 60, 5, -3};
    for (bool wrist : {true, false}) {
      const calibration_internal::PalmSiteCost got(wrist, rotation0, Eigen::Vector3d(1, 2, 400), 0.7);
      ceres::AutoDiffCostFunction<WholeChainPalmSite, 3, calibration_internal::kFrameBlockSize,
                                  calibration_internal::kPalmBlockSize>
          want(new WholeChainPalmSite{wrist, rotation0, Eigen::Vector3d(1, 2, 400), 0.7});
      ExpectSameCost(got, want, frame.data(), palm, calibration_internal::kPalmBlockSize);
    }
  }
}

// The joint-limit penalty: zero within its limits, (q - limit) / e beyond them, and between, over
// the rounding either side of a limit, a corner whose slope is continuous (the analytic Jacobian
// against central differences at each side of it).
TEST(CalibrationCosts, JointLimitPenaltyIsZeroInsideLinearBeyondAndRoundedAtTheLimit) {
  const std::array<JointLimit, kNumReduced> limits = ReducedLimits(HandModel());
  constexpr double kScale = DegToRad(0.5), kRounding = DegToRad(0.02);
  const calibration_internal::JointLimitCost cost(limits, kScale, kRounding);
  constexpr int kRows = kNumReduced - kRThumbCmcRot;
  std::array<double, calibration_internal::kFrameBlockSize> x{};
  for (int r = kRThumbCmcRot; r < kNumReduced; ++r) x[r] = 0.5 * (limits[r].lower + limits[r].upper);
  // The residual and the Jacobian entry of parameter r, with x[r] = q.
  const auto eval = [&](int r, double q, double* slope) {
    std::array<double, calibration_internal::kFrameBlockSize> at = x;
    at[r] = q;
    std::array<double, kRows> residual{};
    std::vector<double> jacobian(kRows * calibration_internal::kFrameBlockSize);
    const double* params[1] = {at.data()};
    double* jacobians[1] = {jacobian.data()};
    EXPECT_TRUE(cost.Evaluate(params, residual.data(), slope != nullptr ? jacobians : nullptr));
    for (int i = 0; i < kRows; ++i) {
      if (i != r - kRThumbCmcRot) {
        EXPECT_EQ(residual[i], 0.0) << "row " << i << " at the middle of its range";
      }
    }
    if (slope != nullptr) *slope = jacobian[(r - kRThumbCmcRot) * calibration_internal::kFrameBlockSize + r];
    return residual[r - kRThumbCmcRot];
  };
  for (int r : {kRIndexPip, kRThumbMcpFlex, kRLittleMcpAbd}) {
    SCOPED_TRACE(r);
    const double lo = limits[r].lower, hi = limits[r].upper;
    EXPECT_EQ(eval(r, x[r], nullptr), 0.0);
    EXPECT_EQ(eval(r, hi - 1.01 * kRounding, nullptr), 0.0);
    EXPECT_EQ(eval(r, lo + 1.01 * kRounding, nullptr), 0.0);
    // At the limit: (sqrt 2 - 1) rounding / e, a fraction of the penalty of a 0.5 deg crossing.
    EXPECT_NEAR(eval(r, hi, nullptr), (std::sqrt(2.0) - 1.0) * kRounding / kScale, 1e-12);
    // Beyond: within rounding^2 / (2 d e) of the linear penalty.
    const double beyond = DegToRad(5.0);
    EXPECT_NEAR(eval(r, hi + beyond, nullptr), beyond / kScale, kRounding * kRounding / (beyond * kScale));
    EXPECT_NEAR(eval(r, lo - beyond, nullptr), -beyond / kScale, kRounding * kRounding / (beyond * kScale));
    for (double q : {hi - 0.5 * kRounding, hi, hi + 0.5 * kRounding, hi + 3 * kRounding, hi + beyond,
                     lo + 0.5 * kRounding, lo - 3 * kRounding}) {
      double slope = 0.0;
      eval(r, q, &slope);
      const double h = 1e-4 * kRounding;
      const double numeric = (eval(r, q + h, nullptr) - eval(r, q - h, nullptr)) / (2 * h);
      EXPECT_NEAR(slope, numeric, 1e-6 / kScale) << "q - hi = " << RadToDeg(q - hi) << " deg";
    }
    double slope = 1.0;
    eval(r, hi - kRounding + 1e-9 * kRounding, &slope);
    EXPECT_LT(slope, 1e-3 / kScale);  // the slope starts from zero at the corner's start
    eval(r, hi + beyond, &slope);
    EXPECT_NEAR(slope, 1.0 / kScale, 1e-4 / kScale);
  }
}

// Noise-free range-of-motion sequences of random sampled hands, right and left. Seven markers do not
// determine every dimension (docs/hands.md, "What a range of motion determines": a fingertip marker
// and three finger angles per frame leave the split between phalanges to the joint limits and the
// prior), so the bounds are on what the shape is for, set about 20 % above the worst of these four
// hands: the markers fitted to 0.05 mm, the calibrated hand's keypoints of new poses within 1.5 mm of
// the truth on average (the default hand's are about 5 mm off), the palm's marker sites within
// 1.5 mm, the dimensions within 1 mm on average.
class CalibrationRecovers : public ::testing::TestWithParam<int> {};

TEST_P(CalibrationRecovers, TheHandFromANoiseFreeRangeOfMotion) {
  Rng rng(static_cast<uint64_t>(100 + GetParam()));
  const HandShape truth = SampleHandShape(rng).shape;
  const Side side = GetParam() % 2 == 0 ? Side::kRight : Side::kLeft;
  const HandModel model(truth, HandScale(), side);
  const std::vector<MarkerSet> frames = MarkersOf(model, RangeOfMotion(model, 200, 7 + GetParam()));
  CalibrationOptions options;
  options.side = side;
  options.marker_noise_mm = 0.1;
  const CalibrationResult result = CalibrateHandShape(frames, options);
  // It stops at its tolerances, well before the iteration limit (docs/hands.md, "Solver").
  EXPECT_TRUE(result.converged) << result.solver_message;
  EXPECT_LT(result.iterations, 200);  // 57-76 on these hands
  EXPECT_EQ(result.frames_used, 200);
  EXPECT_LT(result.rms_marker_residual_mm, 0.05);
  const ShapeVector want = ShapeToVector(truth), got = ShapeToVector(result.shape);
  double sum = 0.0;
  for (const CalibratedDimension& d : result.dimensions) {
    sum += std::abs(got[d.index] - want[d.index]);
    if (d.name.rfind("site.", 0) == 0) {
      EXPECT_NEAR(got[d.index], want[d.index], 1.5) << d.name;
    }
  }
  EXPECT_LT(sum / result.dimensions.size(), 1.0);
  // New poses fitted with the calibrated hand.
  const HandFitter fitter(HandModel(result.shape, HandScale(), side));
  FitOptions fit_options;
  fit_options.method = FitMethod::kRefined;
  double keypoint_error = 0.0;
  constexpr int kPoses = 20;
  for (int k = 0; k < kPoses; ++k) {
    HandPose pose = SampleFingerPose(model, rng);
    pose[kWristTz] = 450;
    pose[kWristRx] = UniformReal(rng, -kPi, kPi);
    pose[kWristRy] = UniformReal(rng, -1.4, 1.4);
    const HandKinematics kin = ForwardKinematics(model, pose);
    const FitResult fit = fitter.Fit(MarkersOf(model, {pose})[0], fit_options);
    for (int j = 0; j < kNumKeypoints; ++j) keypoint_error += (fit.keypoints[j] - kin.keypoints[j]).norm();
  }
  EXPECT_LT(keypoint_error / (kPoses * kNumKeypoints), 1.5);
}

INSTANTIATE_TEST_SUITE_P(SampledHands, CalibrationRecovers, ::testing::Values(0, 1, 2, 3));

// Markers detected on the wrong blob in a few frames (the palm marker 30 mm off in 5 of 200, as
// rendered ranges of motion gave when the thumb crossed the palm): the robust weights keep the shape
// within 0.05 mm (mean over the dimensions) of the clean sequence's, where plain least squares bends
// it into an implausible hand (measured: 0.62 and 0.62 mm against the truth; plain least squares
// puts the thumb's metacarpal at 21.9 mm, outside the admissible range).
TEST(Calibration, AFewMisdetectedMarkersDoNotBendTheShape) {
  Rng rng(103);
  const HandShape truth = SampleHandShape(rng).shape;
  std::vector<MarkerSet> frames = NoisyRangeOfMotion(truth, 5, 0.3, rng);
  CalibrationOptions options;
  options.marker_noise_mm = 0.3;
  options.flat_frames = RangeOfMotionOptions().flat_frames;
  const auto mean_error = [&](const CalibrationResult& r) {
    const ShapeVector want = ShapeToVector(truth), got = ShapeToVector(r.shape);
    double sum = 0.0;
    for (const CalibratedDimension& d : r.dimensions) sum += std::abs(got[d.index] - want[d.index]);
    return sum / r.dimensions.size();
  };
  const double clean = mean_error(CalibrateHandShape(frames, options));
  for (int k : {40, 75, 110, 145, 180}) *frames[k].position_mm[kPalmMarker] += Eigen::Vector3d(18, -12, 21);
  const double robust = mean_error(CalibrateHandShape(frames, options));
  EXPECT_LT(robust, clean + 0.05);
  options.outlier_sd = 0.0;
  EXPECT_THAT([&] { CalibrateHandShape(frames, options); },
              ::testing::ThrowsMessage<std::invalid_argument>(HasSubstr("implausible hand")));
}

// Why a noise-free range of motion leaves the split between a finger's middle and distal phalanges
// to the prior (docs/hands.md, "What a range of motion determines"): moving 1 mm from the middle
// phalanx to the distal one moves the middle fingertip, with the PIP at its 90 deg limit, by a
// displacement that the MP and PIP angles absorb exactly: the PIP bends 0.84 deg less (inside its
// limit), the MP 0.12 deg less. Only with the MP at its lower limit 0 (the PIP-only key) is that
// a crossing, and a 0.12 deg crossing costs a quarter of a marker sd (the limits' scale is 0.5 deg
// per sd): the joint limits see the split with a lever of 0.12 deg per mm, which the prior outweighs.
TEST(Calibration, TheDistalPhalangesSplitIsAbsorbedByTheFingerAngles) {
  const HandShape shape = HandShape::Default();
  HandShape split = shape;
  constexpr double kSplitMm = 1.0;
  split.phalanx_mm[FingerIndex(Finger::kMiddle)][1] -= kSplitMm;
  split.phalanx_mm[FingerIndex(Finger::kMiddle)][2] += kSplitMm;
  for (double mp_deg : {0.0, 90.0}) {
    SCOPED_TRACE(mp_deg);
    ReducedPose reduced;
    reduced[kRMiddleMcpFlex] = DegToRad(mp_deg);
    reduced[kRMiddlePip] = DegToRad(90.0);
    const Eigen::Vector3d want = ShapeMarkerSites(shape, reduced)[kMiddleTip];
    // Gauss-Newton on the two angles for the split hand's tip to reach the true one.
    ReducedPose fitted = reduced;
    for (int iteration = 0; iteration < 10; ++iteration) {
      const Eigen::Vector3d tip = ShapeMarkerSites(split, fitted)[kMiddleTip];
      Eigen::Matrix<double, 3, 2> jacobian;
      for (int c = 0; c < 2; ++c) {
        ReducedPose step = fitted;
        step[c == 0 ? kRMiddleMcpFlex : kRMiddlePip] += 1e-7;
        jacobian.col(c) = (ShapeMarkerSites(split, step)[kMiddleTip] - tip) / 1e-7;
      }
      const Eigen::Vector2d delta = jacobian.colPivHouseholderQr().solve(want - tip);
      fitted[kRMiddleMcpFlex] += delta[0];
      fitted[kRMiddlePip] += delta[1];
    }
    EXPECT_LT((ShapeMarkerSites(split, fitted)[kMiddleTip] - want).norm(), 1e-6);
    const double mp_moved_deg = RadToDeg(fitted[kRMiddleMcpFlex] - reduced[kRMiddleMcpFlex]);
    const double pip_moved_deg = RadToDeg(fitted[kRMiddlePip] - reduced[kRMiddlePip]);
    EXPECT_LT(pip_moved_deg, -0.5);  // inside the PIP's upper limit
    EXPECT_LT(mp_moved_deg, 0.0);    // against the MP's lower limit, when it is at 0
    EXPECT_GT(mp_moved_deg, -0.2);   // by a tenth of a degree
  }
}

// A left hand's frames calibrate the same shape as the mirrored right hand's.
TEST(Calibration, LeftHandIsTheMirroredRightHand) {
  Rng rng(5);
  const HandShape truth = SampleHandShape(rng).shape;
  const HandModel right(truth), left(truth, HandScale(), Side::kLeft);
  const std::vector<HandPose> poses = RangeOfMotion(right, 60, 3);
  std::vector<MarkerSet> mirrored = MarkersOf(right, poses);
  for (MarkerSet& m : mirrored) {
    for (auto& p : m.position_mm) p = MirrorPoint(*p);
  }
  CalibrationOptions options;
  const CalibrationResult r = CalibrateHandShape(MarkersOf(right, poses), options);
  options.side = Side::kLeft;
  const CalibrationResult l = CalibrateHandShape(mirrored, options);
  EXPECT_THAT(ShapeToVector(l.shape), EigenNear(ShapeToVector(r.shape), 1e-6));
}

// The same frames give the same bits however the heap lies (Ceres orders a group's blocks by address).
TEST(Calibration, IsDeterministic) {
  Rng rng(6);
  const HandModel model(SampleHandShape(rng).shape);
  const std::vector<MarkerSet> frames = MarkersOf(model, RangeOfMotion(model, 40, 2));
  const CalibrationResult first = CalibrateHandShape(frames, {});
  std::vector<std::vector<double>> clutter(100, std::vector<double>(37));  // moves later allocations
  const CalibrationResult second = CalibrateHandShape(frames, {});
  EXPECT_THAT(ShapeToVector(second.shape), EigenNear(ShapeToVector(first.shape), 0.0));
}

MarkerSet Frame0(const std::vector<MarkerSet>& frames) { return frames.front(); }

TEST(Calibration, RefusesSequencesThatCannotCalibrate) {
  const HandModel model;
  const std::vector<MarkerSet> frames = MarkersOf(model, RangeOfMotion(model, 60, 1));
  // Too few frames.
  EXPECT_THAT([&] { CalibrateHandShape(std::vector<MarkerSet>(frames.begin(), frames.begin() + 10), {}); },
              ::testing::ThrowsMessage<std::invalid_argument>(HasSubstr("at least 20 frames")));
  // Too many missing markers: the palm marker gone in most frames.
  std::vector<MarkerSet> no_palm = frames;
  for (size_t k = 0; k < no_palm.size(); k += 1) {
    if (k % 4 != 0) no_palm[k].position_mm[kPalmMarker].reset();
  }
  EXPECT_THAT([&] { CalibrateHandShape(no_palm, {}); },
              ::testing::ThrowsMessage<std::invalid_argument>(HasSubstr("palm missing in 45")));
  // No finger motion: one pose repeated, turning only.
  std::vector<MarkerSet> still(40, Frame0(frames));
  for (size_t k = 0; k < still.size(); ++k) {
    const Eigen::AngleAxisd turn(0.02 * k, Eigen::Vector3d::UnitY());
    for (auto& p : still[k].position_mm) p = turn * *p;
  }
  EXPECT_THAT([&] { CalibrateHandShape(still, {}); },
              ::testing::ThrowsMessage<std::invalid_argument>(HasSubstr("needs finger motion")));
  CalibrationOptions bad;
  bad.marker_noise_mm = 0.0;
  EXPECT_THROW(CalibrateHandShape(frames, bad), std::invalid_argument);
  for (double outlier_sd : {-1.0, 101.0, std::nan("")}) {
    bad = {};
    bad.outlier_sd = outlier_sd;
    EXPECT_THAT([&] { CalibrateHandShape(frames, bad); },
                ::testing::ThrowsMessage<std::invalid_argument>(HasSubstr("outlier_sd")));
  }
}

// Noisy markers (2 mm Gaussian per axis): the posterior sds describe the errors of every dimension,
// each within 4 sd and at least 70 % within 2 sd (a Gaussian would put 95 % there; measured on six
// hands, seeds 201-206: 32-44 of 44 besides the yaw, the sds being a local approximation at the
// joint limits), and the palm marker's distance along the hand, which the markers see directly, is
// constrained (sd under half the prior's). The thumb's yaw, which the CMC rotation absorbs in every
// frame but at the limits, is still biased: 0.9-2.5 deg too large on all six of those hands,
// 0.9-2.8 sd (docs/hands.md). The calibration is told of the sequence's flat-hand hold: run to
// convergence without it, the straight fingers' reach is bounded only one-sidedly by the joint
// limits, and noise lengthens the proximal phalanges by about 5 mm (4-5 sd) on this hand.
TEST(Calibration, PosteriorSdsCoverTheErrorsAtTwoMillimetres) {
  Rng rng(201);
  const HandShape truth = SampleHandShape(rng).shape;
  const std::vector<MarkerSet> frames = NoisyRangeOfMotion(truth, 9, 2.0, rng);
  CalibrationOptions options;
  options.marker_noise_mm = 2.0;
  options.flat_frames = RangeOfMotionOptions().flat_frames;
  const CalibrationResult result = CalibrateHandShape(frames, options);
  const ShapeVector want = ShapeToVector(truth);
  int within_2sd = 0;
  for (const CalibratedDimension& d : result.dimensions) {
    const double z = std::abs(d.value - want[d.index]) / d.sd;
    EXPECT_LE(z, 4.0) << d.name << ": " << d.value << " against " << want[d.index] << ", sd " << d.sd;
    within_2sd += z <= 2.0;
    if (d.name == "site.palm.x_mm") {
      EXPECT_TRUE(d.constrained) << d.name << " sd " << d.sd << " prior sd " << d.prior_sd;
    }
  }
  EXPECT_GE(within_2sd, 0.7 * result.dimensions.size());
}

}  // namespace
}  // namespace handfit
