// Stereo rendering throughput of the default scene (procedural hand + 7 markers), next to the
// floor: a minimal OSMesa program that draws the same triangles with a trivial shader into the
// default framebuffer and reads it back once.
//
//   build-*/bin/renderer_bench --benchmark_counters_tabular=true
//
// Every benchmark first renders each view kWarmUpPairs times outside the timed loop: llvmpipe
// compiles (JITs) shader and state variants on the first draws, and Google Benchmark re-runs
// the set-up for each of its trial runs, so without a warm-up that one-off cost lands in the
// per-iteration time of short runs (the floor at 640x480 read 25 ms/pair, at 1280x960 13 ms).
// BM_VsFloor interleaves one floor pair and one pair of ours per iteration (the same load for
// both) and reports ours / floor as `ratio` (target: <= 1.5, docs/renderer.md "Speed").
//
// Counters: pairs/s (stereo pairs per second), and per pair: draw_ms (draw calls + glFinish),
// readback_ms (glReadPixels + RGBA split), upload_ms.

#define GL_GLEXT_PROTOTYPES 1
#include <GL/gl.h>
#include <GL/glext.h>
#include <GL/osmesa.h>

#include <algorithm>
#include <chrono>
#include <stdexcept>
#include <thread>
#include <vector>

#include <benchmark/benchmark.h>
#include <opencv2/core.hpp>
#include <opencv2/imgcodecs.hpp>

#include "hand/hand_mesh.h"
#include "renderer/renderer.h"
#include "scenes/render_scene.h"
#include "scenes/scene.h"

