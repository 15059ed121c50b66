#include "reports/targets.h"

#include <algorithm>
#include <array>
#include <cmath>
#include <cstdio>
#include <utility>

namespace handfit {
namespace {

std::string TargetText(const Target& t) {
  const std::string unit = t.unit.empty() ? "" : " " + t.unit;
  switch (t.kind) {
    case TargetKind::kAtMost: return "<= " + FormatNumber(t.target, 3) + unit;
    case TargetKind::kAtLeast: return ">= " + FormatNumber(t.target, 3) + unit;
    case TargetKind::kNear: return "~ " + FormatNumber(t.target, 3) + " +- " + FormatNumber(t.tolerance, 3) + unit;
  }
  return "";
}

}  // namespace

std::optional<bool> TargetMet(const Target& t) {
  if (!t.measured || !std::isfinite(*t.measured) || !t.mode_gap.empty()) return std::nullopt;
  switch (t.kind) {
    case TargetKind::kAtMost: return *t.measured <= t.target;
    case TargetKind::kAtLeast: return *t.measured >= t.target;
    case TargetKind::kNear: return std::abs(*t.measured - t.target) <= t.tolerance;
  }
  return std::nullopt;
}

TargetStatus StatusOf(const Target& t) {
  if (!t.mode_gap.empty()) return TargetStatus::kNotMeasuredInThisMode;
  const std::optional<bool> met = TargetMet(t);
  if (!met) return TargetStatus::kNotMeasured;
  return *met ? TargetStatus::kMet : TargetStatus::kMissed;
}

std::string TargetStatusText(TargetStatus status) {
  switch (status) {
    case TargetStatus::kMet: return "met";
    case TargetStatus::kMissed: return "MISSED";
    case TargetStatus::kNotMeasured: return "not measured";
    case TargetStatus::kNotMeasuredInThisMode: return "not measured in this mode";
  }
  return "";
}

std::string TargetCounts(const std::vector<Target>& targets) {
  std::array<int, 4> n{};
  for (const Target& t : targets) ++n[static_cast<size_t>(StatusOf(t))];
  std::string out = std::to_string(n[0]) + " met, " + std::to_string(n[1]) + " missed";
  if (n[2] > 0) out += ", " + std::to_string(n[2]) + " not measured";
  if (n[3] > 0) out += ", " + std::to_string(n[3]) + " not measured in this mode";
  return out;
}

std::string TargetHowFar(const Target& t) {
  if (!t.mode_gap.empty()) return "not measured in this mode: " + t.mode_gap;
  if (!t.measured || !std::isfinite(*t.measured)) return "not measured" + (t.note.empty() ? "" : ": " + t.note);
  const double m = *t.measured;
  const std::string unit = t.unit.empty() ? "" : " " + t.unit;
  const double diff = m - t.target;
  const std::string amount = FormatNumber(std::abs(diff), 3) + unit;
  const bool met = *TargetMet(t);
  const std::string note = t.note.empty() ? "" : "; " + t.note;
  switch (t.kind) {
    case TargetKind::kAtMost: return (met ? amount + " under the bound" : amount + " over the bound") + note;
    case TargetKind::kAtLeast: return (met ? amount + " above the bound" : amount + " short of the bound") + note;
    case TargetKind::kNear:
      return amount + (diff >= 0 ? " above" : " below") + " the paper's value" +
             (met ? " (within tolerance)" : " (outside tolerance)") + note;
  }
  return "";
}

namespace {

// A measurement with 4 decimals, or 3 significant digits below 0.01 (an E of 6e-6 is not 0.0000).
std::string MeasuredText(double value) {
  if (value == 0.0 || !std::isfinite(value) || std::abs(value) >= 0.01) return FormatNumber(value, 4);
  char buffer[32];
  std::snprintf(buffer, sizeof(buffer), "%.3g", value);
  return buffer;
}

}  // namespace

HtmlTable TargetsTable(const std::vector<Target>& targets) {
  HtmlTable table;
  table.caption = "Where the numbers should land, measured in this run (" + TargetCounts(targets) + ")";
  table.header = {"target", "paper", "bound", "measured", "how far", "status"};
  for (const Target& t : targets) {
    const TargetStatus status = StatusOf(t);
    table.rows.push_back({t.description, t.paper, TargetText(t),
                          t.measured ? MeasuredText(*t.measured) + (t.unit.empty() ? "" : " " + t.unit) : "n/a",
                          TargetHowFar(t), TargetStatusText(status)});
    table.row_classes.push_back(status == TargetStatus::kMet      ? "met"
                                : status == TargetStatus::kMissed ? "missed"
                                                                  : "note");
  }
  return table;
}

Json TargetsToJson(const std::vector<Target>& targets) {
  Json out = Json::object();
  for (const Target& t : targets) {
    const std::optional<bool> met = TargetMet(t);
    Json j = {{"description", t.description}, {"unit", t.unit}, {"target", t.target}, {"paper", t.paper},
              {"how_far", TargetHowFar(t)}};
    j["kind"] = t.kind == TargetKind::kAtMost ? "at_most" : (t.kind == TargetKind::kAtLeast ? "at_least" : "near");
    if (t.kind == TargetKind::kNear) j["tolerance"] = t.tolerance;
    j["measured"] = t.measured ? Json(*t.measured) : Json(nullptr);
    j["met"] = met ? Json(*met) : Json(nullptr);
    const TargetStatus status = StatusOf(t);
    j["status"] = status == TargetStatus::kMet           ? "met"
                  : status == TargetStatus::kMissed      ? "missed"
                  : status == TargetStatus::kNotMeasured ? "not_measured"
                                                         : "not_measured_in_this_mode";
    if (!t.note.empty()) j["note"] = t.note;
    if (!t.mode_gap.empty()) j["mode_gap"] = t.mode_gap;
    out[t.id] = j;
  }
  return out;
}

}  // namespace handfit

