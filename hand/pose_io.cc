#include "hand/pose_io.h"

#include <algorithm>
#include <cmath>
#include <filesystem>

#include "core/check.h"
#include "core/units.h"

namespace handfit {
namespace {

constexpr double kDependentToleranceDeg = 0.01;

Eigen::Vector3d ReadVector3(const Json& object, const std::string& key, const std::string& context) {
  HANDFIT_CHECK(object.contains(key), context << ": missing " << Quoted(key));
  const Json& v = object.at(key);
  HANDFIT_CHECK(v.is_array() && v.size() == 3, context << ": " << Quoted(key) << " must be an array of 3 numbers");
  Eigen::Vector3d out;
  for (int i = 0; i < 3; ++i) {
    HANDFIT_CHECK(v[i].is_number(),
                  context << ": " << Quoted(key) << "[" << i << "] must be a number, got " << v[i].type_name());
    out[i] = v[i].get<double>();
    HANDFIT_CHECK(std::isfinite(out[i]), context << ": " << Quoted(key) << "[" << i << "] is not finite");
  }
  return out;
}

void ReadWrist(const Json& json, const std::string& context, HandPose& pose) {
  if (!json.contains("wrist")) return;
  const Json& wrist = json["wrist"];
  const std::string wctx = context + " wrist";
  CheckKnownKeys(wrist, {"translation_mm", "rotation_deg"}, wctx);
  if (wrist.contains("translation_mm")) {
    const Eigen::Vector3d t = ReadVector3(wrist, "translation_mm", wctx);
    pose[kWristTx] = t.x();
    pose[kWristTy] = t.y();
    pose[kWristTz] = t.z();
  }
  if (wrist.contains("rotation_deg")) {
    const Eigen::Vector3d r = ReadVector3(wrist, "rotation_deg", wctx);
    pose[kWristRx] = DegToRad(r.x());
    pose[kWristRy] = DegToRad(r.y());
    pose[kWristRz] = DegToRad(r.z());
  }
}

}  // namespace

HandPose PoseFromJson(const HandModel& model, const Json& json, const std::string& context) {
  CheckKnownKeys(json, {"format", "name", "description", "angles_deg", "constrained", "wrist"}, context);
  if (json.contains("format")) {
    HANDFIT_CHECK(json["format"] == "handfit.pose/1",
                  context << ": unsupported format " << ShownJson(json["format"]) << " (expected \"handfit.pose/1\")");
  }
  HANDFIT_CHECK(json.contains("angles_deg") && json["angles_deg"].is_object(),
                context << ": missing object 'angles_deg'");
  HANDFIT_CHECK(!json.contains("constrained") || json["constrained"].is_boolean(),
                context << ": 'constrained' must be true or false, got " << ShownJson(json["constrained"]));
  const bool constrained = json.value("constrained", true);
  const Json& angles = json["angles_deg"];
  for (const auto& [key, value] : angles.items()) {
    const int dof = DofFromName(key);
    HANDFIT_CHECK(dof >= kThumbCmcRot, context << ": unknown joint " << Quoted(key) << " in angles_deg");
    HANDFIT_CHECK(value.is_number(),
                  context << ": joint " << Quoted(key) << " must be a number, got " << value.type_name());
    HANDFIT_CHECK(std::isfinite(value.get<double>()), context << ": joint " << Quoted(key) << " is not finite");
  }
  HandPose pose;
  ReadWrist(json, context, pose);
  for (int dof = kThumbCmcRot; dof < kNumDofs; ++dof) {
    const std::string& name = DofNames()[dof];
    const bool required = !constrained || !IsDependentDof(dof);
    HANDFIT_CHECK(!required || angles.contains(name), context << ": missing joint " << Quoted(name));
    if (angles.contains(name)) pose[dof] = DegToRad(angles[name].get<double>());
  }
  if (constrained) {
    const HandPose given = pose;
    ReducedPose reduced;
    const auto& map = ReducedToDof();
    for (int i = 0; i < kNumReduced; ++i) reduced[i] = pose[map[i]];
    pose = ToFull(model, reduced);
    for (int dof = kThumbCmcRot; dof < kNumDofs; ++dof) {
      const std::string& name = DofNames()[dof];
      if (!IsDependentDof(dof) || !angles.contains(name)) continue;
      HANDFIT_CHECK(std::abs(RadToDeg(given[dof] - pose[dof])) <= kDependentToleranceDeg,
                    context << ": joint " << Quoted(name) << " = " << RadToDeg(given[dof])
                            << " deg violates its constraint (expected " << RadToDeg(pose[dof])
                            << " deg); omit it, or set \"constrained\": false");
    }
  }
  try {
    CheckWithinLimits(model, pose, DegToRad(1e-9));
  } catch (const std::invalid_argument& e) {
    throw std::invalid_argument(context + ": " + e.what());
  }
  return pose;
}

HandPose LoadPoseFile(const HandModel& model, const std::string& path) {
  return PoseFromJson(model, ReadJsonFile(path), "pose file '" + path + "'");
}

Json DofsToJson(const HandPose& pose) {
  Json out = Json::object();
  for (int dof = 0; dof < kNumDofs; ++dof) {
    out[DofNames()[dof]] = IsTranslationDof(dof) ? pose[dof] : RadToDeg(pose[dof]);
  }
  return out;
}

Json PoseToJson(const HandPose& pose, const std::string& name) {
  Json angles = Json::object();
  for (int dof = kThumbCmcRot; dof < kNumDofs; ++dof) angles[DofNames()[dof]] = RadToDeg(pose[dof]);
  Json out = {{"format", "handfit.pose/1"}, {"constrained", false}, {"angles_deg", angles}};
  if (!name.empty()) out["name"] = name;
  out["wrist"] = {{"translation_mm", {pose[kWristTx], pose[kWristTy], pose[kWristTz]}},
                  {"rotation_deg", {RadToDeg(pose[kWristRx]), RadToDeg(pose[kWristRy]), RadToDeg(pose[kWristRz])}}};
  return out;
}

std::string GestureDir() { return std::string(HANDFIT_ASSETS_DIR) + "/gestures"; }

std::vector<std::string> GestureNames() {
  std::vector<std::string> names;
  for (const auto& entry : std::filesystem::directory_iterator(GestureDir())) {
    if (entry.path().extension() == ".json") names.push_back(entry.path().stem().string());
  }
  std::sort(names.begin(), names.end());
  return names;
}

HandPose LoadGesture(const HandModel& model, const std::string& name) {
  const std::vector<std::string> names = GestureNames();
  if (std::find(names.begin(), names.end(), name) == names.end()) {
    std::string list;
    for (const auto& n : names) list += (list.empty() ? "" : ", ") + n;
    HANDFIT_CHECK(false, "unknown gesture " << Quoted(name) << " (known: " << list << ")");
  }
  return LoadPoseFile(model, GestureDir() + "/" + name + ".json");
}

}  // namespace handfit
