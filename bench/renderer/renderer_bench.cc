// Stereo rendering throughput of the default scene (procedural hand + 7 markers), next to the
// floor: a minimal OSMesa program that draws the same triangles with a trivial shader into the
// default framebuffer and reads it back once.
//
//   build-*/bin/renderer_bench --benchmark_counters_tabular=true
//
// Counters: pairs/s (stereo pairs per second), and per pair: draw_ms (draw calls + glFinish),
// readback_ms (glReadPixels + RGBA split), upload_ms.

#define GL_GLEXT_PROTOTYPES 1
#include <GL/gl.h>
#include <GL/glext.h>
#include <GL/osmesa.h>

#include <chrono>
#include <stdexcept>
#include <thread>
#include <vector>

#include <benchmark/benchmark.h>
#include <opencv2/core.hpp>
#include <opencv2/imgcodecs.hpp>

#include "renderer/renderer.h"
#include "scenes/render_scene.h"
#include "scenes/scene.h"

namespace handfit {
namespace {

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

void BM_StereoRender(benchmark::State& state) {
  const int scale = static_cast<int>(state.range(0));
  const int msaa = static_cast<int>(state.range(1));
  const bool mask_depth = state.range(2) != 0;
  const SceneSpec spec = BenchScene(scale, msaa);
  const Views v = MakeViews(spec);
  RendererOptions options;
  options.msaa_samples = msaa;
  Renderer renderer(options);
  const RenderOutputs outputs{true, mask_depth, mask_depth};
  double draw = 0, readback = 0, upload = 0;
  for (auto _ : state) {
    RenderedView l = renderer.Render(v.mesh, v.calib.camera1, v.cam1_from_world, spec.lighting, spec.background, outputs);
    const RenderTiming t1 = renderer.last_timing();
    RenderedView r = renderer.Render(v.mesh, v.calib.camera2, v.cam2_from_world, spec.lighting, spec.background, outputs);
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
                 (msaa > 1 ? " msaa" + std::to_string(msaa) : "") + (mask_depth ? " rgb+depth+mask" : " rgb"));
}

void BM_StereoRenderTwoThreads(benchmark::State& state) {
  const int scale = static_cast<int>(state.range(0));
  const int msaa = static_cast<int>(state.range(1));
  const SceneSpec spec = BenchScene(scale, msaa);
  const Views v = MakeViews(spec);
  RendererOptions options;
  options.msaa_samples = msaa;
  Renderer left(options);
  Renderer right(options);
  for (auto _ : state) {
    RenderedView r;
    std::thread t([&] { r = right.Render(v.mesh, v.calib.camera2, v.cam2_from_world, spec.lighting, spec.background); });
    RenderedView l = left.Render(v.mesh, v.calib.camera1, v.cam1_from_world, spec.lighting, spec.background);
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

void BM_FloorStereo(benchmark::State& state) {
  const int scale = static_cast<int>(state.range(0));
  const SceneSpec spec = BenchScene(scale, 0);
  const Views v = MakeViews(spec);
  const int w = spec.rig.camera1.width_px;
  const int h = spec.rig.camera1.height_px;
  const int attribs[] = {OSMESA_FORMAT, OSMESA_RGBA, OSMESA_DEPTH_BITS, 24, OSMESA_PROFILE, OSMESA_CORE_PROFILE,
                         OSMESA_CONTEXT_MAJOR_VERSION, 3, OSMESA_CONTEXT_MINOR_VERSION, 3, 0};
  OSMesaContext ctx = OSMesaCreateContextAttribs(attribs, nullptr);
  if (ctx == nullptr) {
    state.SkipWithError("no OSMesa context");
    return;
  }
  std::vector<uint8_t> framebuffer(static_cast<size_t>(w) * h * 4);
  std::vector<uint8_t> readback(framebuffer.size());
  OSMesaMakeCurrent(ctx, framebuffer.data(), GL_UNSIGNED_BYTE, w, h);
  const GLuint prog = glCreateProgram();
  glAttachShader(prog, Compile(GL_VERTEX_SHADER, kFloorVs));
  glAttachShader(prog, Compile(GL_FRAGMENT_SHADER, kFloorFs));
  glLinkProgram(prog);
  glUseProgram(prog);
  GLuint vao = 0, vbo = 0, ibo = 0;
  glGenVertexArrays(1, &vao);
  glBindVertexArray(vao);
  glGenBuffers(1, &vbo);
  glGenBuffers(1, &ibo);
  glBindBuffer(GL_ARRAY_BUFFER, vbo);
  glBufferData(GL_ARRAY_BUFFER, static_cast<GLsizeiptr>(v.mesh.positions.size() * 12), v.mesh.positions.data(), GL_STREAM_DRAW);
  glBindBuffer(GL_ELEMENT_ARRAY_BUFFER, ibo);
  glBufferData(GL_ELEMENT_ARRAY_BUFFER, static_cast<GLsizeiptr>(v.mesh.triangles.size() * 12), v.mesh.triangles.data(),
               GL_STATIC_DRAW);
  glEnableVertexAttribArray(0);
  glVertexAttribPointer(0, 3, GL_FLOAT, GL_FALSE, 12, nullptr);
  glEnable(GL_DEPTH_TEST);
  glViewport(0, 0, w, h);
  const GLint loc = glGetUniformLocation(prog, "m");
  const Eigen::Matrix4f m1 = (GlProjectionFromK(v.calib.camera1, 10, 5000) * v.cam1_from_world.matrix()).cast<float>();
  const Eigen::Matrix4f m2 = (GlProjectionFromK(v.calib.camera2, 10, 5000) * v.cam2_from_world.matrix()).cast<float>();
  for (auto _ : state) {
    for (const Eigen::Matrix4f* m : {&m1, &m2}) {
      glBufferSubData(GL_ARRAY_BUFFER, 0, static_cast<GLsizeiptr>(v.mesh.positions.size() * 12), v.mesh.positions.data());
      glUniformMatrix4fv(loc, 1, GL_FALSE, m->data());
      glClear(GL_COLOR_BUFFER_BIT | GL_DEPTH_BUFFER_BIT);
      glDrawElements(GL_TRIANGLES, static_cast<GLsizei>(v.mesh.triangles.size() * 3), GL_UNSIGNED_INT, nullptr);
      glReadPixels(0, 0, w, h, GL_RGBA, GL_UNSIGNED_BYTE, readback.data());
      benchmark::DoNotOptimize(readback.data());
    }
  }
  if (glGetError() != GL_NO_ERROR) state.SkipWithError("GL error in the floor program");
  OSMesaDestroyContext(ctx);
  state.counters["pairs/s"] = benchmark::Counter(static_cast<double>(state.iterations()), benchmark::Counter::kIsRate);
  state.counters["triangles"] = static_cast<double>(v.mesh.NumTriangles());
  state.SetLabel(std::to_string(w) + "x" + std::to_string(h) + " floor (minimal shader, one RGBA read-back)");
}

// Args: {scale, msaa, depth+mask}
BENCHMARK(BM_FloorStereo)->Arg(1)->Arg(2)->Unit(benchmark::kMillisecond)->UseRealTime();
BENCHMARK(BM_StereoRender)
    ->Args({1, 0, 0})
    ->Args({1, 0, 1})
    ->Args({1, 4, 1})
    ->Args({2, 0, 1})
    ->Args({2, 4, 1})
    ->Unit(benchmark::kMillisecond)
    ->UseRealTime();
BENCHMARK(BM_StereoRenderTwoThreads)->Args({1, 0})->Args({2, 0})->Unit(benchmark::kMillisecond)->UseRealTime();
BENCHMARK(BM_StereoPngEncode)->Arg(1)->Arg(2)->Unit(benchmark::kMillisecond)->UseRealTime();

}  // namespace
}  // namespace handfit

BENCHMARK_MAIN();