namespace handfit {
namespace {

std::optional<double> Lookup(const Json& metrics, const std::string& pointer) {
  const Json::json_pointer p(pointer);
  if (!metrics.contains(p)) return std::nullopt;
  const Json& v = metrics.at(p);
  if (!v.is_number()) return std::nullopt;
  return v.get<double>();
}

Target Make(const Json& metrics, const std::string& id, const std::string& description, const std::string& unit,
            TargetKind kind, double target, double tolerance, const std::string& pointer, const std::string& paper,
            const std::string& missing_note) {
  Target t{id, description, unit, kind, target, tolerance, Lookup(metrics, pointer), paper, "", ""};
  if (!t.measured) t.note = missing_note;
  t.id = id;
  return t;
}

// The hands section (reports/exp_hands.cc): sampled hands fitted with their calibrated shape.
void AddHandsTargets(const Json& m, std::vector<Target>* t) {
  const std::string no_hands = "the hands section did not run (see its section)";
  t->push_back(Make(m, "hands_noise_free_calibrated_minus_oracle",
                    "sampled hands, noise-free markers: calibrated shape's mean keypoint error minus the true shape's",
                    "mm", TargetKind::kAtMost, 1.0, 0, "/hands/markers/L0.0mm/calibrated_minus_oracle_keypoints_mm",
                    "-", no_hands));
  t->push_back(Make(m, "hands_noise_free_calibrated",
                    "sampled hands, noise-free markers: calibrated shape's mean keypoint error", "mm",
                    TargetKind::kAtMost, 3.0, 0, "/hands/markers/L0.0mm/calibrated/keypoints_mm/mean", "-", no_hands));
  Target ratio =
      Make(m, "hands_5mm_unmarked_ratio",
           "sampled hands, 5 mm marker noise: calibrated / default hand, mean error of the 14 unmarked joints", "",
           TargetKind::kAtMost, 0.5, 0, "/hands/markers/L5.0mm/calibrated_over_default_unmarked", "-", no_hands);
  const std::optional<double> oracle = Lookup(m, "/hands/markers/L5.0mm/oracle_over_default_unmarked");
  if (ratio.measured && oracle) {
    // Above the bound, the target is out of reach of any calibration: the page says so.
    ratio.note = "the true shape gives " + FormatNumber(*oracle, 2) +
                 (*oracle > ratio.target ? ", also over the bound: no calibration reaches it with per-frame fits" : "");
  }
  t->push_back(ratio);
  Target time =
      Make(m, "hands_calibration_time_200", "subject calibration from a 200-frame range of motion, median time", "s",
           TargetKind::kAtMost, 1.0, 0, "/hands/speed/calibration_median_s", "-", no_hands);
  const std::optional<double> frames = Lookup(m, "/hands/speed/calibration_frames");
  if (frames && *frames < 200) time.mode_gap = FormatNumber(*frames, 0) + " frames where 200 are required";
  t->push_back(time);
  t->push_back(Make(m, "hands_fit_time_ratio", "fit time per frame, calibrated / default hand (refined)", "",
                    TargetKind::kAtMost, 1.2, 0, "/hands/speed/fit_time_ratio_calibrated_to_default", "-", no_hands));
}

}  // namespace

std::vector<Target> CollectTargets(const Json& m) {
  const std::string no_fitter = "the experiment did not run (see its section)";
  const std::string no_e2e = "the end-to-end sections did not run (see their sections)";
  std::vector<Target> t;
  t.push_back(Make(m, "ik_paper_mean_deg", "paper-method closed-form IK, mean |error| over the §4.2 grid (Eq. 19)", "deg",
                   TargetKind::kNear, 1.5, 0.5, "/fig13/all/paper_mean_deg", "about 1.5 deg (§4.2)", no_fitter));
  t.push_back(Make(m, "ik_paper_max_deg", "paper-method closed-form IK, max |error| over the §4.2 grid", "deg",
                   TargetKind::kNear, 3.0, 1.0, "/fig13/all/paper_max_deg", "about 3 deg (§4.2)", no_fitter));
  // refined_silhouette: refined + the silhouette refinement (silhouette/, docs/silhouette.md).
  for (const char* method : {"exact", "refined", "refined_silhouette"}) {
    const std::string mm = method;
    // The report's rig (reports/e2e_common.h); the default rig's numbers are in the e2e_accuracy section.
    t.push_back(Make(m, "e2e_noise_free_E_" + mm,
                     "noise-free, end to end through rendering (report's rig), " + mm + ": E (Eq. 20), mean", "",
                     TargetKind::kAtMost, 0.002, 0, "/e2e_accuracy/report_rig_noise_free/" + mm + "/E/mean",
                     "0.013 (Fig. 15, real images)", no_e2e));
    t.push_back(Make(m, "e2e_noise_free_joint_" + mm,
                     "noise-free, end to end through rendering (report's rig), " + mm + ": mean finger joint error",
                     "deg", TargetKind::kAtMost, 0.5, 0,
                     "/e2e_accuracy/report_rig_noise_free/" + mm + "/finger_mean_deg/mean", "-", no_e2e));
  }
  t.push_back(Make(m, "noise_trials_7_5", "trials at 7.5 mm marker noise (per method)", "", TargetKind::kAtLeast, 1000, 0,
                   "/noise/trials", "not stated", no_fitter));
  // A maximum over fewer trials than the target's can only grow with more: a bound it already
  // crosses is missed, one it stays under is not established.
  const std::optional<double> noise_trials = Lookup(m, "/noise/trials");
  const std::string few_trials =
      noise_trials && *noise_trials < 1000 ? FormatNumber(*noise_trials, 0) + " trials where 1000 are required" : "";
  t.back().mode_gap = few_trials;
  // refined_gesture_prior: refined with the nine gestures as a finger prior - the protocol's own
  // poses, so the label says so (reports/exp_noise.cc, docs/fitter.md "Finger prior").
  for (const char* method : {"paper", "exact", "refined", "generic", "refined_gesture_prior"}) {
    const std::string mm = method;
    const std::string label = mm == "refined_gesture_prior"
                                  ? std::string("refined with the nine gestures as finger prior (the trials' own poses)")
                                  : mm;
    t.push_back(Make(m, "noise_7_5_wrist_max_" + mm, "7.5 mm marker noise, " + label + ": max wrist angle error", "deg",
                     TargetKind::kAtMost, 12.0, 0, "/noise/" + mm + "/L7.5mm/wrist_max_deg/max", "about 12 deg (phi_x)",
                     no_fitter));
    t.push_back(Make(m, "noise_7_5_little_max_" + mm, "7.5 mm marker noise, " + label + ": max little-finger joint error",
                     "deg", TargetKind::kAtMost, 18.0, 0, "/noise/" + mm + "/L7.5mm/little_max_deg/max", "about 18 deg",
                     no_fitter));
    for (size_t k = t.size() - 2; k < t.size(); ++k) {
      if (TargetMet(t[k]).value_or(false)) t[k].mode_gap = few_trials;
    }
  }
  t.push_back(Make(m, "gestures_noise_free_markers", "gesture recognition, noise-free markers (refined)", "%",
                   TargetKind::kAtLeast, 100.0, 0, "/gestures/refined/L0.0mm/accuracy_percent", "not measured",
                   no_fitter));
  t.push_back(Make(m, "gestures_5mm_markers", "gesture recognition, 5 mm marker noise (refined)", "%",
                   TargetKind::kAtLeast, 99.0, 0, "/gestures/refined/L5.0mm/accuracy_percent", "not measured",
                   no_fitter));
  t.push_back(Make(m, "gestures_noise_free_e2e", "gesture recognition, end to end through rendering (refined, report's rig)", "%",
                   TargetKind::kAtLeast, 100.0, 0, "/e2e_gestures/refined/accuracy_percent", "not measured", no_e2e));
  AddHandsTargets(m, &t);
  t.push_back(Make(m, "e2e_frames_per_s",
                   "whole stereo frames per second, 640x480, 2 render workers, 4x MSAA (as the accuracy runs render)",
                   "frames/s", TargetKind::kAtLeast, 60.0, 0, "/e2e_speed/msaa4/two_workers/frames_per_s", "-", no_e2e));
  t.push_back(Make(m, "e2e_frames_per_s_msaa0", "whole stereo frames per second, 640x480, 2 render workers, no MSAA",
                   "frames/s", TargetKind::kAtLeast, 60.0, 0, "/e2e_speed/msaa0/two_workers/frames_per_s", "-", no_e2e));
  return t;
}

}  // namespace handfit

