#pragma once
// Draws everything random about one dataset sample from its config. Sample i depends only on
// (config, i): each aspect (hand, rig, lights, skin, background, markers, render) has its own
// generator RngForItem(SectionSeed(seed, aspect), i), so changing one section of a config
// leaves the draws of the others unchanged. Only our own UniformReal / StandardNormal /
// UniformIndex are used (core/rng.h), so the draws are the same with every standard library.

#include <array>
#include <cstdint>
#include <string>
#include <vector>

#include <Eigen/Geometry>

#include "core/camera.h"
#include "core/palette.h"
#include "dataset/dataset_config.h"
#include "hand/hand_model.h"
#include "hand/hand_pose.h"
#include "hand/hand_shape.h"
#include "renderer/renderer.h"
#include "scenes/scene.h"

namespace handfit::dataset {

// The gestures a config may draw from, as reduced poses (loaded once).
struct GestureLibrary {
  std::vector<std::string> names;
  std::vector<ReducedPose> poses;
};
GestureLibrary LoadGestureLibrary(const PoseSamplingConfig& config);

struct BackgroundSpec {
  enum class Kind { kSolid, kGradient, kNoise, kImage };
  Kind kind = Kind::kSolid;
  std::array<uint8_t, 3> color_a{};  // solid colour, gradient top, noise low
  std::array<uint8_t, 3> color_b{};  // gradient bottom, noise high
  double noise_scale_px = 16.0;
  uint64_t noise_seed = 0;
  size_t image_index = 0;      // into the sorted image list of background.image_dir
  double crop_fraction = 1.0;  // of the largest crop with the view's aspect ratio
  double crop_x = 0.5;         // crop centre, fraction of the free range
  double crop_y = 0.5;
};
std::string BackgroundKindName(BackgroundSpec::Kind kind);  // "solid", "gradient", "noise", "image"

// A grey sphere between camera 1 and the hand.
struct Occluder {
  Eigen::Vector3d center_in_world = Eigen::Vector3d::Zero();
  double radius_mm = 10.0;
  uint8_t grey = 128;
};

struct SampledScene {
  uint64_t index = 0;
  // Hand: its shape (hand_shape_index into the config's pool of sampled hands, -1 for the default
  // hand), side and scale.
  int hand_shape_index = -1;
  HandShape hand_shape = HandShape::Default();
  Side hand_side = Side::kRight;
  HandScale scale;
  std::string pose_source = "uniform";  // "uniform" or "gesture:<name>"
  HandPose pose;                        // 27 DOF, wrist at the world origin
  // Rig: intrinsics, baseline, vergence and placement; roll about the rig's optical axis.
  RigSpec rig;
  double roll_rad = 0.0;
  StereoCalibration calibration;
  Eigen::Isometry3d cam1_from_world = Eigen::Isometry3d::Identity();
  Eigen::Isometry3d cam2_from_world = Eigen::Isometry3d::Identity();
  // Appearance.
  Lighting lighting;
  std::array<uint8_t, 3> skin_srgb{};
  BackgroundSpec background;
  std::array<bool, kNumMarkers> marker_removed{};
  std::vector<Occluder> occluders;
  double marker_radius_mm = 5.0;
  int msaa_samples = 4;
  double image_noise_sigma = 0.0;
  uint64_t image_noise_seed = 0;
};

// The hand model of a sample: its shape, scale and side.
HandModel SampledHandModel(const SampledScene& scene);

// Hand `index` of the config's pool (hand_shape.sampler "anthropometric"): depends only on the
// config's seed, hand_shape options and `index`.
HandShape PooledHandShape(const DatasetConfig& config, int index);

// Draws sample `index`. `gestures` is LoadGestureLibrary(config.pose); `num_background_images`
// the number of images in background.image_dir (0 when unused). Pure: no I/O.
SampledScene SampleScene(const DatasetConfig& config,
                         const GestureLibrary& gestures,
                         size_t num_background_images,
                         uint64_t index);

// The record of a sample's draws as JSON (truth.json's "sample" object).
Json SampledSceneToJson(const SampledScene& scene);

}  // namespace handfit::dataset
