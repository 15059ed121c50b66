#pragma once
// The seven measured 3-D markers, the fitter's input. JSON form (docs/formats.md):
//   {"units": "mm", "markers": {"wrist": [x, y, z], "palm": [...], "thumb": [...],
//    "index": [...], "middle": [...], "ring": [...], "little": [...]}}
// A marker may be null (missing). Any rigid frame may be used; results come back in it.

#include <array>
#include <optional>
#include <string>

#include <Eigen/Core>

#include "core/json_io.h"
#include "core/palette.h"

namespace handfit {

struct MarkerSet {
  std::array<std::optional<Eigen::Vector3d>, kNumMarkers> position_mm;

  int NumPresent() const;
  bool Complete() const { return NumPresent() == kNumMarkers; }
};

// Parses the JSON form. Throws std::invalid_argument naming `context` for: units other than
// "mm" (or "m"/"cm", which are converted), a missing "markers" object, an unknown or missing
// marker name, a value that is neither null nor three finite numbers. A NaN written as a
// JSON string "nan"/"NaN" or a non-finite number is reported as such, never passed on.
MarkerSet MarkerSetFromJson(const Json& json, const std::string& context);
Json MarkerSetToJson(const MarkerSet& markers);
Json Vector3ToJson(const Eigen::Vector3d& v);

}  // namespace handfit
