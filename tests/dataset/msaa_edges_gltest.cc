// Edge-only multisampling (RendererOptions::msaa_edges_only, what the dataset renders with)
// against the full multisampled pass over the mesh's box, on the default config's own scenes
// (hands in random poses with distortion, markers, occluders, noise and gradient backgrounds):
// mask and depth identical, the edge pixels' RGB identical, the other pixels nearly (bounds
// below). And the CPU parts (renderer/msaa_edges.h) on synthetic images.

#include <algorithm>
#include <cstdlib>

#include <gtest/gtest.h>

#include "dataset/dataset_config.h"
#include "dataset/sample_renderer.h"
#include "dataset/scene_sampler.h"
#include "renderer/msaa_edges.h"
#include "renderer/renderer.h"

namespace handfit::dataset {
namespace {

using internal::kMsaaEdgeDepthStepMm;
using internal::MarkEdgePixels;
using internal::PixelBox;
using internal::SelectEdgeTriangles;

// Away from edges the single-sample colour is the one at the pixel centre while the resolve
// averages four samples, which differ where an interior triangle edge crosses the pixel (the
// per-vertex colour interpolated from two triangles: a level or two), where an occluding surface
// is less than kMsaaEdgeDepthStepMm in front, or where samples see through a sub-pixel crack of
// the mesh that no pixel centre sees (the largest differences). Bounds on the fractions of all
// pixels, about twice what 24 views of 320x240 gave (differing 1.8 %, by > 2 levels 0.13 %,
// by > 8 levels 0.0016 %, max 42 levels).
constexpr double kMaxDifferingFraction = 0.04;
constexpr double kMaxOver2LevelsFraction = 0.003;
constexpr double kMaxOver8LevelsFraction = 1e-4;

TEST(MsaaEdgesGl, EdgeOnlyEqualsFullMultisamplingAtEdgesAndNearlyElsewhere) {
  if (!OsMesaAvailable()) GTEST_SKIP() << "no OSMesa context";
  DatasetConfig config = LoadDatasetConfig(DefaultConfigPath());
  config.rig.resolutions = {{320, 240}};
  config.markers.occluder_probability = 0.5;  // occluders are label 0 with depth: their own path
  const GestureLibrary gestures = LoadGestureLibrary(config.pose);
  SampleRenderer sample_renderer(config, {});
  RendererOptions full_options;
  full_options.msaa_samples = 4;
  RendererOptions edges_options = full_options;
  edges_options.msaa_edges_only = true;
  Renderer full(full_options);
  Renderer edges(edges_options);
  int views = 0, with_occluders = 0;
  size_t edge_pixels = 0, pixels = 0, differing = 0, over2 = 0, over8 = 0;
  int max_off_edge = 0;
  for (uint64_t i = 0; i < 12; ++i) {
    SCOPED_TRACE(::testing::Message() << "sample " << i);
    const SampledScene scene = SampleScene(config, gestures, 0, i);
    const Mesh mesh = sample_renderer.BuildSampleMesh(scene);
    const CameraIntrinsics& size = scene.calibration.camera1;
    const Background background = RendererBackground(scene.background, size.width_px, size.height_px, nullptr);
    with_occluders += scene.occluders.empty() ? 0 : 1;
    for (int view = 0; view < 2; ++view) {
      const CameraIntrinsics& camera = view == 0 ? scene.calibration.camera1 : scene.calibration.camera2;
      const Eigen::Isometry3d& cam_from_world = view == 0 ? scene.cam1_from_world : scene.cam2_from_world;
      const RenderedView a = full.Render(mesh, camera, cam_from_world, scene.lighting, background);
      const RenderedView b = edges.Render(mesh, camera, cam_from_world, scene.lighting, background);
      ASSERT_EQ(a.mask.data, b.mask.data) << "view " << view;
      ASSERT_EQ(a.depth_mm.data, b.depth_mm.data) << "view " << view;
      std::vector<uint8_t> marks;
      MarkEdgePixels(a.mask.data.data(), a.depth_mm.data.data(), camera.width_px, camera.height_px,
                     kMsaaEdgeDepthStepMm, &marks);
      for (size_t p = 0; p < marks.size(); ++p) {
        int d = 0;
        for (int k = 0; k < 3; ++k) d = std::max(d, std::abs(int(a.rgb.data[3 * p + k]) - int(b.rgb.data[3 * p + k])));
        if (marks[p] != 0) {
          ASSERT_EQ(d, 0) << "edge pixel " << p % camera.width_px << ", " << p / camera.width_px << ", view " << view;
          ++edge_pixels;
        } else {
          max_off_edge = std::max(max_off_edge, d);
          differing += d > 0 ? 1 : 0;
          over2 += d > 2 ? 1 : 0;
          over8 += d > 8 ? 1 : 0;
        }
      }
      pixels += marks.size();
      ++views;
    }
  }
  const double n = static_cast<double>(pixels);
  EXPECT_LE(differing / n, kMaxDifferingFraction);
  EXPECT_LE(over2 / n, kMaxOver2LevelsFraction);
  EXPECT_LE(over8 / n, kMaxOver8LevelsFraction);
  EXPECT_GT(edge_pixels, pixels / 200);  // the scenes have edges to test
  EXPECT_GT(with_occluders, 0);
  std::printf("%d views: %zu edge pixels of %zu; of the others %zu differ, %zu by > 2 levels, %zu by > 8 (max %d)\n",
              views, edge_pixels, pixels, differing, over2, over8, max_off_edge);
}

// An 8 x 6 image: background, a 3 x 2 block of label 1 at depth 500 whose right column is at
// 510 mm (a step) and whose left column is at 501 mm (smooth).
TEST(MsaaEdges, MarksBothSidesOfLabelAndDepthSteps) {
  constexpr int w = 8, h = 6;
  std::vector<uint8_t> mask(w * h, 0);
  std::vector<float> depth(w * h, 0.0f);
  for (int y = 2; y < 4; ++y) {
    for (int x = 2; x < 5; ++x) {
      mask[y * w + x] = 1;
      depth[y * w + x] = x == 4 ? 510.0f : x == 2 ? 501.0f : 500.0f;
    }
  }
  std::vector<uint8_t> edges;
  const PixelBox box = MarkEdgePixels(mask.data(), depth.data(), w, h, 2.0f, &edges);
  // Every pixel of the block touches the background (8-neighbours), and so does the ring around it.
  for (int y = 0; y < h; ++y) {
    for (int x = 0; x < w; ++x) {
      const bool near_block = x >= 1 && x <= 5 && y >= 1 && y <= 4;
      EXPECT_EQ(edges[y * w + x], near_block ? 1 : 0) << x << ", " << y;
    }
  }
  EXPECT_EQ(box.x0, 1);
  EXPECT_EQ(box.y0, 1);
  EXPECT_EQ(box.x1, 6);
  EXPECT_EQ(box.y1, 5);
  // Inside a larger block only the depth step marks: columns 4 and 5 of rows 1..4 (10 mm step
  // between them), not the 1 mm one between columns 1 and 2.
  std::vector<uint8_t> full_mask(w * h, 1);
  std::vector<float> full_depth(w * h, 500.0f);
  for (int y = 0; y < h; ++y) {
    full_depth[y * w + 1] = 501.0f;
    for (int x = 5; x < w; ++x) full_depth[y * w + x] = 510.0f;
  }
  MarkEdgePixels(full_mask.data(), full_depth.data(), w, h, 2.0f, &edges);
  for (int y = 0; y < h; ++y) {
    for (int x = 0; x < w; ++x) EXPECT_EQ(edges[y * w + x], x == 4 || x == 5 ? 1 : 0) << x << ", " << y;
  }
  // Nothing drawn: nothing marked.
  std::vector<uint8_t> empty_mask(w * h, 0);
  std::vector<float> empty_depth(w * h, 0.0f);
  EXPECT_TRUE(MarkEdgePixels(empty_mask.data(), empty_depth.data(), w, h, 2.0f, &edges).Empty());
  EXPECT_EQ(std::count(edges.begin(), edges.end(), 1), 0);
}

TEST(MsaaEdges, SelectsTheTrianglesThatReachAnEdgePixel) {
  CameraIntrinsics camera;
  camera.width_px = 100;
  camera.height_px = 80;
  camera.fx_px = camera.fy_px = 100.0;
  camera.cx_px = 50.0;
  camera.cy_px = 40.0;
  // One edge pixel at (30, 20).
  std::vector<uint8_t> edges(100 * 80, 0);
  edges[20 * 100 + 30] = 1;
  const PixelBox edge_box{30, 20, 31, 21};
  // At z = 100 mm one pixel is 1 mm. Triangle t's vertices sit at pixel (u, v) offsets.
  const auto at_pixel = [](double u, double v) { return Eigen::Vector3f(float(u - 50.0), float(v - 40.0), 100.0f); };
  Mesh mesh;
  const auto add = [&](const Eigen::Vector3f& a, const Eigen::Vector3f& b, const Eigen::Vector3f& c) {
    const int n = static_cast<int>(mesh.positions.size());
    for (const Eigen::Vector3f& p : {a, b, c}) mesh.positions.push_back(p);
    mesh.triangles.push_back({n, n + 1, n + 2});
  };
  // Pixel u holds the samples in [u - 0.5, u + 0.5), grown by kProjectionSlackPx (0.05 px).
  add(at_pixel(29, 19), at_pixel(32, 19), at_pixel(29, 22));          // 0: covers the pixel
  add(at_pixel(30.52, 20), at_pixel(34, 20), at_pixel(34, 23));       // 1: 0.02 px into pixel 31: kept
  add(at_pixel(30.6, 20), at_pixel(34, 20), at_pixel(34, 23));        // 2: 0.1 px into pixel 31: not
  add(at_pixel(60, 60), at_pixel(64, 60), at_pixel(60, 64));          // 3: far away
  add(at_pixel(29, 19), at_pixel(32, 19), Eigen::Vector3f(0, 0, 5));  // 4: a vertex before the near plane
  std::vector<Eigen::Vector3i> selected;
  SelectEdgeTriangles(mesh, camera, Eigen::Isometry3d::Identity(), 10.0, 4.0, edges, edge_box, &selected);
  ASSERT_EQ(selected.size(), 3u);
  EXPECT_EQ(selected[0], mesh.triangles[0]);
  EXPECT_EQ(selected[1], mesh.triangles[1]);
  EXPECT_EQ(selected[2], mesh.triangles[4]);
}

}  // namespace
}  // namespace handfit::dataset
