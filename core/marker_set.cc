#include "core/marker_set.h"

#include <cmath>

#include "core/check.h"

namespace handfit {

int MarkerSet::NumPresent() const {
  int n = 0;
  for (const auto& p : position_mm) n += p.has_value() ? 1 : 0;
  return n;
}

Json Vector3ToJson(const Eigen::Vector3d& v) { return Json::array({v.x(), v.y(), v.z()}); }

MarkerSet MarkerSetFromJson(const Json& json, const std::string& context) {
  HANDFIT_CHECK(json.is_object(), context << ": expected a JSON object, got " << json.type_name());
  double to_mm = 1.0;
  if (json.contains("units")) {
    HANDFIT_CHECK(json["units"].is_string(), context << ": 'units' must be a string");
    const std::string units = json["units"].get<std::string>();
    if (units == "mm") {
      to_mm = 1.0;
    } else if (units == "cm") {
      to_mm = 10.0;
    } else if (units == "m") {
      to_mm = 1000.0;
    } else {
      HANDFIT_CHECK(false, context << ": unsupported units '" << units << "' (use \"mm\", \"cm\" or \"m\")");
    }
  }
  HANDFIT_CHECK(json.contains("markers") && json["markers"].is_object(), context << ": missing object 'markers'");
  const Json& markers = json["markers"];
  for (const auto& [key, value] : markers.items()) {
    bool known = false;
    for (const auto& name : MarkerNames()) known = known || key == name;
    HANDFIT_CHECK(known, context << ": unknown marker '" << key
                                 << "' (expected wrist, palm, thumb, index, middle, ring, little)");
  }
  MarkerSet set;
  for (int i = 0; i < kNumMarkers; ++i) {
    const std::string& name = MarkerNames()[i];
    HANDFIT_CHECK(markers.contains(name), context << ": marker '" << name << "' is absent (write null if it is missing)");
    const Json& v = markers[name];
    if (v.is_null()) continue;
    HANDFIT_CHECK(v.is_array() && v.size() == 3, context << ": marker '" << name << "' must be [x, y, z] or null");
    Eigen::Vector3d p;
    for (int c = 0; c < 3; ++c) {
      HANDFIT_CHECK(v[c].is_number(), context << ": marker '" << name << "' coordinate " << c
                                              << " is not a number (" << v[c].dump() << ")");
      p[c] = v[c].get<double>() * to_mm;
      HANDFIT_CHECK(std::isfinite(p[c]), context << ": marker '" << name << "' coordinate " << c << " is not finite");
    }
    set.position_mm[i] = p;
  }
  return set;
}

Json MarkerSetToJson(const MarkerSet& markers) {
  Json m = Json::object();
  for (int i = 0; i < kNumMarkers; ++i) {
    m[MarkerNames()[i]] = markers.position_mm[i] ? Vector3ToJson(*markers.position_mm[i]) : Json(nullptr);
  }
  return {{"units", "mm"}, {"markers", m}};
}

}  // namespace handfit
