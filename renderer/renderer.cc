#include "renderer/renderer.h"

#include <algorithm>
#include <atomic>
#include <chrono>
#include <cmath>
#include <condition_variable>
#include <cstring>
#include <functional>
#include <initializer_list>
#include <mutex>
#include <stdexcept>
#include <string>
#include <thread>

#if defined(__x86_64__) || defined(__i386__)
#include <tmmintrin.h>  // SSSE3 (used behind a run-time CPU check)
#endif

#include <glm/gtc/type_ptr.hpp>
#include <glm/mat4x4.hpp>
#include <opencv2/core.hpp>
#include <opencv2/imgcodecs.hpp>
#include <opencv2/imgproc.hpp>  // cvtColor

#include "core/check.h"
#include "core/malloc_tuning.h"
#include "hand/hand_mesh.h"
#include "renderer/gl_context.h"
#include "renderer/sphere_impostors.h"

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

// GLSL sources are assembled from the chunks below (ShaderSource): the "#version" line, the
// light count as a #define, then the chunks. Every mesh program shares kProjectGlsl, so the
// label, per-pixel and per-vertex programs put a vertex on exactly the same pixel position.

// The camera: world -> camera -> (lens distortion) -> clip position.
const char* kProjectGlsl = R"(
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
vec4 ClipPosition() {
  vec4 cam = u_cam_from_world * vec4(a_position, 1.0);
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
  return clip;
}
vec3 LinearAlbedo() { return pow(a_color_label.rgb, vec3(2.2)); }  // sRGB vertex colour -> linear
)";

// Phong lighting of a surface point (world frame), linear RGB, and the display encoding. NUM_LIGHTS
// is a constant: llvmpipe runs a loop over a uniform count with per-iteration mask bookkeeping; a
// constant count is unrolled (the image is the same, the draw ~20 % faster).
const char* kPhongGlsl = R"(
uniform vec3 u_cam_center;
uniform vec3 u_light_dir[4];
uniform vec3 u_light_rgb[4];
uniform float u_ambient;
uniform vec2 u_skin_specular;    // strength, shininess
uniform vec2 u_marker_specular;
vec3 Phong(vec3 position, vec3 normal, vec3 albedo, float label, bool face_viewer) {
  vec3 n = normalize(normal);
  vec3 v = normalize(u_cam_center - position);
  if (face_viewer && dot(n, v) < 0.0) n = -n;
  vec2 spec = label > 1.5 / 255.0 ? u_marker_specular : u_skin_specular;
  vec3 c = albedo * u_ambient;
  for (int i = 0; i < NUM_LIGHTS; ++i) {
    vec3 l = u_light_dir[i];
    float nl = max(dot(n, l), 0.0);
    vec3 r = reflect(-l, n);
    float s = nl > 0.0 ? pow(max(dot(r, v), 0.0), spec.y) : 0.0;
    c += u_light_rgb[i] * (albedo * nl + spec.x * s);
  }
  return c;
}
vec3 Encode(vec3 linear) { return pow(clamp(linear, 0.0, 1.0), vec3(1.0 / 2.2)); }
)";

// Per-pixel lighting (RendererOptions::lighting_per_pixel): the vertex stage passes the surface
// point on; the normal is turned towards the viewer (two-sided).
const char* kPerPixelVertexMain = R"(
out vec3 v_position;
out vec3 v_normal;
out vec3 v_albedo;
flat out float v_label;
void main() {
  v_position = a_position;
  v_normal = a_normal;
  v_albedo = LinearAlbedo();
  v_label = a_color_label.a;
  gl_Position = ClipPosition();
}
)";
const char* kPerPixelFragmentMain = R"(
in vec3 v_position;
in vec3 v_normal;
in vec3 v_albedo;
flat in float v_label;
layout(location = 0) out vec4 o_color_label;
void main() { o_color_label = vec4(Encode(Phong(v_position, v_normal, v_albedo, v_label, true)), v_label); }
)";

// Per-vertex lighting (the default, see RendererOptions::lighting_per_pixel): lit and encoded at
// the vertices, interpolated at the centroid of each pixel's covered samples (no extrapolation
// past a silhouette under MSAA). llvmpipe shades every pixel of every 4x4 block that a triangle
// touches, so on the hand's few-pixel triangles the per-pixel program cost more than the
// rasterisation. The normal is not turned towards the viewer (a closed mesh's visible vertex
// normals at the silhouette point slightly away; flipping them would put a seam there).
const char* kPerVertexVertexMain = R"(
centroid out vec3 v_color;
flat out float v_label;
void main() {
  v_color = Encode(Phong(a_position, a_normal, LinearAlbedo(), a_color_label.a, false));
  v_label = a_color_label.a;
  gl_Position = ClipPosition();
}
)";
const char* kPerVertexFragmentMain = R"(
centroid in vec3 v_color;
flat in float v_label;
layout(location = 0) out vec4 o_color_label;
void main() { o_color_label = vec4(v_color, v_label); }
)";

