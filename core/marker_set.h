#pragma once
// The seven measured 3-D markers, the fitter's input, and the camera rays of markers seen in one
// view only. JSON form (docs/conventions.md, "Marker files"):
//   {"units": "mm", "markers": {"wrist": [x, y, z], "palm": [...], "thumb": [...],
//    "index": [...], "middle": [...], "ring": [...], "little": [...]},
//    "rays": {"ring": {"origin": [x, y, z], "direction": [dx, dy, dz]}}}
// A marker may be null (missing); "rays" is optional. Any rigid frame may be used; results come
// back in it.

#include <array>
#include <istream>
#include <optional>
#include <string>
#include <vector>

#include <Eigen/Core>

#include "core/json_io.h"
#include "core/palette.h"

namespace handfit {

// No marker of a hand seen by a camera lies farther than this from the frame's origin (1 km): a
// larger coordinate is a units or overflow mistake (1e300 "mm" would fit with infinite distances).
inline constexpr double kMaxMarkerCoordinateMm = 1e6;

struct MarkerSet {
  std::array<std::optional<Eigen::Vector3d>, kNumMarkers> position_mm;

  int NumPresent() const;
  bool Complete() const { return NumPresent() == kNumMarkers; }
};

// Parses the JSON form. Throws std::invalid_argument naming `context` for: units other than
// "mm" (or "m"/"cm", which are converted), a missing "markers" object, an unknown or missing
// marker name, a value that is neither null nor three finite numbers, a coordinate beyond
// kMaxMarkerCoordinateMm (after the units' conversion). A NaN written as a
// JSON string "nan"/"NaN" or a non-finite number is reported as such, never passed on.
MarkerSet MarkerSetFromJson(const Json& json, const std::string& context);
Json MarkerSetToJson(const MarkerSet& markers);
Json Vector3ToJson(const Eigen::Vector3d& v);

// JSON Lines of marker sets, one MarkerSetFromJson object a line (blank lines skipped): a
// sequence of frames, as `handfit calibrate` reads. A line that is not JSON or not a marker set
// throws std::invalid_argument naming `context` and the line number, never skipped: a sequence
// without the lines that failed would be silently wrong.
std::vector<MarkerSet> MarkerSetsFromJsonLines(std::istream& in, const std::string& context);
// The same from a file; a missing file or a directory throws std::runtime_error naming the path
// (core/input_file.h).
std::vector<MarkerSet> ReadMarkerSetLines(const std::string& path);

// A camera ray in the markers' frame: the marker centre is origin_mm + t * direction, t > 0.
struct MarkerRay {
  Eigen::Vector3d origin_mm = Eigen::Vector3d::Zero();  // camera centre
  Eigen::Vector3d direction = Eigen::Vector3d::UnitZ();  // unit length
};

// What a stereo frame measured: the triangulated markers and, for markers without a 3-D point,
// the ray of their one detection (nullopt: not seen in either view, or not given). A ray of a
// marker that also has a point is ignored.
struct MarkerObservations {
  MarkerSet points;
  std::array<std::optional<MarkerRay>, kNumMarkers> rays;
  // A usable ray: the marker has no point, and the ray is finite with a non-zero direction.
  bool HasRay(int marker) const;
  int NumRays() const;
};

// The marker form plus the optional "rays" object: each key a marker whose point is null (a ray
// beside a point is refused, as ambiguous), origin in the file's units, direction any finite
// non-zero vector (normalised here). Throws std::invalid_argument naming `context`, as
// MarkerSetFromJson.
MarkerObservations MarkerObservationsFromJson(const Json& json, const std::string& context);
// MarkerSetToJson plus "rays" (an object, empty when no marker has one).
Json MarkerObservationsToJson(const MarkerObservations& observations);

}  // namespace handfit
