#pragma once
// Internal to renderer/: the GL core of a Renderer (renderer.h). Renderer::Impl owns the OSMesa
// context and every GL object (programs, vertex buffers, the single-sample and multisampled
// framebuffers, the background texture) and runs the passes of one render: upload, the
// single-sample pass or the label pass + boxed multisampled RGB pass, the read-back and the CPU
// post-processing (renderer/readback.h). Renderer::RenderInto (renderer.cc) decides which passes.

#include <array>
#include <chrono>
#include <cstddef>
#include <cstdint>
#include <vector>

#include <Eigen/Core>

#include "renderer/gl_context.h"
#include "renderer/readback.h"
#include "renderer/renderer.h"
#include "renderer/shaders.h"
#include "renderer/sphere_impostors.h"

namespace handfit {
namespace internal {

// Interleaved vertex as uploaded: 28 bytes.
struct GpuVertex {
  float position[3];
  float normal[3];
  uint8_t color_label[4];  // sRGB, label (read as normalised: label / 255)
};
static_assert(sizeof(GpuVertex) == 28);

// Seconds between two time points.
inline double Seconds(std::chrono::steady_clock::time_point a, std::chrono::steady_clock::time_point b) {
  return std::chrono::duration<double>(b - a).count();
}

}  // namespace internal

struct Renderer::Impl {
  static constexpr int kMaxLights = internal::kMaxLights;
  using CameraUniformValues = internal::CameraUniformValues;
  using CameraUniforms = internal::CameraUniforms;
  using LightingUniforms = internal::LightingUniforms;
  using SphereUniforms = internal::SphereUniforms;
  using ReversedDepth = internal::ReversedDepth;
  using GpuVertex = internal::GpuVertex;
  using PixelBox = internal::PixelBox;
  using RowChunks = internal::RowChunks;

  gl::OsMesaContext context;
  // The lit program for each light count 0..kMaxLights, lit per vertex ([0], the default) or per
  // pixel ([1], RendererOptions::lighting_per_pixel), built on first use (Lit).
  struct LitProgram {
    GLuint program = 0;
    CameraUniforms camera;
    LightingUniforms lighting;
  };
  std::array<std::array<LitProgram, 2>, kMaxLights + 1> lit{};
  GLuint label_program = 0;  // same projection, label only
  // Sphere impostors (renderer/sphere_impostors.h): label only, and lit per light count (built
  // on first use, LitSpheres). Without GL 4.0 the spheres are drawn as icospheres instead.
  struct SphereProgram {
    GLuint program = 0;
    CameraUniforms camera;
    LightingUniforms lighting;
    SphereUniforms sphere;
  };
  bool sphere_impostors = false;
  SphereProgram label_spheres;
  std::array<SphereProgram, kMaxLights + 1> lit_spheres{};
  const SphereProgram no_spheres{};  // for draws without spheres (DrawMesh draws none)
  GLuint sphere_vao = 0;
  GLuint sphere_vbo = 0;
  size_t sphere_vbo_capacity_bytes = 0;
  std::vector<internal::SphereQuadVertex> staging_spheres;
  std::vector<float> sample_positions;  // of the multisampled framebuffer, 2 floats per sample
  int drawn_samples = 0;                // its actual sample count
  bool clip_zero_to_one = false;  // glClipControl(GL_LOWER_LEFT, GL_ZERO_TO_ONE) is set
  GLuint background_program = 0;
  GLuint mesh_vao = 0;
  GLuint empty_vao = 0;
  GLuint vbo = 0;
  GLuint ibo = 0;
  size_t vbo_capacity_bytes = 0;
  size_t ibo_capacity_bytes = 0;
  std::vector<Eigen::Vector3i> uploaded_triangles;
  // Edge-only multisampling (renderer/msaa_edges.h): the triangles drawn multisampled, their index
  // buffer, the edge marks and the resolved colour of the edges' box (width wide).
  GLuint ibo_edges = 0;
  size_t ibo_edges_capacity_bytes = 0;
  std::vector<Eigen::Vector3i> edge_triangles;
  std::vector<uint8_t> edge_marks;
  std::vector<uint8_t> edge_msaa_rgb;
  std::vector<GpuVertex> staging_vertices;
  // Single-sample framebuffer: colour+label (RGBA8) and depth (float, read back as camera z).
  GLuint fbo = 0;
  GLuint rb_color = 0;
  GLuint rb_depth = 0;
  // Multisampled framebuffer for the RGB image.
  GLuint fbo_ms = 0;
  GLuint rb_color_ms = 0;
  GLuint rb_depth_ms = 0;
  int fbo_width = 0;
  int fbo_height = 0;
  int samples = 0;
  GLuint background_texture = 0;
  std::vector<uint8_t> background_uploaded_pixels;  // copy of the uploaded image
  int background_uploaded_width = 0;
  int background_uploaded_height = 0;
  std::vector<uint8_t> readback;
  RowChunks post;  // the read-back's CPU post-processing, on this thread and one helper
  // The gradient/image background as GL draws it (RGB, top row first), for the single-sample
  // path: drawn once by DrawBackground and read back, then composited on the CPU into the
  // pixels no mesh fragment reached (alpha = label 0), instead of a full-screen pass per frame.
  std::vector<uint8_t> background_rgb;
  Background::Kind background_rgb_kind = Background::Kind::kSolid;
  std::array<uint8_t, 3> background_rgb_top{}, background_rgb_bottom{};
  std::vector<uint8_t> background_rgb_image;
  int background_rgb_image_width = 0, background_rgb_image_height = 0;
  int background_rgb_width = 0, background_rgb_height = 0;
  bool mesh_has_label_zero = false;  // a mesh fragment with label 0 would look like background

