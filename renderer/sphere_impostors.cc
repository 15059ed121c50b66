#include "renderer/sphere_impostors.h"

#include <array>
#include <cmath>
#include <cstring>

namespace handfit::internal {

std::optional<std::array<Eigen::Vector3d, 4>> SphereQuadInCam(const Eigen::Vector3d& center, double radius,
                                                             double near_mm) {
  if (!(center.z() - radius > near_mm)) return std::nullopt;
  // The disc where the tangent cone from the camera centre crosses the plane through the
  // centre perpendicular to the viewing ray has radius r d / sqrt(d^2 - r^2).
  const double distance = center.norm();
  const Eigen::Vector3d axis = center / distance;
  const double half = kSphereQuadMargin * radius * distance / std::sqrt(distance * distance - radius * radius);
  const Eigen::Vector3d e1 = axis.unitOrthogonal() * half;
  const Eigen::Vector3d e2 = axis.cross(e1);
  const std::array<Eigen::Vector3d, 4> corners = {center - e1 - e2, center + e1 - e2, center + e1 + e2,
                                                  center - e1 + e2};
  for (const Eigen::Vector3d& corner : corners) {
    if (!(corner.z() > near_mm)) return std::nullopt;
  }
  return corners;
}

bool SphereQuadsFit(const std::vector<MeshSphere>& spheres, const Eigen::Isometry3d& cam_from_world, double near_mm) {
  for (const MeshSphere& sphere : spheres) {
    if (!SphereQuadInCam(cam_from_world * sphere.center.cast<double>(), sphere.radius_mm, near_mm)) return false;
  }
  return true;
}

void AppendSphereQuads(const std::vector<MeshSphere>& spheres,
                       const Eigen::Isometry3d& cam_from_world,
                       double near_mm,
                       std::vector<SphereQuadVertex>* out) {
  const Eigen::Isometry3d world_from_cam = cam_from_world.inverse();
  for (const MeshSphere& sphere : spheres) {
    const Eigen::Vector3d center = cam_from_world * sphere.center.cast<double>();
    const std::optional<std::array<Eigen::Vector3d, 4>> corners = SphereQuadInCam(center, sphere.radius_mm, near_mm);
    if (!corners) continue;
    SphereQuadVertex vertex{};
    const Eigen::Vector4f sphere_in_cam(center.x(), center.y(), center.z(), sphere.radius_mm);
    std::memcpy(vertex.sphere_in_cam, sphere_in_cam.data(), sizeof(vertex.sphere_in_cam));
    for (int c = 0; c < 3; ++c) vertex.color_label[c] = sphere.color[c];
    vertex.color_label[3] = sphere.label;
    for (int k : {0, 1, 2, 0, 2, 3}) {
      const Eigen::Vector3f corner_in_world = (world_from_cam * (*corners)[k]).cast<float>();
      std::memcpy(vertex.position, corner_in_world.data(), sizeof(vertex.position));
      out->push_back(vertex);
    }
  }
}

// a_position is the quad corner, projected (and distorted) by ClipPosition like any vertex;
// v_ray its undistorted normalised coordinates, interpolated linearly in the image: exact
// without distortion, a close first guess of the undistortion with it.
const char* const kSphereVertexMain = R"(
layout(location = 3) in vec4 a_sphere;
flat out vec4 v_sphere;
flat out vec4 v_color_label;
noperspective out vec2 v_ray;
void main() {
  vec4 cam = u_cam_from_world * vec4(a_position, 1.0);
  v_ray = cam.xy / cam.z;
  v_sphere = a_sphere;
  v_color_label = a_color_label;
  gl_Position = ClipPosition();
}
)";

