#pragma once
// Synthetic stereo pairs for the vision tests and benchmark, without GL: shaded marker spheres
// ray-cast per pixel (4x4 supersampling, exact for lens distortion: each sample's ray comes
// from the undistorted sample position) over a skin-coloured hand-like ellipse on a dark
// gradient. Ground truth is the projection of each sphere centre.

#include <array>
#include <vector>

#include <Eigen/Core>

#include "core/camera.h"
#include "core/image.h"
#include "core/palette.h"
#include "core/rng.h"

namespace handfit::testing {

struct SyntheticMarker {
  Eigen::Vector3d centre_in_cam1 = Eigen::Vector3d(0, 0, 500);
  double radius_mm = 5.0;
  std::array<uint8_t, 3> srgb = {255, 0, 0};
  bool present = true;  // false: not drawn (a marker that is not there)
};

struct SyntheticStereoOptions {
  std::array<uint8_t, 3> skin_srgb = {224, 172, 140};
  bool draw_hand = true;
  Eigen::Vector3d direction_to_light_in_cam1 = Eigen::Vector3d(-0.3, -0.5, -1.0);
  double ambient = 0.3;
  double specular = 0.35;
  double shininess = 30.0;
  int supersampling = 4;  // samples per pixel axis
};

struct SyntheticStereo {
  ImageRgb8 left;
  ImageRgb8 right;
  std::array<Eigen::Vector2d, kNumMarkers> left_truth_px{};
  std::array<Eigen::Vector2d, kNumMarkers> right_truth_px{};
};

// Seven markers of the palette at random positions in front of the rig (depth 420-600 mm, all
// visible in both views, at least 3 radii apart in 3-D and 30 px apart in each image).
std::array<SyntheticMarker, kNumMarkers> RandomMarkers(Rng& rng, const StereoCalibration& calibration,
                                                       const Palette& palette);

SyntheticStereo RenderSyntheticStereo(const StereoCalibration& calibration,
                                      const std::array<SyntheticMarker, kNumMarkers>& markers,
                                      const SyntheticStereoOptions& options = SyntheticStereoOptions());

// Draws a flat anti-aliased disc (4x4 supersampling) of `srgb` centred at `centre_px`.
void DrawDisc(ImageRgb8& image, const Eigen::Vector2d& centre_px, double radius_px, const std::array<uint8_t, 3>& srgb);

// Adds N(0, sigma) to every channel (8-bit units), rounded and clamped; seeded.
void AddGaussianNoise(ImageRgb8& image, double sigma, Rng& rng);

}  // namespace handfit::testing