  CameraUniforms label_camera;
  GLint u_bg_mode = -1, u_bg_top = -1, u_bg_bottom = -1, u_bg_offset = -1, u_bg_size = -1, u_bg_image = -1;

  explicit Impl(int msaa_samples);
  ~Impl();
  void SetSamples(int msaa_samples);
  void Resize(int width, int height);
  // The mesh's triangles, and its spheres' impostor quads for this camera.
  void Upload(const Mesh& mesh, const Eigen::Isometry3d& cam_from_world, double near_mm);
  void DrawBackground(const Background& background, int offset_x, int offset_y, int width, int height);
  // The triangles with `program`, then the uploaded sphere quads with `spheres` (when any).
  // edges_only: the triangles of ibo_edges (UploadEdgeTriangles) instead of all.
  void DrawMesh(const Mesh& mesh, GLuint program, const SphereProgram& spheres, bool edges_only = false);
  const LitProgram& Lit(int num_lights, bool per_pixel);
  const SphereProgram& LitSpheres(int num_lights);
  // Sets this frame's uniforms of the label and the lit sphere programs and returns the lit one
  // (no_spheres when nothing was uploaded); lit_samples: the MSAA sample count of the lit pass.
  const SphereProgram& PrepareSpheres(const CameraUniformValues& camera, const Lighting& lighting,
                                      const ReversedDepth& reversed, const Eigen::Isometry3d& cam_from_world,
                                      int lit_samples);
  SphereProgram BuildSphereProgram(int num_lights, bool lit_colour);
  // One render's inputs and decisions, shared by its passes; each pass adds its time.
  struct Frame {
    const Mesh& mesh;
    const CameraIntrinsics& camera;
    const Background& background;
    const RenderOutputs& outputs;
    RenderedView& view;
    const LitProgram& lit;
    const SphereProgram& lit_spheres;
    bool msaa_pass = false;             // RGB multisampled (pass 2), label and depth from pass 1
    bool msaa_boxed = false;            // ... over the mesh's box only
    bool composite_background = false;  // single-sample RGB: background composited on the CPU
    double draw_s = 0.0;
    double readback_s = 0.0;
    int Width() const { return camera.width_px; }
    int Height() const { return camera.height_px; }
    size_t Pixels() const { return static_cast<size_t>(Width()) * Height(); }
  };
  // Reads the single-sample framebuffer (RGBA when `label_rgba`, and depth when wanted). GL row v
  // is image row v, so the buffers come out top row first.
  void ReadSingleSample(Frame& frame, bool label_rgba);
  // Pass 1 of an MSAA render: label and depth, single-sample, unlit; returns the box of pass 2.
  PixelBox LabelPass(Frame& frame);
  // Pass 2: the RGB image, multisampled, over `box`, resolved and read back into `rgb` (the view's
  // size; only the box is written). edges_only: the triangles of edge_triangles instead of all.
  void MsaaRgbPass(Frame& frame, const PixelBox& box, uint8_t* rgb, bool edges_only);
  // Edge-only multisampling after the single-sample pass and its post-processing (view complete):
  // marks the edge pixels, selects and uploads their triangles, draws them multisampled over the
  // edges' box and copies the resolved colour of the edge pixels into view.rgb.
  void EdgeMsaaPass(Frame& frame, const Eigen::Isometry3d& cam_from_world, double near_mm, double r2_max);
  // Uploads edge_triangles into ibo_edges.
  void UploadEdgeTriangles();
  // Without MSAA: one single-sample pass for RGB (lit) or label, and depth.
  void SingleSamplePass(Frame& frame);
  // The CPU post-processing in row chunks: RGBA split into RGB and label, background outside
  // the MSAA box, window depth into camera z.
  void PostProcess(Frame& frame, const PixelBox& box, const ReversedDepth& reversed);
  // Updates background_rgb for this background and size (a GL pass only when either changed).
  // Leaves the single-sample framebuffer bound with undefined contents.
  void CacheBackgroundRgb(const Background& background, int width, int height);
};

}  // namespace handfit
