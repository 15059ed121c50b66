#include "renderer/renderer.h"

#include <chrono>
#include <cmath>
#include <cstring>
#include <mutex>
#include <optional>
#include <stdexcept>
#include <string>

#include <opencv2/core.hpp>
#include <opencv2/imgcodecs.hpp>
#include <opencv2/imgproc.hpp>  // cvtColor

#include "core/check.h"
#include "core/malloc_tuning.h"
#include "hand/hand_mesh.h"
#include "renderer/gl_context.h"
#include "renderer/gl_core.h"
#include "renderer/readback.h"
#include "renderer/shaders.h"
#include "renderer/sphere_impostors.h"

namespace handfit {
namespace {

using internal::CameraUniformValues;
using internal::kMaxLights;
using internal::PixelBox;
using internal::ReversedDepth;
using internal::Seconds;
using internal::VertexBoundingBox;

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

bool OsMesaUsedInProcess() { return gl::OsMesaContextsCreated(); }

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
  const bool msaa_requested = im.samples > 0 && outputs.rgb;
  // Edge-only multisampling: a single-sample lit pass first (so the spheres' lit program starts
  // single-sampled), the multisampled pass after it (RenderEdgesMultisampled).
  const bool edges_only =
      msaa_requested && options_.msaa_edges_only && !options_.msaa_whole_view && outputs.mask && outputs.depth;
  const bool msaa_pass = msaa_requested && !edges_only;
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
    im.MsaaRgbPass(frame, box, view.rgb.data.data(), false);
  } else {
    im.SingleSamplePass(frame);
  }
  current.reset();
  const Clock::time_point t2 = Clock::now();
  im.PostProcess(frame, box, reversed);
  const Clock::time_point t3 = Clock::now();
  if (edges_only) {
    current.emplace(im.context);
    im.PrepareSpheres(camera_values, lighting, reversed, cam_from_world, im.drawn_samples);
    im.EdgeMsaaPass(frame, cam_from_world, options_.near_mm, r2_max);
    current.reset();
  }

  timing_.upload_s = Seconds(t0, t1);
  timing_.draw_s = frame.draw_s;
  timing_.readback_s = frame.readback_s + Seconds(t2, t3);
}

}  // namespace handfit
