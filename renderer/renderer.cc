#include "renderer/renderer.h"

#include <algorithm>
#include <chrono>
#include <cmath>
#include <cstring>
#include <mutex>
#include <stdexcept>

#include <glm/gtc/type_ptr.hpp>
#include <glm/mat4x4.hpp>
#include <opencv2/core.hpp>
#include <opencv2/imgcodecs.hpp>
#include <opencv2/imgproc.hpp>  // cvtColor

#include "core/check.h"
#include "renderer/gl_context.h"

namespace handfit {
namespace {

// The one Eigen -> GLM conversion: GL-side matrices are glm::mat4 (column-major, float), the
// rest of the project computes in double with Eigen.
glm::mat4 ToGlm(const Eigen::Matrix4d& m) {
  glm::mat4 out(1.0f);
  for (int col = 0; col < 4; ++col) {
    for (int row = 0; row < 4; ++row) out[col][row] = static_cast<float>(m(row, col));
  }
  return out;
}

}  // namespace
}  // namespace handfit

namespace handfit {
namespace {

constexpr int kMaxLights = 4;

// Interleaved vertex as uploaded: 28 bytes.
struct GpuVertex {
  float position[3];
  float normal[3];
  uint8_t color_label[4];  // sRGB, label (read as normalised: label / 255)
};
static_assert(sizeof(GpuVertex) == 28);

const char* kMeshVertexShader = R"(#version 330 core
layout(location = 0) in vec3 a_position;
layout(location = 1) in vec3 a_normal;
layout(location = 2) in vec4 a_color_label;
uniform mat4 u_cam_from_world;
uniform mat4 u_clip_from_cam;  // GlProjectionFromK
uniform int u_distort;         // 1: apply lens distortion per vertex
uniform vec4 u_k;              // fx, fy, cx, cy
uniform vec2 u_size;           // width, height
uniform float u_dist[5];       // k1, k2, p1, p2, k3
uniform float u_r2_max;        // radial term clamped beyond this r^2 (where the polynomial folds)
out vec3 v_position;
out vec3 v_normal;
out vec3 v_color;
flat out float v_label;
out float v_z_cam;
void main() {
  v_position = a_position;
  v_normal = a_normal;
  v_color = a_color_label.rgb;
  v_label = a_color_label.a;
  vec4 cam = u_cam_from_world * vec4(a_position, 1.0);
  v_z_cam = cam.z;
  vec4 clip = u_clip_from_cam * cam;
  if (u_distort == 1 && cam.z > 0.0) {
    // OpenCV's distortion of the normalised coordinates, then K, then pixel -> NDC exactly as
    // GlProjectionFromK does; multiplied by w = z to stay a homogeneous clip position.
    vec2 xy = cam.xy / cam.z;
    float r2 = dot(xy, xy);
    float rc = min(r2, u_r2_max);
    float radial = 1.0 + rc * (u_dist[0] + rc * (u_dist[1] + rc * u_dist[4]));
    vec2 d = xy * radial + vec2(2.0 * u_dist[2] * xy.x * xy.y + u_dist[3] * (r2 + 2.0 * xy.x * xy.x),
                                u_dist[2] * (r2 + 2.0 * xy.y * xy.y) + 2.0 * u_dist[3] * xy.x * xy.y);
    vec2 px = u_k.xy * d + u_k.zw;
    vec2 ndc = (2.0 * px + 1.0) / u_size - 1.0;
    clip.xy = ndc * cam.z;
  }
  gl_Position = clip;
}
)";

const char* kMeshFragmentShader = R"(#version 330 core
in vec3 v_position;
in vec3 v_normal;
in vec3 v_color;
flat in float v_label;
in float v_z_cam;
uniform vec3 u_cam_center;
uniform int u_num_lights;
uniform vec3 u_light_dir[4];
uniform vec3 u_light_rgb[4];
uniform float u_ambient;
uniform vec2 u_skin_specular;    // strength, shininess
uniform vec2 u_marker_specular;
layout(location = 0) out vec4 o_color_label;
layout(location = 1) out vec4 o_depth_bits;  // the float's 32 bits in an RGBA8 attachment
void main() {
  vec3 n = normalize(v_normal);
  vec3 v = normalize(u_cam_center - v_position);
  if (dot(n, v) < 0.0) n = -n;
  vec3 albedo = pow(v_color, vec3(2.2));
  vec2 spec = v_label > 1.5 / 255.0 ? u_marker_specular : u_skin_specular;
  vec3 c = albedo * u_ambient;
  for (int i = 0; i < u_num_lights; ++i) {
    vec3 l = u_light_dir[i];
    float nl = max(dot(n, l), 0.0);
    vec3 r = reflect(-l, n);
    float s = nl > 0.0 ? pow(max(dot(r, v), 0.0), spec.y) : 0.0;
    c += u_light_rgb[i] * (albedo * nl + spec.x * s);
  }
  o_color_label = vec4(pow(clamp(c, 0.0, 1.0), vec3(1.0 / 2.2)), v_label);
  uint b = floatBitsToUint(v_z_cam);
  o_depth_bits = vec4(uvec4(b, b >> 8u, b >> 16u, b >> 24u) & uvec4(255u)) / 255.0;
}
)";

