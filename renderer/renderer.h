#pragma once
// Headless rendering of a labelled triangle mesh (hand/mesh.h) through OSMesa (Mesa's
// software rasteriser; no X display, no GPU). One Renderer owns one OSMesa context and its GL
// objects; they persist across frames (vertex data is streamed with glBufferSubData). A
// context is bound to one thread at a time: to render two views in parallel, use one Renderer
// per thread. OSMesa and GLM stay inside renderer/ (PRIVATE); this API uses our types only.
//
// Camera convention (docs/renderer.md): OpenCV pinhole, x right, y down, z forward, lengths mm,
// pixel centres at integer coordinates (pixel (u, v) covers [u - 0.5, u + 0.5) x
// [v - 0.5, v + 0.5)). The GL projection is built from K so that a point projecting to pixel
// (u, v) under ProjectToPixel (without distortion) lands in the centre of the GL fragment of
// column u and GL row v. GL rows count bottom-up and glReadPixels returns them in that order,
// so mapping image row v to GL row v (no flip in NDC) makes the read-back buffer top-row-first
// as OpenCV wants, with no copy; the price is a mirrored winding (front faces are CW in GL
// window coordinates). Image row 0 is the top row in every output.
//
// Lens distortion (OpenCV k1, k2, p1, p2, k3) is applied per vertex in the vertex shader: each
// vertex lands exactly where ProjectToPixel puts it, and the rasteriser then samples RGB, depth
// and label at the distorted image's pixel centres (no resampling, so masks stay exact). Edges
// between vertices stay straight, which is accurate when triangles are small against the
// distortion's curvature (hand-mesh triangles span ~3 px; a 3 px edge at k1 = -0.3 bends by
// < 0.001 px). Large flat polygons (a wall, a table) would need a finer tessellation.
//
// Exact spheres (Mesh::spheres, the markers) are ray-cast (renderer/sphere_impostors.h): each
// pixel centre, or each MSAA sample, is undistorted into its camera ray and tested against the
// sphere, so the outline, the depth and the label are the true sphere's (no facets), at the cost
// of two triangles per sphere. This needs GL 4.0 (gl_SampleMask); without it, or with
// RendererOptions::spheres_as_triangles, spheres are drawn as icospheres; so are all of a
// render's spheres when one of them reaches the near plane (triangles are clipped there).
//
// Outputs per view:
//   rgb      sRGB, 8 bits per channel.
//   depth_mm metric depth along the camera z axis, float mm, 0 for background.
//   mask     instance labels: 0 background, 1 hand, 2..8 marker id 0..6 (hand/mesh.h labels).

#include <array>
#include <cstdint>
#include <memory>
#include <optional>
#include <string>
#include <vector>

#include <Eigen/Core>
#include <Eigen/Geometry>

#include "core/camera.h"
#include "core/image.h"
#include "hand/mesh.h"

