#include "renderer/gl_context.h"

#include <atomic>
#include <cstdio>
#include <stdexcept>
#include <string>

namespace handfit::gl {
namespace {

constexpr int kBufferSize = 4;

const char* GlErrorName(GLenum error) {
  switch (error) {
    case GL_INVALID_ENUM: return "GL_INVALID_ENUM";
    case GL_INVALID_VALUE: return "GL_INVALID_VALUE";
    case GL_INVALID_OPERATION: return "GL_INVALID_OPERATION";
    case GL_INVALID_FRAMEBUFFER_OPERATION: return "GL_INVALID_FRAMEBUFFER_OPERATION";
    case GL_OUT_OF_MEMORY: return "GL_OUT_OF_MEMORY";
    default: return "unknown";
  }
}

GLuint CompileShader(GLenum type, const char* source, const char* name) {
  const GLuint shader = glCreateShader(type);
  glShaderSource(shader, 1, &source, nullptr);
  glCompileShader(shader);
  GLint ok = 0;
  glGetShaderiv(shader, GL_COMPILE_STATUS, &ok);
  if (ok == GL_FALSE) {
    char log[2048] = {0};
    glGetShaderInfoLog(shader, sizeof(log), nullptr, log);
    glDeleteShader(shader);
    throw std::runtime_error(std::string("renderer: cannot compile the ") + name +
                             (type == GL_VERTEX_SHADER ? " vertex" : " fragment") + " shader: " + log);
  }
  return shader;
}

std::atomic<bool> contexts_created{false};

}  // namespace

bool OsMesaContextsCreated() { return contexts_created.load(); }

OsMesaContext::OsMesaContext() : buffer_(kBufferSize * kBufferSize * 4, 0) {
  contexts_created = true;  // before creation: a failed attempt may have started the screen too
  const int core_attribs[] = {OSMESA_FORMAT,
                              OSMESA_RGBA,
                              OSMESA_DEPTH_BITS,
                              0,
                              OSMESA_PROFILE,
                              OSMESA_CORE_PROFILE,
                              OSMESA_CONTEXT_MAJOR_VERSION,
                              3,
                              OSMESA_CONTEXT_MINOR_VERSION,
                              3,
                              0};
  context_ = OSMesaCreateContextAttribs(core_attribs, nullptr);
  core_profile_ = context_ != nullptr;
  if (context_ == nullptr) {
    const int compat_attribs[] = {OSMESA_FORMAT, OSMESA_RGBA, OSMESA_DEPTH_BITS, 0, 0};
    context_ = OSMesaCreateContextAttribs(compat_attribs, nullptr);
  }
  if (context_ == nullptr) {
    throw std::runtime_error(
        "renderer: cannot create an OSMesa context (is libosmesa6 installed? the renderer needs Mesa's "
        "offscreen GL, no display or GPU)");
  }
  if (!OSMesaMakeCurrent(context_, buffer_.data(), GL_UNSIGNED_BYTE, kBufferSize, kBufferSize)) {
    OSMesaDestroyContext(context_);
    throw std::runtime_error("renderer: OSMesaMakeCurrent failed");
  }
  GLint major = 0;
  GLint minor = 0;
  glGetIntegerv(GL_MAJOR_VERSION, &major);
  glGetIntegerv(GL_MINOR_VERSION, &minor);
  if (major * 10 + minor < 33) {
    ReleaseCurrent();
    OSMesaDestroyContext(context_);
    throw std::runtime_error("renderer: OpenGL 3.3 needed, the OSMesa context offers " + std::to_string(major) +
                             "." + std::to_string(minor));
  }
  ReleaseCurrent();
}

OsMesaContext::~OsMesaContext() {
  if (context_ == nullptr) return;
  if (OSMesaGetCurrentContext() == context_) ReleaseCurrent();
  OSMesaDestroyContext(context_);
}

void OsMesaContext::MakeCurrent() {
  if (OSMesaGetCurrentContext() == context_) return;
  if (!OSMesaMakeCurrent(context_, buffer_.data(), GL_UNSIGNED_BYTE, kBufferSize, kBufferSize)) {
    throw std::runtime_error("renderer: OSMesaMakeCurrent failed");
  }
}

void OsMesaContext::ReleaseCurrent() { OSMesaMakeCurrent(nullptr, nullptr, 0, 0, 0); }

std::mutex& GlMutex() {
  static std::mutex mutex;
  return mutex;
}

void CheckGlError(const char* where) {
  GLenum first = glGetError();
  if (first == GL_NO_ERROR) return;
  while (glGetError() != GL_NO_ERROR) {
  }
  char code[16];
  std::snprintf(code, sizeof(code), "0x%x", first);
  throw std::runtime_error(std::string("renderer: GL error ") + code + " (" + GlErrorName(first) + ") after " + where);
}

GLuint BuildProgram(const char* vertex_source, const char* fragment_source, const char* name) {
  const GLuint vs = CompileShader(GL_VERTEX_SHADER, vertex_source, name);
  const GLuint fs = CompileShader(GL_FRAGMENT_SHADER, fragment_source, name);
  const GLuint program = glCreateProgram();
  glAttachShader(program, vs);
  glAttachShader(program, fs);
  glLinkProgram(program);
  glDeleteShader(vs);
  glDeleteShader(fs);
  GLint ok = 0;
  glGetProgramiv(program, GL_LINK_STATUS, &ok);
  if (ok == GL_FALSE) {
    char log[2048] = {0};
    glGetProgramInfoLog(program, sizeof(log), nullptr, log);
    glDeleteProgram(program);
    throw std::runtime_error(std::string("renderer: cannot link the ") + name + " program: " + log);
  }
  return program;
}

}  // namespace handfit::gl
