#pragma once
// Dataset configuration: what a synthetic dataset randomises, read from a strict JSON file
// (scenes/datasets/*.json, format "handfit.dataset-config/1"). docs/datasets.md lists every key.
//
// Conventions: lengths mm, angles in degrees in the file and radians in this struct (the
// members say which), image sizes and focal lengths in pixels. A range is written either as
// [lo, hi] or as a single number (lo = hi); a sample draws uniformly in [lo, hi).
// Strictness: unknown keys, wrong types, negative counts, lo > hi and values outside a key's
// admissible interval throw std::invalid_argument naming the key ("rig.distance_mm: lo 600 >
// hi 400"). Every key is optional; the defaults are the values below.

#include <array>
#include <cstdint>
#include <string>
#include <vector>

#include "core/json_io.h"

namespace handfit::dataset {

struct Range {
  double lo = 0.0;
  double hi = 0.0;
};

// How finger poses are drawn. A mixture: each sample picks "uniform" with probability
// uniform_weight / (uniform_weight + gesture_weight), else a gesture.
struct PoseSamplingConfig {
  double uniform_weight = 1.0;   // uniform within ReducedLimits (the constrained parameterisation)
  double gesture_weight = 1.0;   // one of `gestures`, each reduced finger angle jittered
  std::vector<std::string> gestures;  // empty = all of assets/gestures/
  double gesture_jitter_rad = 0.0872664625997165;  // sd of the Gaussian jitter (file: gesture_jitter_deg, 5)
  // Wrist rotation phi_x, phi_y, phi_z (Eq. 11), uniform per axis (file: wrist_rotation_deg).
  std::array<Range, 3> wrist_rotation_rad{};
};

struct HandScaleConfig {
  Range uniform{0.9, 1.1};  // HandScale::uniform
  Range finger{0.95, 1.05};  // each HandScale::finger[f], drawn independently
};

// The hand's own dimensions (docs/hands.md): the default hand, or hands drawn from the
// anthropometric sampler (hand/hand_shape_sampler.h). A pool of `pool` hands is drawn from the
// dataset seed and each sample takes one of them, so every job meshes each hand once; the
// hand_scale factors apply on top. The mesh is built from the shape itself.
struct HandShapeConfig {
  std::string sampler = "default";    // "default" or "anthropometric"
  double female_fraction = 0.5;       // [0, 1]
  double individual_variation = 1.0;  // [0, 2], HandShapeSamplerOptions
  int pool = 64;                      // [1, 4096] distinct hands
};

// Left hands (the right hand's mirror image, hand/handedness.h): each sample is a left hand with
// this probability.
struct HandednessConfig {
  double left_fraction = 0.0;  // [0, 1]
};

// The stereo rig around the hand. The rig centre sits at `distance_mm` from the target (the
// palm centre plus a random offset), in the direction given by azimuth (about the wrist's x
// axis, towards radial +z) and elevation (towards distal +x) from the palm normal (+y, volar).
// Camera 1 is half a baseline to the left of the rig centre along its image x axis, camera 2
// half a baseline to the right; with `verge` both look at the target, else both are parallel.
struct RigConfig {
  Range distance_mm{420, 600};
  Range azimuth_rad{-0.5235987755982988, 0.5235987755982988};    // file: azimuth_deg [-30, 30]
  Range elevation_rad{-0.3490658503988659, 0.3490658503988659};  // file: elevation_deg [-20, 20]
  Range roll_rad{-0.17453292519943295, 0.17453292519943295};     // file: roll_deg [-10, 10]
  Range target_offset_mm{0, 15};  // distance of the look-at point from the palm centre
  Range baseline_mm{100, 140};
  bool verge = true;
  Range focal_length_px{560, 640};  // at 640x480; scaled with the width for other resolutions
  Range principal_offset_px{-4, 4};  // cx, cy offset from the image centre, each drawn
  std::vector<std::array<int, 2>> resolutions{{640, 480}};  // [width, height], one picked per sample
  // OpenCV distortion, each coefficient uniform in its range; the same lens for both cameras.
  std::array<Range, 5> distortion{};  // k1, k2, p1, p2, k3
};

struct LightsConfig {
  std::array<int, 2> count{1, 3};  // number of directional lights, uniform integer in [lo, hi]
  Range intensity{0.5, 0.9};
  Range ambient{0.15, 0.35};
  double cone_rad = 1.0471975511965976;  // lights come from within this angle of the viewing direction (file: cone_deg 60)
};

struct SkinConfig {
  // Base skin tones (sRGB); one is picked per sample and each channel jittered uniformly.
  std::vector<std::array<int, 3>> tones{{224, 172, 140}, {198, 134, 100}, {160, 110, 80}, {120, 80, 56}, {236, 192, 160}};
  double jitter = 10.0;  // +- per channel, sRGB units
};

struct BackgroundConfig {
  double solid_weight = 1.0;
  double gradient_weight = 1.0;
  double noise_weight = 1.0;
  double image_weight = 0.0;
  std::string image_dir;  // as written in the file (hashed); required when image_weight > 0
  std::string image_dir_resolved;  // image_dir resolved against the config file's folder (not hashed)
  Range noise_scale_px{8, 64};  // feature size of the procedural value noise
};

// Marker removal (the sphere is not rendered, COCO v = 0) and occluders (grey spheres between
// camera 1 and the hand; they count as background in the mask).
struct MarkersConfig {
  double remove_probability = 0.0;  // per marker
  double occluder_probability = 0.0;  // per sample
  std::array<int, 2> occluder_count{1, 2};
  Range occluder_radius_mm{8, 20};
};

// Rendering knobs.
struct RenderConfig {
  int msaa_samples = 4;  // RGB multisampling (0 or 1 = off, 2, 4, 8): anti-aliased edges (docs/datasets.md, Speed)
  Range marker_radius_mm{5, 5};
  Range image_noise_sigma{0, 2};  // Gaussian RGB noise, 8-bit units, per view
};

struct OutputConfig {
  int png_compression = 1;  // deflate level 0..9 of the RGB PNGs; depth and masks: DeflateLevelForRuns (png_codec.h)
  double depth_units_per_mm = 10.0;  // 16-bit depth PNG value = round(depth_mm * this); 0 = background
};

struct DatasetConfig {
  std::string name = "default";
  uint64_t seed = 1;
  PoseSamplingConfig pose;
  HandScaleConfig hand_scale;
  HandShapeConfig hand_shape;
  HandednessConfig handedness;
  RigConfig rig;
  LightsConfig lights;
  SkinConfig skin;
  BackgroundConfig background;
  MarkersConfig markers;
  RenderConfig render;
  OutputConfig output;
};

// Parses and validates a config. `context` (usually the file name) starts every message.
// `base_dir` resolves a relative background.image_dir. Throws std::invalid_argument.
DatasetConfig DatasetConfigFromJson(const Json& json, const std::string& context, const std::string& base_dir = ".");
DatasetConfig LoadDatasetConfig(const std::string& path);

// The effective config with every default filled in, degrees at the edge, keys sorted. It is
// what the manifest records, and a valid config file itself.
Json ConfigToJson(const DatasetConfig& config);

// "sha256:<hex>" of ConfigToJson(config).dump() (compact, sorted keys).
std::string ConfigHash(const DatasetConfig& config);

// The default config shipped with the project: scenes/datasets/default.json.
std::string DefaultConfigPath();

}  // namespace handfit::dataset
