#include "reports/targets.h"

#include <cmath>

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
  if (!t.measured || !std::isfinite(*t.measured)) return std::nullopt;
  switch (t.kind) {
    case TargetKind::kAtMost: return *t.measured <= t.target;
    case TargetKind::kAtLeast: return *t.measured >= t.target;
    case TargetKind::kNear: return std::abs(*t.measured - t.target) <= t.tolerance;
  }
  return std::nullopt;
}

std::string TargetHowFar(const Target& t) {
  if (!t.measured || !std::isfinite(*t.measured)) return "not measured" + (t.note.empty() ? "" : ": " + t.note);
  const double m = *t.measured;
  const std::string unit = t.unit.empty() ? "" : " " + t.unit;
  const double diff = m - t.target;
  const std::string amount = FormatNumber(std::abs(diff), 3) + unit;
  const bool met = *TargetMet(t);
  switch (t.kind) {
    case TargetKind::kAtMost:
      return met ? amount + " under the bound" : amount + " over the bound";
    case TargetKind::kAtLeast:
      return met ? amount + " above the bound" : amount + " short of the bound";
    case TargetKind::kNear:
      return amount + (diff >= 0 ? " above" : " below") + " the paper's value" +
             (met ? " (within tolerance)" : " (outside tolerance)");
  }
  return "";
}

HtmlTable TargetsTable(const std::vector<Target>& targets) {
  HtmlTable table;
  table.caption = "Where the numbers should land (the issue's list), measured in this run";
  table.header = {"target", "paper", "bound", "measured", "how far", "status"};
  for (const Target& t : targets) {
    const std::optional<bool> met = TargetMet(t);
    table.rows.push_back({t.description, t.paper, TargetText(t),
                          t.measured ? FormatNumber(*t.measured, 4) + (t.unit.empty() ? "" : " " + t.unit) : "n/a",
                          TargetHowFar(t), !met ? "not measured" : (*met ? "met" : "MISSED")});
    table.row_classes.push_back(!met ? "note" : (*met ? "met" : "missed"));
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
    if (!t.note.empty()) j["note"] = t.note;
    out[t.id] = j;
  }
  return out;
}

}  // namespace handfit
