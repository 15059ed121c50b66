#include "scenes/scene.h"

#include <algorithm>
#include <cmath>
#include <filesystem>
#include <stdexcept>

#include "core/check.h"
#include "core/image_limits.h"
#include "core/rng.h"
#include "core/units.h"
#include "hand/hand_file.h"
#include "hand/pose_io.h"

namespace handfit {
namespace {

namespace fs = std::filesystem;

constexpr double kMaxElevationRad = DegToRad(89.0);
constexpr double kMinCameraDistanceMm = 50.0;  // the dataset configs' lower bound too
constexpr double kMaxRadialDistortion = 10.0;
constexpr double kMaxTangentialDistortion = 1.0;

Eigen::Vector3d ReadVec3(const Json& object, const std::string& key, const std::string& context) {
  HANDFIT_CHECK(object.contains(key), context << ": missing key " << Quoted(key));
  const Json& v = object[key];
  HANDFIT_CHECK(v.is_array() && v.size() == 3 && v[0].is_number() && v[1].is_number() && v[2].is_number(),
                context << ": " << Quoted(key) << " must be an array of 3 numbers, got " << ShownJson(v));
  return Eigen::Vector3d(v[0].get<double>(), v[1].get<double>(), v[2].get<double>());
}

std::array<uint8_t, 3> ReadColor(const Json& object, const std::string& key, const std::string& context) {
  const Eigen::Vector3d c = ReadVec3(object, key, context);
  std::array<uint8_t, 3> out{};
  for (int k = 0; k < 3; ++k) {
    HANDFIT_CHECK(c[k] >= 0 && c[k] <= 255 && c[k] == std::floor(c[k]),
                  context << ": " << Quoted(key) << " component " << c[k] << " is not an integer in [0, 255]");
    out[k] = static_cast<uint8_t>(c[k]);
  }
  return out;
}

double OptNumber(const Json& object, const std::string& key, double fallback, const std::string& context) {
  return object.contains(key) ? RequireNumber(object, key, context) : fallback;
}

std::string Resolve(const std::string& path, const std::string& base_dir) {
  if (path.empty() || fs::path(path).is_absolute() || base_dir.empty()) return path;
  return (fs::path(base_dir) / path).lexically_normal().string();
}

CameraIntrinsics IntrinsicsFromJson(const Json& json, int width, int height, const std::string& context) {
  HANDFIT_CHECK(json.is_object(), context << ": 'intrinsics' must be an object");
  CheckKnownKeys(json, {"fx", "fy", "cx", "cy", "hfov_deg"}, context);
  CameraIntrinsics c;
  c.width_px = width;
  c.height_px = height;
  if (json.contains("hfov_deg")) {
    HANDFIT_CHECK(!json.contains("fx") && !json.contains("fy"),
                  context << ": give either 'hfov_deg' or 'fx'/'fy', not both");
    const double hfov_deg = RequireNumber(json, "hfov_deg", context);
    HANDFIT_CHECK(hfov_deg > 1 && hfov_deg < 170, context << ": hfov_deg " << hfov_deg << " outside (1, 170)");
    c.fx_px = 0.5 * width / std::tan(0.5 * DegToRad(hfov_deg));
    c.fy_px = c.fx_px;
  } else {
    c.fx_px = RequireNumber(json, "fx", context);
    c.fy_px = OptNumber(json, "fy", c.fx_px, context);
  }
  HANDFIT_CHECK(c.fx_px > 0 && c.fy_px > 0,
                context << ": focal length must be positive, got fx " << c.fx_px << ", fy " << c.fy_px << " px");
  c.cx_px = OptNumber(json, "cx", 0.5 * (width - 1), context);
  c.cy_px = OptNumber(json, "cy", 0.5 * (height - 1), context);
  return c;
}

void ReadDistortion(const Json& object, CameraIntrinsics& camera, const std::string& context) {
  if (!object.contains("distortion")) return;
  const Json& d = object["distortion"];
  HANDFIT_CHECK(d.is_array() && (d.size() == 4 || d.size() == 5),
                context << ": 'distortion' must be [k1, k2, p1, p2] or [k1, k2, p1, p2, k3], got " << ShownJson(d));
  camera.distortion = {0, 0, 0, 0, 0};
  for (size_t i = 0; i < d.size(); ++i) {
    HANDFIT_CHECK(d[i].is_number(), context << ": distortion[" << i << "] is not a number");
    camera.distortion[i] = d[i].get<double>();
    // Radial terms (k1, k2, k3) beyond 10 and tangential ones beyond 1 fold the image over itself
    // (no real lens); projected through they give NaN pixel positions.
    const double bound = (i == 2 || i == 3) ? kMaxTangentialDistortion : kMaxRadialDistortion;
    HANDFIT_CHECK(std::abs(camera.distortion[i]) <= bound,
                  context << ": distortion[" << i << "] " << ExactNumber(camera.distortion[i]) << " outside [-" << bound
                          << ", " << bound << "] (k1, k2, k3 within 10, p1, p2 within 1: no lens distorts more)");
  }
}

Json IntrinsicsToJson(const CameraIntrinsics& c) {
  return {{"fx", c.fx_px}, {"fy", c.fy_px}, {"cx", c.cx_px}, {"cy", c.cy_px}};
}

Json DistortionToJson(const CameraIntrinsics& c) {
  Json d = Json::array();
  for (double k : c.distortion) d.push_back(k);
  return d;
}

std::string KnownGestures() {
  std::string out;
  for (const std::string& g : GestureNames()) out += (out.empty() ? "" : ", ") + g;
  return out;
}

}  // namespace

void CameraPlacement::Check() const {
  HANDFIT_CHECK(std::isfinite(distance_mm) && distance_mm >= kMinCameraDistanceMm,
                "placement: distance_mm " << distance_mm << " puts the cameras inside or against the hand (at least "
                                          << kMinCameraDistanceMm << " mm from the look-at point)");
  HANDFIT_CHECK(std::isfinite(azimuth_rad), "placement: azimuth is not finite");
  HANDFIT_CHECK(std::isfinite(elevation_rad) && std::abs(elevation_rad) <= kMaxElevationRad,
                "placement: elevation " << RadToDeg(elevation_rad) << " deg outside [-89, 89]");
  HANDFIT_CHECK(look_at_in_world.allFinite(), "placement: look_at is not finite");
}

Eigen::Isometry3d CamFromWorldForPlacement(const CameraPlacement& placement) {
  placement.Check();
  const double az = placement.azimuth_rad;
  const double el = placement.elevation_rad;
  const Eigen::Vector3d d(std::sin(el), std::cos(el) * std::cos(az), std::cos(el) * std::sin(az));
  const Eigen::Vector3d center = placement.look_at_in_world + placement.distance_mm * d;
  const Eigen::Vector3d z = -d;
  // Image up (-y) as close as possible to world +x: y = -(x_w - (x_w . z) z), normalised.
  const Eigen::Vector3d x_world = Eigen::Vector3d::UnitX();
  const Eigen::Vector3d y = -(x_world - x_world.dot(z) * z).normalized();
  const Eigen::Vector3d x = y.cross(z);
  Eigen::Isometry3d world_from_cam = Eigen::Isometry3d::Identity();
  world_from_cam.linear().col(0) = x;
  world_from_cam.linear().col(1) = y;
  world_from_cam.linear().col(2) = z;
  world_from_cam.translation() = center;
  return world_from_cam.inverse();
}

namespace {

// world_from_cam of camera k (0 left, 1 right).
Eigen::Isometry3d WorldFromRigCamera(const RigSpec& rig, int k) {
  const Eigen::Isometry3d world_from_rig = CamFromWorldForPlacement(rig.placement).inverse();
  const double sign = k == 0 ? -1.0 : 1.0;
  Eigen::Isometry3d rig_from_cam = Eigen::Isometry3d::Identity();
  rig_from_cam.translation() = Eigen::Vector3d(sign * 0.5 * rig.baseline_mm, 0, 0);
  // Toe-in: camera 1 (at -x) turns its axis towards +x, camera 2 towards -x.
  rig_from_cam.linear() = Eigen::AngleAxisd(-sign * 0.5 * rig.vergence_rad, Eigen::Vector3d::UnitY()).toRotationMatrix();
  return world_from_rig * rig_from_cam;
}

}  // namespace

void RigSpec::Check() const {
  try {
    camera1.Check();
    camera2.Check();
  } catch (const std::invalid_argument& e) {
    throw std::invalid_argument("rig '" + name + "': " + e.what());
  }
  HANDFIT_CHECK(std::isfinite(baseline_mm) && baseline_mm > 0,
                "rig " << Quoted(name) << ": baseline_mm " << baseline_mm << " must be > 0");
  placement.Check();  // first: a camera inside the hand also shows as a vergence near 180 deg
  HANDFIT_CHECK(std::isfinite(vergence_rad) && std::abs(vergence_rad) < DegToRad(90),
                "rig " << Quoted(name) << ": vergence " << RadToDeg(vergence_rad) << " deg outside (-90, 90)");
}

Eigen::Isometry3d Cam1FromWorld(const RigSpec& rig) { return WorldFromRigCamera(rig, 0).inverse(); }

StereoCalibration RigCalibration(const RigSpec& rig) {
  rig.Check();
  StereoCalibration calib;
  calib.camera1 = rig.camera1;
  calib.camera2 = rig.camera2;
  const Eigen::Isometry3d cam2_from_cam1 = WorldFromRigCamera(rig, 1).inverse() * WorldFromRigCamera(rig, 0);
  calib.R = cam2_from_cam1.linear();
  calib.T = cam2_from_cam1.translation();
  return calib;
}

std::string RigDir() { return std::string(HANDFIT_SCENES_DIR) + "/rigs"; }

RigSpec RigFromJson(const Json& json, const std::string& context) {
  HANDFIT_CHECK(json.is_object(), context << ": a rig must be a JSON object");
  CheckKnownKeys(json,
                 {"format", "name", "description", "image_size", "intrinsics", "distortion", "camera2", "baseline_mm",
                  "vergence_deg", "placement"},
                 context);
  HANDFIT_CHECK(json.contains("format") && json["format"] == "handfit.rig/1",
                context << ": missing or unsupported 'format' (expected \"handfit.rig/1\")");
  for (const char* key : {"image_size", "intrinsics", "baseline_mm", "placement"}) {
    HANDFIT_CHECK(json.contains(key), context << ": missing key " << Quoted(key));
  }
  RigSpec rig;
  rig.name = json.value("name", std::string("rig"));
  const Json& size = json["image_size"];
  HANDFIT_CHECK(
      size.is_array() && size.size() == 2 && size[0].is_number_integer() && size[1].is_number_integer(),
      context << ": 'image_size' must be [width, height] in pixels (positive integers), got " << ShownJson(size));
  // Read wide, so that 4294967936 is refused as itself rather than wrapped into an int.
  const auto side = [](const Json& v) {
    return v.is_number_unsigned() ? static_cast<int64_t>(std::min<uint64_t>(v.get<uint64_t>(), 1ull << 62))
                                  : v.get<int64_t>();
  };
  CheckImageSize(side(size[0]), side(size[1]), context + " image_size");
  const int width = size[0].get<int>();
  const int height = size[1].get<int>();
  rig.camera1 = IntrinsicsFromJson(json["intrinsics"], width, height, context + " intrinsics");
  ReadDistortion(json, rig.camera1, context);
  rig.camera2 = rig.camera1;
  if (json.contains("camera2")) {
    const Json& c2 = json["camera2"];
    const std::string ctx2 = context + " camera2";
    HANDFIT_CHECK(c2.is_object(), ctx2 << ": must be an object");
    CheckKnownKeys(c2, {"intrinsics", "distortion"}, ctx2);
    if (c2.contains("intrinsics")) rig.camera2 = IntrinsicsFromJson(c2["intrinsics"], width, height, ctx2 + " intrinsics");
    rig.camera2.distortion = rig.camera1.distortion;
    ReadDistortion(c2, rig.camera2, ctx2);
  }
  rig.baseline_mm = RequireNumber(json, "baseline_mm", context);
  HANDFIT_CHECK(rig.baseline_mm > 0, context << ": baseline_mm " << rig.baseline_mm << " must be > 0");

  const Json& p = json["placement"];
  const std::string pctx = context + " placement";
  HANDFIT_CHECK(p.is_object(), pctx << ": must be an object");
  CheckKnownKeys(p, {"distance_mm", "azimuth_deg", "elevation_deg", "look_at_mm"}, pctx);
  rig.placement.distance_mm = RequireNumber(p, "distance_mm", pctx);
  rig.placement.azimuth_rad = Degrees(OptNumber(p, "azimuth_deg", 0.0, pctx)).ToRad();
  rig.placement.elevation_rad = Degrees(OptNumber(p, "elevation_deg", 0.0, pctx)).ToRad();
  if (p.contains("look_at_mm")) rig.placement.look_at_in_world = ReadVec3(p, "look_at_mm", pctx);
  try {
    rig.placement.Check();  // before "converge" derives the vergence from the distance
  } catch (const std::invalid_argument& e) {
    throw std::invalid_argument(pctx + ": " + e.what());
  }

  if (json.contains("vergence_deg")) {
    const Json& v = json["vergence_deg"];
    if (v.is_string()) {
      HANDFIT_CHECK(v == "converge",
                    context << ": vergence_deg must be a number or \"converge\", got " << ShownJson(v));
      rig.vergence_rad = 2.0 * std::atan2(0.5 * rig.baseline_mm, rig.placement.distance_mm);
    } else {
      rig.vergence_rad = Degrees(RequireNumber(json, "vergence_deg", context)).ToRad();
    }
  }
  try {
    rig.Check();
  } catch (const std::invalid_argument& e) {
    throw std::invalid_argument(context + ": " + e.what());
  }
  return rig;
}

Json RigToJson(const RigSpec& rig) {
  Json j = {{"format", "handfit.rig/1"},
            {"name", rig.name},
            {"image_size", {rig.camera1.width_px, rig.camera1.height_px}},
            {"intrinsics", IntrinsicsToJson(rig.camera1)},
            {"distortion", DistortionToJson(rig.camera1)},
            {"camera2", {{"intrinsics", IntrinsicsToJson(rig.camera2)}, {"distortion", DistortionToJson(rig.camera2)}}},
            {"baseline_mm", rig.baseline_mm},
            {"vergence_deg", RadToDeg(rig.vergence_rad)},
            {"placement",
             {{"distance_mm", rig.placement.distance_mm},
              {"azimuth_deg", RadToDeg(rig.placement.azimuth_rad)},
              {"elevation_deg", RadToDeg(rig.placement.elevation_rad)},
              {"look_at_mm",
               {rig.placement.look_at_in_world.x(), rig.placement.look_at_in_world.y(),
                rig.placement.look_at_in_world.z()}}}}};
  return j;
}

RigSpec LoadRig(const std::string& name_or_path) {
  const bool is_path = name_or_path.find('/') != std::string::npos || fs::path(name_or_path).extension() == ".json";
  const std::string path = is_path ? name_or_path : RigDir() + "/" + name_or_path + ".json";
  if (!is_path && !fs::exists(path)) {
    std::string known;
    for (const auto& entry : fs::directory_iterator(RigDir())) {
      if (entry.path().extension() == ".json") known += (known.empty() ? "" : ", ") + entry.path().stem().string();
    }
    throw std::invalid_argument("unknown rig '" + name_or_path + "' (known rigs in " + RigDir() + ": " + known + ")");
  }
  return RigFromJson(ReadJsonFile(path), "rig file " + path);
}

std::string MeshKindName(MeshKind kind) { return kind == MeshKind::kProcedural ? "procedural" : "webxr-right"; }

MeshKind ParseMeshKind(const std::string& name) {
  if (name == "procedural") return MeshKind::kProcedural;
  if (name == "webxr-right") return MeshKind::kWebXrRight;
  throw std::invalid_argument("unknown mesh '" + name + "' (choices: procedural, webxr-right)");
}

void SceneSpec::Check() const {
  HANDFIT_CHECK(hand_scale >= 0.5 && hand_scale <= 2.0,
                "scene " << Quoted(name) << ": hand_scale " << hand_scale << " outside [0.5, 2]");
  hand_shape.Check();
  HANDFIT_CHECK(
      mesh != MeshKind::kWebXrRight || hand_side == Side::kRight,
      "scene " << Quoted(name) << ": the webxr-right mesh is a right hand; a left hand needs the procedural mesh");
  HANDFIT_CHECK(marker_radius_mm > 0 && marker_radius_mm <= 50,
                "scene " << Quoted(name) << ": marker_radius_mm " << marker_radius_mm << " outside (0, 50]");
  HANDFIT_CHECK(msaa_samples >= 0 && msaa_samples <= 16,
                "scene " << Quoted(name) << ": msaa_samples " << msaa_samples << " outside [0, 16]");
  HANDFIT_CHECK(image_noise_sigma >= 0 && image_noise_sigma <= 100,
                "scene " << Quoted(name) << ": image_noise_sigma " << image_noise_sigma << " outside [0, 100]");
  HANDFIT_CHECK(pose.AllFinite(), "scene " << Quoted(name) << ": pose is not finite");
  rig.Check();
  lighting.Check();
  if (background.kind == Background::Kind::kImage) {
    HANDFIT_CHECK(!background.image.Empty(), "scene " << Quoted(name) << ": image background without an image");
  }
}

HandModel SceneHandModel(const SceneSpec& scene) {
  HandScale scale;
  scale.uniform = scene.hand_scale;
  return HandModel(scene.hand_shape, scale, scene.hand_side);
}

namespace {

// "hand": {"side": "right"|"left", "model": a hand file's path (relative to the scene) or its object}.
void ReadHand(const Json& json, const std::string& context, const std::string& base_dir, SceneSpec* s) {
  if (!json.contains("hand")) return;
  const Json& hand = json["hand"];
  const std::string hctx = context + " hand";
  HANDFIT_CHECK(hand.is_object(), hctx << ": must be an object {\"side\": ..., \"model\": ...}");
  CheckKnownKeys(hand, {"side", "model"}, hctx);
  HandFile file;
  if (hand.contains("model")) {
    const Json& model = hand["model"];
    if (model.is_string()) {
      file = ReadHandFile(Resolve(model.get<std::string>(), base_dir));
    } else {
      file = HandFileFromJson(model, hctx + " model");
    }
    s->hand_shape = file.shape;
    s->hand_side = file.side;
  }
  if (hand.contains("side")) {
    HANDFIT_CHECK(hand["side"].is_string(), hctx << ": 'side' must be \"right\" or \"left\"");
    s->hand_side = SideFromName(hand["side"].get<std::string>());
  }
}

}  // namespace

SceneSpec SceneFromJson(const Json& json, const std::string& context, const std::string& base_dir) {
  HANDFIT_CHECK(json.is_object(), context << ": a scene must be a JSON object");
  CheckKnownKeys(json,
                 {"format", "name", "description", "pose", "wrist", "hand_scale", "hand", "rig", "lights", "ambient",
                  "background", "seed", "mesh", "marker_radius_mm", "msaa_samples", "distortion", "image_noise_sigma"},
                 context);
  HANDFIT_CHECK(json.contains("format") && json["format"] == "handfit.scene/1",
                context << ": missing or unsupported 'format' (expected \"handfit.scene/1\")");
  for (const char* key : {"pose", "rig"}) HANDFIT_CHECK(json.contains(key), context << ": missing key " << Quoted(key));
  SceneSpec s;
  s.name = json.value("name", std::string("scene"));
  s.hand_scale = OptNumber(json, "hand_scale", 1.0, context);
  HANDFIT_CHECK(s.hand_scale >= 0.5 && s.hand_scale <= 2.0, context << ": hand_scale " << s.hand_scale << " outside [0.5, 2]");
  if (json.contains("seed")) {
    HANDFIT_CHECK(
        json["seed"].is_number_unsigned() || (json["seed"].is_number_integer() && json["seed"].get<int64_t>() >= 0),
        context << ": 'seed' must be a non-negative integer, got " << ShownJson(json["seed"]));
    s.seed = json["seed"].get<uint64_t>();
  }
  ReadHand(json, context, base_dir, &s);
  const HandModel model = SceneHandModel(s);

  // Pose.
  const Json& pose = json["pose"];
  const std::string pctx = context + " pose";
  HANDFIT_CHECK(pose.is_object(), pctx << ": must be an object ({\"gesture\": ...}, {\"file\": ...}, {\"angles_deg\": ...} "
                                          "or {\"random\": true})");
  if (pose.contains("gesture")) {
    CheckKnownKeys(pose, {"gesture"}, pctx);
    s.pose_source.kind = PoseSource::Kind::kGesture;
    HANDFIT_CHECK(pose["gesture"].is_string(), pctx << ": 'gesture' must be a string");
    s.pose_source.gesture = pose["gesture"].get<std::string>();
    const std::vector<std::string> names = GestureNames();
    HANDFIT_CHECK(
        std::find(names.begin(), names.end(), s.pose_source.gesture) != names.end(),
        pctx << ": unknown gesture " << Quoted(s.pose_source.gesture) << " (known: " << KnownGestures() << ")");
    s.pose = LoadGesture(model, s.pose_source.gesture);
  } else if (pose.contains("file")) {
    CheckKnownKeys(pose, {"file"}, pctx);
    s.pose_source.kind = PoseSource::Kind::kFile;
    HANDFIT_CHECK(pose["file"].is_string(), pctx << ": 'file' must be a string");
    s.pose_source.file = Resolve(pose["file"].get<std::string>(), base_dir);
    s.pose = LoadPoseFile(model, s.pose_source.file);
  } else if (pose.contains("random")) {
    CheckKnownKeys(pose, {"random"}, pctx);
    HANDFIT_CHECK(pose["random"] == true, pctx << ": 'random' must be true");
    s.pose_source.kind = PoseSource::Kind::kRandom;
    Rng rng = RngForItem(s.seed, 0);
    s.pose = SampleFingerPose(model, rng);
  } else {
    HANDFIT_CHECK(pose.contains("angles_deg"),
                  pctx << ": give one of 'gesture', 'file', 'angles_deg' or 'random'");
    s.pose_source.kind = PoseSource::Kind::kInline;
    s.pose_source.inline_pose = pose;
    s.pose = PoseFromJson(model, pose, pctx);
  }
  if (json.contains("wrist")) {
    const Json& w = json["wrist"];
    const std::string wctx = context + " wrist";
    HANDFIT_CHECK(w.is_object(), wctx << ": must be an object");
    CheckKnownKeys(w, {"translation_mm", "rotation_deg"}, wctx);
    const Eigen::Vector3d t = w.contains("translation_mm") ? ReadVec3(w, "translation_mm", wctx) : Eigen::Vector3d::Zero();
    const Eigen::Vector3d r = w.contains("rotation_deg") ? ReadVec3(w, "rotation_deg", wctx) : Eigen::Vector3d::Zero();
    s.pose[kWristTx] = t.x();
    s.pose[kWristTy] = t.y();
    s.pose[kWristTz] = t.z();
    s.pose[kWristRx] = Degrees(r.x()).ToRad();
    s.pose[kWristRy] = Degrees(r.y()).ToRad();
    s.pose[kWristRz] = Degrees(r.z()).ToRad();
  }

  // Rig.
  const Json& rig = json["rig"];
  if (rig.is_string()) {
    const std::string name = rig.get<std::string>();
    const bool is_path = name.find('/') != std::string::npos || fs::path(name).extension() == ".json";
    s.rig = LoadRig(is_path ? Resolve(name, base_dir) : name);
  } else {
    s.rig = RigFromJson(rig, context + " rig");
  }

  // Lights.
  if (json.contains("lights")) {
    const Json& lights = json["lights"];
    HANDFIT_CHECK(lights.is_array() && lights.size() <= 4, context << ": 'lights' must be an array of at most 4 lights");
    s.lighting.lights.clear();
    for (size_t i = 0; i < lights.size(); ++i) {
      const std::string lctx = context + " lights[" + std::to_string(i) + "]";
      HANDFIT_CHECK(lights[i].is_object(), lctx << ": must be an object");
      CheckKnownKeys(lights[i], {"direction", "color", "intensity"}, lctx);
      DirectionalLight l;
      l.direction_to_light_in_world = ReadVec3(lights[i], "direction", lctx);
      if (lights[i].contains("color")) {
        const Eigen::Vector3d c = ReadVec3(lights[i], "color", lctx);
        l.color = {c.x(), c.y(), c.z()};
      }
      l.intensity = OptNumber(lights[i], "intensity", 1.0, lctx);
      s.lighting.lights.push_back(l);
    }
  }
  s.lighting.ambient = OptNumber(json, "ambient", s.lighting.ambient, context);

  // Background.
  if (json.contains("background")) {
    const Json& bg = json["background"];
    const std::string bctx = context + " background";
    HANDFIT_CHECK(bg.is_object() && bg.contains("type") && bg["type"].is_string(),
                  bctx << ": must be an object with 'type' (solid, gradient, image)");
    const std::string type = bg["type"].get<std::string>();
    if (type == "solid") {
      CheckKnownKeys(bg, {"type", "color"}, bctx);
      s.background.kind = Background::Kind::kSolid;
      s.background.color_top = s.background.color_bottom = ReadColor(bg, "color", bctx);
    } else if (type == "gradient") {
      CheckKnownKeys(bg, {"type", "top", "bottom"}, bctx);
      s.background.kind = Background::Kind::kGradient;
      s.background.color_top = ReadColor(bg, "top", bctx);
      s.background.color_bottom = ReadColor(bg, "bottom", bctx);
    } else if (type == "image") {
      CheckKnownKeys(bg, {"type", "file"}, bctx);
      HANDFIT_CHECK(bg.contains("file") && bg["file"].is_string(), bctx << ": missing key 'file'");
      s.background.kind = Background::Kind::kImage;
      s.background_file = Resolve(bg["file"].get<std::string>(), base_dir);
      s.background.image = LoadBackgroundImage(s.background_file);
    } else {
      throw std::invalid_argument(bctx + ": unknown type '" + type + "' (choices: solid, gradient, image)");
    }
  }

  if (json.contains("mesh")) {
    HANDFIT_CHECK(json["mesh"].is_string(), context << ": 'mesh' must be a string");
    s.mesh = ParseMeshKind(json["mesh"].get<std::string>());
  }
  s.marker_radius_mm = OptNumber(json, "marker_radius_mm", s.marker_radius_mm, context);
  if (json.contains("msaa_samples")) {
    HANDFIT_CHECK(json["msaa_samples"].is_number_integer(), context << ": 'msaa_samples' must be an integer");
    s.msaa_samples = json["msaa_samples"].get<int>();
  }
  if (json.contains("distortion")) {
    HANDFIT_CHECK(json["distortion"].is_boolean(), context << ": 'distortion' must be true or false");
    s.distortion = json["distortion"].get<bool>();
  }
  s.image_noise_sigma = OptNumber(json, "image_noise_sigma", 0.0, context);
  if (!s.distortion) {
    s.rig.camera1.distortion = {0, 0, 0, 0, 0};
    s.rig.camera2.distortion = {0, 0, 0, 0, 0};
  }
  try {
    s.Check();
  } catch (const std::invalid_argument& e) {
    throw std::invalid_argument(context + ": " + e.what());
  }
  return s;
}

SceneSpec LoadSceneFile(const std::string& path) {
  return SceneFromJson(ReadJsonFile(path), "scene file " + path, fs::path(path).parent_path().string());
}

Json SceneToJson(const SceneSpec& s) {
  Json pose = PoseToJson(s.pose, s.name);
  pose.erase("wrist");
  pose.erase("name");
  pose.erase("format");
  Json j = {{"format", "handfit.scene/1"},
            {"name", s.name},
            {"pose", pose},
            {"wrist",
             {{"translation_mm", {s.pose[kWristTx], s.pose[kWristTy], s.pose[kWristTz]}},
              {"rotation_deg", {RadToDeg(s.pose[kWristRx]), RadToDeg(s.pose[kWristRy]), RadToDeg(s.pose[kWristRz])}}}},
            {"hand_scale", s.hand_scale},
            {"rig", RigToJson(s.rig)},
            {"ambient", s.lighting.ambient},
            {"seed", s.seed},
            {"mesh", MeshKindName(s.mesh)},
            {"marker_radius_mm", s.marker_radius_mm},
            {"msaa_samples", s.msaa_samples},
            {"distortion", s.distortion},
            {"image_noise_sigma", s.image_noise_sigma}};
  // The default right hand writes nothing, so scenes from before hand shapes read back unchanged.
  if (s.hand_side != Side::kRight || !(s.hand_shape == HandShape::Default())) {
    Json hand = {{"side", SideName(s.hand_side)}};
    if (!(s.hand_shape == HandShape::Default())) {
      HandFile file;
      file.name = "scene";
      file.side = s.hand_side;
      file.shape = s.hand_shape;
      hand["model"] = HandFileToJson(file);
    }
    j["hand"] = hand;
  }
  Json lights = Json::array();
  for (const DirectionalLight& l : s.lighting.lights) {
    lights.push_back({{"direction",
                       {l.direction_to_light_in_world.x(), l.direction_to_light_in_world.y(),
                        l.direction_to_light_in_world.z()}},
                      {"color", {l.color[0], l.color[1], l.color[2]}},
                      {"intensity", l.intensity}});
  }
  j["lights"] = lights;
  const auto color = [](const std::array<uint8_t, 3>& c) { return Json::array({c[0], c[1], c[2]}); };
  switch (s.background.kind) {
    case Background::Kind::kSolid: j["background"] = {{"type", "solid"}, {"color", color(s.background.color_top)}}; break;
    case Background::Kind::kGradient:
      j["background"] = {{"type", "gradient"}, {"top", color(s.background.color_top)}, {"bottom", color(s.background.color_bottom)}};
      break;
    case Background::Kind::kImage: j["background"] = {{"type", "image"}, {"file", s.background_file}}; break;
  }
  return j;
}

SceneSpec DefaultScene() {
  return LoadSceneFile(std::string(HANDFIT_SCENES_DIR) + "/default.json");
}

SceneSpec MakeScene(const HandPose& pose, uint64_t seed) {
  SceneSpec s = DefaultScene();
  s.pose = pose;
  s.seed = seed;
  s.pose_source.kind = PoseSource::Kind::kInline;
  s.pose_source.inline_pose = PoseToJson(pose);
  return s;
}

}  // namespace handfit