// Full-screen triangle for gradient and image backgrounds (label 0, depth 0).
const char* kBackgroundVertexShader = R"(#version 330 core
void main() {
  vec2 p = vec2(float((gl_VertexID & 1) * 4 - 1), float((gl_VertexID & 2) * 2 - 1));
  gl_Position = vec4(p, 0.0, 1.0);
}
)";

const char* kBackgroundFragmentShader = R"(#version 330 core
uniform int u_mode;            // 0 gradient, 1 image
uniform vec3 u_top;
uniform vec3 u_bottom;
uniform ivec2 u_offset;        // output pixel (0, 0) sits at this render pixel
uniform ivec2 u_size;          // output size
uniform sampler2D u_image;
layout(location = 0) out vec4 o_color_label;
layout(location = 1) out vec4 o_depth_bits;
void main() {
  ivec2 p = ivec2(gl_FragCoord.xy) - u_offset;   // GL row = image row (see renderer.h)
  if (u_mode == 0) {
    float t = clamp((float(p.y) + 0.5) / float(u_size.y), 0.0, 1.0);
    o_color_label = vec4(mix(u_top, u_bottom, t), 0.0);
  } else {
    ivec2 q = clamp(p, ivec2(0), u_size - 1);
    o_color_label = vec4(texelFetch(u_image, q, 0).rgb, 0.0);
  }
  o_depth_bits = vec4(0.0);
}
)";

double Seconds(std::chrono::steady_clock::time_point a, std::chrono::steady_clock::time_point b) {
  return std::chrono::duration<double>(b - a).count();
}

void CheckMesh(const Mesh& mesh) {
  const size_t n = mesh.positions.size();
  HANDFIT_CHECK(mesh.normals.size() == n && mesh.colors.size() == n && mesh.labels.size() == n,
                "renderer: mesh has " << n << " positions but " << mesh.normals.size() << " normals, "
                                      << mesh.colors.size() << " colors, " << mesh.labels.size() << " labels");
  for (size_t t = 0; t < mesh.triangles.size(); ++t) {
    const Eigen::Vector3i& tri = mesh.triangles[t];
    for (int k = 0; k < 3; ++k) {
      HANDFIT_CHECK(tri[k] >= 0 && static_cast<size_t>(tri[k]) < n,
                    "renderer: triangle " << t << " has vertex index " << tri[k] << " outside [0, " << n << ")");
    }
  }
}

// Largest r^2 up to which r * (1 + k1 r^2 + k2 r^4 + k3 r^6) increases (the radial polynomial
// folds back beyond), capped at 4 (76 deg off-axis, far outside any view we render).
double RadialMonotoneLimitR2(const CameraIntrinsics& camera) {
  const auto& [k1, k2, p1, p2, k3] = camera.distortion;
  (void)p1;
  (void)p2;
  constexpr double kCapR2 = 4.0;
  constexpr int kSteps = 4000;
  for (int i = 1; i <= kSteps; ++i) {
    const double r2 = kCapR2 * i / kSteps;
    // d/dr [r (1 + k1 r^2 + k2 r^4 + k3 r^6)] = 1 + 3 k1 r^2 + 5 k2 r^4 + 7 k3 r^6
    if (1 + r2 * (3 * k1 + r2 * (5 * k2 + r2 * 7 * k3)) <= 0.05) return kCapR2 * (i - 1) / kSteps;
  }
  return kCapR2;
}

}  // namespace

