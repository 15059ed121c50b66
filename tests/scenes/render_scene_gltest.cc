// The scene pipeline end to end on the procedural hand: marker centroids, depth, determinism,
// triangulation through calib.yml with plain OpenCV, output files. Skipped without OSMesa.

#include <algorithm>
#include <cmath>
#include <cstdio>
#include <cstdlib>
#include <filesystem>
#include <fstream>
#include <iterator>
#include <ostream>
#include <string>
#include <vector>

#include <gmock/gmock.h>
#include <gtest/gtest.h>
#include <opencv2/calib3d.hpp>
#include <opencv2/core.hpp>

#include "core/json_io.h"
#include "core/rng.h"
#include "core/units.h"
#include "hand/hand_pose.h"
#include "hand/joints.h"
#include "hand/pose_io.h"
#include "hand/webxr_hand.h"
#include "renderer/renderer.h"
#include "scenes/render_scene.h"
#include "scenes/scene.h"
#include "tests/matchers.h"
#include "tests/test_util.h"
#include "vision/animation_io.h"
#include "vision/image_io.h"

namespace handfit {
namespace {

class SceneGl : public ::testing::Test {
 protected:
  void SetUp() override {
    unsetenv("DISPLAY");
    if (!OsMesaAvailable()) GTEST_SKIP() << "OSMesa context creation failed: GL tests skipped";
  }
};

struct Centroid {
  Eigen::Vector2d px = Eigen::Vector2d::Zero();
  int count = 0;
};

std::array<Centroid, kNumMarkers> MarkerCentroids(const ImageGray8& mask) {
  std::array<Centroid, kNumMarkers> c{};
  for (int y = 0; y < mask.height; ++y) {
    for (int x = 0; x < mask.width; ++x) {
      const int m = static_cast<int>(*mask.Pixel(x, y)) - kLabelFirstMarker;
      if (m >= 0 && m < kNumMarkers) {
        c[m].px += Eigen::Vector2d(x, y);
        ++c[m].count;
      }
    }
  }
  for (Centroid& k : c) {
    if (k.count > 0) k.px /= k.count;
  }
  return c;
}

// The vertices (and the triangles among them) and the exact spheres of a posed mesh whose label
// passes keep(label).
template <typename KeepLabel>
Mesh FilterByLabel(const Mesh& mesh, KeepLabel keep) {
  Mesh out;
  std::vector<int> remap(mesh.NumVertices(), -1);
  for (size_t i = 0; i < mesh.NumVertices(); ++i) {
    if (!keep(mesh.labels[i])) continue;
    remap[i] = static_cast<int>(out.positions.size());
    out.positions.push_back(mesh.positions[i]);
    out.normals.push_back(mesh.normals[i]);
    out.colors.push_back(mesh.colors[i]);
    out.labels.push_back(mesh.labels[i]);
  }
  for (const Eigen::Vector3i& t : mesh.triangles) {
    if (remap[t[0]] >= 0 && remap[t[1]] >= 0 && remap[t[2]] >= 0) out.triangles.emplace_back(remap[t[0]], remap[t[1]], remap[t[2]]);
  }
  for (const MeshSphere& sphere : mesh.spheres) {
    if (keep(sphere.label)) out.spheres.push_back(sphere);
  }
  return out;
}

// Only the marker spheres (labels >= kLabelFirstMarker).
Mesh MarkersOnly(const Mesh& mesh) {
  return FilterByLabel(mesh, [](uint8_t label) { return label >= kLabelFirstMarker; });
}

// The scenes' accuracy targets (docs/renderer.md "Accuracy").
constexpr double kCentroidTolPx = 0.25;
constexpr double kDepthTolMm = 0.5;
constexpr double kTriangulationTolMm = 0.5;
constexpr int kNumPropertyScenes = 50;
constexpr int kNumTriangulationScenes = 8;  // per rig
// 4x-supersampled silhouette centroid vs the model's projection: quantisation ~0.01 px, the
// icosphere's tessellation < 0.01 px, straight edges between distorted vertices (3 px apart) and
// the distorted silhouette's centroid vs the distorted ellipse centre (second order): < 0.01 px.
constexpr double kPerVertexDistortionTolPx = 0.05;

// A seeded random pose (fingers within limits, wrist turned by up to +-20 deg) seen by the
// default rig from a random viewpoint around the palm.
SceneSpec RandomScene(uint64_t seed) {
  Rng rng = RngForItem(seed, 0);
  const HandModel model;
  HandPose pose = SampleFingerPose(model, rng);
  pose[kWristRx] = DegToRad(UniformReal(rng, -20, 20));
  pose[kWristRy] = DegToRad(UniformReal(rng, -20, 20));
  pose[kWristRz] = DegToRad(UniformReal(rng, -20, 20));
  SceneSpec spec = MakeScene(pose, seed);
  spec.rig.placement.azimuth_rad = DegToRad(UniformReal(rng, -35, 35));
  spec.rig.placement.elevation_rad = DegToRad(UniformReal(rng, -25, 25));
  spec.rig.placement.distance_mm = UniformReal(rng, 420, 600);
  spec.msaa_samples = 0;  // masks and depth are single-sample anyway; keeps the test fast
  return spec;
}

// Depth along z of the ray through pixel centre `px` hitting the sphere (pinhole camera), or
// nullopt when the ray misses.
std::optional<double> RaySphereDepthMm(const CameraIntrinsics& camera, const Eigen::Vector2d& px,
                                       const Eigen::Vector3d& center, double radius) {
  const Eigen::Vector3d d((px.x() - camera.cx_px) / camera.fx_px, (px.y() - camera.cy_px) / camera.fy_px, 1.0);
  const double a = d.squaredNorm();
  const double b = -2.0 * d.dot(center);
  const double c = center.squaredNorm() - radius * radius;
  const double disc = b * b - 4 * a * c;
  if (disc < 0) return std::nullopt;
  return (-b - std::sqrt(disc)) / (2 * a);
}

// True when the sphere's image lies inside the image with a margin and no other marker's image
// comes near it (so that the markers-only render shows the whole sphere).
bool SphereImageIsolated(const CameraIntrinsics& camera, const std::array<Eigen::Vector3d, kNumMarkers>& in_cam,
                         double radius, int m) {
  const auto image_radius = [&](int k) { return camera.fx_px * radius / (in_cam[k].z() - radius) + 2.0; };
  const std::optional<Eigen::Vector2d> c = SphereImageCentroidPx(camera, in_cam[m], radius);
  if (!c) return false;
  const double r = image_radius(m);
  if (c->x() < r || c->y() < r || c->x() > camera.width_px - 1 - r || c->y() > camera.height_px - 1 - r) return false;
  for (int k = 0; k < kNumMarkers; ++k) {
    if (k == m) continue;
    const std::optional<Eigen::Vector2d> o = SphereImageCentroidPx(camera, in_cam[k], radius);
    if (o && (*o - *c).norm() < r + image_radius(k)) return false;
  }
  return true;
}

struct ViewCheck {
  int unoccluded_checked = 0;
  int isolated_checked = 0;
  int depth_checked = 0;
  double max_dev_px = 0.0;
  double sum_dev_px = 0.0;
};

// Checks one rendered view of `scene`: marker centroids against the sphere-image centre, and
// the depth at the projected centre against the ray-sphere intersection.
void CheckView(Renderer& renderer, const StereoScene& scene, bool left, ViewCheck& counts) {
  const CameraIntrinsics& camera = left ? scene.calibration.camera1 : scene.calibration.camera2;
  const Eigen::Isometry3d cam_from_world =
      left ? scene.truth.cam1_from_world : scene.calibration.Cam2FromCam1() * scene.truth.cam1_from_world;
  const RenderedView& view = left ? scene.left : scene.right;
  const ViewTruth& truth = left ? scene.truth.left : scene.truth.right;
  const double radius = scene.spec.marker_radius_mm;
  std::array<Eigen::Vector3d, kNumMarkers> in_cam;
  for (int m = 0; m < kNumMarkers; ++m) in_cam[m] = cam_from_world * scene.truth.markers_in_world[m];

  const RenderedView alone = renderer.Render(MarkersOnly(scene.mesh), camera, cam_from_world, scene.spec.lighting,
                                             scene.spec.background, RenderOutputs{false, false, true});
  const std::array<Centroid, kNumMarkers> full = MarkerCentroids(view.mask);
  const std::array<Centroid, kNumMarkers> only = MarkerCentroids(alone.mask);
  for (int m = 0; m < kNumMarkers; ++m) {
    if (!SphereImageIsolated(camera, in_cam, radius, m)) continue;
    const Eigen::Vector2d expected = *SphereImageCentroidPx(camera, in_cam[m], radius);
    // The renderer's geometry: the whole sphere, with the same pose and camera.
    ASSERT_GT(only[m].count, 20) << "marker " << m;
    EXPECT_THAT(only[m].px, EigenNear(expected, kCentroidTolPx)) << "marker " << m << " alone, seed " << scene.spec.seed;
    counts.max_dev_px = std::max(counts.max_dev_px, (only[m].px - expected).norm());
    counts.sum_dev_px += (only[m].px - expected).norm();
    ++counts.isolated_checked;
    // In the full render: markers the hand does not cover at all.
    if (full[m].count == only[m].count) {
      EXPECT_TRUE(truth.marker_visible[m]) << "marker " << m << ", seed " << scene.spec.seed;
      EXPECT_EQ(truth.marker_pixel_count[m], full[m].count);
      EXPECT_THAT(full[m].px, EigenNear(expected, kCentroidTolPx)) << "marker " << m << ", seed " << scene.spec.seed;
      ++counts.unoccluded_checked;
    }
  }
  for (int m = 0; m < kNumMarkers; ++m) {
    if (!truth.marker_visible[m]) continue;
    const Eigen::Vector2d px = truth.marker_px[m];
    const Eigen::Vector2d pixel(std::lround(px.x()), std::lround(px.y()));
    const std::optional<double> z = RaySphereDepthMm(camera, pixel, in_cam[m], radius);
    ASSERT_TRUE(z.has_value()) << "marker " << m;
    EXPECT_NEAR(*view.depth_mm.Pixel(static_cast<int>(pixel.x()), static_cast<int>(pixel.y())), *z, kDepthTolMm)
        << "marker " << m << ", seed " << scene.spec.seed;
    ++counts.depth_checked;
  }
}

TEST_F(SceneGl, MarkerCentroidsAndDepthOverSeededPosesAndViewpoints) {
  Renderer renderer;
  ViewCheck counts;
  for (int i = 0; i < kNumPropertyScenes; ++i) {
    const StereoScene scene = RenderStereoScene(renderer, RandomScene(1000 + i));
    CheckView(renderer, scene, true, counts);
    CheckView(renderer, scene, false, counts);
    if (HasFatalFailure()) return;
  }
  std::cout << "checked " << counts.isolated_checked << " isolated sphere images, " << counts.unoccluded_checked
            << " unoccluded markers in the full render, " << counts.depth_checked << " depths; centroid error mean "
            << counts.sum_dev_px / std::max(1, counts.isolated_checked) << " px, max " << counts.max_dev_px << " px\n";
  // The property must have been exercised broadly (two views x 50 scenes).
  EXPECT_GT(counts.isolated_checked, 300);
  // Fingertip spheres sit half inside the fingertip (the mesh ends at the tip keypoint), so
  // mostly the wrist and palm markers are entirely uncovered.
  EXPECT_GT(counts.unoccluded_checked, 60);
  EXPECT_GT(counts.depth_checked, 300);
}

TEST_F(SceneGl, DefaultSceneShowsAllSevenMarkersInBothViews) {
  Renderer renderer;
  const StereoScene scene = RenderStereoScene(renderer, DefaultScene());
  for (int m = 0; m < kNumMarkers; ++m) {
    EXPECT_TRUE(scene.truth.left.marker_visible[m]) << "marker " << m;
    EXPECT_TRUE(scene.truth.right.marker_visible[m]) << "marker " << m;
    EXPECT_GT(scene.truth.left.marker_pixel_count[m], 40) << "marker " << m;
  }
  EXPECT_EQ(scene.left.rgb.width, 640);
  EXPECT_EQ(scene.left.rgb.height, 480);
}

// Reads calib.yml with plain cv::FileStorage (the cv::stereoCalibrate names) and triangulates.
cv::Point3d TriangulateWithCalibFile(const std::string& calib_path, const Eigen::Vector2d& left_px,
                                     const Eigen::Vector2d& right_px) {
  cv::FileStorage fs(calib_path, cv::FileStorage::READ);
  cv::Mat k1, k2, r, t, d1, d2;
  fs["cameraMatrix1"] >> k1;
  fs["cameraMatrix2"] >> k2;
  fs["distCoeffs1"] >> d1;
  fs["distCoeffs2"] >> d2;
  fs["R"] >> r;
  fs["T"] >> t;
  EXPECT_FALSE(k1.empty() || k2.empty() || r.empty() || t.empty()) << calib_path;
  // Undistort to normalised coordinates, then triangulate with P1 = [I|0], P2 = [R|T].
  std::vector<cv::Point2d> l{{left_px.x(), left_px.y()}}, rr{{right_px.x(), right_px.y()}}, ln, rn;
  cv::undistortPoints(l, ln, k1, d1);
  cv::undistortPoints(rr, rn, k2, d2);
  cv::Mat p1 = cv::Mat::eye(3, 4, CV_64F);
  cv::Mat p2(3, 4, CV_64F);
  r.convertTo(p2(cv::Rect(0, 0, 3, 3)), CV_64F);
  t.reshape(1, 3).convertTo(p2(cv::Rect(3, 0, 1, 3)), CV_64F);
  cv::Mat x4;
  cv::triangulatePoints(p1, p2, ln, rn, x4);
  x4.convertTo(x4, CV_64F);
  const double w = x4.at<double>(3, 0);
  return {x4.at<double>(0, 0) / w, x4.at<double>(1, 0) / w, x4.at<double>(2, 0) / w};
}

// Marker centroids from a mask rendered at `scale` times the resolution, in the original
// camera's pixels. Fine pixel (i, j) has its centre at original pixel ((i - (s-1)/2) / s, ...),
// i.e. fx_s = s fx, cx_s = s cx + (s - 1) / 2 (pixel centres at integers in both grids).
std::array<Centroid, kNumMarkers> SupersampledCentroids(Renderer& renderer, const Mesh& mesh, const CameraIntrinsics& camera,
                                                        const Eigen::Isometry3d& cam_from_world, int scale) {
  CameraIntrinsics fine = camera;
  fine.width_px *= scale;
  fine.height_px *= scale;
  fine.fx_px *= scale;
  fine.fy_px *= scale;
  fine.cx_px = scale * camera.cx_px + 0.5 * (scale - 1);
  fine.cy_px = scale * camera.cy_px + 0.5 * (scale - 1);
  std::array<Centroid, kNumMarkers> c =
      MarkerCentroids(renderer.Render(mesh, fine, cam_from_world, Lighting(), Background(), RenderOutputs{false, false, true}).mask);
  for (Centroid& k : c) k.px = (k.px - Eigen::Vector2d::Constant(0.5 * (scale - 1))) / scale;
  return c;
}

// Only the triangles of one label (one marker's sphere).
Mesh LabelOnly(const Mesh& mesh, uint8_t label) {
  return FilterByLabel(mesh, [label](uint8_t l) { return l == label; });
}

// How much of a marker's sphere image a rendered view shows, decided from the label buffers:
// the sphere rendered alone gives its whole silhouette; the marker is kWhole when every pixel of
// that silhouette carries the marker's label in the scene's mask (nothing in front of any part
// of it: no hand, no other marker) and the silhouette stays off the image border (not clipped).
enum class Coverage { kWhole, kPartial, kHidden };

Coverage MarkerCoverage(const ImageGray8& scene_mask, const ImageGray8& alone_mask, uint8_t label) {
  int silhouette = 0;
  int shown = 0;
  bool on_border = false;
  for (int y = 0; y < alone_mask.height; ++y) {
    for (int x = 0; x < alone_mask.width; ++x) {
      if (*alone_mask.Pixel(x, y) != label) continue;
      ++silhouette;
      shown += *scene_mask.Pixel(x, y) == label ? 1 : 0;
      on_border = on_border || x == 0 || y == 0 || x == alone_mask.width - 1 || y == alone_mask.height - 1;
    }
  }
  if (shown == 0) return Coverage::kHidden;
  return shown == silhouette && !on_border ? Coverage::kWhole : Coverage::kPartial;
}

struct ErrorStats {
  int n = 0;
  double sum_sq = 0.0;
  double max = 0.0;
  void Add(double e) {
    ++n;
    sum_sq += e * e;
    max = std::max(max, e);
  }
  double Rms() const { return n > 0 ? std::sqrt(sum_sq / n) : 0.0; }
};

std::ostream& operator<<(std::ostream& os, const ErrorStats& s) {
  return os << s.n << " markers, rms " << s.Rms() << " mm, max " << s.max << " mm";
}

Eigen::Vector3d ToEigen(const cv::Point3d& p) { return Eigen::Vector3d(p.x, p.y, p.z); }

// One marker of one triangulation scene: how much of its sphere image each view shows, and the
// triangulation error (mm, calib.yml + plain OpenCV) from four kinds of image points.
struct TriangulatedMarker {
  std::string where;
  Coverage left = Coverage::kHidden;
  Coverage right = Coverage::kHidden;
  double native_mm = 0.0;          // the scene's own native-resolution mask centroids
  double exact_ellipse_mm = 0.0;   // the exact sphere-image centres (SphereImageCentroidPx)
  double centre_projection_mm = 0.0;  // the projections of the sphere centres
  double supersampled_mm = 0.0;    // mask centroids of a 4x-resolution markers-only render
  bool Whole() const { return left == Coverage::kWhole && right == Coverage::kWhole; }
  bool Hidden() const { return left == Coverage::kHidden || right == Coverage::kHidden; }
};

// Seeded poses seen by the default and the distorted rig at their 500 mm working distance.
std::vector<TriangulatedMarker> TriangulateTestMarkers() {
  Renderer renderer;
  const std::filesystem::path dir = testing::CreateTestDir();
  std::vector<TriangulatedMarker> out;
  for (const std::string& rig : {std::string("default"), std::string("distorted")}) {
    for (int i = 0; i < kNumTriangulationScenes; ++i) {
      SceneSpec spec = RandomScene(2000 + i);
      const CameraPlacement placement = spec.rig.placement;
      spec.rig = LoadRig(rig);
      spec.rig.placement = placement;
      spec.rig.placement.distance_mm = 500.0;
      const StereoScene scene = RenderStereoScene(renderer, spec);
      const std::string folder = (dir / (rig + std::to_string(i))).string();
      WriteSceneOutputs(folder, scene);
      const std::string calib = folder + "/calib.yml";
      const CameraIntrinsics& cam1 = scene.calibration.camera1;
      const CameraIntrinsics& cam2 = scene.calibration.camera2;
      const Eigen::Isometry3d cam2_from_world = scene.calibration.Cam2FromCam1() * scene.truth.cam1_from_world;
      const auto full_l = MarkerCentroids(scene.left.mask);
      const auto full_r = MarkerCentroids(scene.right.mask);
      const auto fine_l = SupersampledCentroids(renderer, MarkersOnly(scene.mesh), cam1, scene.truth.cam1_from_world, 4);
      const auto fine_r = SupersampledCentroids(renderer, MarkersOnly(scene.mesh), cam2, cam2_from_world, 4);
      const RenderOutputs mask_only{false, false, true};
      for (int m = 0; m < kNumMarkers; ++m) {
        const uint8_t label = static_cast<uint8_t>(kLabelFirstMarker + m);
        const Mesh sphere = LabelOnly(scene.mesh, label);
        TriangulatedMarker t;
        t.where = rig + " scene " + std::to_string(i) + " marker " + std::to_string(m);
        t.left = MarkerCoverage(
            scene.left.mask,
            renderer.Render(sphere, cam1, scene.truth.cam1_from_world, spec.lighting, spec.background, mask_only).mask, label);
        t.right = MarkerCoverage(
            scene.right.mask, renderer.Render(sphere, cam2, cam2_from_world, spec.lighting, spec.background, mask_only).mask,
            label);
        if (t.Hidden()) {
          out.push_back(t);
          continue;
        }
        const Eigen::Vector3d& truth = scene.truth.markers_in_cam1[m];
        const Eigen::Vector3d in_cam2 = cam2_from_world * scene.truth.markers_in_world[m];
        const double r = spec.marker_radius_mm;
        const auto error = [&](const Eigen::Vector2d& l, const Eigen::Vector2d& rr) {
          return (ToEigen(TriangulateWithCalibFile(calib, l, rr)) - truth).norm();
        };
        t.native_mm = error(full_l[m].px, full_r[m].px);
        t.exact_ellipse_mm = error(*SphereImageCentroidPx(cam1, truth, r), *SphereImageCentroidPx(cam2, in_cam2, r));
        t.centre_projection_mm = error(*ProjectToPixel(cam1, truth), *ProjectToPixel(cam2, in_cam2));
        t.supersampled_mm = error(fine_l[m].px, fine_r[m].px);
        out.push_back(t);
      }
    }
  }
  return out;
}

// Render -> detect for markers whose whole sphere image is unoccluded in both views
// (MarkerCoverage, decided from the rendered label buffers; partly hidden markers are reported apart: their mask
// centroid is not the centre's image). What is asserted per marker: the geometric chain
// (renderer K and distortion <-> calib.yml <-> OpenCV) from the exact sphere-image centres, and
// the mask centroids of a 4x-resolution render. The scene's native-resolution mask centroids are
// measured and printed here and asserted in the next test.
TEST_F(SceneGl, TriangulatedMaskCentroidsMatchTrueMarkers) {
  const std::vector<TriangulatedMarker> markers = TriangulateTestMarkers();
  ErrorStats whole, partial, exact_ellipse, centre_projection, supersampled;
  int hidden = 0;
  int native_over = 0;
  std::string worst;
  for (const TriangulatedMarker& t : markers) {
    if (t.Hidden()) {
      ++hidden;
      continue;
    }
    if (!t.Whole()) {
      partial.Add(t.native_mm);
      continue;
    }
    EXPECT_LE(t.exact_ellipse_mm, kTriangulationTolMm) << t.where << " (exact sphere-image centres)";
    EXPECT_LE(t.supersampled_mm, kTriangulationTolMm) << t.where << " (4x-resolution mask centroids)";
    if (t.native_mm > whole.max) worst = t.where;
    native_over += t.native_mm > kTriangulationTolMm ? 1 : 0;
    whole.Add(t.native_mm);
    exact_ellipse.Add(t.exact_ellipse_mm);
    centre_projection.Add(t.centre_projection_mm);
    supersampled.Add(t.supersampled_mm);
  }
  std::cout << "native mask centroids, whole in both views: " << whole << " (worst: " << worst << "); "
            << native_over << " above " << kTriangulationTolMm << " mm\n"
            << "native mask centroids, partly hidden in a view (not asserted): " << partial << "\n"
            << "hidden in a view: " << hidden << " markers\n"
            << "same whole markers from the exact sphere-image centres: " << exact_ellipse << "\n"
            << "same whole markers from the projected sphere centres: " << centre_projection << "\n"
            << "same whole markers from 4x-resolution mask centroids: " << supersampled << "\n";
  // Exercised broadly: 68 of 112 markers are whole in both views with the fingertip markers 5 mm
  // beyond the tip (2643c06); fewer than 50 would mean the tips are buried again.
  EXPECT_GT(whole.n, 50);
  // Float rendering and the ellipse-centre vs centre-projection offset only: far below the bound.
  EXPECT_LT(exact_ellipse.max, 0.05);
}

// The strict triangulation check: every wholly visible marker triangulated from the
// scene's native-resolution mask centroids within 0.5 mm. Measured at f = 800 px: 68 whole markers,
// rms 0.155 mm, max 0.376 mm (seeds 2000-2007, both rigs). At f = 600 px it missed (max 0.74 mm):
// the binary mask's pixel quantisation of a ~110-pixel disc, one pixel of disparity being 3.5 mm of
// depth at 500 mm.
TEST_F(SceneGl, NativeMaskCentroidsOfWholeMarkersTriangulateWithinHalfMm) {
  for (const TriangulatedMarker& t : TriangulateTestMarkers()) {
    if (t.Whole()) {
      EXPECT_LE(t.native_mm, kTriangulationTolMm) << t.where;
    }
  }
}

// Lens distortion is applied per vertex (renderer.h); its result must
// match the file's model. Marker spheres of the distorted rig rendered alone at 4x resolution:
// their silhouette centroid vs cv::projectPoints (calib.yml's cameraMatrix1 and distCoeffs1) of
// the sphere-image centre, at positions across the whole image (the distortion grows to ~30 px
// at the corners).
TEST_F(SceneGl, PerVertexDistortionMatchesOpenCvProjectPoints) {
  Renderer renderer;
  SceneSpec spec = DefaultScene();
  spec.rig = LoadRig("distorted");
  const StereoScene scene = RenderStereoScene(renderer, spec);
  const std::filesystem::path dir = testing::CreateTestDir();
  WriteSceneOutputs(dir.string(), scene);
  cv::FileStorage fs((dir / "calib.yml").string(), cv::FileStorage::READ);
  cv::Mat k1, d1;
  fs["cameraMatrix1"] >> k1;
  fs["distCoeffs1"] >> d1;
  ASSERT_FALSE(k1.empty() || d1.empty());
  ASSERT_GT(cv::norm(d1), 0.01) << "the distorted rig must have distortion";
  const CameraIntrinsics& cam = scene.calibration.camera1;
  const Mesh sphere = LabelOnly(scene.mesh, static_cast<uint8_t>(kLabelFirstMarker));  // marker a's sphere
  const Eigen::Vector3d centre_world = scene.truth.markers_in_world[0];
  const double r = spec.marker_radius_mm;
  const double z = 500.0;
  double max_dev = 0.0;
  double max_shift = 0.0;
  int checked = 0;
  for (double fu : {0.06, 0.3, 0.5, 0.7, 0.94}) {
    for (double fv : {0.07, 0.5, 0.93}) {
      // Put the sphere where its (undistorted) ray through (fu W, fv H) meets z = 500 mm.
      const Eigen::Vector2d xy = UndistortNormalized(
          cam, Eigen::Vector2d((fu * cam.width_px - cam.cx_px) / cam.fx_px, (fv * cam.height_px - cam.cy_px) / cam.fy_px));
      const Eigen::Vector3d c_cam(xy.x() * z, xy.y() * z, z);
      Eigen::Isometry3d cam_from_world = scene.truth.cam1_from_world;
      cam_from_world.translation() += c_cam - cam_from_world * centre_world;  // moves the sphere to c_cam
      const Centroid fine = SupersampledCentroids(renderer, sphere, cam, cam_from_world, 4)[0];
      ASSERT_GT(fine.count, 100) << fu << ", " << fv;
      const double s = z / (z * z - r * r);  // sphere-image centre, normalised (renderer.h)
      std::vector<cv::Point3d> object{{c_cam.x() * s, c_cam.y() * s, 1.0}};
      std::vector<cv::Point2d> image;
      cv::projectPoints(object, cv::Vec3d(0, 0, 0), cv::Vec3d(0, 0, 0), k1, d1, image);
      const double dev = (fine.px - Eigen::Vector2d(image[0].x, image[0].y)).norm();
      EXPECT_LT(dev, kPerVertexDistortionTolPx) << "sphere at " << fu << " W, " << fv << " H";
      max_dev = std::max(max_dev, dev);
      CameraIntrinsics pinhole = cam;
      pinhole.distortion = {0, 0, 0, 0, 0};
      max_shift = std::max(max_shift, (*ProjectToPixel(pinhole, c_cam) - *ProjectToPixel(cam, c_cam)).norm());
      ++checked;
    }
  }
  std::cout << "per-vertex distortion vs cv::projectPoints: " << checked << " sphere positions, max deviation " << max_dev
            << " px (distortion displaces them by up to " << max_shift << " px)\n";
  EXPECT_GT(max_shift, 5.0);
}

// Lighting per vertex (the default) against per pixel (RendererOptions::lighting_per_pixel) on
// the default scene and a fist: the same projection code, so mask
// and depth are identical; the RGB of pixels away from label edges (3x3 neighbourhood of one
// label: shading, not coverage) is close on average and rarely far off (a marker's highlight is
// narrower than its triangles, and the skin's silhouette rim is not turned towards the viewer).
// Measured (docs/renderer.md): mean 0.41-0.54 levels per channel, 0.14-0.47 % of the
// pixels more than 8 levels off.
constexpr double kVertexLightingMeanTolLevels = 1.0;
constexpr double kVertexLightingFarFractionTol = 0.015;  // more than 8 levels off

TEST_F(SceneGl, VertexLightingMatchesPixelLightingAwayFromEdges) {
  Renderer per_vertex;
  RendererOptions options;
  options.lighting_per_pixel = true;
  Renderer per_pixel(options);
  SceneSpec fist = DefaultScene();
  fist.name = "fist";
  const HandPose fingers = LoadGesture(SceneHandModel(fist), "fist");
  for (int dof = kWristRz + 1; dof < kNumDofs; ++dof) fist.pose[dof] = fingers[dof];
  for (const SceneSpec& spec : {DefaultScene(), fist}) {
    const StereoScene a = RenderStereoScene(per_vertex, spec);
    const StereoScene b = RenderStereoScene(per_pixel, spec);
    for (const auto& [va, vb] : {std::pair{&a.left, &b.left}, std::pair{&a.right, &b.right}}) {
      EXPECT_EQ(va->mask.data, vb->mask.data);
      EXPECT_EQ(va->depth_mm.data, vb->depth_mm.data);
      const int w = va->mask.width;
      const int h = va->mask.height;
      double sum = 0;
      size_t channels = 0, far = 0, pixels = 0;
      for (int y = 1; y + 1 < h; ++y) {
        for (int x = 1; x + 1 < w; ++x) {
          const uint8_t label = *va->mask.Pixel(x, y);
          bool interior = label != 0;
          for (int dy = -1; dy <= 1 && interior; ++dy) {
            for (int dx = -1; dx <= 1; ++dx) interior = interior && *va->mask.Pixel(x + dx, y + dy) == label;
          }
          if (!interior) continue;
          int worst = 0;
          for (int k = 0; k < 3; ++k) {
            const int d = std::abs(int(va->rgb.Pixel(x, y)[k]) - int(vb->rgb.Pixel(x, y)[k]));
            sum += d;
            worst = std::max(worst, d);
          }
          channels += 3;
          ++pixels;
          far += worst > 8;
        }
      }
      ASSERT_GT(pixels, 10000u);
      const double mean = sum / static_cast<double>(channels);
      const double far_fraction = static_cast<double>(far) / static_cast<double>(pixels);
      std::printf("%s: %zu interior pixels, mean |diff| %.3f levels, %.4f more than 8 levels off\n",
                  spec.name.c_str(), pixels, mean, far_fraction);
      EXPECT_LE(mean, kVertexLightingMeanTolLevels);
      EXPECT_LE(far_fraction, kVertexLightingFarFractionTol);
      EXPECT_NE(va->rgb.data, vb->rgb.data);  // the option does switch the lighting
    }
  }
}

TEST_F(SceneGl, SameSceneTwiceGivesIdenticalFiles) {
  const std::filesystem::path dir = testing::CreateTestDir();
  SceneSpec spec = DefaultScene();
  spec.image_noise_sigma = 2.0;  // the seeded noise must repeat too
  {
    Renderer renderer;
    WriteSceneOutputs((dir / "a").string(), RenderStereoScene(renderer, spec));
  }
  {
    Renderer left;
    Renderer right;
    WriteSceneOutputs((dir / "b").string(), RenderStereoScene(left, right, spec));
  }
  const auto slurp = [](const std::filesystem::path& p) {
    std::ifstream in(p, std::ios::binary);
    return std::string(std::istreambuf_iterator<char>(in), std::istreambuf_iterator<char>());
  };
  for (const char* name : {"left.png", "right.png", "left_depth.tiff", "right_depth.tiff", "left_mask.png",
                           "right_mask.png", "truth.json", "calib.yml", "scene.json"}) {
    const std::string a = slurp(dir / "a" / name);
    EXPECT_FALSE(a.empty()) << name;
    EXPECT_EQ(a, slurp(dir / "b" / name)) << name;
  }
}

TEST_F(SceneGl, OutputsReadBack) {
  const std::filesystem::path dir = testing::CreateTestDir();
  Renderer renderer;
  const StereoScene scene = RenderStereoScene(renderer, DefaultScene());
  WriteSceneOutputs(dir.string(), scene);
  EXPECT_EQ(ReadDepthTiff((dir / "left_depth.tiff").string()).data, scene.left.depth_mm.data);
  EXPECT_EQ(ReadPngGray((dir / "right_mask.png").string()).data, scene.right.mask.data);
  EXPECT_EQ(ReadImageRgb((dir / "left.png").string()).data, scene.left.rgb.data);
  const Json truth = ReadJsonFile((dir / "truth.json").string());
  EXPECT_EQ(truth["format"], "handfit.truth/1");
  EXPECT_EQ(truth["markers"].size(), 7u);
  EXPECT_EQ(truth["keypoints"].size(), 21u);
  EXPECT_EQ(truth, TruthFileJson(scene));
  EXPECT_EQ(truth["seed"], scene.spec.seed);
  // The resolved scene reads back to the same render.
  const SceneSpec again = LoadSceneFile((dir / "scene.json").string());
  EXPECT_EQ(RenderStereoScene(renderer, again).left.rgb.data, scene.left.rgb.data);
}

TEST_F(SceneGl, WebXrMeshRendersWithOurMarkers) {
  if (!std::filesystem::exists(DefaultWebXrHandPath())) {
    GTEST_SKIP() << "WebXR hand asset " << DefaultWebXrHandPath() << " absent (run assets/fetch-webxr-hand.sh)";
  }
  SceneSpec spec = DefaultScene();
  spec.mesh = MeshKind::kWebXrRight;
  Renderer renderer;
  const StereoScene scene = RenderStereoScene(renderer, spec);
  int hand_pixels = 0;
  for (uint8_t label : scene.left.mask.data) hand_pixels += label == kLabelHand ? 1 : 0;
  EXPECT_GT(hand_pixels, 5000);
  // Our seven spheres are part of the mesh and in view (markers-only render) ...
  const auto alone = MarkerCentroids(renderer.Render(MarkersOnly(scene.mesh), scene.calibration.camera1,
                                                     scene.truth.cam1_from_world, spec.lighting, spec.background).mask);
  for (int m = 0; m < kNumMarkers; ++m) EXPECT_GT(alone[m].count, 40) << "marker " << m;
  // ... but how many the asset's surface leaves visible depends on the asset's shape (its
  // fingertip and palm surfaces lie outside our marker sites): reported, not asserted.
  int visible = 0;
  for (int m = 0; m < kNumMarkers; ++m) visible += scene.truth.left.marker_visible[m] ? 1 : 0;
  std::cout << "webxr-right default scene: " << visible << "/7 markers visible in the left view\n";
  const std::filesystem::path dir = testing::CreateTestDir();
  WriteSceneOutputs(dir.string(), scene);
  EXPECT_TRUE(std::filesystem::exists(dir / "left.png"));
}

TEST_F(SceneGl, CliRendersSceneAndExtraView) {
  const std::filesystem::path dir = testing::CreateTestDir();
  const testing::CliResult ok = testing::RunCli("render --scene " + std::string(HANDFIT_SCENES_DIR) +
                                                "/default.json --out " + (dir / "out").string() + " --view three-quarter");
  EXPECT_EQ(ok.exit_code, 0) << ok.output;
  for (const char* name : {"left.png", "right.png", "left_depth.tiff", "right_depth.tiff", "left_mask.png",
                           "right_mask.png", "truth.json", "calib.yml", "three-quarter.png"}) {
    EXPECT_TRUE(std::filesystem::exists(dir / "out" / name)) << name;
  }
  const testing::CliResult bad = testing::RunCli("render --scene " + (dir / "missing.json").string() + " --out " +
                                                 (dir / "out2").string());
  EXPECT_NE(bad.exit_code, 0);
  EXPECT_THAT(bad.output, ::testing::HasSubstr("missing.json"));
  const testing::CliResult bad_view = testing::RunCli("render --out " + (dir / "out3").string() + " --view sideways");
  EXPECT_NE(bad_view.exit_code, 0);
  EXPECT_THAT(bad_view.output, ::testing::HasSubstr("three-quarter"));
}

// `handfit track` on a rendered pair whose ring marker the right view does not show (painted over
// in grey): refined fits the left view's ray and finds the ring finger; --ignore-rays, the paper's
// input, leaves it at the initial pose.
TEST_F(SceneGl, CliTrackFitsAMarkerSeenInOneView) {
  const std::filesystem::path dir = testing::CreateTestDir();
  const std::string out = (dir / "pair").string();
  ASSERT_EQ(testing::RunCli("render --scene " + std::string(HANDFIT_SCENES_DIR) + "/default.json --out " + out)
                .exit_code,
            0);
  const Json truth = ReadJsonFile(out + "/truth.json");
  const Json& ring = truth["markers"][kRingTip];
  ASSERT_EQ(ring["name"], "ring");
  ImageRgb8 right = ReadImageRgb(out + "/right.png");
  const double cx = ring["right"]["px"][0], cy = ring["right"]["px"][1];
  const double radius_px = std::sqrt(ring["right"]["pixels"].get<double>() / M_PI) + 4.0;
  for (int y = 0; y < right.height; ++y) {
    for (int x = 0; x < right.width; ++x) {
      if (std::hypot(x + 0.5 - cx, y + 0.5 - cy) <= radius_px) std::fill_n(right.Pixel(x, y), 3, uint8_t{128});
    }
  }
  WriteImageRgb(out + "/right_hidden.png", right);
  const std::string track = "track --method refined --left " + out + "/left.png --right " + out +
                            "/right_hidden.png --calib " + out + "/calib.yml --out ";
  const auto ring_error_deg = [&](const Json& fit) {
    double worst = 0;
    for (const char* dof : {"ring_mcp_flex", "ring_mcp_abd", "ring_pip"}) {
      worst = std::max(worst, std::fabs(fit["angles_deg"][dof].get<double>() - truth["dofs"][dof].get<double>()));
    }
    return worst;
  };
  auto r = testing::RunCli(track + (dir / "rays.json").string());
  ASSERT_EQ(r.exit_code, 0) << r.output;
  const Json with_ray = ReadJsonFile((dir / "rays.json").string());
  EXPECT_EQ(with_ray["detection"]["diagnostics"]["ring"]["status"], "missing_right");
  ASSERT_TRUE(with_ray["detection"]["rays"].contains("ring")) << with_ray["detection"]["rays"].dump();
  EXPECT_EQ(with_ray["fitted_to_ray"], Json::array({"ring"}));
  r = testing::RunCli(track + (dir / "points.json").string() + " --ignore-rays");
  ASSERT_EQ(r.exit_code, 0) << r.output;
  const Json points_only = ReadJsonFile((dir / "points.json").string());
  EXPECT_FALSE(points_only.contains("fitted_to_ray"));
  std::printf("ring finger max angle error: %.2f deg with its ray, %.2f deg without\n", ring_error_deg(with_ray),
              ring_error_deg(points_only));
  EXPECT_LT(ring_error_deg(with_ray), 5.0);
  EXPECT_GT(ring_error_deg(points_only), 20.0);
}

// The README's default scene, rendered and tracked with the defaults (refined, the hand's size
// fitted to the markers), comes back `ok`, with the fit near the truth; the picture is written.
TEST_F(SceneGl, CliTrackOfTheDefaultSceneWithTheDefaultsIsOk) {
  const std::filesystem::path dir = testing::CreateTestDir();
  const std::string out = (dir / "pair").string();
  ASSERT_EQ(testing::RunCli("render --out " + out).exit_code, 0);
  const auto r =
      testing::RunCli("track --left " + out + "/left.png --right " + out + "/right.png --calib " + out +
                      "/calib.yml --out " + (dir / "fit.json").string() + " --overlay " + (dir / "pictures").string());
  ASSERT_EQ(r.exit_code, 0) << r.output;
  const Json fit = ReadJsonFile((dir / "fit.json").string());
  EXPECT_EQ(fit["status"], "ok") << fit["message"];
  EXPECT_EQ(fit["method"], "refined");
  EXPECT_NEAR(fit["hand_scale"].get<double>(), 1.0, 0.02);
  EXPECT_TRUE(fit["clamped_tips_mm"].empty());
  const Json truth = ReadJsonFile(out + "/truth.json");
  double worst_deg = 0.0, sum_deg = 0.0;
  int count = 0;
  for (const auto& [dof, value] : fit["angles_deg"].items()) {
    if (dof.rfind("wrist", 0) == 0 || !truth["dofs"].contains(dof)) continue;
    const double error_deg = std::fabs(value.get<double>() - truth["dofs"][dof].get<double>());
    worst_deg = std::max(worst_deg, error_deg);
    sum_deg += error_deg;
    ++count;
  }
  // Measured: mean 2.4 deg, max 5.0 deg (the open hand's 5 deg PIPs fitted straight: with the size
  // free, a nearly straight finger's bend and the hand's size move its tip alike; README, "Defaults").
  EXPECT_LT(sum_deg / count, 3.0);
  EXPECT_LT(worst_deg, 5.5);
  EXPECT_TRUE(std::filesystem::exists(dir / "pictures" / "track.png"));
}

// render --sequence: a motion file beside itself as the truth, one line without a pose (a failed
// fit): one frame per line, truth | fit side by side, and an animation of the same frames.
TEST_F(SceneGl, CliRenderSequenceWritesFramesAndAnAnimation) {
  const std::filesystem::path dir = testing::CreateTestDir();
  const HandModel model;
  std::ofstream poses(dir / "poses.jsonl"), fits(dir / "fits.jsonl");
  for (const std::string name : {"open", "fist", "point"}) {
    poses << PoseToJson(LoadGesture(model, name)).dump() << "\n";
    fits << Json({{"status", "ok"}, {"hand_scale", 1.0}, {"pose", PoseToJson(LoadGesture(model, name))}}).dump()
         << "\n";
  }
  poses << PoseToJson(LoadGesture(model, "y")).dump() << "\n";
  fits << Json({{"status", "failed"}, {"message", "marker 'wrist' is missing"}}).dump() << "\n";
  poses.close();
  fits.close();
  const std::string out = (dir / "frames").string();
  auto r = testing::RunCli("render --sequence " + (dir / "fits.jsonl").string() + " --truth " +
                           (dir / "poses.jsonl").string() + " --frame-ms 50 --out " + out);
  ASSERT_EQ(r.exit_code, 0) << r.output;
  const std::vector<ImageRgb8> animation = ReadAnimatedWebp(out + "/sequence.webp");
  ASSERT_EQ(animation.size(), 4u);
  for (size_t i = 0; i < animation.size(); ++i) {
    const ImageRgb8 frame = ReadImageRgb(out + "/frame_00000" + std::to_string(i + 1) + ".png");
    EXPECT_EQ(frame.width, 1280);  // truth | fit
    EXPECT_EQ(frame.data, animation[i].data) << "the animation is lossless: frame " << i;
  }
  // The truth and the fit are the same pose on the first three frames: the two halves agree (below
  // the captions), and the gestures differ from each other.
  const auto half_difference = [](const ImageRgb8& f) {
    long differ = 0;
    for (int y = 60; y < f.height; ++y) {
      for (int x = 0; x < 640; ++x) differ += f.Pixel(x, y)[1] != f.Pixel(x + 640, y)[1];
    }
    return differ;
  };
  EXPECT_EQ(half_difference(animation[0]), 0);
  EXPECT_NE(animation[0].data, animation[1].data);
  EXPECT_GT(half_difference(animation[3]), 10000);  // no pose: the fit's half is blank
  // A truth of another length is refused, naming both.
  std::ofstream(dir / "short.jsonl") << PoseToJson(LoadGesture(model, "open")).dump() << "\n";
  r = testing::RunCli("render --sequence " + (dir / "fits.jsonl").string() + " --truth " +
                      (dir / "short.jsonl").string() + " --out " + out);
  EXPECT_NE(r.exit_code, 0);
  EXPECT_THAT(r.output, ::testing::HasSubstr("has 1 poses, the sequence 4"));
}

}  // namespace
}  // namespace handfit
