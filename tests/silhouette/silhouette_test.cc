#include "silhouette/silhouette_refine.h"

#include <array>
#include <chrono>
#include <cmath>
#include <cstdio>
#include <optional>
#include <stdexcept>

#include <gtest/gtest.h>

#include "core/units.h"
#include "core/rng.h"
#include "hand/hand_pose.h"
#include "hand/kinematics.h"
#include "hand/pose_io.h"
#include "scenes/render_scene.h"
#include "silhouette/hand_segmentation.h"
#include "vision/marker_detection.h"

namespace handfit {
namespace {

constexpr double kMinSegmentationIou = 0.97;  // segmented hand vs the renderer's mask (test only)
constexpr double kBackTolDeg = 1.0;           // perturbed finger brought back, per angle
constexpr double kHiddenGainDeg = 5.0;        // a hidden finger's mean angle error falls by at least this
// A finger whose tip marker is hidden, mean of its three angles' errors at the end: with the
// silhouette of the whole finger in view (the first hidden-finger test; 0.85 deg measured, 11.4
// before the posterior-mean start) and folded behind the other fingers (the second; its PIP has
// no outline: 7.6 measured).
constexpr double kHiddenTolDeg = 3.0;
constexpr double kHiddenBehindTolDeg = 10.0;
constexpr double kRayOnlyTolDeg = 1.5;  // a ray-only finger's mean angle error at the end
constexpr double kMinShownMarkerPx = 10.0;    // reduced px of a hidden marker the less-flexed pose shows (at least)

// The report's rig: the default rig tilted 20 deg towards the wrist (reports/e2e_common.h).
SceneSpec TestScene(const HandPose& pose, double image_noise = 0.0) {
  SceneSpec spec = MakeScene(pose, 7);
  spec.rig.placement.elevation_rad = DegToRad(-20);
  spec.image_noise_sigma = image_noise;
  return spec;
}

HandPose TestPose(const HandModel& model) {
  HandPose pose = LoadGesture(model, "open");
  pose[kWristRx] = DegToRad(10);
  pose[kWristRy] = DegToRad(-15);
  pose[kWristRz] = DegToRad(20);
  pose[kIndexMcpFlex] = DegToRad(20);
  pose[kIndexPip] = DegToRad(30);
  pose[kIndexDip] = DegToRad(20);
  return pose;
}

// Mean |error| (deg) of a finger's three free angles (abd, MCP flex, PIP) against the truth.
double FingerMeanErrorDeg(const HandPose& pose, const HandPose& truth, std::array<int, 3> dofs) {
  double e = 0;
  for (int d : dofs) e += std::abs(RadToDeg(pose[d] - truth[d])) / 3.0;
  return e;
}

// FingerMeanErrorDeg of the ring finger.
double RingErrorDeg(const HandPose& pose, const HandPose& truth) {
  return FingerMeanErrorDeg(pose, truth, {kRingMcpAbd, kRingMcpFlex, kRingPip});
}

// `truth` with the ring finger unspread and at the given MCP flexion and PIP (DIP coupled, 2/3).
HandPose RingMovedTo(const HandPose& truth, double mcp_flex_deg, double pip_deg) {
  HandPose start = truth;
  start[kRingMcpAbd] = 0.0;
  start[kRingMcpFlex] = DegToRad(mcp_flex_deg);
  start[kRingPip] = DegToRad(pip_deg);
  start[kRingDip] = start[kRingPip] * 2.0 / 3.0;
  return start;
}

struct Frame {
  StereoScene scene;
  HandPose truth_in_cam1;
  std::vector<SilhouetteView> views;
  MarkerObservations markers;  // true marker centres, camera 1
};

Renderer& TestRenderer() {
  static Renderer* r = new Renderer();
  return *r;
}

Frame RenderFrame(const HandModel& model, const HandPose& pose, double image_noise = 0.0) {
  Frame f;
  f.scene = RenderStereoScene(TestRenderer(), TestScene(pose, image_noise));
  f.truth_in_cam1 = f.scene.truth.pose;
  f.truth_in_cam1.SetWorldFromWrist(f.scene.truth.cam1_from_world * f.scene.truth.pose.WorldFromWrist());
  f.views.push_back({f.scene.calibration.camera1, Eigen::Isometry3d::Identity(), SegmentHand(f.scene.left.rgb), std::nullopt});
  f.views.push_back({f.scene.calibration.camera2, f.scene.calibration.Cam2FromCam1(), SegmentHand(f.scene.right.rgb), std::nullopt});
  for (int m = 0; m < kNumMarkers; ++m) f.markers.points.position_mm[m] = f.scene.truth.markers_in_cam1[m];
  (void)model;
  return f;
}

// The detector's outcome per view (which colours it found), as the pipeline gives it.
void SetDetections(Frame* f) {
  static const MarkerDetector detector(DefaultPalette());
  const ImageRgb8* images[2] = {&f->scene.left.rgb, &f->scene.right.rgb};
  for (int v = 0; v < 2; ++v) {
    const ViewDetections d = detector.Detect(*images[v]);
    std::array<bool, kNumMarkers> found{};
    for (int m = 0; m < kNumMarkers; ++m) found[m] = d.markers[m].Found();
    f->views[v].markers_detected = found;
  }
}

FitResult StartFrom(const HandModel& model, const HandPose& pose) {
  FitResult r;
  r.status = FitStatus::kOk;
  r.method = FitMethod::kRefined;
  r.hand_scale = model.scale().uniform;
  r.pose = pose;
  return r;
}

double Iou(const ImageGray8& seg, const ImageGray8& truth_mask) {
  int inter = 0, uni = 0;
  for (size_t i = 0; i < seg.data.size(); ++i) {
    const bool a = seg.data[i] != 0, b = truth_mask.data[i] != 0;
    inter += a && b;
    uni += a || b;
  }
  return uni ? static_cast<double>(inter) / uni : 0.0;
}

class SilhouetteTest : public ::testing::Test {
 protected:
  void SetUp() override {
    if (!OsMesaAvailable()) GTEST_SKIP() << "OSMesa not available";
  }
};

TEST_F(SilhouetteTest, SegmentationMatchesTheRenderedHand) {
  const HandModel model;
  for (double noise : {0.0, 5.0}) {
    const Frame f = RenderFrame(model, TestPose(model), noise);
    const double iou_l = Iou(f.views[0].hand_mask, f.scene.left.mask);
    const double iou_r = Iou(f.views[1].hand_mask, f.scene.right.mask);
    std::printf("image noise %.0f: IoU left %.4f right %.4f\n", noise, iou_l, iou_r);
    EXPECT_GT(iou_l, kMinSegmentationIou);
    EXPECT_GT(iou_r, kMinSegmentationIou);
  }
}

TEST_F(SilhouetteTest, CostIsLowestNearTheTruth) {
  const HandModel model;
  const Frame f = RenderFrame(model, TestPose(model));
  SilhouetteRefiner refiner(model, TestRenderer());
  const double at_truth = refiner.SilhouetteCost(f.truth_in_cam1, f.views);
  for (double d : {-8.0, -4.0, -2.0, -1.0, 1.0, 2.0, 4.0, 8.0}) {
    HandPose p = f.truth_in_cam1;
    p[kIndexPip] += DegToRad(d);
    p[kIndexDip] += DegToRad(d) * 2.0 / 3.0;
    const double c = refiner.SilhouetteCost(p, f.views);
    std::printf("index pip %+.0f deg: cost %.1f (truth %.1f)\n", d, c, at_truth);
    if (std::abs(d) >= 2.0) {
      EXPECT_GT(c, at_truth) << "index pip offset " << d << " deg";
    }
  }
}

TEST_F(SilhouetteTest, BringsAPerturbedFingerBack) {
  const HandModel model;
  const Frame f = RenderFrame(model, TestPose(model));
  SilhouetteRefiner refiner(model, TestRenderer());
  HandPose start = f.truth_in_cam1;
  // Along the weak direction: more MCP, less PIP (the tip moves little).
  start[kIndexMcpFlex] += DegToRad(6);
  start[kIndexPip] -= DegToRad(9);
  start[kIndexDip] = start[kIndexPip] * 2.0 / 3.0;
  const SilhouetteFit fit = refiner.Refine(StartFrom(model, start), f.markers, f.views);
  std::printf("%s; %.3f s\n", fit.fit.message.c_str(), fit.seconds);
  for (int d : {kIndexMcpAbd, kIndexMcpFlex, kIndexPip}) {
    std::printf("%s: start %.2f refined %.2f truth %.2f deg\n", DofNames()[d].c_str(), RadToDeg(start[d]),
                RadToDeg(fit.fit.pose[d]), RadToDeg(f.truth_in_cam1[d]));
    EXPECT_NEAR(RadToDeg(fit.fit.pose[d]), RadToDeg(f.truth_in_cam1[d]), kBackTolDeg) << DofNames()[d];
  }
  EXPECT_LT(fit.cost_end, fit.cost_start);
}

// The ring tip hidden (no marker): the finger starts far from the truth and the silhouette
// alone moves it towards the truth.
TEST_F(SilhouetteTest, MovesAHiddenFingerTowardsTheTruth) {
  const HandModel model;
  HandPose pose = TestPose(model);
  pose[kRingMcpFlex] = DegToRad(40);
  pose[kRingPip] = DegToRad(20);
  pose[kRingDip] = pose[kRingPip] * 2.0 / 3.0;
  Frame f = RenderFrame(model, pose);
  f.markers.points.position_mm[kRingTip].reset();
  const HandPose start = RingMovedTo(f.truth_in_cam1, 10, 50);
  SilhouetteRefiner refiner(model, TestRenderer());
  const SilhouetteFit fit = refiner.Refine(StartFrom(model, start), f.markers, f.views);
  const auto ring_error = [&](const HandPose& p) { return RingErrorDeg(p, f.truth_in_cam1); };
  std::printf("%s; ring mean error %.2f -> %.2f deg\n", fit.fit.message.c_str(), ring_error(start),
              ring_error(fit.fit.pose));
  EXPECT_LT(ring_error(fit.fit.pose), ring_error(start) - kHiddenGainDeg);
  EXPECT_LT(ring_error(fit.fit.pose), kHiddenTolDeg);
}

TEST_F(SilhouetteTest, BadInputIsAClearError) {
  const HandModel model;
  const Frame f = RenderFrame(model, TestPose(model));
  SilhouetteRefiner refiner(model, TestRenderer());
  const FitResult ok = StartFrom(model, f.truth_in_cam1);
  const auto expect_error = [&](const FitResult& start, const std::vector<SilhouetteView>& views,
                                const SilhouetteOptions& o, const std::string& needle) {
    try {
      refiner.Refine(start, f.markers, views, o);
      ADD_FAILURE() << "no error; expected one containing '" << needle << "'";
    } catch (const std::invalid_argument& e) {
      EXPECT_NE(std::string(e.what()).find(needle), std::string::npos) << e.what();
    }
  };
  FitResult failed = ok;
  failed.status = FitStatus::kFailed;
  expect_error(failed, f.views, {}, "start fit failed");
  FitResult scaled = ok;
  scaled.hand_scale = 1.1;
  expect_error(scaled, f.views, {}, "hand scale");
  expect_error(ok, {}, {}, "no views");
  std::vector<SilhouetteView> empty = f.views;
  empty[1].hand_mask = ImageGray8(f.views[1].camera.width_px, f.views[1].camera.height_px, 0);
  expect_error(ok, empty, {}, "no hand pixel");
  std::vector<SilhouetteView> small = f.views;
  small[0].hand_mask = ImageGray8(10, 10, 255);
  expect_error(ok, small, {}, "mask is 10x10");
  SilhouetteOptions bad;
  bad.scale = 0.3;
  expect_error(ok, f.views, bad, "scale 0.3");
  SilhouetteOptions bad_t;
  bad_t.hidden_prior_temperature = 0.0;
  expect_error(ok, f.views, bad_t, "hidden_prior_temperature 0");
  SilhouetteOptions bad_v;
  bad_v.visibility_weight = -1.0;
  expect_error(ok, f.views, bad_v, "visibility_weight -1");
  EXPECT_THROW(SegmentHand(ImageRgb8()), std::invalid_argument);
}

// A random finger pose (SampleFingerPose, seed 1008) with TestPose's wrist: its ring tip marker
// is hidden in both views (behind the other fingers; checked with the detector below).
HandPose HiddenRingPose(const HandModel& model) {
  Rng rng(1008);
  HandPose pose = SampleFingerPose(model, rng);
  const HandPose t = TestPose(model);
  for (int d : {kWristTx, kWristTy, kWristTz, kWristRx, kWristRy, kWristRz}) pose[d] = t[d];
  return pose;
}

TEST_F(SilhouetteTest, VisibilityIsZeroAtTheTruthAndPositiveForAShownHiddenMarker) {
  const HandModel model;
  Frame f = RenderFrame(model, HiddenRingPose(model));
  SetDetections(&f);
  for (const SilhouetteView& v : f.views) {
    ASSERT_FALSE((*v.markers_detected)[kRingTip]) << "the test pose should hide the ring tip";
    ASSERT_TRUE((*v.markers_detected)[kMiddleTip]);
  }
  SilhouetteRefiner refiner(model, TestRenderer());
  EXPECT_EQ(refiner.VisibilityCost(f.truth_in_cam1, f.views), 0.0);
  HandPose shown = f.truth_in_cam1;  // the ring less flexed: its tip marker shows above the others
  shown[kRingMcpFlex] = DegToRad(60);
  shown[kRingPip] = DegToRad(30);
  shown[kRingDip] = shown[kRingPip] * 2.0 / 3.0;
  const double c = refiner.VisibilityCost(shown, f.views);
  std::printf("visibility: truth 0, ring at MCP 60 / PIP 30 deg %.1f reduced px\n", c);
  EXPECT_GT(c, kMinShownMarkerPx);
  // Without the detector's outcome there is no visibility term.
  std::vector<SilhouetteView> unknown = f.views;
  for (SilhouetteView& v : unknown) v.markers_detected.reset();
  EXPECT_EQ(refiner.VisibilityCost(shown, unknown), 0.0);
}

// The ring tip hidden in both views behind the other fingers, started extended (56 deg off):
// the posterior mean (silhouette + visibility: the tip must stay hidden) + pattern search bring
// it near the truth.
TEST_F(SilhouetteTest, BringsAFingerHiddenInBothViewsNearTheTruth) {
  const HandModel model;
  Frame f = RenderFrame(model, HiddenRingPose(model));
  SetDetections(&f);
  f.markers.points.position_mm[kRingTip].reset();
  const HandPose start = RingMovedTo(f.truth_in_cam1, 0, 0);
  SilhouetteRefiner refiner(model, TestRenderer());
  const SilhouetteFit fit = refiner.Refine(StartFrom(model, start), f.markers, f.views);
  const auto ring_error = [&](const HandPose& p) { return RingErrorDeg(p, f.truth_in_cam1); };
  std::printf("%s; ring mean error %.2f -> %.2f deg; %.3f s\n", fit.fit.message.c_str(), ring_error(start),
              ring_error(fit.fit.pose), fit.seconds);
  for (int d : {kRingMcpAbd, kRingMcpFlex, kRingPip}) {
    std::printf("%s: start %.2f refined %.2f truth %.2f deg\n", DofNames()[d].c_str(), RadToDeg(start[d]),
                RadToDeg(fit.fit.pose[d]), RadToDeg(f.truth_in_cam1[d]));
  }
  EXPECT_LT(ring_error(fit.fit.pose), kHiddenBehindTolDeg);
  EXPECT_EQ(fit.visibility_end, 0.0);
}

// The index tip seen by camera 1 only (a ray: one free angle left) and started along it with
// the MCP 25 deg off: the posterior mean along the ray (ray_prior_samples) + pattern search bring
// the finger back near the truth.
TEST_F(SilhouetteTest, BringsARayOnlyFingerBackAlongItsRay) {
  const HandModel model;
  Frame f = RenderFrame(model, TestPose(model));
  SetDetections(&f);
  const Eigen::Vector3d tip = *f.markers.points.position_mm[kIndexTip];
  f.markers.points.position_mm[kIndexTip].reset();
  f.markers.rays[kIndexTip] = MarkerRay{Eigen::Vector3d::Zero(), tip.normalized()};
  HandPose start = f.truth_in_cam1;
  start[kIndexMcpFlex] += DegToRad(25);
  start[kIndexPip] -= DegToRad(25);
  start[kIndexDip] = start[kIndexPip] * 2.0 / 3.0;
  SilhouetteRefiner refiner(model, TestRenderer());
  SilhouetteOptions options;
  options.ray_prior_samples = 32;
  const SilhouetteFit fit = refiner.Refine(StartFrom(model, start), f.markers, f.views, options);
  const auto index_error = [&](const HandPose& p) {
    return FingerMeanErrorDeg(p, f.truth_in_cam1, {kIndexMcpAbd, kIndexMcpFlex, kIndexPip});
  };
  std::printf("%s; index mean error %.2f -> %.2f deg; %.3f s\n", fit.fit.message.c_str(), index_error(start),
              index_error(fit.fit.pose), fit.seconds);
  EXPECT_LT(index_error(fit.fit.pose), kRayOnlyTolDeg);
  SilhouetteOptions bad;
  bad.ray_prior_samples = -1;
  EXPECT_THROW(refiner.Refine(StartFrom(model, start), f.markers, f.views, bad), std::invalid_argument);
}

}  // namespace
}  // namespace handfit