namespace handfit {
namespace {

constexpr int kWarmUpPairs = 3;

SceneSpec BenchScene(int scale, int msaa) {
  SceneSpec spec = DefaultScene();
  for (CameraIntrinsics* c : {&spec.rig.camera1, &spec.rig.camera2}) {
    c->width_px *= scale;
    c->height_px *= scale;
    c->fx_px *= scale;
    c->fy_px *= scale;
    c->cx_px = scale * c->cx_px + 0.5 * (scale - 1);
    c->cy_px = scale * c->cy_px + 0.5 * (scale - 1);
  }
  spec.msaa_samples = msaa;
  return spec;
}

struct Views {
  Mesh mesh;
  StereoCalibration calib;
  Eigen::Isometry3d cam1_from_world;
  Eigen::Isometry3d cam2_from_world;
};

Views MakeViews(const SceneSpec& spec) {
  Views v;
  v.mesh = PoseScene(spec).mesh;
  v.calib = RigCalibration(spec.rig);
  v.cam1_from_world = Cam1FromWorld(spec.rig);
  v.cam2_from_world = v.calib.Cam2FromCam1() * v.cam1_from_world;
  return v;
}

void StereoRender(benchmark::State& state, bool msaa_whole_view) {
  const int scale = static_cast<int>(state.range(0));
  const int msaa = static_cast<int>(state.range(1));
  const bool mask_depth = state.range(2) != 0;
  const SceneSpec spec = BenchScene(scale, msaa);
  Views v = MakeViews(spec);
  // The marker spheres as icospheres, posed as triangles (RendererOptions::spheres_as_triangles).
  if (state.range(3) != 0) v.mesh = TessellateSpheres(v.mesh, kSphereTriangleSubdivisions);
  RendererOptions options;
  options.msaa_samples = msaa;
  options.msaa_whole_view = msaa_whole_view;
  Renderer renderer(options);
  const RenderOutputs outputs{true, mask_depth, mask_depth};
  for (int i = 0; i < kWarmUpPairs; ++i) {
    renderer.Render(v.mesh, v.calib.camera1, v.cam1_from_world, spec.lighting, spec.background, outputs);
    renderer.Render(v.mesh, v.calib.camera2, v.cam2_from_world, spec.lighting, spec.background, outputs);
  }
  double draw = 0, readback = 0, upload = 0;
  RenderedView l, r;  // kept across frames, as a render loop does (Renderer::RenderInto)
  for (auto _ : state) {
    renderer.RenderInto(v.mesh, v.calib.camera1, v.cam1_from_world, spec.lighting, spec.background, l, outputs);
    const RenderTiming t1 = renderer.last_timing();
    renderer.RenderInto(v.mesh, v.calib.camera2, v.cam2_from_world, spec.lighting, spec.background, r, outputs);
    const RenderTiming t2 = renderer.last_timing();
    benchmark::DoNotOptimize(l.rgb.data.data());
    benchmark::DoNotOptimize(r.rgb.data.data());
    draw += t1.draw_s + t2.draw_s;
    readback += t1.readback_s + t2.readback_s;
    upload += t1.upload_s + t2.upload_s;
  }
  const double n = static_cast<double>(state.iterations());
  state.counters["pairs/s"] = benchmark::Counter(n, benchmark::Counter::kIsRate);
  state.counters["draw_ms"] = 1e3 * draw / n;
  state.counters["readback_ms"] = 1e3 * readback / n;
  state.counters["upload_ms"] = 1e3 * upload / n;
  state.counters["triangles"] = static_cast<double>(v.mesh.NumTriangles());
  state.SetLabel(std::to_string(spec.rig.camera1.width_px) + "x" + std::to_string(spec.rig.camera1.height_px) +
                 (msaa > 1 ? " msaa" + std::to_string(msaa) : "") + (mask_depth ? " rgb+depth+mask" : " rgb") +
                 (msaa > 1 && msaa_whole_view ? " whole view" : ""));
}

// Args: see the BENCHMARK lines at the end. MSAA over the mesh's bounding box (the default).
void BM_StereoRender(benchmark::State& state) { StereoRender(state, false); }
// The same with the multisampled pass over the whole view (RendererOptions::msaa_whole_view),
// the baseline of the bounding-box pass, in one binary.
void BM_StereoRenderMsaaWholeView(benchmark::State& state) { StereoRender(state, true); }

void BM_StereoRenderTwoThreads(benchmark::State& state) {
  const int scale = static_cast<int>(state.range(0));
  const int msaa = static_cast<int>(state.range(1));
  const SceneSpec spec = BenchScene(scale, msaa);
  const Views v = MakeViews(spec);
  RendererOptions options;
  options.msaa_samples = msaa;
  Renderer left(options);
  Renderer right(options);
  for (int i = 0; i < kWarmUpPairs; ++i) {
    left.Render(v.mesh, v.calib.camera1, v.cam1_from_world, spec.lighting, spec.background);
    right.Render(v.mesh, v.calib.camera2, v.cam2_from_world, spec.lighting, spec.background);
  }
  RenderedView l, r;
  for (auto _ : state) {
    std::thread t([&] { right.RenderInto(v.mesh, v.calib.camera2, v.cam2_from_world, spec.lighting, spec.background, r); });
    left.RenderInto(v.mesh, v.calib.camera1, v.cam1_from_world, spec.lighting, spec.background, l);
    t.join();
    benchmark::DoNotOptimize(l.rgb.data.data());
    benchmark::DoNotOptimize(r.rgb.data.data());
  }
  state.counters["pairs/s"] = benchmark::Counter(static_cast<double>(state.iterations()), benchmark::Counter::kIsRate);
  state.SetLabel(std::to_string(spec.rig.camera1.width_px) + "x" + std::to_string(spec.rig.camera1.height_px) +
                 (msaa > 1 ? " msaa" + std::to_string(msaa) : "") + " rgb+depth+mask, 2 threads");
}

void BM_StereoPngEncode(benchmark::State& state) {
  const int scale = static_cast<int>(state.range(0));
  const SceneSpec spec = BenchScene(scale, 0);
  const Views v = MakeViews(spec);
  Renderer renderer;
  const RenderedView l = renderer.Render(v.mesh, v.calib.camera1, v.cam1_from_world, spec.lighting, spec.background);
  const RenderedView r = renderer.Render(v.mesh, v.calib.camera2, v.cam2_from_world, spec.lighting, spec.background);
  std::vector<uchar> buffer;
  const std::vector<int> params = {cv::IMWRITE_PNG_COMPRESSION, 1};  // as WriteSceneOutputs
  for (auto _ : state) {
    for (const RenderedView* view : {&l, &r}) {
      const cv::Mat rgb(view->rgb.height, view->rgb.width, CV_8UC3, const_cast<uint8_t*>(view->rgb.data.data()));
      cv::imencode(".png", rgb, buffer, params);
      benchmark::DoNotOptimize(buffer.data());
    }
  }
  state.counters["pairs/s"] = benchmark::Counter(static_cast<double>(state.iterations()), benchmark::Counter::kIsRate);
  state.SetLabel(std::to_string(spec.rig.camera1.width_px) + "x" + std::to_string(spec.rig.camera1.height_px) + " RGB PNG x2");
}

// The floor: a bare OSMesa program (compatibility context rendering straight into the OSMesa
// buffer), the same triangles, a pass-through shader, depth test, one glReadPixels per view.
const char* kFloorVs = R"(#version 330 core
layout(location = 0) in vec3 p;
uniform mat4 m;
void main() { gl_Position = m * vec4(p, 1.0); }
)";
const char* kFloorFs = R"(#version 330 core
out vec4 c;
void main() { c = vec4(1.0, 0.8, 0.6, 1.0); }
)";

GLuint Compile(GLenum type, const char* src) {
  const GLuint s = glCreateShader(type);
  glShaderSource(s, 1, &src, nullptr);
  glCompileShader(s);
  GLint ok = 0;
  glGetShaderiv(s, GL_COMPILE_STATUS, &ok);
  if (!ok) throw std::runtime_error("floor shader does not compile");
  return s;
}