void Lighting::Check() const {
  HANDFIT_CHECK(lights.size() <= kMaxLights, "lighting: at most " << kMaxLights << " lights, got " << lights.size());
  for (size_t i = 0; i < lights.size(); ++i) {
    const DirectionalLight& l = lights[i];
    HANDFIT_CHECK(l.direction_to_light_in_world.allFinite() && l.direction_to_light_in_world.norm() > 1e-9,
                  "lighting: light " << i << " has a zero or non-finite direction");
    HANDFIT_CHECK(std::isfinite(l.intensity) && l.intensity >= 0,
                  "lighting: light " << i << " intensity " << l.intensity << " must be >= 0");
    for (double c : l.color) {
      HANDFIT_CHECK(std::isfinite(c) && c >= 0, "lighting: light " << i << " colour component " << c << " must be >= 0");
    }
  }
  const auto non_negative = [](double x) { return std::isfinite(x) && x >= 0; };
  HANDFIT_CHECK(non_negative(ambient), "lighting: ambient " << ambient << " must be >= 0");
  HANDFIT_CHECK(non_negative(skin_specular) && non_negative(marker_specular),
                "lighting: specular strengths must be >= 0 (skin " << skin_specular << ", marker " << marker_specular
                                                                    << ")");
  HANDFIT_CHECK(std::isfinite(skin_shininess) && skin_shininess >= 1 && std::isfinite(marker_shininess) &&
                    marker_shininess >= 1,
                "lighting: shininess must be >= 1 (skin " << skin_shininess << ", marker " << marker_shininess << ")");
}

void RendererOptions::Check() const {
  HANDFIT_CHECK(msaa_samples >= 0 && msaa_samples <= 16,
                "renderer: msaa_samples " << msaa_samples << " outside [0, 16]");
  HANDFIT_CHECK(std::isfinite(near_mm) && std::isfinite(far_mm) && near_mm > 0 && far_mm > near_mm,
                "renderer: clip planes near " << near_mm << " mm, far " << far_mm << " mm (need 0 < near < far)");
}

ImageRgb8 LoadBackgroundImage(const std::string& path) {
  const cv::Mat bgr = cv::imread(path, cv::IMREAD_COLOR);
  if (bgr.empty()) throw std::runtime_error("background image '" + path + "' cannot be read");
  cv::Mat rgb;
  cv::cvtColor(bgr, rgb, cv::COLOR_BGR2RGB);
  ImageRgb8 image(rgb.cols, rgb.rows);
  for (int y = 0; y < rgb.rows; ++y) std::memcpy(image.Pixel(0, y), rgb.ptr(y), static_cast<size_t>(rgb.cols) * 3);
  return image;
}

Eigen::Matrix4d GlProjectionFromK(const CameraIntrinsics& camera, double near_mm, double far_mm) {
  const double w = camera.width_px;
  const double h = camera.height_px;
  Eigen::Matrix4d p = Eigen::Matrix4d::Zero();
  p(0, 0) = 2.0 * camera.fx_px / w;
  p(0, 2) = (2.0 * camera.cx_px + 1.0) / w - 1.0;
  p(1, 1) = 2.0 * camera.fy_px / h;
  p(1, 2) = (2.0 * camera.cy_px + 1.0) / h - 1.0;
  p(2, 2) = (far_mm + near_mm) / (far_mm - near_mm);
  p(2, 3) = -2.0 * far_mm * near_mm / (far_mm - near_mm);
  p(3, 2) = 1.0;
  return p;
}

std::optional<Eigen::Vector2d> SphereImageCentroidPx(const CameraIntrinsics& camera,
                                                     const Eigen::Vector3d& center_in_cam,
                                                     double radius_mm) {
  const double z = center_in_cam.z();
  if (!(z > radius_mm)) return std::nullopt;
  const double s = z / (z * z - radius_mm * radius_mm);
  Eigen::Vector2d xy(center_in_cam.x() * s, center_in_cam.y() * s);
  if (camera.HasDistortion()) xy = DistortNormalized(camera, xy);
  return Eigen::Vector2d(camera.fx_px * xy.x() + camera.cx_px, camera.fy_px * xy.y() + camera.cy_px);
}

