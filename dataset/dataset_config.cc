#include "dataset/dataset_config.h"

#include <cmath>
#include <filesystem>
#include <limits>

#include "core/check.h"
#include "core/image_limits.h"
#include "core/units.h"
#include "dataset/sha256.h"
#include "hand/pose_io.h"

namespace handfit::dataset {
namespace {

constexpr double kInf = std::numeric_limits<double>::infinity();
constexpr char kFormat[] = "handfit.dataset-config/1";

std::string Key(const std::string& context, const std::string& key) { return context + "." + key; }

double ReadNumber(const Json& j, const std::string& name, double lo, double hi) {
  HANDFIT_CHECK(j.is_number(), name << ": expected a number, got " << j.type_name() << " " << ShownJson(j));
  const double v = j.get<double>();
  HANDFIT_CHECK(std::isfinite(v), name << ": value must be finite");
  HANDFIT_CHECK(v >= lo && v <= hi, name << ": value " << v << " outside the admissible [" << lo << ", " << hi << "]");
  return v;
}

// Optional number at object[key], admissible in [lo, hi].
void OptNumber(const Json& obj, const std::string& ctx, const char* key, double lo, double hi, double* out) {
  if (obj.contains(key)) *out = ReadNumber(obj.at(key), Key(ctx, key), lo, hi);
}

void OptInt(const Json& obj, const std::string& ctx, const char* key, int lo, int hi, int* out) {
  if (!obj.contains(key)) return;
  const Json& j = obj.at(key);
  const std::string name = Key(ctx, key);
  HANDFIT_CHECK(j.is_number_integer(), name << ": expected an integer, got " << ShownJson(j));
  const int64_t v = j.get<int64_t>();
  HANDFIT_CHECK(v >= lo && v <= hi, name << ": value " << v << " outside the admissible [" << lo << ", " << hi << "]");
  *out = static_cast<int>(v);
}

// A range [lo, hi] or a single number; values admissible in [min, max]; `to_internal` converts
// file units to struct units (degrees -> radians).
Range ParseRange(const Json& j, const std::string& name, double min, double max, double to_internal) {
  Range r;
  if (j.is_number()) {
    r.lo = r.hi = ReadNumber(j, name, min, max);
  } else {
    HANDFIT_CHECK(j.is_array() && j.size() == 2,
                  name << ": expected a number or a range [lo, hi], got " << ShownJson(j));
    r.lo = ReadNumber(j[0], name + "[0]", min, max);
    r.hi = ReadNumber(j[1], name + "[1]", min, max);
    HANDFIT_CHECK(r.lo <= r.hi, name << ": impossible range, lo " << r.lo << " > hi " << r.hi);
  }
  r.lo *= to_internal;
  r.hi *= to_internal;
  return r;
}

void OptRange(const Json& obj, const std::string& ctx, const char* key, double min, double max, double to_internal,
              Range* out) {
  if (obj.contains(key)) *out = ParseRange(obj.at(key), Key(ctx, key), min, max, to_internal);
}

void OptIntRange(const Json& obj, const std::string& ctx, const char* key, int min, int max, std::array<int, 2>* out) {
  if (!obj.contains(key)) return;
  const std::string name = Key(ctx, key);
  const Json& j = obj.at(key);
  auto read = [&](const Json& v, const std::string& n) {
    HANDFIT_CHECK(v.is_number_integer(), n << ": expected an integer, got " << ShownJson(v));
    const int64_t x = v.get<int64_t>();
    HANDFIT_CHECK(x >= min && x <= max, n << ": value " << x << " outside the admissible [" << min << ", " << max << "]");
    return static_cast<int>(x);
  };
  if (j.is_number()) {
    (*out)[0] = (*out)[1] = read(j, name);
  } else {
    HANDFIT_CHECK(j.is_array() && j.size() == 2,
                  name << ": expected an integer or a range [lo, hi], got " << ShownJson(j));
    (*out)[0] = read(j[0], name + "[0]");
    (*out)[1] = read(j[1], name + "[1]");
    HANDFIT_CHECK((*out)[0] <= (*out)[1], name << ": impossible range, lo " << (*out)[0] << " > hi " << (*out)[1]);
  }
}

const Json& ConfigSection(const Json& root, const char* key, const std::string& ctx) {
  static const Json kEmpty = Json::object();
  if (!root.contains(key)) return kEmpty;
  const Json& s = root.at(key);
  HANDFIT_CHECK(s.is_object(), Key(ctx, key) << ": expected an object, got " << s.type_name());
  return s;
}

void ParsePose(const Json& j, const std::string& ctx, PoseSamplingConfig* c) {
  CheckKnownKeys(j, {"uniform_weight", "gesture_weight", "gestures", "gesture_jitter_deg", "wrist_rotation_deg"}, ctx);
  OptNumber(j, ctx, "uniform_weight", 0, kInf, &c->uniform_weight);
  OptNumber(j, ctx, "gesture_weight", 0, kInf, &c->gesture_weight);
  HANDFIT_CHECK(c->uniform_weight + c->gesture_weight > 0,
                ctx << ": uniform_weight and gesture_weight are both 0 (nothing to sample)");
  double jitter_deg = RadToDeg(c->gesture_jitter_rad);
  OptNumber(j, ctx, "gesture_jitter_deg", 0, 90, &jitter_deg);
  c->gesture_jitter_rad = DegToRad(jitter_deg);
  if (j.contains("gestures")) {
    const Json& g = j.at("gestures");
    HANDFIT_CHECK(g.is_array(), Key(ctx, "gestures") << ": expected an array of gesture names, got " << ShownJson(g));
    const std::vector<std::string> known = GestureNames();
    c->gestures.clear();
    for (const Json& name : g) {
      HANDFIT_CHECK(name.is_string(), Key(ctx, "gestures") << ": expected a gesture name, got " << ShownJson(name));
      bool found = false;
      for (const auto& k : known) found = found || k == name.get<std::string>();
      std::string list;
      for (const auto& k : known) list += (list.empty() ? "" : ", ") + k;
      HANDFIT_CHECK(found, Key(ctx, "gestures") << ": unknown gesture " << Quoted(name.get<std::string>())
                                                << " (known: " << list << ")");
      c->gestures.push_back(name.get<std::string>());
    }
  }
  if (c->gesture_weight > 0 && c->gestures.empty()) c->gestures = GestureNames();
  if (j.contains("wrist_rotation_deg")) {
    const Json& w = j.at("wrist_rotation_deg");
    const std::string name = Key(ctx, "wrist_rotation_deg");
    HANDFIT_CHECK(w.is_array() && w.size() == 3,
                  name << ": expected three ranges (phi_x, phi_y, phi_z), got " << ShownJson(w));
    for (int a = 0; a < 3; ++a) c->wrist_rotation_rad[a] = ParseRange(w[a], StrCat(name, "[", a, "]"), -180, 180, kPi / 180);
  }
}

void ParseScale(const Json& j, const std::string& ctx, HandScaleConfig* c) {
  CheckKnownKeys(j, {"uniform", "finger"}, ctx);
  // HandScale::Check admits [0.5, 2] per factor.
  OptRange(j, ctx, "uniform", 0.5, 2.0, 1.0, &c->uniform);
  OptRange(j, ctx, "finger", 0.5, 2.0, 1.0, &c->finger);
  HANDFIT_CHECK(c->uniform.lo * c->finger.lo >= 0.5 && c->uniform.hi * c->finger.hi <= 2.0,
                ctx << ": uniform x finger scale must stay within [0.5, 2], got [" << c->uniform.lo * c->finger.lo << ", "
                    << c->uniform.hi * c->finger.hi << "]");
}

void ParseHandShape(const Json& j, const std::string& ctx, HandShapeConfig* c) {
  CheckKnownKeys(j, {"sampler", "female_fraction", "individual_variation", "pool"}, ctx);
  if (j.contains("sampler")) {
    const Json& s = j.at("sampler");
    HANDFIT_CHECK(s == "default" || s == "anthropometric",
                  Key(ctx, "sampler") << ": expected \"default\" or \"anthropometric\", got " << ShownJson(s));
    c->sampler = s.get<std::string>();
  }
  OptNumber(j, ctx, "female_fraction", 0.0, 1.0, &c->female_fraction);
  OptNumber(j, ctx, "individual_variation", 0.0, 2.0, &c->individual_variation);
  OptInt(j, ctx, "pool", 1, 4096, &c->pool);
}

void ParseHandedness(const Json& j, const std::string& ctx, HandednessConfig* c) {
  CheckKnownKeys(j, {"left_fraction"}, ctx);
  OptNumber(j, ctx, "left_fraction", 0.0, 1.0, &c->left_fraction);
}

void ParseRig(const Json& j, const std::string& ctx, RigConfig* c) {
  CheckKnownKeys(j, {"distance_mm", "azimuth_deg", "elevation_deg", "roll_deg", "target_offset_mm", "baseline_mm", "verge",
                     "focal_length_px", "principal_offset_px", "resolutions", "distortion"},
                 ctx);
  constexpr double kDeg = kPi / 180;
  OptRange(j, ctx, "distance_mm", 50, 1e5, 1, &c->distance_mm);
  OptRange(j, ctx, "azimuth_deg", -180, 180, kDeg, &c->azimuth_rad);
  OptRange(j, ctx, "elevation_deg", -85, 85, kDeg, &c->elevation_rad);
  OptRange(j, ctx, "roll_deg", -180, 180, kDeg, &c->roll_rad);
  OptRange(j, ctx, "target_offset_mm", 0, 1e4, 1, &c->target_offset_mm);
  OptRange(j, ctx, "baseline_mm", 1, 1e4, 1, &c->baseline_mm);
  OptRange(j, ctx, "focal_length_px", 1, 1e5, 1, &c->focal_length_px);
  OptRange(j, ctx, "principal_offset_px", -1e4, 1e4, 1, &c->principal_offset_px);
  if (j.contains("verge")) {
    HANDFIT_CHECK(j.at("verge").is_boolean(), Key(ctx, "verge")
                                                  << ": expected true or false, got " << ShownJson(j.at("verge")));
    c->verge = j.at("verge").get<bool>();
  }
  if (j.contains("resolutions")) {
    const Json& r = j.at("resolutions");
    const std::string name = Key(ctx, "resolutions");
    HANDFIT_CHECK(r.is_array() && !r.empty(),
                  name << ": expected a non-empty array of [width, height], got " << ShownJson(r));
    c->resolutions.clear();
    for (const Json& wh : r) {
      HANDFIT_CHECK(wh.is_array() && wh.size() == 2 && wh[0].is_number_integer() && wh[1].is_number_integer(),
                    name << ": expected [width, height] integers, got " << ShownJson(wh));
      const int64_t w = wh[0].get<int64_t>(), h = wh[1].get<int64_t>();
      HANDFIT_CHECK(w >= 16 && h >= 16 && w <= 8192 && h <= 8192,
                    name << ": resolution " << w << "x" << h << " outside 16..8192 pixels");
      CheckImageSize(w, h, name);
      c->resolutions.push_back({static_cast<int>(w), static_cast<int>(h)});
    }
  }
  if (j.contains("distortion")) {
    const Json& d = j.at("distortion");
    const std::string name = Key(ctx, "distortion");
    CheckKnownKeys(d, {"k1", "k2", "p1", "p2", "k3"}, name);
    const char* keys[5] = {"k1", "k2", "p1", "p2", "k3"};
    const double bound[5] = {1.0, 1.0, 0.05, 0.05, 1.0};
    for (int i = 0; i < 5; ++i) OptRange(d, name, keys[i], -bound[i], bound[i], 1, &c->distortion[i]);
  }
}

void ParseLights(const Json& j, const std::string& ctx, LightsConfig* c) {
  CheckKnownKeys(j, {"count", "intensity", "ambient", "cone_deg"}, ctx);
  OptIntRange(j, ctx, "count", 0, 8, &c->count);
  OptRange(j, ctx, "intensity", 0, 4, 1, &c->intensity);
  OptRange(j, ctx, "ambient", 0, 1, 1, &c->ambient);
  double cone_deg = RadToDeg(c->cone_rad);
  OptNumber(j, ctx, "cone_deg", 0, 90, &cone_deg);
  c->cone_rad = DegToRad(cone_deg);
}

void ParseSkin(const Json& j, const std::string& ctx, SkinConfig* c) {
  CheckKnownKeys(j, {"tones_srgb", "jitter"}, ctx);
  OptNumber(j, ctx, "jitter", 0, 128, &c->jitter);
  if (j.contains("tones_srgb")) {
    const Json& t = j.at("tones_srgb");
    const std::string name = Key(ctx, "tones_srgb");
    HANDFIT_CHECK(t.is_array() && !t.empty(),
                  name << ": expected a non-empty array of [r, g, b], got " << ShownJson(t));
    c->tones.clear();
    for (const Json& rgb : t) {
      HANDFIT_CHECK(rgb.is_array() && rgb.size() == 3, name << ": expected [r, g, b], got " << ShownJson(rgb));
      std::array<int, 3> tone{};
      for (int k = 0; k < 3; ++k) {
        HANDFIT_CHECK(rgb[k].is_number_integer() && rgb[k].get<int64_t>() >= 0 && rgb[k].get<int64_t>() <= 255,
                      name << ": colour channels must be integers 0..255, got " << ShownJson(rgb));
        tone[k] = static_cast<int>(rgb[k].get<int64_t>());
      }
      c->tones.push_back(tone);
    }
  }
}

void ParseBackground(const Json& j, const std::string& ctx, const std::string& base_dir, BackgroundConfig* c) {
  CheckKnownKeys(j, {"solid_weight", "gradient_weight", "noise_weight", "image_weight", "image_dir", "noise_scale_px"}, ctx);
  OptNumber(j, ctx, "solid_weight", 0, kInf, &c->solid_weight);
  OptNumber(j, ctx, "gradient_weight", 0, kInf, &c->gradient_weight);
  OptNumber(j, ctx, "noise_weight", 0, kInf, &c->noise_weight);
  OptNumber(j, ctx, "image_weight", 0, kInf, &c->image_weight);
  OptRange(j, ctx, "noise_scale_px", 1, 4096, 1, &c->noise_scale_px);
  HANDFIT_CHECK(c->solid_weight + c->gradient_weight + c->noise_weight + c->image_weight > 0,
                ctx << ": every background weight is 0 (nothing to sample)");
  if (j.contains("image_dir")) {
    HANDFIT_CHECK(j.at("image_dir").is_string(), Key(ctx, "image_dir") << ": expected a folder name");
    c->image_dir = j.at("image_dir").get<std::string>();
  }
  if (c->image_weight > 0) {
    HANDFIT_CHECK(!c->image_dir.empty(), ctx << ": image_weight > 0 needs image_dir");
    std::filesystem::path dir(c->image_dir);
    if (dir.is_relative()) dir = std::filesystem::path(base_dir) / dir;
    HANDFIT_CHECK(std::filesystem::is_directory(dir), Key(ctx, "image_dir") << ": '" << dir.string() << "' is not a folder");
    c->image_dir_resolved = dir.lexically_normal().string();
  }
}

void ParseMarkers(const Json& j, const std::string& ctx, MarkersConfig* c) {
  CheckKnownKeys(j, {"remove_probability", "occluder_probability", "occluder_count", "occluder_radius_mm"}, ctx);
  OptNumber(j, ctx, "remove_probability", 0, 1, &c->remove_probability);
  OptNumber(j, ctx, "occluder_probability", 0, 1, &c->occluder_probability);
  OptIntRange(j, ctx, "occluder_count", 0, 16, &c->occluder_count);
  OptRange(j, ctx, "occluder_radius_mm", 1, 200, 1, &c->occluder_radius_mm);
}

void ParseRender(const Json& j, const std::string& ctx, RenderConfig* c) {
  CheckKnownKeys(j, {"msaa_samples", "marker_radius_mm", "image_noise_sigma"}, ctx);
  OptInt(j, ctx, "msaa_samples", 0, 8, &c->msaa_samples);
  HANDFIT_CHECK(c->msaa_samples <= 1 || c->msaa_samples == 2 || c->msaa_samples == 4 || c->msaa_samples == 8,
                Key(ctx, "msaa_samples") << ": must be 0, 1, 2, 4 or 8, got " << c->msaa_samples);
  OptRange(j, ctx, "marker_radius_mm", 1, 50, 1, &c->marker_radius_mm);
  OptRange(j, ctx, "image_noise_sigma", 0, 64, 1, &c->image_noise_sigma);
}

void ParseOutput(const Json& j, const std::string& ctx, OutputConfig* c) {
  CheckKnownKeys(j, {"png_compression", "depth_units_per_mm"}, ctx);
  OptInt(j, ctx, "png_compression", 0, 9, &c->png_compression);
  OptNumber(j, ctx, "depth_units_per_mm", 0.01, 1000, &c->depth_units_per_mm);
}

Json RangeJson(const Range& r, double from_internal = 1.0) { return Json::array({r.lo * from_internal, r.hi * from_internal}); }

}  // namespace

// The 16-bit depth PNGs must hold the farthest hand pixel: the rig's largest distance plus the hand's
// reach beyond its target (a hand of scale 2 is under 400 mm long), in depth units.
void CheckDepthRange(const DatasetConfig& c, const std::string& context) {
  constexpr double kHandReachMm = 400.0;
  const double farthest_units = c.output.depth_units_per_mm * (c.rig.distance_mm.hi + kHandReachMm);
  HANDFIT_CHECK(farthest_units <= 65535.0, Key(context, "output")
                                               << ".depth_units_per_mm " << c.output.depth_units_per_mm
                                               << " with rig.distance_mm up to " << c.rig.distance_mm.hi
                                               << " mm would clamp hand depths at 65535 (16-bit PNG): at most "
                                               << 65535.0 / (c.rig.distance_mm.hi + kHandReachMm) << " units per mm");
}

DatasetConfig DatasetConfigFromJson(const Json& json, const std::string& context, const std::string& base_dir) {
  CheckKnownKeys(json,
                 {"format", "name", "seed", "pose", "hand_scale", "hand_shape", "handedness", "rig", "lights", "skin",
                  "background", "markers", "render", "output"},
                 context);
  HANDFIT_CHECK(json.contains("format") && json.at("format") == kFormat,
                context << ": 'format' must be \"" << kFormat << "\", got "
                        << (json.contains("format") ? ShownJson(json.at("format")) : std::string("nothing")));
  DatasetConfig c;
  if (json.contains("name")) {
    HANDFIT_CHECK(json.at("name").is_string(), Key(context, "name") << ": expected a string");
    c.name = json.at("name").get<std::string>();
  }
  if (json.contains("seed")) {
    const Json& s = json.at("seed");
    HANDFIT_CHECK(s.is_number_unsigned() || (s.is_number_integer() && s.get<int64_t>() >= 0),
                  Key(context, "seed") << ": expected a non-negative integer, got " << ShownJson(s));
    c.seed = s.get<uint64_t>();
  }
  ParsePose(ConfigSection(json, "pose", context), Key(context, "pose"), &c.pose);
  ParseScale(ConfigSection(json, "hand_scale", context), Key(context, "hand_scale"), &c.hand_scale);
  ParseHandShape(ConfigSection(json, "hand_shape", context), Key(context, "hand_shape"), &c.hand_shape);
  ParseHandedness(ConfigSection(json, "handedness", context), Key(context, "handedness"), &c.handedness);
  ParseRig(ConfigSection(json, "rig", context), Key(context, "rig"), &c.rig);
  ParseLights(ConfigSection(json, "lights", context), Key(context, "lights"), &c.lights);
  ParseSkin(ConfigSection(json, "skin", context), Key(context, "skin"), &c.skin);
  ParseBackground(ConfigSection(json, "background", context), Key(context, "background"), base_dir, &c.background);
  ParseMarkers(ConfigSection(json, "markers", context), Key(context, "markers"), &c.markers);
  ParseRender(ConfigSection(json, "render", context), Key(context, "render"), &c.render);
  ParseOutput(ConfigSection(json, "output", context), Key(context, "output"), &c.output);
  CheckDepthRange(c, context);
  return c;
}

DatasetConfig LoadDatasetConfig(const std::string& path) {
  const Json json = ReadJsonFile(path);
  const std::string base = std::filesystem::path(path).parent_path().string();
  return DatasetConfigFromJson(json, path, base.empty() ? "." : base);
}

Json ConfigToJson(const DatasetConfig& c) {
  constexpr double kToDeg = 180 / kPi;
  Json j;
  j["format"] = kFormat;
  j["name"] = c.name;
  j["seed"] = c.seed;
  Json wrist = Json::array();
  for (const Range& r : c.pose.wrist_rotation_rad) wrist.push_back(RangeJson(r, kToDeg));
  j["pose"] = {{"uniform_weight", c.pose.uniform_weight},
               {"gesture_weight", c.pose.gesture_weight},
               {"gestures", c.pose.gestures},
               {"gesture_jitter_deg", c.pose.gesture_jitter_rad * kToDeg},
               {"wrist_rotation_deg", wrist}};
  j["hand_scale"] = {{"uniform", RangeJson(c.hand_scale.uniform)}, {"finger", RangeJson(c.hand_scale.finger)}};
  j["hand_shape"] = {{"sampler", c.hand_shape.sampler},
                     {"female_fraction", c.hand_shape.female_fraction},
                     {"individual_variation", c.hand_shape.individual_variation},
                     {"pool", c.hand_shape.pool}};
  j["handedness"] = {{"left_fraction", c.handedness.left_fraction}};
  Json resolutions = Json::array();
  for (const auto& wh : c.rig.resolutions) resolutions.push_back({wh[0], wh[1]});
  const char* dkeys[5] = {"k1", "k2", "p1", "p2", "k3"};
  Json distortion = Json::object();
  for (int i = 0; i < 5; ++i) distortion[dkeys[i]] = RangeJson(c.rig.distortion[i]);
  j["rig"] = {{"distance_mm", RangeJson(c.rig.distance_mm)},
              {"azimuth_deg", RangeJson(c.rig.azimuth_rad, kToDeg)},
              {"elevation_deg", RangeJson(c.rig.elevation_rad, kToDeg)},
              {"roll_deg", RangeJson(c.rig.roll_rad, kToDeg)},
              {"target_offset_mm", RangeJson(c.rig.target_offset_mm)},
              {"baseline_mm", RangeJson(c.rig.baseline_mm)},
              {"verge", c.rig.verge},
              {"focal_length_px", RangeJson(c.rig.focal_length_px)},
              {"principal_offset_px", RangeJson(c.rig.principal_offset_px)},
              {"resolutions", resolutions},
              {"distortion", distortion}};
  j["lights"] = {{"count", {c.lights.count[0], c.lights.count[1]}},
                 {"intensity", RangeJson(c.lights.intensity)},
                 {"ambient", RangeJson(c.lights.ambient)},
                 {"cone_deg", c.lights.cone_rad * kToDeg}};
  Json tones = Json::array();
  for (const auto& t : c.skin.tones) tones.push_back({t[0], t[1], t[2]});
  j["skin"] = {{"tones_srgb", tones}, {"jitter", c.skin.jitter}};
  j["background"] = {{"solid_weight", c.background.solid_weight},   {"gradient_weight", c.background.gradient_weight},
                     {"noise_weight", c.background.noise_weight},   {"image_weight", c.background.image_weight},
                     {"image_dir", c.background.image_dir},         {"noise_scale_px", RangeJson(c.background.noise_scale_px)}};
  j["markers"] = {{"remove_probability", c.markers.remove_probability},
                  {"occluder_probability", c.markers.occluder_probability},
                  {"occluder_count", {c.markers.occluder_count[0], c.markers.occluder_count[1]}},
                  {"occluder_radius_mm", RangeJson(c.markers.occluder_radius_mm)}};
  j["render"] = {{"msaa_samples", c.render.msaa_samples},
                 {"marker_radius_mm", RangeJson(c.render.marker_radius_mm)},
                 {"image_noise_sigma", RangeJson(c.render.image_noise_sigma)}};
  j["output"] = {{"png_compression", c.output.png_compression}, {"depth_units_per_mm", c.output.depth_units_per_mm}};
  return j;
}

std::string ConfigHash(const DatasetConfig& config) { return "sha256:" + Sha256Hex(ConfigToJson(config).dump()); }

std::string DefaultConfigPath() { return std::string(HANDFIT_SCENES_DIR) + "/datasets/default.json"; }

}  // namespace handfit::dataset