// The floor program: its own OSMesa context (core profile, rendering into the OSMesa buffer),
// the mesh's positions streamed per view as ours are, one glReadPixels per view.
class FloorProgram {
 public:
  explicit FloorProgram(const Views& v) : v_(v) {
    w_ = v.calib.camera1.width_px;
    h_ = v.calib.camera1.height_px;
    const int attribs[] = {OSMESA_FORMAT, OSMESA_RGBA, OSMESA_DEPTH_BITS, 24, OSMESA_PROFILE, OSMESA_CORE_PROFILE,
                           OSMESA_CONTEXT_MAJOR_VERSION, 3, OSMESA_CONTEXT_MINOR_VERSION, 3, 0};
    ctx_ = OSMesaCreateContextAttribs(attribs, nullptr);
    if (ctx_ == nullptr) throw std::runtime_error("no OSMesa context for the floor program");
    framebuffer_.resize(static_cast<size_t>(w_) * h_ * 4);
    readback_.resize(framebuffer_.size());
    MakeCurrent();
    prog_ = glCreateProgram();
    glAttachShader(prog_, Compile(GL_VERTEX_SHADER, kFloorVs));
    glAttachShader(prog_, Compile(GL_FRAGMENT_SHADER, kFloorFs));
    glLinkProgram(prog_);
    glUseProgram(prog_);
    glGenVertexArrays(1, &vao_);
    glBindVertexArray(vao_);
    glGenBuffers(1, &vbo_);
    glGenBuffers(1, &ibo_);
    glBindBuffer(GL_ARRAY_BUFFER, vbo_);
    glBufferData(GL_ARRAY_BUFFER, static_cast<GLsizeiptr>(v.mesh.positions.size() * 12), v.mesh.positions.data(),
                 GL_STREAM_DRAW);
    glBindBuffer(GL_ELEMENT_ARRAY_BUFFER, ibo_);
    glBufferData(GL_ELEMENT_ARRAY_BUFFER, static_cast<GLsizeiptr>(v.mesh.triangles.size() * 12), v.mesh.triangles.data(),
                 GL_STATIC_DRAW);
    glEnableVertexAttribArray(0);
    glVertexAttribPointer(0, 3, GL_FLOAT, GL_FALSE, 12, nullptr);
    glEnable(GL_DEPTH_TEST);
    glViewport(0, 0, w_, h_);
    loc_ = glGetUniformLocation(prog_, "m");
    m1_ = (GlProjectionFromK(v.calib.camera1, 10, 5000) * v.cam1_from_world.matrix()).cast<float>();
    m2_ = (GlProjectionFromK(v.calib.camera2, 10, 5000) * v.cam2_from_world.matrix()).cast<float>();
    OSMesaMakeCurrent(nullptr, nullptr, 0, 0, 0);
  }
  ~FloorProgram() { OSMesaDestroyContext(ctx_); }
  FloorProgram(const FloorProgram&) = delete;
  FloorProgram& operator=(const FloorProgram&) = delete;

  // One stereo pair; false on a GL error.
  bool DrawPair() {
    MakeCurrent();
    for (const Eigen::Matrix4f* m : {&m1_, &m2_}) {
      glBufferSubData(GL_ARRAY_BUFFER, 0, static_cast<GLsizeiptr>(v_.mesh.positions.size() * 12), v_.mesh.positions.data());
      glUniformMatrix4fv(loc_, 1, GL_FALSE, m->data());
      glClear(GL_COLOR_BUFFER_BIT | GL_DEPTH_BUFFER_BIT);
      glDrawElements(GL_TRIANGLES, static_cast<GLsizei>(v_.mesh.triangles.size() * 3), GL_UNSIGNED_INT, nullptr);
      glReadPixels(0, 0, w_, h_, GL_RGBA, GL_UNSIGNED_BYTE, readback_.data());
      benchmark::DoNotOptimize(readback_.data());
    }
    const bool ok = glGetError() == GL_NO_ERROR;
    OSMesaMakeCurrent(nullptr, nullptr, 0, 0, 0);
    return ok;
  }
  int width() const { return w_; }
  int height() const { return h_; }

 private:
  void MakeCurrent() {
    if (!OSMesaMakeCurrent(ctx_, framebuffer_.data(), GL_UNSIGNED_BYTE, w_, h_)) {
      throw std::runtime_error("floor: OSMesaMakeCurrent failed");
    }
  }
  const Views& v_;
  int w_ = 0, h_ = 0;
  OSMesaContext ctx_ = nullptr;
  std::vector<uint8_t> framebuffer_, readback_;
  GLuint prog_ = 0, vao_ = 0, vbo_ = 0, ibo_ = 0;
  GLint loc_ = -1;
  Eigen::Matrix4f m1_, m2_;
};

