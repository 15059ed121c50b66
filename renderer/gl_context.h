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
class OsMesaContext {
 public:
  OsMesaContext();  // throws std::runtime_error when no context can be created
  ~OsMesaContext();
  OsMesaContext(const OsMesaContext&) = delete;
  OsMesaContext& operator=(const OsMesaContext&) = delete;

  // Binds the context to the calling thread (cheap when it already is).
  void MakeCurrent();
  bool core_profile() const { return core_profile_; }

 private:
  OSMesaContext context_ = nullptr;
  std::vector<unsigned char> buffer_;  // 4x4 RGBA default framebuffer
  bool core_profile_ = false;
};

// The one process-wide lock around GL work (OSMesa is not safe with concurrent contexts here).
std::mutex& GlMutex();

// Throws std::runtime_error "GL error 0x502 (GL_INVALID_OPERATION) after <where>" when glGetError
// reports anything; drains the error queue.
void CheckGlError(const char* where);

// Compiles and links a vertex + fragment program; throws std::runtime_error with the info log.
GLuint BuildProgram(const char* vertex_source, const char* fragment_source, const char* name);

}  // namespace handfit::gl
