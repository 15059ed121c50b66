#include "renderer/gl_core.h"

#include <algorithm>
#include <cstring>
#include <mutex>
#include <optional>
#include <stdexcept>
#include <string>

#include "core/check.h"
#include "renderer/msaa_edges.h"

namespace handfit {
namespace {

using internal::CopyBackgroundOutsideBox;
using internal::kBackgroundFragmentShader;
using internal::kBackgroundVertexShader;
using internal::kLabelFragmentMain;
using internal::kLabelVertexMain;
using internal::kPerPixelFragmentMain;
using internal::kPerPixelVertexMain;
using internal::kPerVertexFragmentMain;
using internal::kPerVertexVertexMain;
using internal::kPhongGlsl;
using internal::kProjectGlsl;
using internal::LabelBoundingBox;
using internal::PixelBox;
using internal::PostChunks;
using internal::Seconds;
using internal::ShaderSource;
using internal::SplitRgbaRange;
using internal::WindowDepthToCameraZ;

bool GlVersionAtLeast(int want_major, int want_minor) {
  GLint major = 0, minor = 0;
  glGetIntegerv(GL_MAJOR_VERSION, &major);
  glGetIntegerv(GL_MINOR_VERSION, &minor);
  return major > want_major || (major == want_major && minor >= want_minor);
}

bool HasClipControl() {
  if (GlVersionAtLeast(4, 5)) return true;
  GLint n = 0;
  glGetIntegerv(GL_NUM_EXTENSIONS, &n);
  for (GLint i = 0; i < n; ++i) {
    const GLubyte* e = glGetStringi(GL_EXTENSIONS, static_cast<GLuint>(i));
    if (e != nullptr && std::strcmp(reinterpret_cast<const char*>(e), "GL_ARB_clip_control") == 0) return true;
  }
  return false;
}

constexpr float kZeroRgba[4] = {0, 0, 0, 0};
constexpr float kDepthClear = 0.0f;  // the far plane in the reversed mapping
constexpr GLenum kFirstAttachment = GL_COLOR_ATTACHMENT0;

// The background's top colour, label 0: the clear colour of an RGB pass.
static std::array<float, 4> ClearRgba(const Background& background) {
  return {background.color_top[0] / 255.0f, background.color_top[1] / 255.0f, background.color_top[2] / 255.0f, 0.0f};
}

}  // namespace

Renderer::Impl::Impl(int msaa_samples) : samples(msaa_samples > 1 ? msaa_samples : 0) {
  const gl::CurrentScope current(context);
  const std::string label_vertex = ShaderSource(330, 0, {kProjectGlsl, kLabelVertexMain});
  const std::string label_fragment = ShaderSource(330, 0, {kLabelFragmentMain});
  label_program = gl::BuildProgram(label_vertex.c_str(), label_fragment.c_str(), "label");
  background_program = gl::BuildProgram(kBackgroundVertexShader, kBackgroundFragmentShader, "background");
  label_camera.Locate(label_program);
  u_bg_mode = glGetUniformLocation(background_program, "u_mode");
  u_bg_top = glGetUniformLocation(background_program, "u_top");
  u_bg_bottom = glGetUniformLocation(background_program, "u_bottom");
  u_bg_offset = glGetUniformLocation(background_program, "u_offset");
  u_bg_size = glGetUniformLocation(background_program, "u_size");
  u_bg_image = glGetUniformLocation(background_program, "u_image");

  glGenVertexArrays(1, &mesh_vao);
  glGenVertexArrays(1, &empty_vao);
  glGenBuffers(1, &vbo);
  glGenBuffers(1, &ibo);
  glBindVertexArray(mesh_vao);
  glBindBuffer(GL_ARRAY_BUFFER, vbo);
  glBindBuffer(GL_ELEMENT_ARRAY_BUFFER, ibo);
  glEnableVertexAttribArray(0);
  glEnableVertexAttribArray(1);
  glEnableVertexAttribArray(2);
  glVertexAttribPointer(0, 3, GL_FLOAT, GL_FALSE, sizeof(GpuVertex), reinterpret_cast<void*>(offsetof(GpuVertex, position)));
  glVertexAttribPointer(1, 3, GL_FLOAT, GL_FALSE, sizeof(GpuVertex), reinterpret_cast<void*>(offsetof(GpuVertex, normal)));
  glVertexAttribPointer(2, 4, GL_UNSIGNED_BYTE, GL_TRUE, sizeof(GpuVertex),
                        reinterpret_cast<void*>(offsetof(GpuVertex, color_label)));
  sphere_impostors = GlVersionAtLeast(4, 0);
  if (sphere_impostors) {
    label_spheres = BuildSphereProgram(0, false);
    using internal::SphereQuadVertex;
    glGenVertexArrays(1, &sphere_vao);
    glGenBuffers(1, &sphere_vbo);
    glBindVertexArray(sphere_vao);
    glBindBuffer(GL_ARRAY_BUFFER, sphere_vbo);
    glEnableVertexAttribArray(0);
    glEnableVertexAttribArray(2);
    glEnableVertexAttribArray(3);
    glVertexAttribPointer(0, 3, GL_FLOAT, GL_FALSE, sizeof(SphereQuadVertex),
                          reinterpret_cast<void*>(offsetof(SphereQuadVertex, position)));
    glVertexAttribPointer(2, 4, GL_UNSIGNED_BYTE, GL_TRUE, sizeof(SphereQuadVertex),
                          reinterpret_cast<void*>(offsetof(SphereQuadVertex, color_label)));
    glVertexAttribPointer(3, 4, GL_FLOAT, GL_FALSE, sizeof(SphereQuadVertex),
                          reinterpret_cast<void*>(offsetof(SphereQuadVertex, sphere_in_cam)));
  }
  glBindVertexArray(0);

  glGenTextures(1, &background_texture);
  glBindTexture(GL_TEXTURE_2D, background_texture);
  glTexParameteri(GL_TEXTURE_2D, GL_TEXTURE_MIN_FILTER, GL_NEAREST);
  glTexParameteri(GL_TEXTURE_2D, GL_TEXTURE_MAG_FILTER, GL_NEAREST);

  glGenFramebuffers(1, &fbo);
  glGenRenderbuffers(1, &rb_color);
  glGenRenderbuffers(1, &rb_depth);
  const int requested = samples;
  samples = 0;
  SetSamples(requested);
  // Fixed state. Front faces: the mesh is CCW from outside; with image row v drawn at GL row v
  // the screen is mirrored vertically, so front faces are CW in window coordinates.
  glFrontFace(GL_CW);
  glCullFace(GL_BACK);
  glEnable(GL_CULL_FACE);
  // Reversed depth (ReversedDepth): nearer is greater.
  glDepthFunc(GL_GREATER);
  // libOSMesa does not export the GL 4.5 entry point: look it up.
  const auto clip_control = reinterpret_cast<PFNGLCLIPCONTROLPROC>(OSMesaGetProcAddress("glClipControl"));
  clip_zero_to_one = clip_control != nullptr && HasClipControl();
  if (clip_zero_to_one) clip_control(GL_LOWER_LEFT, GL_ZERO_TO_ONE);
  glPixelStorei(GL_PACK_ALIGNMENT, 1);
  glPixelStorei(GL_UNPACK_ALIGNMENT, 1);
  gl::CheckGlError("renderer setup");
}

Renderer::Impl::~Impl() {
  std::optional<gl::CurrentScope> current;
  try {
    current.emplace(context);
  } catch (...) {
    return;  // the context goes with the OsMesaContext destructor anyway
  }
  for (const std::array<LitProgram, 2>& per_light_count : lit) {
    for (const LitProgram& p : per_light_count) {
      if (p.program != 0) glDeleteProgram(p.program);
    }
  }
  glDeleteProgram(label_program);
  if (label_spheres.program != 0) glDeleteProgram(label_spheres.program);
  for (const SphereProgram& p : lit_spheres) {
    if (p.program != 0) glDeleteProgram(p.program);
  }
  if (sphere_vao != 0) glDeleteVertexArrays(1, &sphere_vao);
  if (sphere_vbo != 0) glDeleteBuffers(1, &sphere_vbo);
  glDeleteProgram(background_program);
  glDeleteVertexArrays(1, &mesh_vao);
  glDeleteVertexArrays(1, &empty_vao);
  glDeleteBuffers(1, &vbo);
  glDeleteBuffers(1, &ibo);
  if (ibo_edges != 0) glDeleteBuffers(1, &ibo_edges);
  glDeleteTextures(1, &background_texture);
  glDeleteFramebuffers(1, &fbo);
  glDeleteRenderbuffers(1, &rb_color);
  glDeleteRenderbuffers(1, &rb_depth);
  if (fbo_ms != 0) {
    glDeleteFramebuffers(1, &fbo_ms);
    glDeleteRenderbuffers(1, &rb_color_ms);
    glDeleteRenderbuffers(1, &rb_depth_ms);
  }
}

void Renderer::Impl::SetSamples(int msaa_samples) {
  const int wanted = msaa_samples > 1 ? msaa_samples : 0;
  if (wanted == samples) return;
  if (wanted > 0) {
    GLint max_samples = 0;
    glGetIntegerv(GL_MAX_SAMPLES, &max_samples);
    HANDFIT_CHECK(wanted <= max_samples,
                  "renderer: msaa_samples " << wanted << " above this GL's maximum " << max_samples);
    if (fbo_ms == 0) {
      glGenFramebuffers(1, &fbo_ms);
      glGenRenderbuffers(1, &rb_color_ms);
      glGenRenderbuffers(1, &rb_depth_ms);
    }
  }
  samples = wanted;
  fbo_width = 0;  // reallocate on the next frame
  fbo_height = 0;
}

void Renderer::Impl::Resize(int width, int height) {
  if (width == fbo_width && height == fbo_height) return;
  GLint max_size = 0;
  glGetIntegerv(GL_MAX_RENDERBUFFER_SIZE, &max_size);
  HANDFIT_CHECK(width <= max_size && height <= max_size,
                "renderer: image " << width << "x" << height << " above the GL maximum " << max_size);
  glBindRenderbuffer(GL_RENDERBUFFER, rb_color);
  glRenderbufferStorage(GL_RENDERBUFFER, GL_RGBA8, width, height);
  glBindRenderbuffer(GL_RENDERBUFFER, rb_depth);
  glRenderbufferStorage(GL_RENDERBUFFER, GL_DEPTH_COMPONENT32F, width, height);
  glBindFramebuffer(GL_FRAMEBUFFER, fbo);
  glFramebufferRenderbuffer(GL_FRAMEBUFFER, GL_COLOR_ATTACHMENT0, GL_RENDERBUFFER, rb_color);
  glFramebufferRenderbuffer(GL_FRAMEBUFFER, GL_DEPTH_ATTACHMENT, GL_RENDERBUFFER, rb_depth);
  GLenum status = glCheckFramebufferStatus(GL_FRAMEBUFFER);
  if (status != GL_FRAMEBUFFER_COMPLETE) {
    throw std::runtime_error(StrCat("renderer: framebuffer incomplete (status 0x", std::hex, status, ")"));
  }
  if (samples > 0) {
    glBindRenderbuffer(GL_RENDERBUFFER, rb_color_ms);
    glRenderbufferStorageMultisample(GL_RENDERBUFFER, samples, GL_RGBA8, width, height);
    glBindRenderbuffer(GL_RENDERBUFFER, rb_depth_ms);
    glRenderbufferStorageMultisample(GL_RENDERBUFFER, samples, GL_DEPTH_COMPONENT32F, width, height);
    glBindFramebuffer(GL_FRAMEBUFFER, fbo_ms);
    glFramebufferRenderbuffer(GL_FRAMEBUFFER, GL_COLOR_ATTACHMENT0, GL_RENDERBUFFER, rb_color_ms);
    glFramebufferRenderbuffer(GL_FRAMEBUFFER, GL_DEPTH_ATTACHMENT, GL_RENDERBUFFER, rb_depth_ms);
    status = glCheckFramebufferStatus(GL_FRAMEBUFFER);
    if (status != GL_FRAMEBUFFER_COMPLETE) {
      throw std::runtime_error(StrCat("renderer: multisampled framebuffer incomplete (status 0x", std::hex, status, ")"));
    }
    // The sphere impostors test coverage at the sample positions themselves.
    glGetIntegerv(GL_SAMPLES, &drawn_samples);
    HANDFIT_CHECK(drawn_samples >= 1 && drawn_samples <= 16,
                  "renderer: multisampled framebuffer has " << drawn_samples << " samples (sphere impostors: 1-16)");
    sample_positions.assign(2 * static_cast<size_t>(drawn_samples), 0.0f);
    for (int i = 0; i < drawn_samples; ++i) glGetMultisamplefv(GL_SAMPLE_POSITION, i, &sample_positions[2 * i]);
  }
  fbo_width = width;
  fbo_height = height;
  gl::CheckGlError("framebuffer resize");
}

void Renderer::Impl::Upload(const Mesh& mesh, const Eigen::Isometry3d& cam_from_world, double near_mm) {
  const size_t n = mesh.positions.size();
  staging_vertices.resize(n);
  for (size_t i = 0; i < n; ++i) {
    GpuVertex& g = staging_vertices[i];
    std::memcpy(g.position, mesh.positions[i].data(), sizeof(g.position));
    std::memcpy(g.normal, mesh.normals[i].data(), sizeof(g.normal));
    g.color_label[0] = mesh.colors[i][0];
    g.color_label[1] = mesh.colors[i][1];
    g.color_label[2] = mesh.colors[i][2];
    g.color_label[3] = mesh.labels[i];
  }
  mesh_has_label_zero = std::find(mesh.labels.begin(), mesh.labels.end(), uint8_t{0}) != mesh.labels.end();
  glBindVertexArray(mesh_vao);
  const size_t vbytes = n * sizeof(GpuVertex);
  glBindBuffer(GL_ARRAY_BUFFER, vbo);
  if (vbytes > vbo_capacity_bytes) {
    vbo_capacity_bytes = std::max(vbytes, vbo_capacity_bytes * 3 / 2);
    glBufferData(GL_ARRAY_BUFFER, static_cast<GLsizeiptr>(vbo_capacity_bytes), nullptr, GL_STREAM_DRAW);
  }
  if (vbytes > 0) glBufferSubData(GL_ARRAY_BUFFER, 0, static_cast<GLsizeiptr>(vbytes), staging_vertices.data());
  // Topology rarely changes between frames: upload indices only when they do.
  const size_t ibytes = mesh.triangles.size() * sizeof(Eigen::Vector3i);
  static_assert(sizeof(Eigen::Vector3i) == 3 * sizeof(GLint));
  const bool same = uploaded_triangles.size() == mesh.triangles.size() &&
                    (ibytes == 0 || std::memcmp(uploaded_triangles.data(), mesh.triangles.data(), ibytes) == 0);
  if (!same) {
    if (ibytes > ibo_capacity_bytes) {
      ibo_capacity_bytes = std::max(ibytes, ibo_capacity_bytes * 3 / 2);
      glBufferData(GL_ELEMENT_ARRAY_BUFFER, static_cast<GLsizeiptr>(ibo_capacity_bytes), nullptr, GL_STATIC_DRAW);
    }
    if (ibytes > 0) glBufferSubData(GL_ELEMENT_ARRAY_BUFFER, 0, static_cast<GLsizeiptr>(ibytes), mesh.triangles.data());
    uploaded_triangles = mesh.triangles;
  }
  staging_spheres.clear();
  if (!mesh.spheres.empty()) {
    HANDFIT_CHECK(sphere_impostors, "renderer: exact spheres need GL 4.0 (tessellate them first)");
    internal::AppendSphereQuads(mesh.spheres, cam_from_world, near_mm, &staging_spheres);
    mesh_has_label_zero = mesh_has_label_zero || std::any_of(mesh.spheres.begin(), mesh.spheres.end(),
                                                             [](const MeshSphere& s) { return s.label == 0; });
    const size_t sbytes = staging_spheres.size() * sizeof(internal::SphereQuadVertex);
    glBindVertexArray(sphere_vao);
    glBindBuffer(GL_ARRAY_BUFFER, sphere_vbo);
    if (sbytes > sphere_vbo_capacity_bytes) {
      sphere_vbo_capacity_bytes = std::max(sbytes, sphere_vbo_capacity_bytes * 3 / 2);
      glBufferData(GL_ARRAY_BUFFER, static_cast<GLsizeiptr>(sphere_vbo_capacity_bytes), nullptr, GL_STREAM_DRAW);
    }
    if (sbytes > 0) glBufferSubData(GL_ARRAY_BUFFER, 0, static_cast<GLsizeiptr>(sbytes), staging_spheres.data());
  }
}

void Renderer::Impl::DrawBackground(const Background& background, int offset_x, int offset_y, int width, int height) {
  if (background.kind == Background::Kind::kSolid) return;  // the clear colour does it
  glUseProgram(background_program);
  glUniform1i(u_bg_mode, background.kind == Background::Kind::kImage ? 1 : 0);
  const auto to_float = [](const std::array<uint8_t, 3>& c) {
    return std::array<float, 3>{c[0] / 255.0f, c[1] / 255.0f, c[2] / 255.0f};
  };
  const std::array<float, 3> top = to_float(background.color_top);
  const std::array<float, 3> bottom = to_float(background.color_bottom);
  glUniform3fv(u_bg_top, 1, top.data());
  glUniform3fv(u_bg_bottom, 1, bottom.data());
  glUniform2i(u_bg_offset, offset_x, offset_y);
  if (background.kind == Background::Kind::kImage) {
    HANDFIT_CHECK(!background.image.Empty(), "renderer: image background without an image");
    glActiveTexture(GL_TEXTURE0);
    glBindTexture(GL_TEXTURE_2D, background_texture);
    // Re-upload when the image differs from the uploaded one (compared by content: an address
    // can be reused by a different image).
    if (background_uploaded_width != background.image.width || background_uploaded_height != background.image.height ||
        background_uploaded_pixels != background.image.data) {
      // Texture row r = image row r (top first), matching GL row = image row.
      glTexImage2D(GL_TEXTURE_2D, 0, GL_RGB8, background.image.width, background.image.height, 0, GL_RGB,
                   GL_UNSIGNED_BYTE, background.image.data.data());
      background_uploaded_pixels = background.image.data;
      background_uploaded_width = background.image.width;
      background_uploaded_height = background.image.height;
    }
    glUniform1i(u_bg_image, 0);
    // Nearest resize to the output: the shader clamps; sample by scaling in the shader would be
    // nicer, but a background image the size of the view is the documented use.
    glUniform2i(u_bg_size, std::min(width, background.image.width), std::min(height, background.image.height));
  } else {
    glUniform2i(u_bg_size, width, height);
  }
  glDisable(GL_DEPTH_TEST);
  glDisable(GL_CULL_FACE);
  glDepthMask(GL_FALSE);
  glBindVertexArray(empty_vao);
  glDrawArrays(GL_TRIANGLES, 0, 3);
  glDepthMask(GL_TRUE);
}

const Renderer::Impl::LitProgram& Renderer::Impl::Lit(int num_lights, bool per_pixel) {
  HANDFIT_CHECK(num_lights >= 0 && num_lights <= kMaxLights, "renderer: " << num_lights << " lights, at most " << kMaxLights);
  LitProgram& p = lit[static_cast<size_t>(num_lights)][per_pixel ? 1 : 0];
  if (p.program != 0) return p;
  // Compilation stays serialised, as in the constructor (the context is current).
  std::lock_guard<std::mutex> lock(gl::GlMutex());
  const std::string vertex =
      ShaderSource(330, num_lights, {kProjectGlsl, kPhongGlsl, per_pixel ? kPerPixelVertexMain : kPerVertexVertexMain});
  const std::string fragment =
      ShaderSource(330, num_lights, {kPhongGlsl, per_pixel ? kPerPixelFragmentMain : kPerVertexFragmentMain});
  p.program = gl::BuildProgram(vertex.c_str(), fragment.c_str(), per_pixel ? "lit per pixel" : "lit per vertex");
  p.camera.Locate(p.program);
  p.lighting.Locate(p.program);
  return p;
}

void Renderer::Impl::CacheBackgroundRgb(const Background& background, int width, int height) {
  const bool is_image = background.kind == Background::Kind::kImage;
  if (background_rgb_width == width && background_rgb_height == height && background_rgb_kind == background.kind &&
      background_rgb_top == background.color_top && background_rgb_bottom == background.color_bottom &&
      (!is_image || (background_rgb_image_width == background.image.width &&
                     background_rgb_image_height == background.image.height &&
                     background_rgb_image == background.image.data))) {
    return;
  }
  glBindFramebuffer(GL_FRAMEBUFFER, fbo);
  glViewport(0, 0, width, height);
  glDrawBuffers(1, &kFirstAttachment);
  const std::array<float, 4> clear_rgba = ClearRgba(background);
  glClearBufferfv(GL_COLOR, 0, clear_rgba.data());
  DrawBackground(background, 0, 0, width, height);
  const size_t npix = static_cast<size_t>(width) * height;
  readback.resize(npix * 4);
  glReadBuffer(GL_COLOR_ATTACHMENT0);
  glReadPixels(0, 0, width, height, GL_RGBA, GL_UNSIGNED_BYTE, readback.data());
  gl::CheckGlError("background");
  background_rgb.resize(npix * 3);
  for (size_t i = 0; i < npix; ++i) std::memcpy(&background_rgb[3 * i], &readback[4 * i], 3);
  background_rgb_kind = background.kind;
  background_rgb_top = background.color_top;
  background_rgb_bottom = background.color_bottom;
  background_rgb_image = is_image ? background.image.data : std::vector<uint8_t>();
  background_rgb_image_width = is_image ? background.image.width : 0;
  background_rgb_image_height = is_image ? background.image.height : 0;
  background_rgb_width = width;
  background_rgb_height = height;
}

void Renderer::Impl::DrawMesh(const Mesh& mesh, GLuint program, const SphereProgram& spheres, bool edges_only) {
  glEnable(GL_DEPTH_TEST);
  glEnable(GL_CULL_FACE);
  glUseProgram(program);
  glBindVertexArray(mesh_vao);
  if (edges_only) {
    // The element buffer is the VAO's: switched for this draw, then back.
    glBindBuffer(GL_ELEMENT_ARRAY_BUFFER, ibo_edges);
    glDrawElements(GL_TRIANGLES, static_cast<GLsizei>(edge_triangles.size() * 3), GL_UNSIGNED_INT, nullptr);
    glBindBuffer(GL_ELEMENT_ARRAY_BUFFER, ibo);
  } else {
    glDrawElements(GL_TRIANGLES, static_cast<GLsizei>(mesh.triangles.size() * 3), GL_UNSIGNED_INT, nullptr);
  }
  if (staging_spheres.empty()) return;
  glDisable(GL_CULL_FACE);  // the quads' winding is arbitrary
  glUseProgram(spheres.program);
  glBindVertexArray(sphere_vao);
  glDrawArrays(GL_TRIANGLES, 0, static_cast<GLsizei>(staging_spheres.size()));
}

const Renderer::Impl::SphereProgram& Renderer::Impl::PrepareSpheres(const CameraUniformValues& camera,
                                                                   const Lighting& lighting,
                                                                   const ReversedDepth& reversed,
                                                                   const Eigen::Isometry3d& cam_from_world,
                                                                   int lit_samples) {
  if (staging_spheres.empty()) return no_spheres;
  glUseProgram(label_spheres.program);
  label_spheres.camera.Set(camera);
  label_spheres.sphere.Set(0, sample_positions, reversed, cam_from_world);
  const SphereProgram& lit_program = LitSpheres(static_cast<int>(lighting.lights.size()));
  glUseProgram(lit_program.program);
  lit_program.camera.Set(camera);
  lit_program.lighting.Set(lighting, cam_from_world);
  lit_program.sphere.Set(lit_samples, sample_positions, reversed, cam_from_world);
  return lit_program;
}

Renderer::Impl::SphereProgram Renderer::Impl::BuildSphereProgram(int num_lights, bool lit_colour) {
  const std::string vertex = ShaderSource(400, num_lights, {kProjectGlsl, internal::kSphereVertexMain});
  const std::string fragment =
      lit_colour ? ShaderSource(400, num_lights, {"#define SPHERE_LIT\n", kPhongGlsl, internal::kSphereFragmentMain})
                 : ShaderSource(400, num_lights, {internal::kSphereFragmentMain});
  SphereProgram p;
  p.program = gl::BuildProgram(vertex.c_str(), fragment.c_str(), lit_colour ? "lit spheres" : "label spheres");
  p.camera.Locate(p.program);
  p.lighting.Locate(p.program);
  p.sphere.Locate(p.program);
  return p;
}

const Renderer::Impl::SphereProgram& Renderer::Impl::LitSpheres(int num_lights) {
  HANDFIT_CHECK(num_lights >= 0 && num_lights <= kMaxLights, "renderer: " << num_lights << " lights, at most " << kMaxLights);
  SphereProgram& p = lit_spheres[static_cast<size_t>(num_lights)];
  if (p.program != 0) return p;
  std::lock_guard<std::mutex> lock(gl::GlMutex());
  p = BuildSphereProgram(num_lights, true);
  return p;
}
void Renderer::Impl::ReadSingleSample(Frame& frame, bool label_rgba) {
  glBindFramebuffer(GL_READ_FRAMEBUFFER, fbo);
  if (label_rgba) {
    readback.resize(frame.Pixels() * 4);  // (CacheBackgroundRgb leaves it this size)
    glReadBuffer(GL_COLOR_ATTACHMENT0);
    glReadPixels(0, 0, frame.Width(), frame.Height(), GL_RGBA, GL_UNSIGNED_BYTE, readback.data());
  }
  if (frame.outputs.depth) {
    glReadPixels(0, 0, frame.Width(), frame.Height(), GL_DEPTH_COMPONENT, GL_FLOAT, frame.view.depth_mm.data.data());
  }
  gl::CheckGlError("read-back");
}

PixelBox Renderer::Impl::LabelPass(Frame& frame) {
  using Clock = std::chrono::steady_clock;
  const Clock::time_point p0 = Clock::now();
  // The label is the alpha of the colour attachment. First, so that its read-back gives the box.
  glBindFramebuffer(GL_FRAMEBUFFER, fbo);
  glDrawBuffers(1, &kFirstAttachment);
  glClearBufferfv(GL_COLOR, 0, kZeroRgba);
  glClearBufferfv(GL_DEPTH, 0, &kDepthClear);
  DrawMesh(frame.mesh, label_program, label_spheres);
  glFinish();
  gl::CheckGlError("draw");
  const Clock::time_point p1 = Clock::now();
  frame.draw_s += Seconds(p0, p1);
  ReadSingleSample(frame, true);
  const PixelBox box = frame.msaa_boxed
                           ? LabelBoundingBox(readback.data(), frame.Width(), frame.Height(), kMsaaBoxMarginPx)
                           : PixelBox{0, 0, frame.Width(), frame.Height()};
  frame.readback_s += Seconds(p1, Clock::now());
  return box;
}

void Renderer::Impl::UploadEdgeTriangles() {
  if (ibo_edges == 0) glGenBuffers(1, &ibo_edges);
  glBindVertexArray(empty_vao);  // not to change mesh_vao's element buffer
  glBindBuffer(GL_ELEMENT_ARRAY_BUFFER, ibo_edges);
  const size_t bytes = edge_triangles.size() * sizeof(Eigen::Vector3i);
  if (bytes > ibo_edges_capacity_bytes) {
    ibo_edges_capacity_bytes = std::max(bytes, ibo_edges_capacity_bytes * 3 / 2);
    glBufferData(GL_ELEMENT_ARRAY_BUFFER, static_cast<GLsizeiptr>(ibo_edges_capacity_bytes), nullptr, GL_STREAM_DRAW);
  }
  if (bytes > 0) glBufferSubData(GL_ELEMENT_ARRAY_BUFFER, 0, static_cast<GLsizeiptr>(bytes), edge_triangles.data());
}

void Renderer::Impl::MsaaRgbPass(Frame& frame, const PixelBox& box, uint8_t* rgb, bool edges_only) {
  using Clock = std::chrono::steady_clock;
  if (box.Empty()) return;
  const Clock::time_point p0 = Clock::now();
  // Scissored to the box: the clears, the draws and the resolve into the single-sample colour
  // attachment (whose label pass 1 has already read).
  const std::array<float, 4> clear_rgba = ClearRgba(frame.background);
  glEnable(GL_SCISSOR_TEST);
  glScissor(box.x0, box.y0, box.Width(), box.Height());
  glBindFramebuffer(GL_FRAMEBUFFER, fbo_ms);
  glDrawBuffers(1, &kFirstAttachment);
  glClearBufferfv(GL_COLOR, 0, clear_rgba.data());
  glClearBufferfv(GL_DEPTH, 0, &kDepthClear);
  DrawBackground(frame.background, 0, 0, frame.Width(), frame.Height());
  DrawMesh(frame.mesh, frame.lit.program, frame.lit_spheres, edges_only);
  glBindFramebuffer(GL_READ_FRAMEBUFFER, fbo_ms);
  glBindFramebuffer(GL_DRAW_FRAMEBUFFER, fbo);
  glReadBuffer(GL_COLOR_ATTACHMENT0);
  glDrawBuffers(1, &kFirstAttachment);
  glBlitFramebuffer(box.x0, box.y0, box.x1, box.y1, box.x0, box.y0, box.x1, box.y1, GL_COLOR_BUFFER_BIT, GL_NEAREST);
  glDisable(GL_SCISSOR_TEST);
  glFinish();
  gl::CheckGlError("draw");
  const Clock::time_point p1 = Clock::now();
  frame.draw_s += Seconds(p0, p1);
  glBindFramebuffer(GL_READ_FRAMEBUFFER, fbo);
  glReadBuffer(GL_COLOR_ATTACHMENT0);
  glPixelStorei(GL_PACK_ROW_LENGTH, frame.Width());
  glReadPixels(box.x0, box.y0, box.Width(), box.Height(), GL_RGB, GL_UNSIGNED_BYTE,
               rgb + 3 * (static_cast<size_t>(box.y0) * frame.Width() + box.x0));
  glPixelStorei(GL_PACK_ROW_LENGTH, 0);
  gl::CheckGlError("read-back");
  frame.readback_s += Seconds(p1, Clock::now());
}

void Renderer::Impl::SingleSamplePass(Frame& frame) {
  using Clock = std::chrono::steady_clock;
  const Clock::time_point p0 = Clock::now();
  const bool rgb = frame.outputs.rgb;
  const std::array<float, 4> clear_rgba = ClearRgba(frame.background);
  glBindFramebuffer(GL_FRAMEBUFFER, fbo);
  glDrawBuffers(1, &kFirstAttachment);
  glClearBufferfv(GL_COLOR, 0, rgb ? clear_rgba.data() : kZeroRgba);
  glClearBufferfv(GL_DEPTH, 0, &kDepthClear);
  if (rgb && !frame.composite_background) DrawBackground(frame.background, 0, 0, frame.Width(), frame.Height());
  DrawMesh(frame.mesh, rgb ? frame.lit.program : label_program, rgb ? frame.lit_spheres : label_spheres);
  glFinish();
  gl::CheckGlError("draw");
  const Clock::time_point p1 = Clock::now();
  frame.draw_s += Seconds(p0, p1);
  ReadSingleSample(frame, rgb || frame.outputs.mask);
  frame.readback_s += Seconds(p1, Clock::now());
}

void Renderer::Impl::PostProcess(Frame& frame, const PixelBox& box, const ReversedDepth& reversed) {
  // Single-sample: RGBA -> RGB (+ background composite) and label. MSAA: the label from pass 1's
  // RGBA; RGB outside the box from the cached background (boxed) or, whole view, already
  // complete from the read-back.
  const RenderOutputs& outputs = frame.outputs;
  const uint8_t* src = outputs.rgb || outputs.mask ? readback.data() : nullptr;
  uint8_t* rgb = outputs.rgb ? frame.view.rgb.data.data() : nullptr;
  uint8_t* mask = outputs.mask ? frame.view.mask.data.data() : nullptr;
  const uint8_t* bg = frame.composite_background || frame.msaa_boxed ? background_rgb.data() : nullptr;
  float* depth = outputs.depth ? frame.view.depth_mm.data.data() : nullptr;
  const int width = frame.Width();
  const size_t row = static_cast<size_t>(width);
  const RowChunks::Fn rows_fn = [&](int row_begin, int row_end) {
    const size_t begin = row * static_cast<size_t>(row_begin);
    const size_t end = row * static_cast<size_t>(row_end);
    if (frame.msaa_pass) {
      if (mask != nullptr) SplitRgbaRange(src, nullptr, mask, nullptr, begin, end);
      if (frame.msaa_boxed) CopyBackgroundOutsideBox(bg, rgb, width, box, row_begin, row_end);
    } else if (src != nullptr) {
      SplitRgbaRange(src, rgb, mask, bg, begin, end);
    }
    if (depth != nullptr) WindowDepthToCameraZ(depth, reversed.a, reversed.b, begin, end);
  };
  post.Run(frame.Height(), PostChunks(frame.Pixels()), rows_fn);
}

void Renderer::Impl::EdgeMsaaPass(Frame& frame, const Eigen::Isometry3d& cam_from_world, double near_mm,
                                  double r2_max) {
  using Clock = std::chrono::steady_clock;
  const Clock::time_point t0 = Clock::now();
  RenderedView& view = frame.view;
  const int width = frame.Width();
  const PixelBox edge_box = internal::MarkEdgePixels(view.mask.data.data(), view.depth_mm.data.data(), width,
                                                     frame.Height(), internal::kMsaaEdgeDepthStepMm, &edge_marks);
  if (edge_box.Empty()) {
    frame.readback_s += Seconds(t0, Clock::now());
    return;
  }
  edge_triangles.clear();
  internal::SelectEdgeTriangles(frame.mesh, frame.camera, cam_from_world, near_mm, r2_max, edge_marks, edge_box,
                                &edge_triangles);
  UploadEdgeTriangles();
  edge_msaa_rgb.resize(frame.Pixels() * 3);
  frame.readback_s += Seconds(t0, Clock::now());
  // A pixel's resolve depends on its own samples only: the edges' box is enough.
  MsaaRgbPass(frame, edge_box, edge_msaa_rgb.data(), true);
  const Clock::time_point t1 = Clock::now();
  internal::CopyEdgePixels(edge_msaa_rgb.data(), edge_marks, width, edge_box, view.rgb.data.data());
  frame.readback_s += Seconds(t1, Clock::now());
}

}  // namespace handfit