void BM_FloorStereo(benchmark::State& state) {
  const int scale = static_cast<int>(state.range(0));
  const SceneSpec spec = BenchScene(scale, 0);
  const Views v = MakeViews(spec);
  FloorProgram floor(v);
  for (int i = 0; i < kWarmUpPairs; ++i) floor.DrawPair();
  bool ok = true;
  for (auto _ : state) ok = floor.DrawPair() && ok;
  if (!ok) state.SkipWithError("GL error in the floor program");
  state.counters["pairs/s"] = benchmark::Counter(static_cast<double>(state.iterations()), benchmark::Counter::kIsRate);
  state.counters["triangles"] = static_cast<double>(v.mesh.NumTriangles());
  state.SetLabel(std::to_string(floor.width()) + "x" + std::to_string(floor.height()) +
                 " floor (minimal shader, one RGBA read-back)");
}

// Ours (RGB + depth + mask, no MSAA: what a dataset sample needs) and the floor, alternating
// within each iteration so that both see the same machine load; `ratio` = ours / floor.
void BM_VsFloor(benchmark::State& state) {
  using Clock = std::chrono::steady_clock;
  const int scale = static_cast<int>(state.range(0));
  const bool mask_depth = state.range(1) != 0;
  const SceneSpec spec = BenchScene(scale, 0);
  const Views v = MakeViews(spec);
  FloorProgram floor(v);
  Renderer renderer;
  const RenderOutputs outputs{true, mask_depth, mask_depth};
  RenderedView l, r;
  const auto ours_pair = [&] {
    renderer.RenderInto(v.mesh, v.calib.camera1, v.cam1_from_world, spec.lighting, spec.background, l, outputs);
    renderer.RenderInto(v.mesh, v.calib.camera2, v.cam2_from_world, spec.lighting, spec.background, r, outputs);
    benchmark::DoNotOptimize(l.rgb.data.data());
    benchmark::DoNotOptimize(r.rgb.data.data());
  };
  for (int i = 0; i < kWarmUpPairs; ++i) {
    floor.DrawPair();
    ours_pair();
  }
  double floor_s = 0, ours_s = 0;
  bool ok = true;
  for (auto _ : state) {
    const Clock::time_point t0 = Clock::now();
    ok = floor.DrawPair() && ok;
    const Clock::time_point t1 = Clock::now();
    ours_pair();
    const Clock::time_point t2 = Clock::now();
    floor_s += std::chrono::duration<double>(t1 - t0).count();
    ours_s += std::chrono::duration<double>(t2 - t1).count();
  }
  if (!ok) state.SkipWithError("GL error in the floor program");
  const double n = static_cast<double>(state.iterations());
  state.counters["floor_ms"] = 1e3 * floor_s / n;
  state.counters["ours_ms"] = 1e3 * ours_s / n;
  state.counters["ratio"] = ours_s / std::max(floor_s, 1e-12);
  state.SetLabel(std::to_string(floor.width()) + "x" + std::to_string(floor.height()) +
                 (mask_depth ? " rgb+depth+mask" : " rgb") + " vs floor, per pair");
}

// Args: {scale, msaa, depth+mask}
BENCHMARK(BM_FloorStereo)->Arg(1)->Arg(2)->Unit(benchmark::kMillisecond)->UseRealTime();
// Args: {scale, depth+mask}
BENCHMARK(BM_VsFloor)->Args({1, 1})->Args({2, 1})->Args({1, 0})->Unit(benchmark::kMillisecond)->UseRealTime();
// Args: {scale, msaa, depth+mask, marker spheres as icospheres (1: a baseline in the same
// run)}. MSAA over the mesh's bounding box (the default).
BENCHMARK(BM_StereoRender)
    ->Args({1, 0, 0, 0})
    ->Args({1, 0, 1, 0})
    ->Args({1, 4, 0, 0})
    ->Args({1, 4, 0, 1})
    ->Args({1, 4, 1, 0})
    ->Args({1, 4, 1, 1})
    ->Args({2, 0, 1, 0})
    ->Args({2, 4, 1, 0})
    ->Unit(benchmark::kMillisecond)
    ->UseRealTime();
BENCHMARK(BM_StereoRenderMsaaWholeView)->Args({1, 4, 1, 0})->Args({2, 4, 1, 0})->Unit(benchmark::kMillisecond)->UseRealTime();
BENCHMARK(BM_StereoRenderTwoThreads)->Args({1, 0})->Args({2, 0})->Unit(benchmark::kMillisecond)->UseRealTime();
BENCHMARK(BM_StereoPngEncode)->Arg(1)->Arg(2)->Unit(benchmark::kMillisecond)->UseRealTime();

}  // namespace
}  // namespace handfit

BENCHMARK_MAIN();
