#pragma once
// Hand files (`handfit.hand/1`, JSON, mm): a hand shape (hand/hand_shape.h), the side it belongs
// to, and what produced it. docs/conventions.md, "Hand files", has the format:
//
//   {"format": "handfit.hand/1", "name": "default", "side": "right", "units": "mm",
//    "phalanges_mm": {"thumb": [metacarpal, proximal, distal], "index": [proximal, middle, distal], ...},
//    "cmc_in_wrist_mm": {"thumb": [x, y, z], "index": [...], "middle": ..., "ring": ..., "little": ...},
//    "mcp_in_wrist_mm": {"index": [x, 0, z], "middle": [x, 0, 0], "ring": [...], "little": [...]},
//    "thumb_base_yaw_deg": -10, "palm_width_mm": 80, "palm_length_mm": 103,
//    "marker_sites_mm": {"wrist": [x, y, z], "palm": [x, y, z], "tip_offset": 5},
//    "calibration": {...}}
//
// Every key but "description" and "calibration" is required; unknown keys, non-numbers, wrong
// units and values outside the shape's ranges (HandShape::Check) are errors that name the file and
// the field. "calibration" (written by `handfit calibrate`) is kept as given.

#include <string>

#include "core/json_io.h"
#include "hand/hand_shape.h"
#include "hand/handedness.h"

namespace handfit {

struct HandFile {
  std::string name;
  std::string description;
  Side side = Side::kRight;
  HandShape shape = HandShape::Default();
  Json calibration;  // null, or the object `handfit calibrate` wrote
};

Json HandFileToJson(const HandFile& file);
// The file's text as WriteHandFile writes it: the keys in the order above, one a line.
std::string HandFileText(const HandFile& file);
// Throws std::invalid_argument starting with `context` and naming the field.
HandFile HandFileFromJson(const Json& json, const std::string& context);

// Throws std::runtime_error when the file cannot be read, std::invalid_argument when it is not a
// valid hand file (both name the path).
HandFile ReadHandFile(const std::string& path);
void WriteHandFile(const std::string& path, const HandFile& file);

// assets/hands/default.json: HandShape::Default() as a file.
std::string DefaultHandFilePath();

}  // namespace handfit
