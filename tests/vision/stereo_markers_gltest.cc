// Detection and triangulation on rendered stereo pairs (OSMesa): 50 seeded poses and
// viewpoints of the procedural hand seen by the default rig, scored against the renderer's
// ground truth. Skipped without OSMesa.
#include <cmath>
#include <cstdio>
#include <cstdlib>

#include <gmock/gmock.h>
#include <gtest/gtest.h>
#include <opencv2/imgproc.hpp>

#include "core/check.h"
#include "core/rng.h"
#include "core/units.h"
#include "hand/hand_pose.h"
#include "renderer/renderer.h"
#include "scenes/render_scene.h"
#include "scenes/scene.h"
#include "tests/vision/synthetic_stereo.h"
#include "vision/stereo_markers.h"

namespace handfit {
namespace {

// Targets (docs/vision.md; 3-D marker error against ground truth, camera-1 frame).
constexpr double kRmsTolMm = 0.5;
constexpr double kMaxTolMm = 2.0;
constexpr double kNoisyRmsTolMm = 1.0;  // with Gaussian pixel noise sigma = 5/255
constexpr int kNumScenes = 50;

class StereoMarkersGl : public ::testing::Test {
 protected:
  void SetUp() override {
    unsetenv("DISPLAY");
    if (!OsMesaAvailable()) GTEST_SKIP() << "OSMesa context creation failed: GL tests skipped";
  }
};

// A seeded random pose (fingers within limits, wrist turned by up to +-20 deg) seen by the
// given rig from a random viewpoint around the palm.
SceneSpec RandomScene(uint64_t seed, const std::string& rig) {
  Rng rng = RngForItem(seed, 0);
  const HandModel model;
  HandPose pose = SampleFingerPose(model, rng);
  pose[kWristRx] = DegToRad(UniformReal(rng, -20, 20));
  pose[kWristRy] = DegToRad(UniformReal(rng, -20, 20));
  pose[kWristRz] = DegToRad(UniformReal(rng, -20, 20));
  SceneSpec spec = MakeScene(pose, seed);
  spec.rig = LoadRig(rig);
  spec.rig.placement.azimuth_rad = DegToRad(UniformReal(rng, -35, 35));
  spec.rig.placement.elevation_rad = DegToRad(UniformReal(rng, -25, 25));
  spec.rig.placement.distance_mm = UniformReal(rng, 420, 600);
  return spec;
}

struct Score {
  double sum_sq_mm = 0;
  double max_mm = 0;
  int measured = 0;       // visible in both views and measured
  int visible_missed = 0; // visible in both views (centre unhidden) but reported missing
  int hidden = 0;         // no marker pixel in at least one view
  int hidden_reported = 0;  // ... and reported (must stay 0)
  std::vector<std::array<std::optional<Eigen::Vector3d>, kNumMarkers>> results;
  // Diagnostics by visibility class: the visible fraction of the marker's disc in the view
  // where less of it shows (mask pixels / pi r^2 with r = f R / distance): >= 0.9 whole,
  // 0.5-0.9 partly hidden, < 0.5 mostly hidden.
  std::array<double, 3> class_sum_sq_mm{};
  std::array<double, 3> class_max_mm{};
  std::array<int, 3> class_count{};
  double Rms() const { return measured ? std::sqrt(sum_sq_mm / measured) : 0.0; }
};

double VisibleFraction(const StereoScene& scene, int m, bool left) {
  const CameraIntrinsics& cam = left ? scene.calibration.camera1 : scene.calibration.camera2;
  const Eigen::Vector3d p = left ? scene.truth.markers_in_cam1[m] : scene.calibration.Cam2FromCam1() * scene.truth.markers_in_cam1[m];
  const double r_px = 0.5 * (cam.fx_px + cam.fy_px) * scene.truth.marker_radius_mm / p.norm();
  const int count = left ? scene.truth.left.marker_pixel_count[m] : scene.truth.right.marker_pixel_count[m];
  return count / (3.14159265358979 * r_px * r_px);
}

// Detects and triangulates every scene; `tweak` may alter the scene before rendering, `modify`
// the images after.
template <typename Modify, typename Tweak>
Score RunScenes(Renderer& renderer, const std::string& rig, double noise_sigma, Modify modify, Tweak tweak) {
  const MarkerDetector detector(DefaultPalette());
  Score score;
  for (int i = 0; i < kNumScenes; ++i) {
    SceneSpec spec = RandomScene(5000 + i, rig);
    spec.image_noise_sigma = noise_sigma;
    tweak(spec);
    StereoScene scene = RenderStereoScene(renderer, spec);
    modify(scene, i);
    const StereoMarkers result = DetectStereoMarkers(scene.left.rgb, scene.right.rgb, scene.calibration, detector);
    score.results.push_back(result.markers_in_cam1.position_mm);
    for (int m = 0; m < kNumMarkers; ++m) {
      const bool visible = scene.truth.left.marker_visible[m] && scene.truth.right.marker_visible[m];
      const bool hidden = scene.truth.left.marker_pixel_count[m] == 0 || scene.truth.right.marker_pixel_count[m] == 0;
      const auto& p = result.markers_in_cam1.position_mm[m];
      if (hidden) {
        ++score.hidden;
        if (p) {
          ++score.hidden_reported;
          ADD_FAILURE() << "seed " << spec.seed << " marker " << m << " is hidden in a view but was reported";
        }
      }
      if (!visible) continue;
      if (!p) {
        ++score.visible_missed;
        std::printf("seed %llu marker %d visible (%d / %d px) but missing: %s\n",
                    static_cast<unsigned long long>(spec.seed), m, scene.truth.left.marker_pixel_count[m],
                    scene.truth.right.marker_pixel_count[m], result.diagnostics[m].message.c_str());
        continue;
      }
      const double e = (*p - scene.truth.markers_in_cam1[m]).norm();
      if (e > kMaxTolMm) {
        const MarkerDiagnostics& d = result.diagnostics[m];
        std::printf("seed %llu marker %d error %.2f mm (px %d / %d, epi %.2f, 2-D error %.2f / %.2f px, r %.1f / %.1f)\n",
                    static_cast<unsigned long long>(spec.seed), m, e, scene.truth.left.marker_pixel_count[m],
                    scene.truth.right.marker_pixel_count[m], d.epipolar_distance_px,
                    (*d.left_px - scene.truth.left.marker_px[m]).norm(),
                    (*d.right_px - scene.truth.right.marker_px[m]).norm(), d.left_radius_px, d.right_radius_px);
        if (const char* dump = std::getenv("HANDFIT_VISION_DUMP")) {
          WriteSceneOutputs(StrCat(dump, "/", spec.seed), scene);
        }
      }
      score.sum_sq_mm += e * e;
      score.max_mm = std::max(score.max_mm, e);
      const double fraction = std::min(VisibleFraction(scene, m, true), VisibleFraction(scene, m, false));
      const int cls = fraction >= 0.9 ? 0 : fraction >= 0.5 ? 1 : 2;
      score.class_sum_sq_mm[cls] += e * e;
      score.class_max_mm[cls] = std::max(score.class_max_mm[cls], e);
      ++score.class_count[cls];
      ++score.measured;
    }
  }
  std::printf("%s, noise %.1f: %d measured, rms %.3f mm, max %.3f mm, %d visible but missed, %d hidden (%d reported)\n",
              rig.c_str(), noise_sigma, score.measured, score.Rms(), score.max_mm, score.visible_missed, score.hidden,
              score.hidden_reported);
  const char* class_names[3] = {"whole (>= 0.9 visible)", "partly hidden (0.5-0.9)", "mostly hidden (< 0.5)"};
  for (int c = 0; c < 3; ++c) {
    std::printf("  %s: %d markers, rms %.3f mm, max %.3f mm\n", class_names[c], score.class_count[c],
                score.class_count[c] ? std::sqrt(score.class_sum_sq_mm[c] / score.class_count[c]) : 0.0,
                score.class_max_mm[c]);
  }
  return score;
}

template <typename Modify>
Score RunScenes(Renderer& renderer, const std::string& rig, double noise_sigma, Modify modify) {
  return RunScenes(renderer, rig, noise_sigma, modify, [](SceneSpec&) {});
}

Score RunScenes(Renderer& renderer, const std::string& rig, double noise_sigma) {
  return RunScenes(renderer, rig, noise_sigma, [](StereoScene&, int) {});
}

TEST_F(StereoMarkersGl, DefaultRigWithinHalfAMillimetre) {
  Renderer renderer;
  const Score s = RunScenes(renderer, "default", 0.0);
  EXPECT_GT(s.measured, kNumScenes * 4);  // most markers are visible in both views
  EXPECT_LE(s.Rms(), kRmsTolMm);
  EXPECT_LE(s.max_mm, kMaxTolMm);
  EXPECT_EQ(s.hidden_reported, 0);
}

TEST_F(StereoMarkersGl, DistortedRigKeepsTheBounds) {
  Renderer renderer;
  const Score s = RunScenes(renderer, "distorted", 0.0);
  EXPECT_GT(s.measured, kNumScenes * 4);
  EXPECT_LE(s.Rms(), kRmsTolMm);
  EXPECT_LE(s.max_mm, kMaxTolMm);
}

TEST_F(StereoMarkersGl, PixelNoise) {
  Renderer renderer;
  const Score s = RunScenes(renderer, "default", 5.0);  // sigma = 5/255
  EXPECT_GT(s.measured, kNumScenes * 4);
  EXPECT_LE(s.Rms(), kNoisyRmsTolMm);
}

// Defocus: both views blurred with a Gaussian of sigma 1 px (OpenCV), as a slightly soft lens.
// Measured: RMS 0.61 mm, max 2.2 mm (the blur widens partly hidden discs' occlusion edges).
TEST_F(StereoMarkersGl, BlurKeepsTheNoisyBound) {
  constexpr double kBlurSigmaPx = 1.0;
  Renderer renderer;
  const Score s = RunScenes(renderer, "default", 0.0, [&](StereoScene& scene, int) {
    for (ImageRgb8* image : {&scene.left.rgb, &scene.right.rgb}) {
      cv::Mat view(image->height, image->width, CV_8UC3, image->data.data());
      cv::GaussianBlur(view.clone(), view, cv::Size(0, 0), kBlurSigmaPx);
    }
  });
  EXPECT_GT(s.measured, kNumScenes * 4);
  EXPECT_LE(s.Rms(), kNoisyRmsTolMm);
  EXPECT_EQ(s.hidden_reported, 0);
}

// Lighting: the scene's lights at half intensity with less ambient light (a dimmer room), and
// separately one strong light from the side (harder shading across each marker): the clean
// bounds hold (measured: RMS 0.39 / 0.36 mm, max 1.64 / 1.59 mm).
TEST_F(StereoMarkersGl, LightingChangesKeepTheCleanBounds) {
  Renderer renderer;
  const auto none = [](StereoScene&, int) {};
  const Score dim = RunScenes(renderer, "default", 0.0, none, [](SceneSpec& spec) {
    for (DirectionalLight& l : spec.lighting.lights) l.intensity *= 0.5;
    spec.lighting.ambient *= 0.5;
  });
  const Score side = RunScenes(renderer, "default", 0.0, none, [](SceneSpec& spec) {
    DirectionalLight light;
    light.direction_to_light_in_world = Eigen::Vector3d(1, 0.3, 0);
    light.intensity = 1.3;
    spec.lighting.lights = {light};
  });
  for (const Score* s : {&dim, &side}) {
    EXPECT_GT(s->measured, kNumScenes * 4);
    EXPECT_LE(s->Rms(), kRmsTolMm);
    EXPECT_LE(s->max_mm, kMaxTolMm);
    EXPECT_EQ(s->hidden_reported, 0);
  }
}

TEST_F(StereoMarkersGl, SpuriousBlobPerColourDoesNotChangeTheResult) {
  Renderer renderer;
  const Score clean = RunScenes(renderer, "default", 0.0);
  // One disc of every marker colour in each view, at a random place away from the true
  // markers, with a random marker-like radius.
  const Score spurious = RunScenes(renderer, "default", 0.0, [](StereoScene& scene, int i) {
    Rng rng = RngForItem(77, i);
    for (bool left : {true, false}) {
      ImageRgb8& image = left ? scene.left.rgb : scene.right.rgb;
      const ViewTruth& truth = left ? scene.truth.left : scene.truth.right;
      for (int m = 0; m < kNumMarkers; ++m) {
        for (int attempt = 0; attempt < 200; ++attempt) {
          const Eigen::Vector2d c(UniformReal(rng, 15, image.width - 15), UniformReal(rng, 15, image.height - 15));
          bool clear = true;
          for (const Eigen::Vector2d& t : truth.marker_px) clear = clear && (t - c).norm() > 30;
          if (!clear) continue;
          testing::DrawDisc(image, c, UniformReal(rng, 4, 9), DefaultPalette()[m].srgb);
          break;
        }
      }
    }
  });
  int changed = 0;
  for (size_t s = 0; s < clean.results.size(); ++s) {
    for (int m = 0; m < kNumMarkers; ++m) {
      const auto& a = clean.results[s][m];
      const auto& b = spurious.results[s][m];
      if (a.has_value() != b.has_value() || (a && (*a - *b).norm() > 1e-9)) {
        ++changed;
        ADD_FAILURE() << "scene " << s << " marker " << m << " changed by the spurious blobs";
      }
    }
  }
  EXPECT_EQ(changed, 0);
}

}  // namespace
}  // namespace handfit
