// Concurrency stress: Renderers used from several threads must give the same bytes as
// single-threaded renders, and must not crash. Two patterns: each worker thread owns its
// Renderer for the whole run (dataset workers), and Renderers created on the main thread used
// from a fresh thread every frame (the stereo pipeline) - the pattern that crashed Mesa while a
// context stayed current on the thread that last used it. The iteration count comes from
// HANDFIT_STRESS_ITERATIONS (default: a quick run; the "heavy" CTest entry runs many).

#include <algorithm>
#include <cstdlib>
#include <iostream>
#include <memory>
#include <string>
#include <thread>
#include <vector>

#include <gtest/gtest.h>

#include "core/camera.h"
#include "renderer/renderer.h"
#include "tests/renderer/test_meshes.h"

namespace handfit {
namespace {

class RendererThreads : public ::testing::Test {
 protected:
  void SetUp() override {
    unsetenv("DISPLAY");
    if (!OsMesaAvailable()) GTEST_SKIP() << "OSMesa context creation failed: GL tests skipped";
  }
};

int StressIterations() {
  const char* env = std::getenv("HANDFIT_STRESS_ITERATIONS");
  return env != nullptr ? std::max(1, std::atoi(env)) : 10;
}

Mesh StressMesh() {
  Mesh mesh;
  testing::AppendBox(mesh, Eigen::Vector3d(0, 0, 560), Eigen::Vector3d(60, 45, 10), kLabelHand, {200, 150, 120});
  // Enough triangles (~20k) that draws last several ms and overlap between threads.
  for (int i = 0; i < 7; ++i) {
    testing::AppendSphere(mesh, Eigen::Vector3d(-45 + 15 * i, -20 + 6 * i, 500), 6.0,
                          static_cast<uint8_t>(kLabelFirstMarker + i), {255, static_cast<uint8_t>(30 * i), 90}, 64, 32);
  }
  return mesh;
}

CameraIntrinsics StressCamera() {
  CameraIntrinsics c;  // 640x480, f = 600
  return c;
}

// View k of kNumViews: the camera moves sideways and turns a little.
constexpr int kNumViews = 4;
Eigen::Isometry3d CamFromWorld(int k) {
  Eigen::Isometry3d t = Eigen::Isometry3d::Identity();
  t.rotate(Eigen::AngleAxisd(0.02 * k, Eigen::Vector3d::UnitY()));
  t.translation() = Eigen::Vector3d(-20.0 * k, 5.0 * k, 0);
  return t;
}

struct Reference {
  std::vector<RenderedView> views;
};

Reference SingleThreaded(const Mesh& mesh, int msaa) {
  RendererOptions options;
  options.msaa_samples = msaa;
  Renderer renderer(options);
  Reference ref;
  for (int k = 0; k < kNumViews; ++k) {
    ref.views.push_back(renderer.Render(mesh, StressCamera(), CamFromWorld(k), Lighting(), Background()));
  }
  return ref;
}

bool SameBytes(const RenderedView& a, const RenderedView& b) {
  return a.rgb.data == b.rgb.data && a.mask.data == b.mask.data && a.depth_mm.data == b.depth_mm.data;
}

TEST_F(RendererThreads, WorkerOwnedRenderersMatchSingleThreaded) {
  const Mesh mesh = StressMesh();
  const Reference ref = SingleThreaded(mesh, 0);
  const int iterations = StressIterations();
  std::vector<int> mismatches(2, 0);
  std::vector<std::thread> workers;
  for (int w = 0; w < 2; ++w) {
    workers.emplace_back([&, w] {
      Renderer renderer;  // created, used and destroyed on this thread
      for (int i = 0; i < iterations; ++i) {
        const int k = (2 * i + w) % kNumViews;
        const RenderedView view = renderer.Render(mesh, StressCamera(), CamFromWorld(k), Lighting(), Background());
        mismatches[w] += SameBytes(view, ref.views[k]) ? 0 : 1;
      }
    });
  }
  for (std::thread& t : workers) t.join();
  EXPECT_EQ(mismatches[0], 0);
  EXPECT_EQ(mismatches[1], 0);
  std::cout << "2 worker threads x " << iterations << " renders each: " << mismatches[0] + mismatches[1]
            << " mismatches\n";
}

TEST_F(RendererThreads, RenderersUsedFromAFreshThreadEachFrameMatchSingleThreaded) {
  const Mesh mesh = StressMesh();
  const Reference ref = SingleThreaded(mesh, 4);
  RendererOptions options;
  options.msaa_samples = 4;
  Renderer left(options);
  Renderer right(options);
  // Both used on the main thread first (as a pipeline's set-up would).
  EXPECT_TRUE(SameBytes(left.Render(mesh, StressCamera(), CamFromWorld(0), Lighting(), Background()), ref.views[0]));
  EXPECT_TRUE(SameBytes(right.Render(mesh, StressCamera(), CamFromWorld(1), Lighting(), Background()), ref.views[1]));
  const int iterations = StressIterations();
  int mismatches = 0;
  for (int i = 0; i < iterations; ++i) {
    const int kl = (2 * i) % kNumViews;
    const int kr = (2 * i + 1) % kNumViews;
    RenderedView r;
    std::thread t([&] { r = right.Render(mesh, StressCamera(), CamFromWorld(kr), Lighting(), Background()); });
    const RenderedView l = left.Render(mesh, StressCamera(), CamFromWorld(kl), Lighting(), Background());
    t.join();
    mismatches += (SameBytes(l, ref.views[kl]) ? 0 : 1) + (SameBytes(r, ref.views[kr]) ? 0 : 1);
  }
  EXPECT_EQ(mismatches, 0);
  std::cout << iterations << " stereo frames, right view on a fresh thread each: " << mismatches << " mismatches\n";
}

TEST_F(RendererThreads, RendererDestroyedOnAnotherThreadThanItLastRenderedOn) {
  const Mesh mesh = StressMesh();
  const Reference ref = SingleThreaded(mesh, 0);
  for (int i = 0; i < std::max(2, StressIterations() / 10); ++i) {
    auto renderer = std::make_unique<Renderer>();
    std::thread t([&] { EXPECT_TRUE(SameBytes(renderer->Render(mesh, StressCamera(), CamFromWorld(2), Lighting(), Background()), ref.views[2])); });
    t.join();
    Renderer other;  // binding another context on this thread must not touch the first one
    EXPECT_TRUE(SameBytes(other.Render(mesh, StressCamera(), CamFromWorld(3), Lighting(), Background()), ref.views[3]));
    renderer.reset();
  }
}

}  // namespace
}  // namespace handfit