namespace handfit {

Json NoiseGestureTargets(const Json& m) {
  Json out = Json::object();
  struct Source {
    const char* protocol;
    std::string (*pointer)(const std::string& method);
  };
  const std::array<Source, 2> sources = {
      Source{"fixed_gesture", [](const std::string& method) { return "/noise/fixed_gesture/" + method + "/L7.5mm"; }},
      Source{"mixed", [](const std::string& method) { return "/noise/" + method + "/L7.5mm/per_gesture"; }}};
  const Json::json_pointer methods_ptr("/noise/fixed_gesture");
  if (!m.contains(methods_ptr)) return out;
  for (const auto& [method, unused] : m.at(methods_ptr).items()) {
    if (method == "poses" || method == "trials_per_gesture") continue;
    for (const Source& src : sources) {
      const Json::json_pointer p(src.pointer(method));
      if (!m.contains(p) || !m.at(p).is_object()) continue;
      Json entry = Json::object();
      for (const auto& [quantity, bound] : {std::pair<std::string, double>{"wrist_max_deg", 12.0},
                                            std::pair<std::string, double>{"little_max_deg", 18.0}}) {
        Json met = Json::array();
        Json missed = Json::object();
        for (const auto& [gesture, stats] : m.at(p).items()) {
          if (gesture == "all" || !stats.contains(quantity)) continue;
          const double max = stats.at(quantity).at("max").get<double>();
          if (max < bound) {
            met.push_back(gesture);
          } else {
            missed[gesture] = max;
          }
        }
        entry[quantity] = {{"bound", bound}, {"met_for", met}, {"missed_for", missed}};
      }
      out[method][src.protocol] = entry;
    }
  }
  return out;
}

HtmlTable NoiseGestureTargetsTable(const Json& per_gesture) {
  HtmlTable table;
  table.caption = "The 7.5 mm noise targets per gesture (max wrist error < 12 deg, max little-finger error < 18 deg): "
                  "'one fixed pose' = the paper's literal protocol, each gesture its own run; 'mixed' = the "
                  "headline trials split by gesture. Missed gestures with their max (deg)";
  table.header = {"method", "protocol", "wrist < 12: met for", "wrist: missed for (max)", "little < 18: met for",
                  "little: missed for (max)"};
  auto names = [](const Json& list) {
    std::string out;
    for (const Json& n : list) out += (out.empty() ? "" : ", ") + n.get<std::string>();
    return out.empty() ? std::string("none") : out;
  };
  auto missed = [](const Json& obj) {
    std::string out;
    for (const auto& [g, v] : obj.items()) out += (out.empty() ? "" : ", ") + g + " (" + FormatNumber(v.get<double>(), 1) + ")";
    return out.empty() ? std::string("none") : out;
  };
  // The noise section's method order first, then any other (e.g. a new variant), alphabetically.
  std::vector<std::string> order;
  for (const char* known : {"paper", "exact", "refined", "generic"}) {
    if (per_gesture.contains(known)) order.push_back(known);
  }
  for (const auto& [method, unused] : per_gesture.items()) {
    if (std::find(order.begin(), order.end(), method) == order.end()) order.push_back(method);
  }
  for (const std::string& method : order) {
    const Json& protocols = per_gesture.at(method);
    for (const char* protocol : {"fixed_gesture", "mixed"}) {
      if (!protocols.contains(protocol)) continue;
      const Json& e = protocols.at(protocol);
      table.rows.push_back({method, std::string(protocol) == "mixed" ? "mixed" : "one fixed pose",
                            names(e.at("wrist_max_deg").at("met_for")), missed(e.at("wrist_max_deg").at("missed_for")),
                            names(e.at("little_max_deg").at("met_for")),
                            missed(e.at("little_max_deg").at("missed_for"))});
      const bool all_met = e.at("wrist_max_deg").at("missed_for").empty() && e.at("little_max_deg").at("missed_for").empty();
      table.row_classes.push_back(all_met ? "met" : "missed");
    }
  }
  return table;
}

}  // namespace handfit
