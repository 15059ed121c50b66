// Marker detection and triangulation per stereo pair at 640x480 and 1280x960, next to the naive
// baseline (seven per-colour full-image inRange + connectedComponentsWithStats passes) in the
// same run. Images are rendered with OSMesa (default and hd rigs) when a context can be
// created, else drawn synthetically (tests/vision/synthetic_stereo.h); the label says which.
#include <cstdlib>
#include <map>
#include <string>

#include <benchmark/benchmark.h>

#include "core/rng.h"
#include "renderer/renderer.h"
#include "scenes/render_scene.h"
#include "scenes/scene.h"
#include "tests/vision/synthetic_stereo.h"
#include "vision/stereo_markers.h"

namespace handfit {
namespace {

struct Pair {
  ImageRgb8 left, right;
  StereoCalibration calibration;
  std::string source;
};

const Pair& GetPair(int width) {
  static std::map<int, Pair> cache;
  auto it = cache.find(width);
  if (it != cache.end()) return it->second;
  Pair pair;
  unsetenv("DISPLAY");
  bool rendered = false;
  if (OsMesaAvailable()) {
    try {
      Renderer renderer;
      SceneSpec spec = DefaultScene();
      spec.rig = LoadRig(width == 640 ? "default" : "hd");
      const StereoScene scene = RenderStereoScene(renderer, spec);
      pair.left = scene.left.rgb;
      pair.right = scene.right.rgb;
      pair.calibration = scene.calibration;
      pair.source = "rendered";
      rendered = true;
    } catch (const std::exception&) {
      rendered = false;
    }
  }
  if (!rendered) {
    StereoCalibration calib;
    const double s = width / 640.0;
    for (CameraIntrinsics* c : {&calib.camera1, &calib.camera2}) {
      c->width_px = static_cast<int>(640 * s);
      c->height_px = static_cast<int>(480 * s);
      c->fx_px = c->fy_px = 600 * s;
      c->cx_px = (c->width_px - 1) / 2.0;
      c->cy_px = (c->height_px - 1) / 2.0;
    }
    Rng rng(1);
    const auto synthetic = testing::RenderSyntheticStereo(calib, testing::RandomMarkers(rng, calib, DefaultPalette()));
    pair.left = synthetic.left;
    pair.right = synthetic.right;
    pair.calibration = calib;
    pair.source = "synthetic";
  }
  return cache.emplace(width, std::move(pair)).first->second;
}

// One pass: detection in both views (µs per stereo pair).
void BM_DetectSinglePass(benchmark::State& state) {
  const Pair& pair = GetPair(static_cast<int>(state.range(0)));
  const MarkerDetector detector(DefaultPalette());
  int found = 0;
  for (auto _ : state) {
    const ViewDetections l = detector.Detect(pair.left);
    const ViewDetections r = detector.Detect(pair.right);
    found = 0;
    for (int m = 0; m < kNumMarkers; ++m) found += l.markers[m].Found() + r.markers[m].Found();
    benchmark::DoNotOptimize(found);
  }
  state.counters["found_of_14"] = found;
  state.SetLabel(pair.source);
}

// The naive baseline: seven full-image passes per view.
void BM_DetectSevenPass(benchmark::State& state) {
  const Pair& pair = GetPair(static_cast<int>(state.range(0)));
  const DetectionOptions options;
  int found = 0;
  for (auto _ : state) {
    const ViewDetections l = DetectMarkersSevenPass(pair.left, DefaultPalette(), options);
    const ViewDetections r = DetectMarkersSevenPass(pair.right, DefaultPalette(), options);
    found = 0;
    for (int m = 0; m < kNumMarkers; ++m) found += l.markers[m].Found() + r.markers[m].Found();
    benchmark::DoNotOptimize(found);
  }
  state.counters["found_of_14"] = found;
  state.SetLabel(pair.source);
}

// Pairing + triangulation of the seven markers (detections precomputed).
void BM_MatchAndTriangulate(benchmark::State& state) {
  const Pair& pair = GetPair(static_cast<int>(state.range(0)));
  const MarkerDetector detector(DefaultPalette());
  const ViewDetections l = detector.Detect(pair.left);
  const ViewDetections r = detector.Detect(pair.right);
  int measured = 0;
  for (auto _ : state) {
    const StereoMarkers result = MatchAndTriangulate(l, r, pair.calibration);
    measured = result.markers_in_cam1.NumPresent();
    benchmark::DoNotOptimize(measured);
  }
  state.counters["measured"] = measured;
  state.SetLabel(pair.source);
}

// Everything per stereo pair: detection in both views, pairing, triangulation.
void BM_DetectStereoMarkers(benchmark::State& state) {
  const Pair& pair = GetPair(static_cast<int>(state.range(0)));
  const MarkerDetector detector(DefaultPalette());
  int measured = 0;
  for (auto _ : state) {
    const StereoMarkers result = DetectStereoMarkers(pair.left, pair.right, pair.calibration, detector);
    measured = result.markers_in_cam1.NumPresent();
    benchmark::DoNotOptimize(measured);
  }
  state.counters["measured"] = measured;
  state.SetLabel(pair.source);
}

BENCHMARK(BM_DetectSinglePass)->Arg(640)->Arg(1280)->Unit(benchmark::kMicrosecond);
BENCHMARK(BM_DetectSevenPass)->Arg(640)->Arg(1280)->Unit(benchmark::kMicrosecond);
BENCHMARK(BM_MatchAndTriangulate)->Arg(640)->Arg(1280)->Unit(benchmark::kMicrosecond);
BENCHMARK(BM_DetectStereoMarkers)->Arg(640)->Arg(1280)->Unit(benchmark::kMicrosecond);

}  // namespace
}  // namespace handfit

BENCHMARK_MAIN();
