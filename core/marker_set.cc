#include "core/marker_set.h"

#include <cmath>
#include <fstream>
#include <string>

#include "core/check.h"
#include "core/input_file.h"
#include "core/json_io.h"

namespace handfit {

int MarkerSet::NumPresent() const {
  int n = 0;
  for (const auto& p : position_mm) n += p.has_value() ? 1 : 0;
  return n;
}

Json Vector3ToJson(const Eigen::Vector3d& v) { return Json::array({v.x(), v.y(), v.z()}); }

namespace {

// The factor from the file's "units" (mm by default) to millimetres.
double ToMillimetres(const Json& json, const std::string& context) {
  if (!json.contains("units")) return 1.0;
  HANDFIT_CHECK(json["units"].is_string(), context << ": 'units' must be a string");
  const std::string units = json["units"].get<std::string>();
  if (units == "mm") return 1.0;
  if (units == "cm") return 10.0;
  if (units == "m") return 1000.0;
  HANDFIT_CHECK(false, context << ": unsupported units " << Quoted(units) << " (use \"mm\", \"cm\" or \"m\")");
  return 1.0;
}

// Three finite numbers, times `scale`; `what` names the value in messages. A position (`scale`
// set: the factor to mm) is also kept within kMaxMarkerCoordinateMm; a direction has no scale.
Eigen::Vector3d Vector3FromJson(const Json& v, const std::string& context, const std::string& what,
                                std::optional<double> scale) {
  HANDFIT_CHECK(v.is_array() && v.size() == 3, context << ": " << what << " must be [x, y, z]");
  Eigen::Vector3d p;
  for (int c = 0; c < 3; ++c) {
    HANDFIT_CHECK(v[c].is_number(),
                  context << ": " << what << " coordinate " << c << " is not a number (" << ShownJson(v[c]) << ")");
    p[c] = v[c].get<double>() * scale.value_or(1.0);
    HANDFIT_CHECK(std::isfinite(p[c]), context << ": " << what << " coordinate " << c << " is not finite");
    HANDFIT_CHECK(!scale || std::abs(p[c]) <= kMaxMarkerCoordinateMm,
                  context << ": " << what << " coordinate " << c << " is " << ExactNumber(p[c])
                          << " mm, farther than 1 km from the frame's origin: not a hand measured in millimetres");
  }
  return p;
}

int MarkerIndex(const std::string& name, const std::string& context) {
  const auto& names = MarkerNames();
  for (int i = 0; i < kNumMarkers; ++i) {
    if (names[i] == name) return i;
  }
  HANDFIT_CHECK(false, context << ": unknown marker '" << name
                               << "' (expected wrist, palm, thumb, index, middle, ring, little)");
  return -1;
}

}  // namespace

MarkerSet MarkerSetFromJson(const Json& json, const std::string& context) {
  HANDFIT_CHECK(json.is_object(), context << ": expected a JSON object, got " << json.type_name());
  const double to_mm = ToMillimetres(json, context);
  HANDFIT_CHECK(json.contains("markers") && json["markers"].is_object(), context << ": missing object 'markers'");
  const Json& markers = json["markers"];
  for (const auto& item : markers.items()) MarkerIndex(item.key(), context);
  MarkerSet set;
  for (int i = 0; i < kNumMarkers; ++i) {
    const std::string& name = MarkerNames()[i];
    HANDFIT_CHECK(markers.contains(name),
                  context << ": marker " << Quoted(name) << " is absent (write null if it is missing)");
    const Json& v = markers[name];
    if (v.is_null()) continue;
    HANDFIT_CHECK(v.is_array() && v.size() == 3,
                  context << ": marker " << Quoted(name) << " must be [x, y, z] or null");
    set.position_mm[i] = Vector3FromJson(v, context, "marker '" + name + "'", to_mm);
  }
  return set;
}

std::vector<MarkerSet> MarkerSetsFromJsonLines(std::istream& in, const std::string& context) {
  std::vector<MarkerSet> frames;
  std::string line;
  for (long number = 1; std::getline(in, line); ++number) {
    if (line.find_first_not_of(" \t\r") == std::string::npos) continue;
    const std::string line_context = context + " line " + std::to_string(number);
    Json json;
    try {
      json = ParseJson(line);
    } catch (const JsonSyntaxError& e) {  // a syntax error, or a number like 1e999
      HANDFIT_CHECK(false, line_context << ": not JSON (" << e.what() << ")");
    }
    frames.push_back(MarkerSetFromJson(json, line_context));
  }
  if (in.bad()) throw std::runtime_error(context + ": read failed");
  return frames;
}

std::vector<MarkerSet> ReadMarkerSetLines(const std::string& path) {
  CheckInputFile(path, "marker file");
  std::ifstream in(path);
  if (!in) throw std::runtime_error("cannot open marker file '" + path + "'");
  return MarkerSetsFromJsonLines(in, path);
}

Json MarkerSetToJson(const MarkerSet& markers) {
  Json m = Json::object();
  for (int i = 0; i < kNumMarkers; ++i) {
    m[MarkerNames()[i]] = markers.position_mm[i] ? Vector3ToJson(*markers.position_mm[i]) : Json(nullptr);
  }
  return {{"units", "mm"}, {"markers", m}};
}

bool MarkerObservations::HasRay(int marker) const {
  return !points.position_mm[marker] && rays[marker].has_value() && rays[marker]->origin_mm.allFinite() &&
         rays[marker]->direction.allFinite() && rays[marker]->direction.norm() > 1e-12;
}

int MarkerObservations::NumRays() const {
  int n = 0;
  for (int i = 0; i < kNumMarkers; ++i) n += HasRay(i) ? 1 : 0;
  return n;
}

MarkerObservations MarkerObservationsFromJson(const Json& json, const std::string& context) {
  MarkerObservations o;
  o.points = MarkerSetFromJson(json, context);
  if (!json.contains("rays") || json["rays"].is_null()) return o;
  HANDFIT_CHECK(json["rays"].is_object(), context << ": 'rays' must be an object of marker names");
  const double to_mm = ToMillimetres(json, context);
  for (const auto& [name, value] : json["rays"].items()) {
    const int i = MarkerIndex(name, context);
    const std::string what = "ray of '" + name + "'";
    HANDFIT_CHECK(!o.points.position_mm[i], context << ": marker '" << name
                                                    << "' has both a point and a ray (a ray is for a marker seen "
                                                       "in one view only: set its point to null)");
    HANDFIT_CHECK(value.is_object() && value.contains("origin") && value.contains("direction"),
                  context << ": " << what << " must be {\"origin\": [x, y, z], \"direction\": [x, y, z]}");
    MarkerRay ray;
    ray.origin_mm = Vector3FromJson(value["origin"], context, what + " origin", to_mm);
    const Eigen::Vector3d d = Vector3FromJson(value["direction"], context, what + " direction", std::nullopt);
    HANDFIT_CHECK(d.norm() > 1e-9, context << ": " << what << " has a zero direction");
    ray.direction = d.normalized();
    o.rays[i] = ray;
  }
  return o;
}

Json MarkerObservationsToJson(const MarkerObservations& observations) {
  Json json = MarkerSetToJson(observations.points);
  Json rays = Json::object();
  for (int i = 0; i < kNumMarkers; ++i) {
    if (!observations.HasRay(i)) continue;
    rays[MarkerNames()[i]] = {{"origin", Vector3ToJson(observations.rays[i]->origin_mm)},
                              {"direction", Vector3ToJson(observations.rays[i]->direction)}};
  }
  json["rays"] = rays;
  return json;
}

}  // namespace handfit