namespace handfit {

// A directional light fixed in the world frame.
struct DirectionalLight {
  Eigen::Vector3d direction_to_light_in_world = Eigen::Vector3d(0, 1, 0);  // need not be unit
  std::array<double, 3> color = {1.0, 1.0, 1.0};                           // linear RGB
  double intensity = 1.0;
};

// Phong lighting: c = albedo * (ambient + sum_l I_l max(n.l, 0)) + specular * sum_l I_l
// max(r.v, 0)^shininess, with albedo the vertex colour. Skin and markers use separate
// specular settings (markers are glossy plastic, skin is mostly matte).
struct Lighting {
  std::vector<DirectionalLight> lights = {DirectionalLight{}};
  double ambient = 0.25;
  double skin_specular = 0.08;
  double skin_shininess = 12.0;
  double marker_specular = 0.25;
  double marker_shininess = 40.0;
  void Check() const;  // throws std::invalid_argument on negative or non-finite values
};

struct Background {
  enum class Kind { kSolid, kGradient, kImage };
  Kind kind = Kind::kSolid;
  std::array<uint8_t, 3> color_top = {40, 40, 48};     // solid colour, or the gradient's top row
  std::array<uint8_t, 3> color_bottom = {40, 40, 48};  // the gradient's bottom row
  ImageRgb8 image;  // kImage: resized (nearest) to the view when the size differs
};

// Loads a PNG/JPEG as a background image. Throws std::runtime_error naming the file.
ImageRgb8 LoadBackgroundImage(const std::string& path);

struct RendererOptions {
  // 0 or 1: no multisampling; otherwise the sample count for the RGB image (2, 4, 8). Depth and
  // mask are always single-sample (one label and one depth per pixel centre).
  int msaa_samples = 0;
  // With multisampling, where the multisampled RGB pass runs. false (default): only over the
  // bounding box of the mesh's pixels (label != 0 in the single-sample label pass, which runs
  // first), dilated by kMsaaBoxMarginPx and clamped to the view; outside it the RGB is the
  // background as the single-sample path composites it (no mesh sample reaches there). true:
  // over the whole view (a reference for tests and benchmarks).
  // Depth and mask are the same either way; RGB differs by at most a level (docs/renderer.md).
  bool msaa_whole_view = false;
  // With multisampling, and RGB, mask and depth all asked for: multisample only where it changes
  // pixels. A single-sample lit pass gives the mask, the depth and the RGB; the pixels with
  // another label or a depth step beyond kMsaaEdgeDepthStepMm (renderer/msaa_edges.h) in their
  // 8-neighbourhood are the edges; only the triangles that can reach an edge pixel (and the
  // spheres) are drawn multisampled, over the edges' box, and only edge pixels take the resolved
  // colour. Edge pixels are the full multisampled pass's bytes; the others differ from it by the
  // resolve's blend across interior triangle edges (docs/renderer.md, "Edge-only multisampling").
  // Mask and depth are those of the other modes. Ignored with msaa_whole_view.
  bool msaa_edges_only = false;
  // Where the Lighting model is evaluated. false (default): at the vertices, the display-encoded
  // colour interpolated across each triangle (the procedural hand's triangles cover a few pixels,
  // its marker spheres' about one). true: per pixel (a reference for tests and benchmarks, ~20 %
  // slower). docs/renderer.md.
  bool lighting_per_pixel = false;
  // Exact spheres drawn as icospheres of kSphereTriangleSubdivisions levels instead of ray-cast
  // (a reference for tests and benchmarks). docs/renderer.md, "Exact spheres".
  bool spheres_as_triangles = false;
  // Near and far clip planes along z, mm. Geometry outside is not drawn.
  double near_mm = 10.0;
  double far_mm = 5000.0;
  void Check() const;  // throws std::invalid_argument
};

// Margin around the mesh pixels' bounding box for the boxed MSAA pass, px: a 4x sample sits at
// most 0.375 px from its pixel centre, so a pixel with mesh samples but an uncovered centre is
// next to a covered one unless the silhouette is thinner than a pixel there.
inline constexpr int kMsaaBoxMarginPx = 2;

// Icosphere level of exact spheres drawn as triangles (1280 triangles each; the scenes' marker
// spheres were meshed so before they became exact).
inline constexpr int kSphereTriangleSubdivisions = 3;

struct RenderedView {
  ImageRgb8 rgb;
  ImageDepth32f depth_mm;
  ImageGray8 mask;
};

// What to produce; skipping outputs saves read-back time.
struct RenderOutputs {
  bool rgb = true;
  bool depth = true;
  bool mask = true;
};

// Wall time of the last Render() call, split by phase, seconds.
struct RenderTiming {
  double upload_s = 0.0;
  double draw_s = 0.0;      // draw calls + glFinish
  double readback_s = 0.0;  // glReadPixels + splitting RGBA into RGB and label
  double distort_s = 0.0;   // always 0: lens distortion is applied per vertex, inside draw_s
};

// True when an OSMesa context can be created here (tests use it to GTEST_SKIP).
bool OsMesaAvailable();

// True once this process has created an OSMesa context (OsMesaAvailable included): llvmpipe's
// rasteriser threads then run, and a fork()ed child could not render (it has none of them).
bool OsMesaUsedInProcess();

class Renderer {
 public:
  // Creates an OSMesa context (core profile 3.3 when available) and the GL objects for images
  // up to the given size (resized on demand). Throws std::runtime_error with a clear message
  // when no OSMesa/GL context can be created.
  explicit Renderer(const RendererOptions& options = RendererOptions());
  ~Renderer();
  Renderer(const Renderer&) = delete;
  Renderer& operator=(const Renderer&) = delete;

