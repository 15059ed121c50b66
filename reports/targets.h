#pragma once
// The "where the numbers should land" list: each target, the measured value, and how
// far the measurement is from the target. Shown as the report's first table and stored in
// metrics.json under "targets".

#include <optional>
#include <string>
#include <vector>

#include "core/json_io.h"
#include "reports/html_writer.h"

namespace handfit {

enum class TargetKind {
  kAtMost,   // measured <= target
  kAtLeast,  // measured >= target
  kNear,     // |measured - target| <= tolerance (a reproduction of the paper's value)
};

struct Target {
  std::string id;           // metrics key, e.g. "ik_paper_mean_deg"
  std::string description;  // "paper-method closed-form IK, mean |error| (Eq. 19)"
  std::string unit;         // "deg", "%", "", "frames/s"
  TargetKind kind = TargetKind::kAtMost;
  double target = 0.0;
  double tolerance = 0.0;         // kNear only
  std::optional<double> measured; // nullopt: not measured (why: `note`)
  std::string paper;              // the paper's number, as text ("1.5 deg (§4.2)")
  std::string note;
};

// nullopt when not measured.
std::optional<bool> TargetMet(const Target& target);
// "0.42 deg under the bound", "3.1 over the bound (target <= 2)", "not measured: ...".
std::string TargetHowFar(const Target& target);
HtmlTable TargetsTable(const std::vector<Target>& targets);
Json TargetsToJson(const std::vector<Target>& targets);

// The targets read from the report's metrics (metrics.json "sections"): measured is
// nullopt, with a note, where a section did not run. docs/reports.md lists the keys.
std::vector<Target> CollectTargets(const Json& section_metrics);

// The 7.5 mm noise targets (max wrist < 12 deg, max little finger < 18 deg) per gesture, from the
// noise section's per-gesture metrics: {method: {"fixed_gesture" | "mixed": {"wrist_max_deg" |
// "little_max_deg": {"bound", "met_for": [gestures], "missed_for": {gesture: max}}}}}. Empty when
// the noise section did not run.
Json NoiseGestureTargets(const Json& section_metrics);
HtmlTable NoiseGestureTargetsTable(const Json& per_gesture);

}  // namespace handfit
