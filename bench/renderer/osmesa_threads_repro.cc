// A bare OSMesa program (none of our code) that shows what made two renderers in two threads
// crash Mesa 22.3 (llvmpipe), and what does not:
//
//   osmesa_threads_repro stale N    two contexts used from a fresh thread every frame, each left
//                                   current on the thread that last used it (the renderer's old
//                                   pattern): crashes (SIGSEGV) in most runs of N = 150 frames.
//   osmesa_threads_repro release N  the same, but every user unbinds the context when done
//                                   (OSMesaMakeCurrent(NULL, ...)): no crash, same bytes.
//   osmesa_threads_repro owned N    each context created, bound once and used on its own thread.
//
// Each frame draws 7200 triangles into a 640x480 FBO and reads it back; the bytes are compared
// with the first frame's. Exit status 0: no mismatch. See docs/renderer.md, "Threads".

#define GL_GLEXT_PROTOTYPES 1
#include <GL/gl.h>
#include <GL/glext.h>
#include <GL/osmesa.h>

#include <cmath>
#include <cstdio>
#include <cstdlib>
#include <cstring>
#include <mutex>
#include <string>
#include <thread>
#include <vector>

namespace {

const char* kVs =
    "#version 330 core\nlayout(location=0) in vec2 p; uniform float s; out vec3 c;\n"
    "void main() { c = vec3(p * 0.5 + 0.5, s); gl_Position = vec4(p * s, 0.5, 1.0); }\n";
const char* kFs = "#version 330 core\nin vec3 c; out vec4 o; void main() { o = vec4(pow(c, vec3(2.2)), 1.0); }\n";

constexpr int kW = 640;
constexpr int kH = 480;

struct Context {
  OSMesaContext ctx = nullptr;
  unsigned char buffer[4 * 4 * 4] = {};
  GLuint prog = 0, vao = 0, vbo = 0, fbo = 0, rb_color = 0, rb_depth = 0;
  GLint loc = -1;
  int vertices = 0;

  void Bind() {
    if (!OSMesaMakeCurrent(ctx, buffer, GL_UNSIGNED_BYTE, 4, 4)) {
      std::fprintf(stderr, "OSMesaMakeCurrent failed\n");
      std::exit(2);
    }
  }
  static void Unbind() { OSMesaMakeCurrent(nullptr, nullptr, 0, 0, 0); }

  void Create() {
    const int attribs[] = {OSMESA_FORMAT, OSMESA_RGBA, OSMESA_DEPTH_BITS, 0, OSMESA_PROFILE, OSMESA_CORE_PROFILE,
                           OSMESA_CONTEXT_MAJOR_VERSION, 3, OSMESA_CONTEXT_MINOR_VERSION, 3, 0};
    ctx = OSMesaCreateContextAttribs(attribs, nullptr);
    if (ctx == nullptr) {
      std::fprintf(stderr, "no OSMesa context\n");
      std::exit(2);
    }
    Bind();
    const GLuint vs = glCreateShader(GL_VERTEX_SHADER);
    glShaderSource(vs, 1, &kVs, nullptr);
    glCompileShader(vs);
    const GLuint fs = glCreateShader(GL_FRAGMENT_SHADER);
    glShaderSource(fs, 1, &kFs, nullptr);
    glCompileShader(fs);
    prog = glCreateProgram();
    glAttachShader(prog, vs);
    glAttachShader(prog, fs);
    glLinkProgram(prog);
    loc = glGetUniformLocation(prog, "s");
    std::vector<float> points;
    constexpr int kGrid = 60;
    for (int i = 0; i < kGrid; ++i) {
      for (int j = 0; j < kGrid; ++j) {
        const float x0 = -1 + 2.0f * i / kGrid, y0 = -1 + 2.0f * j / kGrid, d = 2.0f / kGrid;
        const float quad[12] = {x0, y0, x0 + d, y0, x0, y0 + d, x0 + d, y0, x0 + d, y0 + d, x0, y0 + d};
        for (float t : quad) points.push_back(t + 0.01f * std::sin(13 * t));
      }
    }
    vertices = static_cast<int>(points.size() / 2);
    glGenVertexArrays(1, &vao);
    glBindVertexArray(vao);
    glGenBuffers(1, &vbo);
    glBindBuffer(GL_ARRAY_BUFFER, vbo);
    glBufferData(GL_ARRAY_BUFFER, static_cast<GLsizeiptr>(points.size() * 4), points.data(), GL_STATIC_DRAW);
    glEnableVertexAttribArray(0);
    glVertexAttribPointer(0, 2, GL_FLOAT, GL_FALSE, 8, nullptr);
    glGenFramebuffers(1, &fbo);
    glGenRenderbuffers(1, &rb_color);
    glGenRenderbuffers(1, &rb_depth);
    glBindRenderbuffer(GL_RENDERBUFFER, rb_color);
    glRenderbufferStorage(GL_RENDERBUFFER, GL_RGBA8, kW, kH);
    glBindRenderbuffer(GL_RENDERBUFFER, rb_depth);
    glRenderbufferStorage(GL_RENDERBUFFER, GL_DEPTH_COMPONENT32F, kW, kH);
    glBindFramebuffer(GL_FRAMEBUFFER, fbo);
    glFramebufferRenderbuffer(GL_FRAMEBUFFER, GL_COLOR_ATTACHMENT0, GL_RENDERBUFFER, rb_color);
    glFramebufferRenderbuffer(GL_FRAMEBUFFER, GL_DEPTH_ATTACHMENT, GL_RENDERBUFFER, rb_depth);
    glEnable(GL_DEPTH_TEST);
    glViewport(0, 0, kW, kH);
  }