// The ray of an image position: OpenCV's undistortion (fixed-point iteration, as undistortPoints)
// of the model ClipPosition applies, radial clamp included, started from the interpolated ray
// (its error is second order in the quad's size, a few 1e-5; each step divides it by > 5 at
// |k1| r^2 < 0.1, and with no distortion the first step is exact). A loop to convergence from the
// distorted position instead made llvmpipe's shader ~2 ms per stereo pair slower.
// The sphere test uses |c x d|, not |c|^2 - (c.d)^2, which cancels in float at 500 mm.
const char* const kSphereFragmentMain = R"(
flat in vec4 v_sphere;       // centre in the camera frame (mm), radius
flat in vec4 v_color_label;  // sRGB, label / 255
noperspective in vec2 v_ray;
uniform vec4 u_k;            // fx, fy, cx, cy
uniform float u_dist[5];
uniform float u_r2_max;
uniform int u_samples;          // 0: single-sample (the pixel centre); else the MSAA sample count
uniform vec2 u_sample_pos[16];  // sample positions within the pixel, [0, 1)^2, GL's order
uniform vec2 u_depth_ab;        // window depth of camera z: a + b / z (ReversedDepth)
uniform mat4 u_world_from_cam;
layout(location = 0) out vec4 o_color_label;

vec2 Undistort(vec2 px, vec2 guess) {
  vec2 xd = (px - u_k.zw) / u_k.xy;
  vec2 x = guess;
  for (int i = 0; i < 3; ++i) {
    float r2 = dot(x, x);
    float rc = min(r2, u_r2_max);
    float radial = 1.0 + rc * (u_dist[0] + rc * (u_dist[1] + rc * u_dist[4]));
    vec2 tangential = vec2(2.0 * u_dist[2] * x.x * x.y + u_dist[3] * (r2 + 2.0 * x.x * x.x),
                           u_dist[2] * (r2 + 2.0 * x.y * x.y) + 2.0 * u_dist[3] * x.x * x.y);
    x = (xd - tangential) / radial;
  }
  return x;
}

// Whether the ray through image position px meets the sphere; its unit direction and the
// distance to the nearer intersection.
bool Hit(vec2 px, vec2 guess, out vec3 dir, out float t) {
  dir = normalize(vec3(Undistort(px, guess), 1.0));
  vec3 q = cross(v_sphere.xyz, dir);
  float h2 = v_sphere.w * v_sphere.w - dot(q, q);
  t = dot(v_sphere.xyz, dir) - sqrt(max(h2, 0.0));
  return h2 >= 0.0;
}

void main() {
  vec2 ray_dx = dFdx(v_ray);  // per pixel; before any discard (derivatives need the whole quad)
  vec2 ray_dy = dFdy(v_ray);
  vec2 center = gl_FragCoord.xy - 0.5;  // window (u + 0.5, v + 0.5) is pixel (u, v): GL row = image row
  vec3 dir;
  float t;
  if (u_samples == 0) {
    if (!Hit(center, v_ray, dir, t)) discard;
  } else {
    int mask = 0;
    vec2 sum = vec2(0.0);
    for (int i = 0; i < u_samples; ++i) {
      vec2 o = u_sample_pos[i] - 0.5;
      if (Hit(center + o, v_ray + ray_dx * o.x + ray_dy * o.y, dir, t)) {
        mask |= 1 << i;
        sum += o;
      }
    }
    if (mask == 0) discard;
    gl_SampleMask[0] = mask;
    // Depth and colour at the covered samples' centroid (as centroid interpolation does).
    vec2 o = sum / float(bitCount(mask));
    Hit(center + o, v_ray + ray_dx * o.x + ray_dy * o.y, dir, t);
  }
  vec3 p_cam = t * dir;
  gl_FragDepth = u_depth_ab.x + u_depth_ab.y / p_cam.z;
#ifdef SPHERE_LIT
  vec3 normal = mat3(u_world_from_cam) * ((p_cam - v_sphere.xyz) / v_sphere.w);
  vec3 position = (u_world_from_cam * vec4(p_cam, 1.0)).xyz;
  vec3 albedo = pow(v_color_label.rgb, vec3(2.2));
  o_color_label = vec4(Encode(Phong(position, normal, albedo, v_color_label.a, false)), v_color_label.a);
#else
  o_color_label = vec4(0.0, 0.0, 0.0, v_color_label.a);
#endif
}
)";

}  // namespace handfit::internal
