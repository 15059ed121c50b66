#include <gtest/gtest.h>

#include "reports/stereo_pipeline.h"

namespace handfit {
namespace {

constexpr double kOnRayTolMm = 1e-6;

double RayDistance(const MarkerRay& r, const Eigen::Vector3d& p) {
  const Eigen::Vector3d v = p - r.origin_mm;
  return (v - v.dot(r.direction) * r.direction).norm();
}

StereoCalibration Rig() {
  StereoCalibration c;
  c.camera1.fx_px = c.camera1.fy_px = 800;
  c.camera2 = c.camera1;
  c.camera1.distortion = {-0.1, 0.02, 0.001, -0.001, 0};
  c.R = Eigen::AngleAxisd(0.05, Eigen::Vector3d::UnitY()).toRotationMatrix();
  return c;
}

BlobCandidate BlobAt(const Eigen::Vector2d& px) {
  BlobCandidate b;
  b.centroid_px = px;
  b.confidence = 1;
  return b;
}

TEST(ObservationsFromStereo, OneViewMarkersBecomeRaysThroughTheMarker) {
  const StereoCalibration cal = Rig();
  const Eigen::Vector3d p_left_only(30, -20, 480), p_right_only(-40, 10, 520), p_both(0, 0, 500);
  StereoMarkers sm;
  sm.markers_in_cam1.position_mm[kWristMarker] = p_both;
  sm.diagnostics[kWristMarker].status = MarkerStatus::kOk;
  sm.diagnostics[kIndexTip].status = MarkerStatus::kMissingRight;
  sm.left.markers[kIndexTip].candidates.push_back(BlobAt(*ProjectToPixel(cal.camera1, p_left_only)));
  sm.diagnostics[kRingTip].status = MarkerStatus::kMissingLeft;
  sm.right.markers[kRingTip].candidates.push_back(
      BlobAt(*ProjectToPixel(cal.camera2, cal.Cam2FromCam1() * p_right_only)));
  sm.diagnostics[kLittleTip].status = MarkerStatus::kMissingBoth;
  const MarkerObservations o = ObservationsFromStereo(sm, cal);
  ASSERT_TRUE(o.rays[kIndexTip].has_value());
  ASSERT_TRUE(o.rays[kRingTip].has_value());
  EXPECT_FALSE(o.rays[kWristMarker].has_value());  // has a point
  EXPECT_FALSE(o.rays[kLittleTip].has_value());
  EXPECT_EQ(o.NumRays(), 2);
  EXPECT_LT(RayDistance(*o.rays[kIndexTip], p_left_only), kOnRayTolMm);
  EXPECT_LT(RayDistance(*o.rays[kRingTip], p_right_only), kOnRayTolMm);
  EXPECT_NEAR(o.rays[kRingTip]->direction.norm(), 1.0, 1e-12);

  MissingByCause causes;
  causes.Add(sm);
  EXPECT_EQ(causes.one_view, 2);
  EXPECT_EQ(causes.both_views, 4);  // palm, thumb, middle (default status) and little
  EXPECT_EQ(causes.not_paired, 0);

  // The attribution's perfect detector: the rays through the true centres, same origins.
  std::array<Eigen::Vector3d, kNumMarkers> truth{};
  truth[kIndexTip] = p_left_only + Eigen::Vector3d(1, 1, 0);
  const MarkerObservations t = TrueObservations(o, truth);
  EXPECT_LT(RayDistance(*t.rays[kIndexTip], truth[kIndexTip]), kOnRayTolMm);
  EXPECT_TRUE(t.points.position_mm[kWristMarker].has_value());
}

}  // namespace
}  // namespace handfit