  // Renders `mesh` (positions mm in the world frame) as seen by `camera` at `cam_from_world`.
  // The image size is the camera's. Throws std::invalid_argument for a bad camera or mesh
  // (sizes of the per-vertex arrays differ, index out of range) and std::runtime_error when GL
  // reports an error or an incomplete framebuffer.
  RenderedView Render(const Mesh& mesh,
                      const CameraIntrinsics& camera,
                      const Eigen::Isometry3d& cam_from_world,
                      const Lighting& lighting,
                      const Background& background,
                      const RenderOutputs& outputs = RenderOutputs());

  // As Render, into `view`: its images' storage is reused when their size matches (a render
  // loop that keeps its RenderedView allocates nothing per frame); outputs not requested are
  // left empty.
  void RenderInto(const Mesh& mesh,
                  const CameraIntrinsics& camera,
                  const Eigen::Isometry3d& cam_from_world,
                  const Lighting& lighting,
                  const Background& background,
                  RenderedView& view,
                  const RenderOutputs& outputs = RenderOutputs());

  // Changes the RGB multisampling (0 or 1: off); the buffers are reallocated on the next Render.
  // Throws std::invalid_argument above the GL's maximum.
  void SetMsaaSamples(int samples);

  const RenderTiming& last_timing() const { return timing_; }
  const RendererOptions& options() const { return options_; }
  // "OpenGL 4.5 (Core Profile) Mesa 22.3.6, llvmpipe (LLVM 15.0.6, 256 bits)".
  std::string GlInfo() const;

 private:
  struct Impl;
  std::unique_ptr<Impl> impl_;
  RendererOptions options_;
  RenderTiming timing_;
};

// The GL clip-from-camera projection that realises K exactly for a width x height viewport,
// applied directly to OpenCV camera coordinates (x right, y down, z forward; w_clip = z):
//   x_ndc = (2 (fx x/z + cx) + 1) / width - 1,   y_ndc = (2 (fy y/z + cy) + 1) / height - 1,
//   z_ndc = -1 at z = near_mm, +1 at z = far_mm.
// The +1 is the half-pixel shift: OpenCV's pixel u is centred at u, GL's fragment u at u + 0.5.
// y_ndc grows with v, so image row v is GL row v (see the top of this file). Exposed for tests.
Eigen::Matrix4d GlProjectionFromK(const CameraIntrinsics& camera, double near_mm, double far_mm);

// The centroid (centre) of the image of a sphere: a sphere's silhouette under a pinhole is an
// ellipse whose centre is not the projection of the sphere's centre. For a centre c = (X, Y, Z)
// in the camera frame and radius r < |c|, the ellipse centre in normalised coordinates is
// (X, Y) Z / (Z^2 - r^2) (the tangent cone's conic). With lens distortion the distorted centre
// is returned (the distorted silhouette is no longer an ellipse; the error is second order in
// r/Z). nullopt when the sphere is not entirely in front of the camera (Z <= r).
std::optional<Eigen::Vector2d> SphereImageCentroidPx(const CameraIntrinsics& camera,
                                                     const Eigen::Vector3d& center_in_cam,
                                                     double radius_mm);

}  // namespace handfit