  void Draw(float scale, std::vector<unsigned char>& out) {
    glBindFramebuffer(GL_FRAMEBUFFER, fbo);
    glUseProgram(prog);
    glBindVertexArray(vao);
    glUniform1f(loc, scale);
    glClearColor(0.1f, 0.2f, 0.3f, 1.0f);
    glClear(GL_COLOR_BUFFER_BIT | GL_DEPTH_BUFFER_BIT);
    glDrawArrays(GL_TRIANGLES, 0, vertices);
    glFinish();
    out.resize(static_cast<size_t>(kW) * kH * 4);
    glReadPixels(0, 0, kW, kH, GL_RGBA, GL_UNSIGNED_BYTE, out.data());
    if (glGetError() != GL_NO_ERROR) {
      std::fprintf(stderr, "GL error\n");
      std::exit(2);
    }
  }
};

}  // namespace

int main(int argc, char** argv) {
  if (argc != 3) {
    std::fprintf(stderr, "usage: osmesa_threads_repro stale|release|owned FRAMES\n");
    return 2;
  }
  const std::string mode = argv[1];
  const int frames = std::atoi(argv[2]);
  if ((mode != "stale" && mode != "release" && mode != "owned") || frames < 1) {
    std::fprintf(stderr, "bad arguments '%s' '%s'\n", argv[1], argv[2]);
    return 2;
  }
  Context a, b;
  int mismatches = 0;
  if (mode == "owned") {
    std::mutex create;  // context creation serialised, drawing not
    std::vector<unsigned char> ref_a, ref_b, xa, xb;
    int bad_a = 0, bad_b = 0;
    std::thread ta([&] {
      {
        std::lock_guard<std::mutex> lock(create);
        a.Create();
      }
      for (int i = 0; i < frames; ++i) {
        a.Draw(0.9f, xa);
        if (i == 0) ref_a = xa; else bad_a += xa != ref_a;
      }
    });
    std::thread tb([&] {
      {
        std::lock_guard<std::mutex> lock(create);
        b.Create();
      }
      for (int i = 0; i < frames; ++i) {
        b.Draw(0.7f, xb);
        if (i == 0) ref_b = xb; else bad_b += xb != ref_b;
      }
    });
    ta.join();
    tb.join();
    mismatches = bad_a + bad_b;
  } else {
    const bool release = mode == "release";
    std::vector<unsigned char> ref_a, ref_b, xa, xb;
    a.Create();
    b.Create();
    a.Bind();
    a.Draw(0.9f, ref_a);
    b.Bind();
    b.Draw(0.7f, ref_b);  // b stays current on the main thread unless released
    if (release) Context::Unbind();
    for (int i = 0; i < frames; ++i) {
      std::thread t([&] {
        b.Bind();
        b.Draw(0.7f, xb);
        if (release) Context::Unbind();
      });
      a.Bind();  // "stale": unbinds b from this thread while t draws with it
      a.Draw(0.9f, xa);
      if (release) Context::Unbind();
      t.join();
      mismatches += (xa != ref_a) + (xb != ref_b);
    }
  }
  std::printf("%s: %d frames, %d mismatches\n", mode.c_str(), frames, mismatches);
  return mismatches == 0 ? 0 : 1;
}