// Label and depth only (RGB not wanted, or the single-sample pass before a multisampled RGB
// pass): no lighting.
const char* kLabelVertexMain = R"(
flat out float v_label;
void main() {
  v_label = a_color_label.a;
  gl_Position = ClipPosition();
}
)";
const char* kLabelFragmentMain = R"(
flat in float v_label;
layout(location = 0) out vec4 o_color_label;
void main() { o_color_label = vec4(0.0, 0.0, 0.0, v_label); }
)";

// GLSL 3.30 for the mesh programs; 4.00 for the sphere impostors (gl_SampleMask).
std::string ShaderSource(int glsl_version, int num_lights, std::initializer_list<const char*> chunks) {
  std::string source =
      "#version " + std::to_string(glsl_version) + " core\n#define NUM_LIGHTS " + std::to_string(num_lights) + "\n";
  for (const char* chunk : chunks) source += chunk;
  return source;
}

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
void main() {
  ivec2 p = ivec2(gl_FragCoord.xy) - u_offset;   // GL row = image row (see renderer.h)
  if (u_mode == 0) {
    float t = clamp((float(p.y) + 0.5) / float(u_size.y), 0.0, 1.0);
    o_color_label = vec4(mix(u_top, u_bottom, t), 0.0);
  } else {
    ivec2 q = clamp(p, ivec2(0), u_size - 1);
    o_color_label = vec4(texelFetch(u_image, q, 0).rgb, 0.0);
  }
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
  for (size_t i = 0; i < mesh.spheres.size(); ++i) {
    const MeshSphere& sphere = mesh.spheres[i];
    HANDFIT_CHECK(sphere.Valid(), "renderer: sphere " << i << " has a non-finite centre or a radius that is not > 0");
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

// Depth: the GL depth buffer itself (GL_DEPTH_COMPONENT32F), read back as float and turned into
// camera z on the CPU, with a reversed mapping for precision. The window depth is
//   d = a + b / z,   a = -near / (far - near),   b = near far / (far - near),
// so d = 1 at the near plane, 0 at the far plane (depth test GL_GREATER, cleared to 0), and
// z = b / (d - a). A float's relative precision is uniform, so d (~0.02 at 500 mm) keeps about
// 7 significant digits of z; the usual mapping (d = 1 at far) puts z = 500 mm at d ~ 0.98, where
// a float step is ~1.5e-3 mm. With glClipControl(GL_ZERO_TO_ONE) the clip-space z is d w
// directly; without it (GL < 4.5 and no ARB_clip_control) z_ndc = 2 d - 1 and the window
// transform's (z_ndc + 1) / 2 rounds at the precision of 1 (~3e-5 relative), which is still
// < 0.02 mm at 500 mm.
struct ReversedDepth {
  double a = 0, b = 0;
  ReversedDepth(double near_mm, double far_mm)
      : a(-near_mm / (far_mm - near_mm)), b(near_mm * far_mm / (far_mm - near_mm)) {}
  // Row 2 of the clip-from-camera matrix (acting on (x, y, z, 1)).
  Eigen::Vector4d ClipZRow(bool zero_to_one) const {
    return zero_to_one ? Eigen::Vector4d(0, 0, a, b) : Eigen::Vector4d(0, 0, 2 * a - 1, 2 * b);
  }
};

// The camera's uniforms as every mesh program's projection (kProjectGlsl) takes them, computed
// once per render: x, y and w rows of the clip matrix as GlProjectionFromK, the z row mapping to
// the reversed depth (ReversedDepth).
struct CameraUniformValues {
  glm::mat4 cam_from_world;
  glm::mat4 clip_from_cam;
  bool distort = false;
  std::array<float, 4> k{};  // fx, fy, cx, cy
  std::array<float, 2> size{};
  std::array<float, 5> dist{};
  float r2_max = 4.0f;
  CameraUniformValues(const CameraIntrinsics& camera, const Eigen::Isometry3d& cam_from_world_d, double near_mm,
                      double far_mm, const ReversedDepth& reversed, bool clip_zero_to_one, float radial_r2_max)
      : cam_from_world(ToGlm(cam_from_world_d.matrix())), distort(camera.HasDistortion()), r2_max(radial_r2_max) {
    Eigen::Matrix4d clip = GlProjectionFromK(camera, near_mm, far_mm);
    clip.row(2) = reversed.ClipZRow(clip_zero_to_one).transpose();
    clip_from_cam = ToGlm(clip);
    k = {static_cast<float>(camera.fx_px), static_cast<float>(camera.fy_px), static_cast<float>(camera.cx_px),
         static_cast<float>(camera.cy_px)};
    size = {static_cast<float>(camera.width_px), static_cast<float>(camera.height_px)};
    for (int i = 0; i < 5; ++i) dist[i] = static_cast<float>(camera.distortion[i]);
  }
};

// Uniform locations of kProjectGlsl in one program; Set writes them into the program in use.
struct CameraUniforms {
  GLint cam_from_world = -1, clip_from_cam = -1, distort = -1, k = -1, size = -1, dist = -1, r2_max = -1;
  void Locate(GLuint program) {
    cam_from_world = glGetUniformLocation(program, "u_cam_from_world");
    clip_from_cam = glGetUniformLocation(program, "u_clip_from_cam");
    distort = glGetUniformLocation(program, "u_distort");
    k = glGetUniformLocation(program, "u_k");
    size = glGetUniformLocation(program, "u_size");
    dist = glGetUniformLocation(program, "u_dist");
    r2_max = glGetUniformLocation(program, "u_r2_max");
  }
  void Set(const CameraUniformValues& v) const {
    glUniformMatrix4fv(cam_from_world, 1, GL_FALSE, glm::value_ptr(v.cam_from_world));
    glUniformMatrix4fv(clip_from_cam, 1, GL_FALSE, glm::value_ptr(v.clip_from_cam));
    glUniform1i(distort, v.distort ? 1 : 0);
    glUniform4f(k, v.k[0], v.k[1], v.k[2], v.k[3]);
    glUniform2f(size, v.size[0], v.size[1]);
    glUniform1fv(dist, 5, v.dist.data());
    glUniform1f(r2_max, v.r2_max);
  }
};

// Uniform locations of kPhongGlsl in one program; Set writes them into the program in use.
struct LightingUniforms {
  GLint cam_center = -1, light_dir = -1, light_rgb = -1, ambient = -1, skin_specular = -1, marker_specular = -1;
  void Locate(GLuint program) {
    cam_center = glGetUniformLocation(program, "u_cam_center");
    light_dir = glGetUniformLocation(program, "u_light_dir");
    light_rgb = glGetUniformLocation(program, "u_light_rgb");
    ambient = glGetUniformLocation(program, "u_ambient");
    skin_specular = glGetUniformLocation(program, "u_skin_specular");
    marker_specular = glGetUniformLocation(program, "u_marker_specular");
  }
  void Set(const Lighting& lighting, const Eigen::Isometry3d& cam_from_world) const {
    const Eigen::Vector3f center = cam_from_world.inverse().translation().cast<float>();
    std::array<float, 3 * kMaxLights> dirs{};
    std::array<float, 3 * kMaxLights> rgbs{};
    for (size_t i = 0; i < lighting.lights.size(); ++i) {
      const Eigen::Vector3d d = lighting.lights[i].direction_to_light_in_world.normalized();
      for (int c = 0; c < 3; ++c) {
        dirs[3 * i + c] = static_cast<float>(d[c]);
        rgbs[3 * i + c] = static_cast<float>(lighting.lights[i].color[c] * lighting.lights[i].intensity);
      }
    }
    glUniform3fv(cam_center, 1, center.data());
    glUniform3fv(light_dir, kMaxLights, dirs.data());
    glUniform3fv(light_rgb, kMaxLights, rgbs.data());
    glUniform1f(ambient, static_cast<float>(lighting.ambient));
    glUniform2f(skin_specular, static_cast<float>(lighting.skin_specular), static_cast<float>(lighting.skin_shininess));
    glUniform2f(marker_specular, static_cast<float>(lighting.marker_specular),
                static_cast<float>(lighting.marker_shininess));
  }
};

// Uniform locations of the sphere fragment stage (kSphereFragmentMain) besides the camera's.
struct SphereUniforms {
  GLint samples = -1, sample_pos = -1, depth_ab = -1, world_from_cam = -1;
  void Locate(GLuint program) {
    samples = glGetUniformLocation(program, "u_samples");
    sample_pos = glGetUniformLocation(program, "u_sample_pos");
    depth_ab = glGetUniformLocation(program, "u_depth_ab");
    world_from_cam = glGetUniformLocation(program, "u_world_from_cam");
  }
  // `sample_positions`: 2 floats per sample; num_samples 0 for a single-sample target.
  void Set(int num_samples, const std::vector<float>& sample_positions, const ReversedDepth& reversed,
           const Eigen::Isometry3d& cam_from_world) const {
    glUniform1i(samples, num_samples);
    if (num_samples > 0) glUniform2fv(sample_pos, num_samples, sample_positions.data());
    glUniform2f(depth_ab, static_cast<float>(reversed.a), static_cast<float>(reversed.b));
    const glm::mat4 world_from_cam_f = ToGlm(cam_from_world.inverse().matrix());
    glUniformMatrix4fv(world_from_cam, 1, GL_FALSE, glm::value_ptr(world_from_cam_f));
  }
};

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

// Runs a row-range function over [0, rows) in chunks shared by the calling thread and one
// helper thread (owned here, started on construction). Chunks are taken from an atomic counter,
// so the caller never waits for the helper to wake up: under load the caller simply does more
// of the chunks itself, and waits only for a chunk the helper is in the middle of. Used for the
// CPU post-processing after the read-back (RGBA split and depth conversion), which runs while
// llvmpipe's rasteriser threads are idle; each output byte is computed by exactly the same code
// as before, so the split changes no output.
class RowChunks {
 public:
  using Fn = std::function<void(int, int)>;  // fn(row_begin, row_end)
  RowChunks() : thread_([this] { HelperLoop(); }) {}
  ~RowChunks() {
    {
      const std::lock_guard<std::mutex> lock(mutex_);
      stop_ = true;
    }
    wake_.notify_one();
    thread_.join();
  }
  RowChunks(const RowChunks&) = delete;
  RowChunks& operator=(const RowChunks&) = delete;

  // Returns when every chunk is done. fn must not throw.
  void Run(int rows, int chunks, const Fn& fn) {
    if (chunks <= 1 || rows < 2) {
      fn(0, rows);
      return;
    }
    {
      const std::lock_guard<std::mutex> lock(mutex_);
      job_ = &fn;
      rows_ = rows;
      chunks_ = chunks;
      next_.store(0, std::memory_order_relaxed);
      ++generation_;
    }
    wake_.notify_one();
    Drain(fn, rows, chunks);
    std::unique_lock<std::mutex> lock(mutex_);
    job_ = nullptr;
    idle_.wait(lock, [this] { return helpers_busy_ == 0; });
  }

 private:
  void Drain(const Fn& fn, int rows, int chunks) {
    for (int c = next_.fetch_add(1); c < chunks; c = next_.fetch_add(1)) {
      fn(static_cast<int>(static_cast<int64_t>(rows) * c / chunks),
         static_cast<int>(static_cast<int64_t>(rows) * (c + 1) / chunks));
    }
  }
  void HelperLoop() {
    uint64_t seen = 0;
    std::unique_lock<std::mutex> lock(mutex_);
    for (;;) {
      wake_.wait(lock, [&] { return stop_ || (job_ != nullptr && generation_ != seen); });
      if (stop_) return;
      seen = generation_;
      const Fn* fn = job_;
      const int rows = rows_;
      const int chunks = chunks_;
      ++helpers_busy_;
      lock.unlock();
      Drain(*fn, rows, chunks);
      lock.lock();
      if (--helpers_busy_ == 0) idle_.notify_all();
    }
  }

  std::mutex mutex_;
  std::condition_variable wake_;
  std::condition_variable idle_;
  const Fn* job_ = nullptr;
  int rows_ = 0;
  int chunks_ = 0;
  uint64_t generation_ = 0;
  int helpers_busy_ = 0;
  bool stop_ = false;
  std::atomic<int> next_{0};
  std::thread thread_;  // last: started after the members it uses
};

// Splits read-back RGBA pixels [begin, end) into RGB (alpha 0 -> the cached background when
// `bg` is given) and the label (alpha). One instantiation per output combination, so the inner
// loop has no per-pixel tests of what is wanted.
template <bool kRgb, bool kMask, bool kBackground>
void SplitRgba(const uint8_t* src, uint8_t* rgb, uint8_t* mask, const uint8_t* bg, size_t begin, size_t end) {
  for (size_t i = begin; i < end; ++i) {
    const uint8_t* p = src + 4 * i;
    if constexpr (kRgb) {
      const uint8_t* from = kBackground && p[3] == 0 ? bg + 3 * i : p;
      rgb[3 * i] = from[0];
      rgb[3 * i + 1] = from[1];
      rgb[3 * i + 2] = from[2];
    }
    if constexpr (kMask) mask[i] = p[3];
  }
}

#if defined(__x86_64__) || defined(__i386__)
#define HANDFIT_RENDERER_SSSE3 1
// SplitRgba<true, true, kBackground> four pixels at a time with SSSE3 byte shuffles (same bytes):
// 4 RGBA pixels -> 12 RGB bytes and 4 labels; a block whose four labels are all 0 takes its RGB
// from the background (when given), a mixed block per pixel. The generic loop above moves one byte
// at a time and cost ~3.3 ms per 1280x960 view, this ~1.2 ms (standalone check, same data).
__attribute__((target("ssse3"))) void SplitRgbaAndMaskSsse3(const uint8_t* src,
                                                             uint8_t* rgb,
                                                             uint8_t* mask,
                                                             const uint8_t* bg,
                                                             size_t begin,
                                                             size_t end) {
  const __m128i to_rgb = _mm_setr_epi8(0, 1, 2, 4, 5, 6, 8, 9, 10, 12, 13, 14, -1, -1, -1, -1);
  const __m128i to_alpha = _mm_setr_epi8(3, 7, 11, 15, -1, -1, -1, -1, -1, -1, -1, -1, -1, -1, -1, -1);
  const __m128i alpha_bits = _mm_set1_epi32(static_cast<int>(0xff000000u));
  const size_t end4 = begin + (end - begin) / 4 * 4;
  alignas(16) uint8_t block[16];
  for (size_t i = begin; i < end4; i += 4) {
    const __m128i v = _mm_loadu_si128(reinterpret_cast<const __m128i*>(src + 4 * i));
    const uint32_t labels = static_cast<uint32_t>(_mm_cvtsi128_si32(_mm_shuffle_epi8(v, to_alpha)));
    std::memcpy(mask + i, &labels, 4);
    if (bg != nullptr && labels == 0) {
      std::memcpy(rgb + 3 * i, bg + 3 * i, 12);
      continue;
    }
    _mm_store_si128(reinterpret_cast<__m128i*>(block), _mm_shuffle_epi8(v, to_rgb));
    if (bg != nullptr) {
      const int background = _mm_movemask_epi8(_mm_cmpeq_epi32(_mm_and_si128(v, alpha_bits), _mm_setzero_si128()));
      for (int k = 0; k < 4; ++k) {
        if (((background >> (4 * k)) & 1) != 0) std::memcpy(block + 3 * k, bg + 3 * (i + static_cast<size_t>(k)), 3);
      }
    }
    std::memcpy(rgb + 3 * i, block, 12);
  }
  if (bg != nullptr) {
    SplitRgba<true, true, true>(src, rgb, mask, bg, end4, end);
  } else {
    SplitRgba<true, true, false>(src, rgb, mask, bg, end4, end);
  }
}
#endif

void SplitRgbaRange(const uint8_t* src, uint8_t* rgb, uint8_t* mask, const uint8_t* bg, size_t begin, size_t end) {
#ifdef HANDFIT_RENDERER_SSSE3
  static const bool has_ssse3 = __builtin_cpu_supports("ssse3");
  if (rgb != nullptr && mask != nullptr && has_ssse3) return SplitRgbaAndMaskSsse3(src, rgb, mask, bg, begin, end);
#endif
  if (rgb != nullptr && mask != nullptr && bg != nullptr) return SplitRgba<true, true, true>(src, rgb, mask, bg, begin, end);
  if (rgb != nullptr && mask != nullptr) return SplitRgba<true, true, false>(src, rgb, mask, bg, begin, end);
  if (rgb != nullptr && bg != nullptr) return SplitRgba<true, false, true>(src, rgb, mask, bg, begin, end);
  if (rgb != nullptr) return SplitRgba<true, false, false>(src, rgb, mask, bg, begin, end);
  if (mask != nullptr) return SplitRgba<false, true, false>(src, rgb, mask, bg, begin, end);
}

// Window depth -> camera z (ReversedDepth) in place; 0 (the cleared far plane) -> 0, background.
// Blocks of 8 pixels that are all background (bits all 0) are skipped: they already hold 0.0f,
// and most of a view is background (the double division is the cost, ~1.8 -> ~0.8 ms per
// 1280x960 view in a standalone check).
void WindowDepthToCameraZ(float* depth, double a, double b, size_t begin, size_t end) {
  const auto convert = [&](size_t i) {
    const double d = depth[i];
    depth[i] = d > 0.0 ? static_cast<float>(b / (d - a)) : 0.0f;
  };
  const size_t end8 = begin + (end - begin) / 8 * 8;
  for (size_t i = begin; i < end8; i += 8) {
    uint32_t bits[8];
    std::memcpy(bits, depth + i, sizeof(bits));
    if ((bits[0] | bits[1] | bits[2] | bits[3] | bits[4] | bits[5] | bits[6] | bits[7]) == 0) continue;
    for (size_t j = i; j < i + 8; ++j) convert(j);
  }
  for (size_t i = end8; i < end; ++i) convert(i);
}

// Post-processing chunks for an image of npix pixels: one per ~128k pixels, at most 8 (1 at
// 320x240 and below: there the hand-off would cost more than it saves).
int PostChunks(size_t npix) { return static_cast<int>(std::clamp<size_t>(npix / (128 * 1024), 1, 8)); }

// A pixel rectangle [x0, x1) x [y0, y1), image rows = GL rows (renderer.h).
struct PixelBox {
  int x0 = 0, y0 = 0, x1 = 0, y1 = 0;
  bool Empty() const { return x1 <= x0 || y1 <= y0; }
  int Width() const { return x1 - x0; }
  int Height() const { return y1 - y0; }
};

// The bounding box of the pixels with alpha (label) != 0 in a width x height RGBA buffer,
// dilated by `margin` px and clamped to the image; empty when no pixel has a label. Rows are
// tested 2 pixels at a time; inside the box's rows only the parts outside the box found so far
// are scanned.
PixelBox LabelBoundingBox(const uint8_t* rgba, int width, int height, int margin) {
  const auto label = [&](int x, int y) { return rgba[4 * (static_cast<size_t>(y) * width + x) + 3] != 0; };
  const auto row_has_label = [&](int y) {
    const uint8_t* row = rgba + 4 * static_cast<size_t>(y) * width;
    int x = 0;
    for (; x + 2 <= width; x += 2) {
      uint64_t two = 0;
      std::memcpy(&two, row + 4 * x, 8);
      if ((two & 0xff000000ff000000ull) != 0) return true;
    }
    return x < width && row[4 * x + 3] != 0;
  };
  int top = 0;
  while (top < height && !row_has_label(top)) ++top;
  if (top == height) return PixelBox{};
  int bottom = height - 1;
  while (!row_has_label(bottom)) --bottom;
  int left = width;
  int right = -1;
  for (int y = top; y <= bottom; ++y) {
    for (int x = 0; x < left; ++x) {
      if (label(x, y)) {
        left = x;
        break;
      }
    }
    for (int x = width - 1; x > right; --x) {
      if (label(x, y)) {
        right = x;
        break;
      }
    }
  }
  return PixelBox{std::max(0, left - margin), std::max(0, top - margin), std::min(width, right + 1 + margin),
                  std::min(height, bottom + 1 + margin)};
}

// The pixels that can hold a mesh sample, from the vertices' projections (the vertex shader's
// mapping, in double; float rounding is far below the margin): a triangle's samples lie inside
// its vertices' bounding box, since edges are straight in the image (renderer.h). Pixel u holds
// samples in [u - 0.5, u + 0.5). All vertices count, not only the visible ones (a superset), and
// so do the sphere impostors' quad corners (a sphere's samples lie inside its quad). The whole
// view when a vertex is at or behind the near plane (the clipped triangle can reach anywhere) or
// a projection is not finite; empty without triangles and quads.
PixelBox VertexBoundingBox(const Mesh& mesh,
                           const std::vector<internal::SphereQuadVertex>& sphere_quads,
                           const CameraIntrinsics& camera,
                           const Eigen::Isometry3d& cam_from_world,
                           double near_mm,
                           double r2_max,
                           int margin) {
  const PixelBox whole{0, 0, camera.width_px, camera.height_px};
  if (mesh.triangles.empty() && sphere_quads.empty()) return PixelBox{};
  const bool distort = camera.HasDistortion();
  double u_min = INFINITY, u_max = -INFINITY, v_min = INFINITY, v_max = -INFINITY;
  const auto add = [&](const Eigen::Vector3f& position) {
    const Eigen::Vector3d c = cam_from_world * position.cast<double>();
    if (!(c.z() > near_mm)) return false;
    Eigen::Vector2d xy = c.head<2>() / c.z();
    if (distort) xy = DistortNormalized(camera, xy, r2_max);
    const double u = camera.fx_px * xy.x() + camera.cx_px;
    const double v = camera.fy_px * xy.y() + camera.cy_px;
    u_min = std::min(u_min, u);
    u_max = std::max(u_max, u);
    v_min = std::min(v_min, v);
    v_max = std::max(v_max, v);
    return true;
  };
  for (const Eigen::Vector3f& position : mesh.positions) {
    if (!add(position)) return whole;
  }
  for (const internal::SphereQuadVertex& corner : sphere_quads) {
    if (!add(Eigen::Vector3f(corner.position[0], corner.position[1], corner.position[2]))) return whole;
  }
  if (!std::isfinite(u_min) || !std::isfinite(u_max) || !std::isfinite(v_min) || !std::isfinite(v_max)) return whole;
  const auto clamp_to = [](double value, int hi) { return static_cast<int>(std::clamp(value, 0.0, double(hi))); };
  PixelBox box{clamp_to(std::floor(u_min + 0.5) - margin, camera.width_px),
               clamp_to(std::floor(v_min + 0.5) - margin, camera.height_px),
               clamp_to(std::floor(u_max + 0.5) + 1 + margin, camera.width_px),
               clamp_to(std::floor(v_max + 0.5) + 1 + margin, camera.height_px)};
  if (box.Empty()) return PixelBox{};
  return box;
}

// Copies the cached background's RGB into the pixels of rows [row_begin, row_end) outside `box`.
void CopyBackgroundOutsideBox(const uint8_t* bg, uint8_t* rgb, int width, const PixelBox& box, int row_begin,
                              int row_end) {
  const size_t row_bytes = 3 * static_cast<size_t>(width);
  for (int y = row_begin; y < row_end; ++y) {
    const size_t at = row_bytes * static_cast<size_t>(y);
    if (box.Empty() || y < box.y0 || y >= box.y1) {
      std::memcpy(rgb + at, bg + at, row_bytes);
      continue;
    }
    std::memcpy(rgb + at, bg + at, 3 * static_cast<size_t>(box.x0));
    const size_t right = at + 3 * static_cast<size_t>(box.x1);
    std::memcpy(rgb + right, bg + right, row_bytes - 3 * static_cast<size_t>(box.x1));
  }
}

constexpr float kZeroRgba[4] = {0, 0, 0, 0};
constexpr float kDepthClear = 0.0f;  // the far plane in the reversed mapping
constexpr GLenum kFirstAttachment = GL_COLOR_ATTACHMENT0;

// The background's top colour, label 0: the clear colour of an RGB pass.
static std::array<float, 4> ClearRgba(const Background& background) {
  return {background.color_top[0] / 255.0f, background.color_top[1] / 255.0f, background.color_top[2] / 255.0f, 0.0f};
}

struct Renderer::Impl {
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
  void DrawMesh(const Mesh& mesh, GLuint program, const SphereProgram& spheres);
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
  // Pass 2: the RGB image, multisampled, over `box`, resolved and read back into view.rgb.
  void MsaaRgbPass(Frame& frame, const PixelBox& box);
  // Without MSAA: one single-sample pass for RGB (lit) or label, and depth.
  void SingleSamplePass(Frame& frame);
  // The CPU post-processing in row chunks: RGBA split into RGB and label, background outside
  // the MSAA box, window depth into camera z.
  void PostProcess(Frame& frame, const PixelBox& box, const ReversedDepth& reversed);
  // Updates background_rgb for this background and size (a GL pass only when either changed).
  // Leaves the single-sample framebuffer bound with undefined contents.
  void CacheBackgroundRgb(const Background& background, int width, int height);
};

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

void Renderer::Impl::DrawMesh(const Mesh& mesh, GLuint program, const SphereProgram& spheres) {
  glEnable(GL_DEPTH_TEST);
  glEnable(GL_CULL_FACE);
  glUseProgram(program);
  glBindVertexArray(mesh_vao);
  glDrawElements(GL_TRIANGLES, static_cast<GLsizei>(mesh.triangles.size() * 3), GL_UNSIGNED_INT, nullptr);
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

Renderer::Renderer(const RendererOptions& options) : options_(options) {
  options_.Check();
  KeepFreedMemoryForReuse();  // a frame loop's buffers stay mapped (core/malloc_tuning.h)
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

void Renderer::RenderInto(const Mesh& mesh_in,
                          const CameraIntrinsics& camera,
                          const Eigen::Isometry3d& cam_from_world,
                          const Lighting& lighting,
                          const Background& background,
                          RenderedView& view,
                          const RenderOutputs& outputs) {
  using Clock = std::chrono::steady_clock;
  camera.Check();
  lighting.Check();
  CheckMesh(mesh_in);
  HANDFIT_CHECK(cam_from_world.matrix().allFinite(), "renderer: cam_from_world is not finite");
  timing_ = RenderTiming{};
  Impl& im = *impl_;
  // No process-wide lock: the context is bound for this call only (gl::CurrentScope), so two
  // Renderers draw concurrently from two threads safely (docs/renderer.md, "Threads").
  std::optional<gl::CurrentScope> current;
  current.emplace(im.context);

  const int rw = camera.width_px;
  const int rh = camera.height_px;

  const Clock::time_point t0 = Clock::now();
  // Exact spheres are ray-cast impostors, or icospheres: options_.spheres_as_triangles, no GL 4.0,
  // or a sphere reaching the near plane (triangles are clipped there; an impostor cannot be).
  Mesh tessellated;
  const bool tessellate =
      !mesh_in.spheres.empty() && (options_.spheres_as_triangles || !im.sphere_impostors ||
                                   !internal::SphereQuadsFit(mesh_in.spheres, cam_from_world, options_.near_mm));
  if (tessellate) tessellated = TessellateSpheres(mesh_in, kSphereTriangleSubdivisions);
  const Mesh& mesh = tessellate ? tessellated : mesh_in;
  im.Resize(rw, rh);
  im.Upload(mesh, cam_from_world, options_.near_mm);

  const Impl::LitProgram& lit = im.Lit(static_cast<int>(lighting.lights.size()), options_.lighting_per_pixel);
  const ReversedDepth reversed(options_.near_mm, options_.far_mm);
  const float r2_max = camera.HasDistortion() ? static_cast<float>(RadialMonotoneLimitR2(camera)) : 4.0f;
  const CameraUniformValues camera_values(camera, cam_from_world, options_.near_mm, options_.far_mm, reversed,
                                          im.clip_zero_to_one, r2_max);
  glUseProgram(im.label_program);
  im.label_camera.Set(camera_values);
  glUseProgram(lit.program);
  lit.camera.Set(camera_values);
  lit.lighting.Set(lighting, cam_from_world);
  const bool msaa_pass = im.samples > 0 && outputs.rgb;
  const Impl::SphereProgram& lit_spheres =
      im.PrepareSpheres(camera_values, lighting, reversed, cam_from_world, msaa_pass ? im.drawn_samples : 0);
  gl::CheckGlError("upload");
  // MSAA over the mesh's box only (options_.msaa_whole_view: the whole view). A mesh with
  // label-0 vertices has no box to find: the whole view.
  const bool msaa_boxed = msaa_pass && !options_.msaa_whole_view && !im.mesh_has_label_zero;
  // Single-sample RGB over a gradient or image: the background is composited on the CPU.
  const bool composite_background = outputs.rgb && !msaa_pass && background.kind != Background::Kind::kSolid &&
                                     !im.mesh_has_label_zero;
  if (composite_background || msaa_boxed) im.CacheBackgroundRgb(background, rw, rh);
  const Clock::time_point t1 = Clock::now();

  ShapeImage(view.rgb, outputs.rgb, rw, rh);
  ShapeImage(view.mask, outputs.mask, rw, rh);
  ShapeImage(view.depth_mm, outputs.depth, rw, rh);
  Impl::Frame frame{mesh, camera, background, outputs, view, lit, lit_spheres};
  frame.msaa_pass = msaa_pass;
  frame.msaa_boxed = msaa_boxed;
  frame.composite_background = composite_background;
  glViewport(0, 0, rw, rh);
  PixelBox box;  // the boxed MSAA pass's rectangle
  // RGB only (the end-to-end pipeline): no label pass at all; the box comes from the vertices.
  const bool label_pass = msaa_pass && (outputs.mask || outputs.depth || !msaa_boxed);
  if (msaa_pass && !label_pass) {
    box = VertexBoundingBox(mesh, im.staging_spheres, camera, cam_from_world, options_.near_mm, r2_max, kMsaaBoxMarginPx);
  }
  frame.readback_s += Seconds(t1, Clock::now());
  if (label_pass) box = im.LabelPass(frame);
  if (msaa_pass) {
    im.MsaaRgbPass(frame, box);
  } else {
    im.SingleSamplePass(frame);
  }
  current.reset();
  const Clock::time_point t2 = Clock::now();
  im.PostProcess(frame, box, reversed);
  const Clock::time_point t3 = Clock::now();

  timing_.upload_s = Seconds(t0, t1);
  timing_.draw_s = frame.draw_s;
  timing_.readback_s = frame.readback_s + Seconds(t2, t3);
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

void Renderer::Impl::MsaaRgbPass(Frame& frame, const PixelBox& box) {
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
  DrawMesh(frame.mesh, frame.lit.program, frame.lit_spheres);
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
               frame.view.rgb.data.data() + 3 * (static_cast<size_t>(box.y0) * frame.Width() + box.x0));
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

}  // namespace handfit
