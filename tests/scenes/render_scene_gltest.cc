// The scene pipeline end to end on the procedural hand: marker centroids, depth, determinism,
// triangulation through calib.yml with plain OpenCV, output files. Skipped without OSMesa.

#include <cstdlib>
#include <filesystem>
#include <fstream>
#include <iterator>

#include <gmock/gmock.h>
#include <gtest/gtest.h>
#include <opencv2/calib3d.hpp>
#include <opencv2/core.hpp>

#include "core/json_io.h"
#include "core/rng.h"
#include "core/units.h"
#include "hand/hand_pose.h"
#include "hand/webxr_hand.h"
#include "renderer/renderer.h"
#include "scenes/render_scene.h"
#include "scenes/scene.h"
#include "tests/matchers.h"
#include "tests/test_util.h"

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

// Only the marker spheres of a posed mesh (labels >= kLabelFirstMarker).
Mesh MarkersOnly(const Mesh& mesh) {
  Mesh out;
  std::vector<int> remap(mesh.NumVertices(), -1);
  for (size_t i = 0; i < mesh.NumVertices(); ++i) {
    if (mesh.labels[i] < kLabelFirstMarker) continue;
    remap[i] = static_cast<int>(out.positions.size());
    out.positions.push_back(mesh.positions[i]);
    out.normals.push_back(mesh.normals[i]);
    out.colors.push_back(mesh.colors[i]);
    out.labels.push_back(mesh.labels[i]);
  }
  for (const Eigen::Vector3i& t : mesh.triangles) {
    if (remap[t[0]] >= 0 && remap[t[1]] >= 0 && remap[t[2]] >= 0) out.triangles.emplace_back(remap[t[0]], remap[t[1]], remap[t[2]]);
  }
  return out;
}


// Issue tolerances.
constexpr double kCentroidTolPx = 0.25;
constexpr double kDepthTolMm = 0.5;
constexpr double kTriangulationTolMm = 0.5;
constexpr int kNumPropertyScenes = 50;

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

TEST_F(SceneGl, TriangulatedMaskCentroidsMatchTrueMarkers) {
  Renderer renderer;
  const std::filesystem::path dir = testing::CreateTestDir();
  int checked = 0;
  int checked_full = 0;
  double native_max_mm = 0.0;
  double native_sum_sq = 0.0;
  int native_n = 0;
  for (const std::string& rig : {std::string("default"), std::string("distorted")}) {
    for (int i = 0; i < 5; ++i) {
      SceneSpec spec = RandomScene(2000 + i);
      const CameraPlacement placement = spec.rig.placement;
      spec.rig = LoadRig(rig);
      spec.rig.placement = placement;
      spec.rig.placement.distance_mm = 500.0;  // the rig's working distance
      const StereoScene scene = RenderStereoScene(renderer, spec);
      const std::string out = (dir / (rig + std::to_string(i))).string();
      WriteSceneOutputs(out, scene);
      const Eigen::Isometry3d cam2_from_world = scene.calibration.Cam2FromCam1() * scene.truth.cam1_from_world;
      const Mesh markers = MarkersOnly(scene.mesh);
      const auto only_l = MarkerCentroids(renderer.Render(markers, scene.calibration.camera1, scene.truth.cam1_from_world,
                                                          spec.lighting, spec.background).mask);
      const auto only_r = MarkerCentroids(
          renderer.Render(markers, scene.calibration.camera2, cam2_from_world, spec.lighting, spec.background).mask);
      std::array<Eigen::Vector3d, kNumMarkers> in_cam2;
      for (int m = 0; m < kNumMarkers; ++m) in_cam2[m] = cam2_from_world * scene.truth.markers_in_world[m];
      const auto full_l = MarkerCentroids(scene.left.mask);
      const auto full_r = MarkerCentroids(scene.right.mask);
      // Native-resolution centroids of a binary mask are quantised (mean 0.075 px, max ~0.25 px
      // for a 5 mm sphere at 500 mm); at 500 mm a disparity error of 0.1 px is 0.35 mm of depth.
      // The geometric chain (renderer K, calib.yml, OpenCV) is therefore checked on 4x
      // supersampled marker masks, where the quantisation is four times smaller, and the native
      // numbers are reported.
      const auto fine_l = SupersampledCentroids(renderer, markers, scene.calibration.camera1, scene.truth.cam1_from_world, 4);
      const auto fine_r = SupersampledCentroids(renderer, markers, scene.calibration.camera2, cam2_from_world, 4);
      for (int m = 0; m < kNumMarkers; ++m) {
        if (!SphereImageIsolated(scene.calibration.camera1, scene.truth.markers_in_cam1, spec.marker_radius_mm, m) ||
            !SphereImageIsolated(scene.calibration.camera2, in_cam2, spec.marker_radius_mm, m)) {
          continue;
        }
        const cv::Point3d x = TriangulateWithCalibFile(out + "/calib.yml", fine_l[m].px, fine_r[m].px);
        EXPECT_THAT(Eigen::Vector3d(x.x, x.y, x.z), EigenNear(scene.truth.markers_in_cam1[m], kTriangulationTolMm))
            << rig << " scene " << i << " marker " << m << " (4x supersampled markers)";
        ++checked;
        const cv::Point3d native = TriangulateWithCalibFile(out + "/calib.yml", only_l[m].px, only_r[m].px);
        const double err = (Eigen::Vector3d(native.x, native.y, native.z) - scene.truth.markers_in_cam1[m]).norm();
        native_max_mm = std::max(native_max_mm, err);
        native_sum_sq += err * err;
        ++native_n;
        if (full_l[m].count == only_l[m].count && full_r[m].count == only_r[m].count) ++checked_full;
      }
    }
  }
  std::cout << "triangulated " << checked << " markers (" << checked_full
            << " of them uncovered by the hand in both views); native-resolution mask centroids: rms "
            << std::sqrt(native_sum_sq / std::max(1, native_n)) << " mm, max " << native_max_mm << " mm\n";
  EXPECT_GT(checked, 40);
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
  EXPECT_EQ(ReadPngRgb((dir / "left.png").string()).data, scene.left.rgb.data);
  const Json truth = ReadJsonFile((dir / "truth.json").string());
  EXPECT_EQ(truth["format"], "handfit.truth/1");
  EXPECT_EQ(truth["markers"].size(), 7u);
  EXPECT_EQ(truth["keypoints"].size(), 21u);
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

}  // namespace
}  // namespace handfit
