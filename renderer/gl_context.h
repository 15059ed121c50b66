#pragma once
// Internal to renderer/: the OSMesa context as an RAII object, GL headers and error checks.

#define GL_GLEXT_PROTOTYPES 1
#include <GL/gl.h>
#include <GL/glext.h>
#include <GL/osmesa.h>

#include <mutex>
#include <string>
#include <vector>

namespace handfit::gl {

// One OSMesa context with a tiny default framebuffer (all rendering goes to FBOs). Core
// profile 3.3 is asked for first, then a compatibility context (GL >= 3.3 is still needed).
// True once an OsMesaContext was constructed in this process (renderer.h OsMesaUsedInProcess).
bool OsMesaContextsCreated();

class OsMesaContext {
 public:
  OsMesaContext();  // throws std::runtime_error when no context can be created
  ~OsMesaContext();
  OsMesaContext(const OsMesaContext&) = delete;
  OsMesaContext& operator=(const OsMesaContext&) = delete;

  // Binds the context to the calling thread (cheap when it already is).
  void MakeCurrent();
  // Unbinds whatever context is current on the calling thread (OSMesaMakeCurrent(NULL, ...)).
  static void ReleaseCurrent();
  bool core_profile() const { return core_profile_; }

 private:
  OSMesaContext context_ = nullptr;
  std::vector<unsigned char> buffer_;  // 4x4 RGBA default framebuffer
  bool core_profile_ = false;
};

// Binds a context for one scope and unbinds it at the end, so that a Renderer's context is never
// left current on a thread between calls. Mesa does not track contexts across threads: when a
// thread that still has context A current later binds context B (or exits and its slot is
// reused), Mesa flushes and unreferences A from that thread, racing with another thread now
// drawing with A, or touching A after it was destroyed elsewhere.
class CurrentScope {
 public:
  explicit CurrentScope(OsMesaContext& context) { context.MakeCurrent(); }
  ~CurrentScope() { OsMesaContext::ReleaseCurrent(); }
  CurrentScope(const CurrentScope&) = delete;
  CurrentScope& operator=(const CurrentScope&) = delete;
};

// The process-wide lock around context creation, shader compilation and destruction (once per
// Renderer; rendering itself runs unlocked in several threads).
std::mutex& GlMutex();

// Throws std::runtime_error "GL error 0x502 (GL_INVALID_OPERATION) after <where>" when glGetError
// reports anything; drains the error queue.
void CheckGlError(const char* where);

// Compiles and links a vertex + fragment program; throws std::runtime_error with the info log.
GLuint BuildProgram(const char* vertex_source, const char* fragment_source, const char* name);

}  // namespace handfit::gl