bool OsMesaAvailable() {
  static const bool available = [] {
    try {
      std::lock_guard<std::mutex> lock(gl::GlMutex());
      gl::OsMesaContext context;
      return true;
    } catch (const std::exception&) {
      return false;
    }
  }();
  return available;
}

struct Renderer::Impl {
  gl::OsMesaContext context;
  GLuint mesh_program = 0;
  GLuint background_program = 0;
  GLuint mesh_vao = 0;
  GLuint empty_vao = 0;
  GLuint vbo = 0;
  GLuint ibo = 0;
  size_t vbo_capacity_bytes = 0;
  size_t ibo_capacity_bytes = 0;
  std::vector<Eigen::Vector3i> uploaded_triangles;
  std::vector<GpuVertex> staging_vertices;
  // Single-sample framebuffer: colour+label (RGBA8), camera z (float bits in RGBA8), depth.
  GLuint fbo = 0;
  GLuint rb_color = 0;
  GLuint rb_z = 0;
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

  GLint u_cam_from_world = -1, u_clip_from_cam = -1, u_distort = -1, u_k = -1, u_size = -1, u_dist = -1,
        u_r2_max = -1, u_cam_center = -1, u_num_lights = -1, u_light_dir = -1,
        u_light_rgb = -1, u_ambient = -1, u_skin_specular = -1, u_marker_specular = -1;
  GLint u_bg_mode = -1, u_bg_top = -1, u_bg_bottom = -1, u_bg_offset = -1, u_bg_size = -1, u_bg_image = -1;

  explicit Impl(int msaa_samples);
  ~Impl();
  void SetSamples(int msaa_samples);
  void Resize(int width, int height);
  void Upload(const Mesh& mesh);
  void DrawBackground(const Background& background, int offset_x, int offset_y, int width, int height);
  void DrawMesh(const Mesh& mesh);
};

Renderer::Impl::Impl(int msaa_samples) : samples(msaa_samples > 1 ? msaa_samples : 0) {
  const gl::CurrentScope current(context);
  mesh_program = gl::BuildProgram(kMeshVertexShader, kMeshFragmentShader, "mesh");
  background_program = gl::BuildProgram(kBackgroundVertexShader, kBackgroundFragmentShader, "background");
  u_cam_from_world = glGetUniformLocation(mesh_program, "u_cam_from_world");
  u_clip_from_cam = glGetUniformLocation(mesh_program, "u_clip_from_cam");
  u_distort = glGetUniformLocation(mesh_program, "u_distort");
  u_k = glGetUniformLocation(mesh_program, "u_k");
  u_size = glGetUniformLocation(mesh_program, "u_size");
  u_dist = glGetUniformLocation(mesh_program, "u_dist");
  u_r2_max = glGetUniformLocation(mesh_program, "u_r2_max");
  u_cam_center = glGetUniformLocation(mesh_program, "u_cam_center");
  u_num_lights = glGetUniformLocation(mesh_program, "u_num_lights");
  u_light_dir = glGetUniformLocation(mesh_program, "u_light_dir");
  u_light_rgb = glGetUniformLocation(mesh_program, "u_light_rgb");
  u_ambient = glGetUniformLocation(mesh_program, "u_ambient");
  u_skin_specular = glGetUniformLocation(mesh_program, "u_skin_specular");
  u_marker_specular = glGetUniformLocation(mesh_program, "u_marker_specular");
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
  glBindVertexArray(0);

  glGenTextures(1, &background_texture);
  glBindTexture(GL_TEXTURE_2D, background_texture);
  glTexParameteri(GL_TEXTURE_2D, GL_TEXTURE_MIN_FILTER, GL_NEAREST);
  glTexParameteri(GL_TEXTURE_2D, GL_TEXTURE_MAG_FILTER, GL_NEAREST);

  glGenFramebuffers(1, &fbo);
  glGenRenderbuffers(1, &rb_color);
  glGenRenderbuffers(1, &rb_z);
  glGenRenderbuffers(1, &rb_depth);
  const int requested = samples;
  samples = 0;
  SetSamples(requested);
  // Fixed state. Front faces: the mesh is CCW from outside; with image row v drawn at GL row v
  // the screen is mirrored vertically, so front faces are CW in window coordinates.
  glFrontFace(GL_CW);
  glCullFace(GL_BACK);
  glEnable(GL_CULL_FACE);
  glDepthFunc(GL_LESS);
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
  glDeleteProgram(mesh_program);
  glDeleteProgram(background_program);
  glDeleteVertexArrays(1, &mesh_vao);
  glDeleteVertexArrays(1, &empty_vao);
  glDeleteBuffers(1, &vbo);
  glDeleteBuffers(1, &ibo);
  glDeleteTextures(1, &background_texture);
  glDeleteFramebuffers(1, &fbo);
  glDeleteRenderbuffers(1, &rb_color);
  glDeleteRenderbuffers(1, &rb_z);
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
  glBindRenderbuffer(GL_RENDERBUFFER, rb_z);
  // Camera z as the bit pattern of a float in RGBA8: Mesa reads RGBA8 back with a plain copy,
  // while a GL_R32F read-back takes a slow per-pixel conversion path (7 ms at 640x480).
  glRenderbufferStorage(GL_RENDERBUFFER, GL_RGBA8, width, height);
  glBindRenderbuffer(GL_RENDERBUFFER, rb_depth);
  glRenderbufferStorage(GL_RENDERBUFFER, GL_DEPTH_COMPONENT32F, width, height);
  glBindFramebuffer(GL_FRAMEBUFFER, fbo);
  glFramebufferRenderbuffer(GL_FRAMEBUFFER, GL_COLOR_ATTACHMENT0, GL_RENDERBUFFER, rb_color);
  glFramebufferRenderbuffer(GL_FRAMEBUFFER, GL_COLOR_ATTACHMENT1, GL_RENDERBUFFER, rb_z);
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
  }
  fbo_width = width;
  fbo_height = height;
  gl::CheckGlError("framebuffer resize");
}

