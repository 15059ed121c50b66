#include "tests/vision/synthetic_stereo.h"

#include <algorithm>
#include <cmath>

#include "vision/calibration_io.h"

namespace handfit::testing {
namespace {

double SrgbToLinear(double c) {
  c /= 255.0;
  return c <= 0.04045 ? c / 12.92 : std::pow((c + 0.055) / 1.055, 2.4);
}

uint8_t LinearToSrgb(double c) {
  c = std::clamp(c, 0.0, 1.0);
  const double s = c <= 0.0031308 ? 12.92 * c : 1.055 * std::pow(c, 1 / 2.4) - 0.055;
  return static_cast<uint8_t>(std::lround(s * 255.0));
}

void FillBackground(ImageRgb8& image, const CameraIntrinsics& camera, const SyntheticStereoOptions& options,
                    const Eigen::Vector2d& hand_centre_px, double hand_scale_px) {
  (void)camera;
  for (int y = 0; y < image.height; ++y) {
    const uint8_t g = static_cast<uint8_t>(30 + 30 * y / std::max(1, image.height - 1));
    for (int x = 0; x < image.width; ++x) {
      uint8_t* p = image.Pixel(x, y);
      p[0] = g;
      p[1] = g;
      p[2] = static_cast<uint8_t>(g + 8);
      if (!options.draw_hand) continue;
      const double dx = (x - hand_centre_px.x()) / (0.8 * hand_scale_px);
      const double dy = (y - hand_centre_px.y()) / (1.2 * hand_scale_px);
      const double r2 = dx * dx + dy * dy;
      if (r2 < 1.0) {
        const double shade = 0.75 + 0.25 * std::sqrt(1.0 - r2);
        for (int c = 0; c < 3; ++c) p[c] = static_cast<uint8_t>(std::lround(options.skin_srgb[c] * shade));
      }
    }
  }
}

// Renders the spheres into one view whose pose is cam_from_cam1.
void RenderView(ImageRgb8& image, const CameraIntrinsics& camera, const Eigen::Isometry3d& cam_from_cam1,
                const std::array<SyntheticMarker, kNumMarkers>& markers, const SyntheticStereoOptions& options,
                std::array<Eigen::Vector2d, kNumMarkers>& truth_px) {
  const Eigen::Vector3d light = (cam_from_cam1.linear() * options.direction_to_light_in_cam1).normalized();
  struct Sphere {
    Eigen::Vector3d c;
    double r;
    std::array<double, 3> albedo;
  };
  std::vector<Sphere> spheres;
  Eigen::Vector2d lo(1e9, 1e9), hi(-1e9, -1e9);
  for (int m = 0; m < kNumMarkers; ++m) {
    const Eigen::Vector3d c = cam_from_cam1 * markers[m].centre_in_cam1;
    truth_px[m] = ProjectToPixel(camera, c).value_or(Eigen::Vector2d(-1, -1));
    if (!markers[m].present) continue;
    spheres.push_back({c, markers[m].radius_mm,
                       {SrgbToLinear(markers[m].srgb[0]), SrgbToLinear(markers[m].srgb[1]),
                        SrgbToLinear(markers[m].srgb[2])}});
  }
  std::sort(spheres.begin(), spheres.end(), [](const Sphere& a, const Sphere& b) { return a.c.z() > b.c.z(); });
  const int ss = options.supersampling;
  for (const Sphere& s : spheres) {
    // Pixel bounding box: project points around the sphere generously.
    const double extent_px = 1.6 * camera.fx_px * s.r / (s.c.z() - s.r) + 3;
    const Eigen::Vector2d centre = *ProjectToPixel(camera, s.c);
    const int x0 = std::max(0, static_cast<int>(std::floor(centre.x() - extent_px)));
    const int x1 = std::min(image.width - 1, static_cast<int>(std::ceil(centre.x() + extent_px)));
    const int y0 = std::max(0, static_cast<int>(std::floor(centre.y() - extent_px)));
    const int y1 = std::min(image.height - 1, static_cast<int>(std::ceil(centre.y() + extent_px)));
    for (int y = y0; y <= y1; ++y) {
      for (int x = x0; x <= x1; ++x) {
        uint8_t* p = image.Pixel(x, y);
        std::array<double, 3> acc = {0, 0, 0};
        int hits = 0;
        for (int sy = 0; sy < ss; ++sy) {
          for (int sx = 0; sx < ss; ++sx) {
            const Eigen::Vector2d sample(x - 0.5 + (sx + 0.5) / ss, y - 0.5 + (sy + 0.5) / ss);
            const Eigen::Vector3d ray = PixelToNormalized(camera, sample).homogeneous().normalized();
            // Nearest sphere hit along the ray (the other spheres occlude).
            double best_t = INFINITY;
            const Sphere* hit = nullptr;
            for (const Sphere& o : spheres) {
              const double b = ray.dot(o.c);
              const double disc = b * b - (o.c.squaredNorm() - o.r * o.r);
              if (disc < 0) continue;
              const double t = b - std::sqrt(disc);
              if (t > 0 && t < best_t) {
                best_t = t;
                hit = &o;
              }
            }
            if (hit != &s) {
              // Background, or a sphere drawn before (farther) or after (nearer, which repaints).
              for (int c = 0; c < 3; ++c) acc[c] += p[c];
              continue;
            }
            ++hits;
            const Eigen::Vector3d point = best_t * ray;
            const Eigen::Vector3d n = (point - s.c).normalized();
            const double diffuse = std::max(0.0, n.dot(light));
            const Eigen::Vector3d view = -ray;
            const Eigen::Vector3d refl = 2 * n.dot(light) * n - light;
            const double spec = options.specular * std::pow(std::max(0.0, refl.dot(view)), options.shininess);
            for (int c = 0; c < 3; ++c) {
              acc[c] += LinearToSrgb(s.albedo[c] * (options.ambient + (1 - options.ambient) * diffuse) + spec);
            }
          }
        }
        if (hits == 0) continue;
        // Samples are averaged as encoded sRGB values, as the renderer's MSAA resolve does.
        for (int c = 0; c < 3; ++c) p[c] = static_cast<uint8_t>(std::lround(acc[c] / (ss * ss)));
      }
    }
  }
}

}  // namespace

std::array<SyntheticMarker, kNumMarkers> RandomMarkers(Rng& rng, const StereoCalibration& calibration,
                                                       const Palette& palette) {
  std::array<SyntheticMarker, kNumMarkers> markers;
  const Eigen::Isometry3d cam2_from_cam1 = calibration.Cam2FromCam1();
  const Eigen::Vector3d rig_centre_in_cam1 = -0.5 * calibration.R.transpose() * calibration.T;
  for (int m = 0; m < kNumMarkers; ++m) {
    markers[m].srgb = palette[m].srgb;
    for (int attempt = 0; attempt < 1000; ++attempt) {
      const double z = UniformReal(rng, 420, 600);
      const Eigen::Vector3d c(UniformReal(rng, -0.35, 0.35) * z + rig_centre_in_cam1.x(),
                              UniformReal(rng, -0.3, 0.3) * z, z);
      const auto p1 = ProjectToPixel(calibration.camera1, c);
      const auto p2 = ProjectToPixel(calibration.camera2, cam2_from_cam1 * c);
      const double margin = 20;
      auto inside = [&](const std::optional<Eigen::Vector2d>& p, const CameraIntrinsics& cam) {
        return p && p->x() > margin && p->y() > margin && p->x() < cam.width_px - margin &&
               p->y() < cam.height_px - margin;
      };
      if (!inside(p1, calibration.camera1) || !inside(p2, calibration.camera2)) continue;
      bool ok = true;
      for (int k = 0; k < m && ok; ++k) {
        const Eigen::Vector3d& o = markers[k].centre_in_cam1;
        if ((o - c).norm() < 3 * markers[k].radius_mm) ok = false;
        if ((*ProjectToPixel(calibration.camera1, o) - *p1).norm() < 30) ok = false;
        if ((*ProjectToPixel(calibration.camera2, cam2_from_cam1 * o) - *p2).norm() < 30) ok = false;
      }
      if (!ok) continue;
      markers[m].centre_in_cam1 = c;
      break;
    }
  }
  return markers;
}

SyntheticStereo RenderSyntheticStereo(const StereoCalibration& calibration,
                                      const std::array<SyntheticMarker, kNumMarkers>& markers,
                                      const SyntheticStereoOptions& options) {
  SyntheticStereo out;
  out.left = ImageRgb8(calibration.camera1.width_px, calibration.camera1.height_px);
  out.right = ImageRgb8(calibration.camera2.width_px, calibration.camera2.height_px);
  Eigen::Vector3d mean = Eigen::Vector3d::Zero();
  for (const auto& m : markers) mean += m.centre_in_cam1 / kNumMarkers;
  const Eigen::Isometry3d cam2_from_cam1 = calibration.Cam2FromCam1();
  const double scale1 = calibration.camera1.fx_px * 60.0 / mean.z();
  FillBackground(out.left, calibration.camera1, options,
                 ProjectToPixel(calibration.camera1, mean).value_or(Eigen::Vector2d(320, 240)), scale1);
  FillBackground(out.right, calibration.camera2, options,
                 ProjectToPixel(calibration.camera2, cam2_from_cam1 * mean).value_or(Eigen::Vector2d(320, 240)),
                 scale1);
  RenderView(out.left, calibration.camera1, Eigen::Isometry3d::Identity(), markers, options, out.left_truth_px);
  RenderView(out.right, calibration.camera2, cam2_from_cam1, markers, options, out.right_truth_px);
  return out;
}

void DrawDisc(ImageRgb8& image, const Eigen::Vector2d& centre_px, double radius_px, const std::array<uint8_t, 3>& srgb) {
  const int x0 = std::max(0, static_cast<int>(std::floor(centre_px.x() - radius_px - 1)));
  const int x1 = std::min(image.width - 1, static_cast<int>(std::ceil(centre_px.x() + radius_px + 1)));
  const int y0 = std::max(0, static_cast<int>(std::floor(centre_px.y() - radius_px - 1)));
  const int y1 = std::min(image.height - 1, static_cast<int>(std::ceil(centre_px.y() + radius_px + 1)));
  constexpr int kSs = 4;
  for (int y = y0; y <= y1; ++y) {
    for (int x = x0; x <= x1; ++x) {
      int hits = 0;
      for (int sy = 0; sy < kSs; ++sy) {
        for (int sx = 0; sx < kSs; ++sx) {
          const double dx = x - 0.5 + (sx + 0.5) / kSs - centre_px.x();
          const double dy = y - 0.5 + (sy + 0.5) / kSs - centre_px.y();
          if (dx * dx + dy * dy <= radius_px * radius_px) ++hits;
        }
      }
      if (hits == 0) continue;
      const double a = static_cast<double>(hits) / (kSs * kSs);
      uint8_t* p = image.Pixel(x, y);
      for (int c = 0; c < 3; ++c) p[c] = static_cast<uint8_t>(std::lround(a * srgb[c] + (1 - a) * p[c]));
    }
  }
}

void AddGaussianNoise(ImageRgb8& image, double sigma, Rng& rng) {
  for (uint8_t& v : image.data) {
    v = static_cast<uint8_t>(std::clamp(std::lround(v + sigma * StandardNormal(rng)), 0L, 255L));
  }
}

}  // namespace handfit::testing
