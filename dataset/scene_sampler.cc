#include "dataset/scene_sampler.h"

#include <algorithm>
#include <cmath>

#include "core/check.h"
#include "core/units.h"
#include "hand/hand_shape_sampler.h"
#include "hand/kinematics.h"
#include "hand/pose_io.h"

namespace handfit::dataset {
namespace {

// One generator per aspect of a sample: changing one config section leaves the other
// sections' draws unchanged.
// The hand-shape sections came last so that the others' streams did not change when they were
// added: kHandShape draws a sample's pick from the pool, kHandPool the pool's hands themselves.
enum class Section : uint64_t {
  kHand = 1,
  kRig,
  kLights,
  kSkin,
  kBackground,
  kMarkers,
  kRender,
  kHandShape,
  kHandPool
};

uint64_t SplitMix64(uint64_t x) {
  x += 0x9e3779b97f4a7c15ull;
  x = (x ^ (x >> 30)) * 0xbf58476d1ce4e5b9ull;
  x = (x ^ (x >> 27)) * 0x94d049bb133111ebull;
  return x ^ (x >> 31);
}

Rng SectionRng(uint64_t seed, Section section, uint64_t index) {
  return RngForItem(SplitMix64(seed ^ (static_cast<uint64_t>(section) * 0x51ed270b27a1c3ull)), index);
}

double Draw(Rng& rng, const Range& r) { return r.lo == r.hi ? r.lo : UniformReal(rng, r.lo, r.hi); }
int DrawInt(Rng& rng, const std::array<int, 2>& r) {
  return r[0] + static_cast<int>(UniformIndex(rng, static_cast<uint64_t>(r[1] - r[0] + 1)));
}
uint8_t Clamp8(double v) { return static_cast<uint8_t>(std::clamp(std::lround(v), 0L, 255L)); }
std::array<uint8_t, 3> RandomColor(Rng& rng) {
  return {static_cast<uint8_t>(UniformIndex(rng, 256)), static_cast<uint8_t>(UniformIndex(rng, 256)),
          static_cast<uint8_t>(UniformIndex(rng, 256))};
}

// A unit vector uniform on the spherical cap of half-angle `cone_rad` around unit `axis`.
Eigen::Vector3d DirectionInCone(Rng& rng, const Eigen::Vector3d& axis, double cone_rad) {
  const double cos_theta = 1.0 - Uniform01(rng) * (1.0 - std::cos(cone_rad));
  const double sin_theta = std::sqrt(std::max(0.0, 1.0 - cos_theta * cos_theta));
  const double phi = 2.0 * kPi * Uniform01(rng);
  const Eigen::Vector3d helper = std::abs(axis.x()) < 0.9 ? Eigen::Vector3d::UnitX() : Eigen::Vector3d::UnitY();
  const Eigen::Vector3d u = axis.cross(helper).normalized();
  const Eigen::Vector3d v = axis.cross(u);
  return (cos_theta * axis + sin_theta * (std::cos(phi) * u + std::sin(phi) * v)).normalized();
}

// The hand's shape and side, from their own stream (the pose's draws stay as they were).
void SampleHandShapeAndSide(const DatasetConfig& config, Rng& rng, SampledScene* s) {
  if (config.hand_shape.sampler == "anthropometric") {
    s->hand_shape_index = static_cast<int>(UniformIndex(rng, static_cast<uint64_t>(config.hand_shape.pool)));
    s->hand_shape = PooledHandShape(config, s->hand_shape_index);
  }
  if (config.handedness.left_fraction > 0 && Uniform01(rng) < config.handedness.left_fraction)
    s->hand_side = Side::kLeft;
}

void SampleHand(const DatasetConfig& config, const GestureLibrary& gestures, Rng& rng, SampledScene* s) {
  const PoseSamplingConfig& pc = config.pose;
  s->scale.uniform = Draw(rng, config.hand_scale.uniform);
  for (double& f : s->scale.finger) f = Draw(rng, config.hand_scale.finger);
  const HandModel model = SampledHandModel(*s);
  const std::array<JointLimit, kNumReduced> limits = ReducedLimits(model);
  const double total = pc.uniform_weight + pc.gesture_weight;
  const bool use_gesture = !gestures.poses.empty() && Uniform01(rng) * total >= pc.uniform_weight;
  ReducedPose reduced;
  if (use_gesture) {
    const size_t g = UniformIndex(rng, gestures.poses.size());
    s->pose_source = "gesture:" + gestures.names[g];
    reduced = gestures.poses[g];
    for (int i = kRThumbCmcRot; i < kNumReduced; ++i) {
      const double jitter = pc.gesture_jitter_rad * StandardNormal(rng);
      reduced[i] = std::clamp(reduced[i] + jitter, limits[i].lower, limits[i].upper);
    }
  } else {
    s->pose_source = "uniform";
    for (int i = kRThumbCmcRot; i < kNumReduced; ++i) reduced[i] = UniformReal(rng, limits[i].lower, limits[i].upper);
  }
  for (int a = 0; a < 3; ++a) reduced[kRWristTx + a] = 0.0;
  for (int a = 0; a < 3; ++a) reduced[kRWristRx + a] = Draw(rng, pc.wrist_rotation_rad[a]);
  s->pose = ToFull(model, reduced);
}

void SampleRig(const DatasetConfig& config, Rng& rng, SampledScene* s) {
  const RigConfig& rc = config.rig;
  const auto& wh = rc.resolutions[UniformIndex(rng, rc.resolutions.size())];
  CameraIntrinsics cam;
  cam.width_px = wh[0];
  cam.height_px = wh[1];
  const double focal = Draw(rng, rc.focal_length_px) * wh[0] / 640.0;
  cam.fx_px = cam.fy_px = focal;
  cam.cx_px = 0.5 * (wh[0] - 1) + Draw(rng, rc.principal_offset_px);
  cam.cy_px = 0.5 * (wh[1] - 1) + Draw(rng, rc.principal_offset_px);
  for (int k = 0; k < 5; ++k) cam.distortion[k] = Draw(rng, rc.distortion[k]);
  RigSpec& rig = s->rig;
  rig.name = "dataset";
  rig.camera1 = cam;
  rig.camera2 = cam;
  rig.baseline_mm = Draw(rng, rc.baseline_mm);
  rig.placement.distance_mm = Draw(rng, rc.distance_mm);
  rig.placement.azimuth_rad = Draw(rng, rc.azimuth_rad);
  rig.placement.elevation_rad = Draw(rng, rc.elevation_rad);
  s->roll_rad = Draw(rng, rc.roll_rad);
  // Look at the centroid of the 21 keypoints plus an offset in a uniformly random direction.
  const HandKinematics kin = ForwardKinematics(SampledHandModel(*s), s->pose);
  Eigen::Vector3d centroid = Eigen::Vector3d::Zero();
  for (const auto& k : kin.keypoints) centroid += k;
  centroid /= kNumKeypoints;
  const Eigen::Vector3d offset_dir = DirectionInCone(rng, Eigen::Vector3d::UnitZ(), kPi);
  rig.placement.look_at_in_world = centroid + Draw(rng, rc.target_offset_mm) * offset_dir;
  rig.vergence_rad = rc.verge ? 2.0 * std::atan2(0.5 * rig.baseline_mm, rig.placement.distance_mm) : 0.0;
  rig.Check();
  s->calibration = RigCalibration(rig);
  // Roll the whole rig about its optical axis: world_from_rig' = world_from_rig * Rz(roll).
  const Eigen::Isometry3d rig_from_world = CamFromWorldForPlacement(rig.placement);
  const Eigen::Isometry3d cam1_from_rig = Cam1FromWorld(rig) * rig_from_world.inverse();
  const Eigen::Isometry3d rolled_from_rig(Eigen::AngleAxisd(-s->roll_rad, Eigen::Vector3d::UnitZ()));
  s->cam1_from_world = cam1_from_rig * rolled_from_rig * rig_from_world;
  s->cam2_from_world = s->calibration.Cam2FromCam1() * s->cam1_from_world;
}

void SampleLights(const DatasetConfig& config, Rng& rng, SampledScene* s) {
  const LightsConfig& lc = config.lights;
  const Eigen::Vector3d view_dir =
      (s->cam1_from_world.inverse().translation() - s->rig.placement.look_at_in_world).normalized();
  s->lighting.lights.clear();
  const int n = DrawInt(rng, lc.count);
  for (int l = 0; l < n; ++l) {
    DirectionalLight light;
    light.direction_to_light_in_world = DirectionInCone(rng, view_dir, lc.cone_rad);
    light.intensity = Draw(rng, lc.intensity);
    s->lighting.lights.push_back(light);
  }
  s->lighting.ambient = Draw(rng, lc.ambient);
}

void SampleSkin(const DatasetConfig& config, Rng& rng, SampledScene* s) {
  const auto& tone = config.skin.tones[UniformIndex(rng, config.skin.tones.size())];
  for (int c = 0; c < 3; ++c) s->skin_srgb[c] = Clamp8(tone[c] + UniformReal(rng, -config.skin.jitter, config.skin.jitter));
}

void SampleBackground(const DatasetConfig& config, size_t num_images, Rng& rng, SampledScene* s) {
  const BackgroundConfig& bc = config.background;
  const double image_weight = num_images > 0 ? bc.image_weight : 0.0;
  const double weights[4] = {bc.solid_weight, bc.gradient_weight, bc.noise_weight, image_weight};
  const double total = weights[0] + weights[1] + weights[2] + weights[3];
  double u = Uniform01(rng) * total;
  int kind = 0;
  while (kind < 3 && (u >= weights[kind] || weights[kind] == 0.0)) {
    u -= weights[kind];
    ++kind;
  }
  BackgroundSpec& b = s->background;
  b.kind = static_cast<BackgroundSpec::Kind>(kind);
  b.color_a = RandomColor(rng);
  b.color_b = RandomColor(rng);
  b.noise_scale_px = Draw(rng, bc.noise_scale_px);
  b.noise_seed = rng();
  b.image_index = num_images > 0 ? UniformIndex(rng, num_images) : 0;
  b.crop_fraction = UniformReal(rng, 0.5, 1.0);
  b.crop_x = Uniform01(rng);
  b.crop_y = Uniform01(rng);
}

void SampleMarkers(const DatasetConfig& config, Rng& rng, SampledScene* s) {
  const MarkersConfig& mc = config.markers;
  for (bool& removed : s->marker_removed) removed = Uniform01(rng) < mc.remove_probability;
  s->occluders.clear();
  if (!(Uniform01(rng) < mc.occluder_probability)) return;
  const HandKinematics kin = ForwardKinematics(SampledHandModel(*s), s->pose);
  const Eigen::Vector3d cam1_center = s->cam1_from_world.inverse().translation();
  const int n = DrawInt(rng, mc.occluder_count);
  for (int k = 0; k < n; ++k) {
    Occluder o;
    o.radius_mm = Draw(rng, mc.occluder_radius_mm);
    const Eigen::Vector3d& target = kin.keypoints[UniformIndex(rng, kNumKeypoints)];
    // Between the keypoint and camera 1, clear of the hand surface by about a radius.
    const double distance = (cam1_center - target).norm();
    const double along = std::min(UniformReal(rng, 1.5, 4.0) * o.radius_mm + 15.0, 0.6 * distance);
    o.center_in_world = target + along * (cam1_center - target) / distance;
    o.grey = static_cast<uint8_t>(40 + UniformIndex(rng, 176));
    s->occluders.push_back(o);
  }
}

void SampleRender(const DatasetConfig& config, Rng& rng, SampledScene* s) {
  s->marker_radius_mm = Draw(rng, config.render.marker_radius_mm);
  s->msaa_samples = config.render.msaa_samples;
  s->image_noise_sigma = Draw(rng, config.render.image_noise_sigma);
  s->image_noise_seed = rng();
}

Json Vec(const Eigen::Vector3d& v) { return Json::array({v.x(), v.y(), v.z()}); }

}  // namespace

HandModel SampledHandModel(const SampledScene& scene) {
  return HandModel(scene.hand_shape, scene.scale, scene.hand_side);
}

HandShape PooledHandShape(const DatasetConfig& config, int index) {
  HandShapeSamplerOptions options;
  options.female_fraction = config.hand_shape.female_fraction;
  options.individual_variation = config.hand_shape.individual_variation;
  Rng rng = SectionRng(config.seed, Section::kHandPool, static_cast<uint64_t>(index));
  return SampleHandShape(rng, options).shape;
}

GestureLibrary LoadGestureLibrary(const PoseSamplingConfig& config) {
  GestureLibrary library;
  if (config.gesture_weight <= 0) return library;
  const HandModel model;
  for (const std::string& name : config.gestures) {
    library.names.push_back(name);
    library.poses.push_back(ToReduced(model, LoadGesture(model, name), 1e-6));
  }
  return library;
}

std::string BackgroundKindName(BackgroundSpec::Kind kind) {
  switch (kind) {
    case BackgroundSpec::Kind::kSolid: return "solid";
    case BackgroundSpec::Kind::kGradient: return "gradient";
    case BackgroundSpec::Kind::kNoise: return "noise";
    case BackgroundSpec::Kind::kImage: return "image";
  }
  return "?";
}

SampledScene SampleScene(const DatasetConfig& config,
                         const GestureLibrary& gestures,
                         size_t num_background_images,
                         uint64_t index) {
  SampledScene s;
  s.index = index;
  Rng shape_rng = SectionRng(config.seed, Section::kHandShape, index);
  SampleHandShapeAndSide(config, shape_rng, &s);
  Rng hand_rng = SectionRng(config.seed, Section::kHand, index);
  SampleHand(config, gestures, hand_rng, &s);
  Rng rig_rng = SectionRng(config.seed, Section::kRig, index);
  SampleRig(config, rig_rng, &s);
  Rng lights_rng = SectionRng(config.seed, Section::kLights, index);
  SampleLights(config, lights_rng, &s);
  Rng skin_rng = SectionRng(config.seed, Section::kSkin, index);
  SampleSkin(config, skin_rng, &s);
  Rng background_rng = SectionRng(config.seed, Section::kBackground, index);
  SampleBackground(config, num_background_images, background_rng, &s);
  Rng markers_rng = SectionRng(config.seed, Section::kMarkers, index);
  SampleMarkers(config, markers_rng, &s);
  Rng render_rng = SectionRng(config.seed, Section::kRender, index);
  SampleRender(config, render_rng, &s);
  return s;
}

Json SampledSceneToJson(const SampledScene& s) {
  Json j;
  j["index"] = s.index;
  j["pose_source"] = s.pose_source;
  j["hand_scale"] = {{"uniform", s.scale.uniform}, {"finger", s.scale.finger}};
  j["hand"] = SideName(s.hand_side);
  j["hand_shape_index"] = s.hand_shape_index;
  j["rig"] = {{"distance_mm", s.rig.placement.distance_mm},
              {"azimuth_deg", RadToDeg(s.rig.placement.azimuth_rad)},
              {"elevation_deg", RadToDeg(s.rig.placement.elevation_rad)},
              {"roll_deg", RadToDeg(s.roll_rad)},
              {"look_at_in_world_mm", Vec(s.rig.placement.look_at_in_world)},
              {"baseline_mm", s.rig.baseline_mm},
              {"vergence_deg", RadToDeg(s.rig.vergence_rad)}};
  Json lights = Json::array();
  for (const auto& l : s.lighting.lights)
    lights.push_back({{"direction_to_light_in_world", Vec(l.direction_to_light_in_world)}, {"intensity", l.intensity}});
  j["lights"] = {{"directional", lights}, {"ambient", s.lighting.ambient}};
  j["skin_srgb"] = s.skin_srgb;
  Json bg = {{"kind", BackgroundKindName(s.background.kind)}};
  if (s.background.kind == BackgroundSpec::Kind::kSolid) bg["srgb"] = s.background.color_a;
  if (s.background.kind == BackgroundSpec::Kind::kGradient) {
    bg["top_srgb"] = s.background.color_a;
    bg["bottom_srgb"] = s.background.color_b;
  }
  if (s.background.kind == BackgroundSpec::Kind::kNoise) {
    bg["low_srgb"] = s.background.color_a;
    bg["high_srgb"] = s.background.color_b;
    bg["scale_px"] = s.background.noise_scale_px;
    bg["seed"] = s.background.noise_seed;
  }
  if (s.background.kind == BackgroundSpec::Kind::kImage) {
    bg["image_index"] = s.background.image_index;
    bg["crop"] = {s.background.crop_fraction, s.background.crop_x, s.background.crop_y};
  }
  j["background"] = bg;
  Json removed = Json::array();
  for (int m = 0; m < kNumMarkers; ++m)
    if (s.marker_removed[m]) removed.push_back(MarkerNames()[m]);
  j["removed_markers"] = removed;
  Json occluders = Json::array();
  for (const auto& o : s.occluders)
    occluders.push_back({{"center_in_world_mm", Vec(o.center_in_world)}, {"radius_mm", o.radius_mm}, {"grey", o.grey}});
  j["occluders"] = occluders;
  j["marker_radius_mm"] = s.marker_radius_mm;
  j["msaa_samples"] = s.msaa_samples;
  j["image_noise_sigma"] = s.image_noise_sigma;
  return j;
}

}  // namespace handfit::dataset