void Renderer::Impl::Upload(const Mesh& mesh) {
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

void Renderer::Impl::DrawMesh(const Mesh& mesh) {
  glEnable(GL_DEPTH_TEST);
  glEnable(GL_CULL_FACE);
  glUseProgram(mesh_program);
  glBindVertexArray(mesh_vao);
  glDrawElements(GL_TRIANGLES, static_cast<GLsizei>(mesh.triangles.size() * 3), GL_UNSIGNED_INT, nullptr);
}

Renderer::Renderer(const RendererOptions& options) : options_(options) {
  options_.Check();
  // Context creation, shader compilation and destruction stay serialised (once per Renderer;
  // they touch Mesa's screen-wide state), rendering does not.
  std::lock_guard<std::mutex> lock(gl::GlMutex());
  impl_ = std::make_unique<Impl>(options_.msaa_samples);
}

Renderer::~Renderer() {
  std::lock_guard<std::mutex> lock(gl::GlMutex());
  impl_.reset();
}

void Renderer::SetMsaaSamples(int samples) {
  RendererOptions changed = options_;
  changed.msaa_samples = samples;
  changed.Check();
  const gl::CurrentScope current(impl_->context);
  impl_->SetSamples(samples);
  options_ = changed;
}

std::string Renderer::GlInfo() const {
  const gl::CurrentScope current(impl_->context);
  const auto str = [](GLenum name) {
    const GLubyte* s = glGetString(name);
    return s == nullptr ? std::string("?") : std::string(reinterpret_cast<const char*>(s));
  };
  return "OpenGL " + str(GL_VERSION) + (impl_->context.core_profile() ? " (core profile)" : " (compatibility)") +
         ", " + str(GL_RENDERER);
}

RenderedView Renderer::Render(const Mesh& mesh,
                              const CameraIntrinsics& camera,
                              const Eigen::Isometry3d& cam_from_world,
                              const Lighting& lighting,
                              const Background& background,
                              const RenderOutputs& outputs) {
  RenderedView view;
  RenderInto(mesh, camera, cam_from_world, lighting, background, view, outputs);
  return view;
}

namespace {

// Reuses the image's storage when the size matches (no allocation, no zero fill, no fresh
// pages: at 1280x960 those cost more than the read-back itself); empties it when not wanted.
template <typename ImageT>
void ShapeImage(ImageT& image, bool wanted, int width, int height) {
  if (!wanted) {
    image = ImageT();
  } else if (image.width != width || image.height != height ||
             image.data.size() != static_cast<size_t>(width) * height * ImageT::channels) {
    image = ImageT(width, height);
  }
}

}  // namespace

void Renderer::RenderInto(const Mesh& mesh,
                          const CameraIntrinsics& camera,
                          const Eigen::Isometry3d& cam_from_world,
                          const Lighting& lighting,
                          const Background& background,
                          RenderedView& view,
                          const RenderOutputs& outputs) {
  using Clock = std::chrono::steady_clock;
  camera.Check();
  lighting.Check();
  CheckMesh(mesh);
  HANDFIT_CHECK(cam_from_world.matrix().allFinite(), "renderer: cam_from_world is not finite");
  timing_ = RenderTiming{};
  Impl& im = *impl_;
  // No process-wide lock: the context is bound for this call only (gl::CurrentScope), so two
  // Renderers draw concurrently from two threads safely (docs/renderer.md, "Threads").
  std::optional<gl::CurrentScope> current;
  current.emplace(im.context);

  const int rw = camera.width_px;
  const int rh = camera.height_px;
  constexpr int offset_x = 0;
  constexpr int offset_y = 0;

  const Clock::time_point t0 = Clock::now();
  im.Resize(rw, rh);
  im.Upload(mesh);

  // Uniforms.
  const glm::mat4 clip_from_cam = ToGlm(GlProjectionFromK(camera, options_.near_mm, options_.far_mm));
  const glm::mat4 cam_from_world_gl = ToGlm(cam_from_world.matrix());
  const Eigen::Vector3f cam_center = (cam_from_world.inverse().translation()).cast<float>();
  glUseProgram(im.mesh_program);
  glUniformMatrix4fv(im.u_cam_from_world, 1, GL_FALSE, glm::value_ptr(cam_from_world_gl));
  glUniformMatrix4fv(im.u_clip_from_cam, 1, GL_FALSE, glm::value_ptr(clip_from_cam));
  glUniform1i(im.u_distort, camera.HasDistortion() ? 1 : 0);
  glUniform4f(im.u_k, static_cast<float>(camera.fx_px), static_cast<float>(camera.fy_px),
              static_cast<float>(camera.cx_px), static_cast<float>(camera.cy_px));
  glUniform2f(im.u_size, static_cast<float>(rw), static_cast<float>(rh));
  std::array<float, 5> dist{};
  for (int k = 0; k < 5; ++k) dist[k] = static_cast<float>(camera.distortion[k]);
  glUniform1fv(im.u_dist, 5, dist.data());
  glUniform1f(im.u_r2_max, camera.HasDistortion() ? static_cast<float>(RadialMonotoneLimitR2(camera)) : 4.0f);
  glUniform3fv(im.u_cam_center, 1, cam_center.data());
  std::array<float, 3 * kMaxLights> dirs{};
  std::array<float, 3 * kMaxLights> rgbs{};
  for (size_t i = 0; i < lighting.lights.size(); ++i) {
    const Eigen::Vector3d d = lighting.lights[i].direction_to_light_in_world.normalized();
    for (int k = 0; k < 3; ++k) {
      dirs[3 * i + k] = static_cast<float>(d[k]);
      rgbs[3 * i + k] = static_cast<float>(lighting.lights[i].color[k] * lighting.lights[i].intensity);
    }
  }
  glUniform1i(im.u_num_lights, static_cast<GLint>(lighting.lights.size()));
  glUniform3fv(im.u_light_dir, kMaxLights, dirs.data());
  glUniform3fv(im.u_light_rgb, kMaxLights, rgbs.data());
  glUniform1f(im.u_ambient, static_cast<float>(lighting.ambient));
  glUniform2f(im.u_skin_specular, static_cast<float>(lighting.skin_specular), static_cast<float>(lighting.skin_shininess));
  glUniform2f(im.u_marker_specular, static_cast<float>(lighting.marker_specular),
              static_cast<float>(lighting.marker_shininess));
  gl::CheckGlError("upload");
  const Clock::time_point t1 = Clock::now();

  const float clear_rgba[4] = {background.color_top[0] / 255.0f, background.color_top[1] / 255.0f,
                               background.color_top[2] / 255.0f, 0.0f};
  const float zero[4] = {0, 0, 0, 0};
  const float depth_one = 1.0f;
  const GLenum both[2] = {GL_COLOR_ATTACHMENT0, GL_COLOR_ATTACHMENT1};
  glViewport(0, 0, rw, rh);
  const bool msaa_pass = im.samples > 0 && outputs.rgb;
  if (msaa_pass) {
    // Pass 1: the RGB image, multisampled, resolved into the colour attachment.
    glBindFramebuffer(GL_FRAMEBUFFER, im.fbo_ms);
    const GLenum first = GL_COLOR_ATTACHMENT0;
    glDrawBuffers(1, &first);
    glClearBufferfv(GL_COLOR, 0, clear_rgba);
    glClearBufferfv(GL_DEPTH, 0, &depth_one);
    im.DrawBackground(background, offset_x, offset_y, camera.width_px, camera.height_px);
    im.DrawMesh(mesh);
    glBindFramebuffer(GL_READ_FRAMEBUFFER, im.fbo_ms);
    glBindFramebuffer(GL_DRAW_FRAMEBUFFER, im.fbo);
    glReadBuffer(GL_COLOR_ATTACHMENT0);
    glDrawBuffers(1, &first);
    glBlitFramebuffer(0, 0, rw, rh, 0, 0, rw, rh, GL_COLOR_BUFFER_BIT, GL_NEAREST);
    // Pass 2: label (alpha of attachment 0) and camera z, single-sample.
    glBindFramebuffer(GL_FRAMEBUFFER, im.fbo);
    glDrawBuffers(2, both);
    glColorMaski(0, GL_FALSE, GL_FALSE, GL_FALSE, GL_TRUE);
    glClearBufferfv(GL_COLOR, 0, zero);
    glClearBufferfv(GL_COLOR, 1, zero);
    glClearBufferfv(GL_DEPTH, 0, &depth_one);
    im.DrawMesh(mesh);
    glColorMaski(0, GL_TRUE, GL_TRUE, GL_TRUE, GL_TRUE);
  } else {
    glBindFramebuffer(GL_FRAMEBUFFER, im.fbo);
    glDrawBuffers(2, both);
    glClearBufferfv(GL_COLOR, 0, clear_rgba);
    glClearBufferfv(GL_COLOR, 1, zero);
    glClearBufferfv(GL_DEPTH, 0, &depth_one);
    if (outputs.rgb) im.DrawBackground(background, offset_x, offset_y, camera.width_px, camera.height_px);
    im.DrawMesh(mesh);
  }
  glFinish();
  gl::CheckGlError("draw");
  const Clock::time_point t2 = Clock::now();

  // Read-back: GL row v is image row v, so the buffers come out top row first.
  ShapeImage(view.rgb, outputs.rgb, rw, rh);
  ShapeImage(view.mask, outputs.mask, rw, rh);
  ShapeImage(view.depth_mm, outputs.depth, rw, rh);
  glBindFramebuffer(GL_READ_FRAMEBUFFER, im.fbo);
  const size_t npix = static_cast<size_t>(rw) * rh;
  if (outputs.rgb || outputs.mask) {
    im.readback.resize(npix * 4);
    glReadBuffer(GL_COLOR_ATTACHMENT0);
    glReadPixels(0, 0, rw, rh, GL_RGBA, GL_UNSIGNED_BYTE, im.readback.data());
  }
  if (outputs.depth) {
    glReadBuffer(GL_COLOR_ATTACHMENT1);
    static_assert(sizeof(float) == 4);
    // Little-endian: byte k of the RGBA8 pixel is byte k of the float (R = lowest byte).
    glReadPixels(0, 0, rw, rh, GL_RGBA, GL_UNSIGNED_BYTE, view.depth_mm.data.data());
  }
  gl::CheckGlError("read-back");
  current.reset();
  if (outputs.rgb || outputs.mask) {
    const uint8_t* src = im.readback.data();
    uint8_t* rgb = outputs.rgb ? view.rgb.data.data() : nullptr;
    uint8_t* mask = outputs.mask ? view.mask.data.data() : nullptr;
    for (size_t i = 0; i < npix; ++i) {
      if (rgb != nullptr) {
        rgb[3 * i] = src[4 * i];
        rgb[3 * i + 1] = src[4 * i + 1];
        rgb[3 * i + 2] = src[4 * i + 2];
      }
      if (mask != nullptr) mask[i] = src[4 * i + 3];
    }
  }
  const Clock::time_point t3 = Clock::now();

  timing_.upload_s = Seconds(t0, t1);
  timing_.draw_s = Seconds(t1, t2);
  timing_.readback_s = Seconds(t2, t3);
}

}  // namespace handfit
