#include "hand/hand_file.h"

#include <cmath>

#include "core/check.h"

namespace handfit {
namespace {

constexpr const char* kFormat = "handfit.hand/1";
const std::array<std::string, 4> kFingersIIToV = {"index", "middle", "ring", "little"};

Json ToJson(const Eigen::Vector3d& v) { return Json::array({v.x(), v.y(), v.z()}); }

double ReadNumber(const Json& value, const std::string& field) {
  HANDFIT_CHECK(value.is_number(), field << " must be a number, got " << value.type_name());
  const double x = value.get<double>();
  HANDFIT_CHECK(std::isfinite(x), field << " is not finite");
  return x;
}

template <size_t N>
std::array<double, N> ReadNumbers(const Json& value, const std::string& field) {
  HANDFIT_CHECK(value.is_array() && value.size() == N, field << " must be an array of " << N << " numbers");
  std::array<double, N> out{};
  for (size_t i = 0; i < N; ++i) out[i] = ReadNumber(value[i], field + "[" + std::to_string(i) + "]");
  return out;
}

Eigen::Vector3d ReadPoint(const Json& value, const std::string& field) {
  const std::array<double, 3> p = ReadNumbers<3>(value, field);
  return {p[0], p[1], p[2]};
}

const Json& Require(const Json& object, const std::string& key, const std::string& context) {
  HANDFIT_CHECK(object.contains(key), context << ": missing " << Quoted(key));
  return object.at(key);
}

const Json& RequireObject(const Json& object, const std::string& key, const std::string& context) {
  const Json& value = Require(object, key, context);
  HANDFIT_CHECK(value.is_object(), context << ": " << Quoted(key) << " must be an object, got " << value.type_name());
  return value;
}

// Reads the object `key` whose keys are finger names (`fingers`), one entry each.
template <typename Read>
void ReadPerFinger(const Json& json, const std::string& key, std::initializer_list<const char*> fingers,
                   const std::string& context, Read read) {
  const Json& object = RequireObject(json, key, context);
  CheckKnownKeys(object, fingers, context + " " + key);
  for (const char* finger : fingers) read(finger, Require(object, finger, context + " " + key), key + "." + finger);
}

int FingerFromName(const std::string& name) {
  for (Finger f : kAllFingers) {
    if (FingerName(f) == name) return FingerIndex(f);
  }
  return -1;
}

}  // namespace

Json HandFileToJson(const HandFile& file) {
  const HandShape& s = file.shape;
  Json phalanges = Json::object(), cmc = Json::object(), mcp = Json::object();
  for (Finger f : kAllFingers) {
    const int i = FingerIndex(f);
    phalanges[FingerName(f)] = s.phalanx_mm[i];
    cmc[FingerName(f)] = ToJson(s.cmc_in_wrist[i]);
    if (f != Finger::kThumb) mcp[FingerName(f)] = ToJson(s.mcp_in_wrist[i]);
  }
  Json out = {{"format", kFormat}, {"name", file.name}};
  if (!file.description.empty()) out["description"] = file.description;
  out["side"] = SideName(file.side);
  out["units"] = "mm";
  out["phalanges_mm"] = phalanges;
  out["cmc_in_wrist_mm"] = cmc;
  out["mcp_in_wrist_mm"] = mcp;
  out["thumb_base_yaw_deg"] = s.thumb_base_yaw_deg;
  out["palm_width_mm"] = s.palm_width_mm;
  out["palm_length_mm"] = s.palm_length_mm;
  out["marker_sites_mm"] = {{"wrist", ToJson(s.wrist_marker_in_wrist)},
                            {"palm", ToJson(s.palm_marker_in_wrist)},
                            {"tip_offset", s.tip_marker_offset_mm}};
  if (!file.calibration.is_null()) out["calibration"] = file.calibration;
  return out;
}

HandFile HandFileFromJson(const Json& json, const std::string& context) {
  HANDFIT_CHECK(json.is_object(), context << ": a hand file is a JSON object, got " << json.type_name());
  CheckKnownKeys(
      json,
      {"format", "name", "description", "side", "units", "phalanges_mm", "cmc_in_wrist_mm", "mcp_in_wrist_mm",
       "thumb_base_yaw_deg", "palm_width_mm", "palm_length_mm", "marker_sites_mm", "calibration"},
      context);
  HANDFIT_CHECK(Require(json, "format", context) == kFormat,
                context << ": unsupported format " << ShownJson(json["format"]) << " (expected \"" << kFormat << "\")");
  const Json& units = Require(json, "units", context);
  HANDFIT_CHECK(units == "mm", context << ": units " << ShownJson(units)
                                       << " not supported: hand files are in millimetres (\"units\": \"mm\")");
  HandFile file;
  const Json& name = Require(json, "name", context);
  HANDFIT_CHECK(name.is_string(), context << ": 'name' must be a string");
  file.name = name.get<std::string>();
  if (json.contains("description")) {
    HANDFIT_CHECK(json["description"].is_string(), context << ": 'description' must be a string");
    file.description = json["description"].get<std::string>();
  }
  const Json& side = Require(json, "side", context);
  HANDFIT_CHECK(side.is_string(), context << ": 'side' must be \"right\" or \"left\"");
  try {
    file.side = SideFromName(side.get<std::string>());
    HandShape& s = file.shape;
    s = HandShape();
    const auto prefixed = [&context](const std::string& field) { return context + ": " + field; };
    ReadPerFinger(json, "phalanges_mm", {"thumb", "index", "middle", "ring", "little"}, context,
                  [&](const std::string& f, const Json& v, const std::string& field) {
                    s.phalanx_mm[FingerFromName(f)] = ReadNumbers<3>(v, prefixed(field));
                  });
    ReadPerFinger(json, "cmc_in_wrist_mm", {"thumb", "index", "middle", "ring", "little"}, context,
                  [&](const std::string& f, const Json& v, const std::string& field) {
                    s.cmc_in_wrist[FingerFromName(f)] = ReadPoint(v, prefixed(field));
                  });
    ReadPerFinger(json, "mcp_in_wrist_mm", {"index", "middle", "ring", "little"}, context,
                  [&](const std::string& f, const Json& v, const std::string& field) {
                    s.mcp_in_wrist[FingerFromName(f)] = ReadPoint(v, prefixed(field));
                  });
    s.thumb_base_yaw_deg = ReadNumber(Require(json, "thumb_base_yaw_deg", context), prefixed("thumb_base_yaw_deg"));
    s.palm_width_mm = ReadNumber(Require(json, "palm_width_mm", context), prefixed("palm_width_mm"));
    s.palm_length_mm = ReadNumber(Require(json, "palm_length_mm", context), prefixed("palm_length_mm"));
    const Json& sites = RequireObject(json, "marker_sites_mm", context);
    CheckKnownKeys(sites, {"wrist", "palm", "tip_offset"}, context + " marker_sites_mm");
    s.wrist_marker_in_wrist = ReadPoint(Require(sites, "wrist", context), prefixed("marker_sites_mm.wrist"));
    s.palm_marker_in_wrist = ReadPoint(Require(sites, "palm", context), prefixed("marker_sites_mm.palm"));
    s.tip_marker_offset_mm = ReadNumber(Require(sites, "tip_offset", context), prefixed("marker_sites_mm.tip_offset"));
    s.Check();
  } catch (const std::invalid_argument& e) {
    const std::string what = e.what();
    if (what.rfind(context, 0) == 0) throw;
    throw std::invalid_argument(context + ": " + what);
  }
  if (json.contains("calibration")) {
    HANDFIT_CHECK(json["calibration"].is_object(), context << ": 'calibration' must be an object");
    file.calibration = json["calibration"];
  }
  return file;
}

std::string HandFileText(const HandFile& file) {
  // The keys of HandFileToJson in reading order, one field a line, per-finger objects in finger
  // order (nlohmann's objects sort their keys).
  const Json json = HandFileToJson(file);
  const auto per_finger = [&json](const char* key) {
    std::string text = "{";
    for (Finger f : kAllFingers) {
      if (!json[key].contains(FingerName(f))) continue;
      text += (text.size() > 1 ? ", \"" : "\"") + FingerName(f) + "\": " + json[key][FingerName(f)].dump();
    }
    return text + "}";
  };
  std::string text = "{\n";
  for (const char* key :
       {"format", "name", "description", "side", "units", "phalanges_mm", "cmc_in_wrist_mm", "mcp_in_wrist_mm",
        "thumb_base_yaw_deg", "palm_width_mm", "palm_length_mm", "marker_sites_mm", "calibration"}) {
    if (!json.contains(key)) continue;
    const std::string value =
        std::string(key).find("in_wrist") != std::string::npos || std::string(key) == "phalanges_mm" ? per_finger(key)
                                                                                                     : json[key].dump();
    text += std::string(text.size() > 2 ? ",\n" : "") + "  \"" + key + "\": " + value;
  }
  return text + "\n}\n";
}

HandFile ReadHandFile(const std::string& path) {
  return HandFileFromJson(ReadJsonFile(path), "hand file '" + path + "'");
}

void WriteHandFile(const std::string& path, const HandFile& file) {
  file.shape.Check();
  WriteTextFile(path, HandFileText(file));
}

std::string DefaultHandFilePath() { return std::string(HANDFIT_ASSETS_DIR) + "/hands/default.json"; }

}  // namespace handfit
