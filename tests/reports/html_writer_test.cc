#include "reports/html_writer.h"

#include <gtest/gtest.h>

#include "reports/targets.h"

namespace handfit {
namespace {

TEST(HtmlEscape, EscapesMarkup) { EXPECT_EQ(HtmlEscape("<a href=\"x\">&'"), "&lt;a href=&quot;x&quot;&gt;&amp;&#39;"); }

TEST(FormatNumber, DigitsNegativeZeroAndNan) {
  EXPECT_EQ(FormatNumber(1.23456, 2), "1.23");
  EXPECT_EQ(FormatNumber(-0.0001, 2), "0.00");
  EXPECT_EQ(FormatNumber(-1.5, 1), "-1.5");
  EXPECT_EQ(FormatNumber(std::nan(""), 2), "n/a");
}

TEST(RenderReportHtml, HasSectionsImagesMetaAndImageCheck) {
  ReportMeta meta;
  meta.seed = 42;
  meta.version = "v0-test";
  ReportSection s;
  s.id = "fig13";
  s.title = "Fig. 13 <IK>";
  s.figures.push_back({"fig13.png", "error per finger", "The y axis is clipped at 3 deg: 2 points lie beyond it."});
  s.tables.push_back({"caption", {"finger", "mean"}, {{"index", "1.50"}}, {}});
  ReportSection missing;
  missing.id = "e2e";
  missing.title = "End to end";
  missing.unavailable = "renderer not built";
  const std::string html = RenderReportHtml(meta, {s, missing});
  EXPECT_NE(html.find("<img src=\"fig13.png\""), std::string::npos);
  EXPECT_NE(html.find("Fig. 13 &lt;IK&gt;"), std::string::npos);
  EXPECT_NE(html.find("id=\"image-check\""), std::string::npos);
  EXPECT_NE(html.find("v0-test"), std::string::npos);
  EXPECT_NE(html.find(">42<"), std::string::npos);
  EXPECT_NE(html.find("Section unavailable: renderer not built"), std::string::npos);
  EXPECT_NE(html.find("error per finger. <span class=\"clip\">The y axis is clipped at 3 deg: 2 points lie beyond "
                      "it.</span></figcaption>"),
            std::string::npos);
  EXPECT_NE(html.find("id=\"error-check\" data-errors=\"0\""), std::string::npos);
  // No 3-D view: no viewer script.
  EXPECT_EQ(html.find(kModelViewerScript), std::string::npos);
}

// A 3-D view: the model embedded, the viewer's script loaded, the note for a missing viewer and the
// download link; the model check after the body's content.
TEST(RenderReportHtml, ModelViewWithItsNoteAndCheck) {
  ReportSection s;
  s.id = "e2e_tracking";
  s.title = "Tracking";
  s.models.push_back({"models/worst.glb", "data:model/gltf-binary;base64,Z2xURg==", "The worst frame."});
  const std::string html = RenderReportHtml(ReportMeta{}, {s});
  const size_t script = html.find("<script src=\"model-viewer-umd.min.js\"></script>");
  const size_t viewer = html.find(
      "<model-viewer id=\"model-worst\" src=\"data:model/gltf-binary;base64,Z2xURg==\" alt=\"The worst frame.\"");
  const size_t note = html.find("<p class=\"viewer-missing\">3-D view not shown");
  ASSERT_NE(script, std::string::npos);
  ASSERT_NE(viewer, std::string::npos);
  ASSERT_NE(note, std::string::npos);
  EXPECT_LT(script, html.find("<body>"));
  EXPECT_LT(viewer, note);
  EXPECT_NE(html.find("<a href=\"models/worst.glb\">models/worst.glb</a>", note), std::string::npos);
  EXPECT_NE(html.find("id=\"model-check\""), std::string::npos);
  EXPECT_GT(html.rfind("getElementsByTagName('model-viewer')"), viewer);
}

TEST(TargetMet, KindsAndMissing) {
  Target at_most{"a", "a", "deg", TargetKind::kAtMost, 2.0, 0.0, 1.5, "", "", ""};
  EXPECT_TRUE(*TargetMet(at_most));
  at_most.measured = 2.5;
  EXPECT_FALSE(*TargetMet(at_most));
  EXPECT_NE(TargetHowFar(at_most).find("0.500 deg over"), std::string::npos) << TargetHowFar(at_most);
  Target near{"b", "b", "deg", TargetKind::kNear, 1.5, 0.5, 1.9, "", "", ""};
  EXPECT_TRUE(*TargetMet(near));
  Target at_least{"c", "c", "%", TargetKind::kAtLeast, 99.0, 0.0, std::nullopt, "", "renderer not built", ""};
  EXPECT_FALSE(TargetMet(at_least).has_value());
  EXPECT_NE(TargetHowFar(at_least).find("renderer not built"), std::string::npos);
  const Json j = TargetsToJson({at_most, near, at_least});
  EXPECT_EQ(j["a"]["met"], false);
  EXPECT_EQ(j["a"]["status"], "missed");
  EXPECT_TRUE(j["c"]["measured"].is_null());
  EXPECT_EQ(j["c"]["status"], "not_measured");
}

// A measurement below 0.01 keeps 3 significant digits: an E of 6.09e-6 is not shown as 0.0000.
TEST(TargetsTable, SmallMeasurementsKeepTheirDigits) {
  Target e{"e", "E", "", TargetKind::kAtMost, 0.002, 0.0, 6.09e-6, "", "", ""};
  Target zero{"z", "zero", "", TargetKind::kAtMost, 0.002, 0.0, 0.0, "", "", ""};
  Target deg{"d", "deg", "deg", TargetKind::kAtMost, 0.5, 0.0, 1.51063, "", "", ""};
  const HtmlTable table = TargetsTable({e, zero, deg});
  ASSERT_EQ(table.rows.size(), 3u);
  EXPECT_EQ(table.rows[0][3], "6.09e-06");
  EXPECT_EQ(table.rows[1][3], "0.0000");
  EXPECT_EQ(table.rows[2][3], "1.5106 deg");
}

// The 5 mm hands target carries the true shape's ratio: the best any calibration can reach.
TEST(CollectTargets, HandsRatioNamesTheTrueShapesBound) {
  Json m;
  m["hands"]["markers"]["L5.0mm"]["calibrated_over_default_unmarked"] = 0.77;
  m["hands"]["markers"]["L5.0mm"]["oracle_over_default_unmarked"] = 0.62;
  const auto find = [](const std::vector<Target>& targets) {
    for (const Target& t : targets) {
      if (t.id == "hands_5mm_unmarked_ratio") return t;
    }
    return Target{};
  };
  const Target unreachable = find(CollectTargets(m));
  EXPECT_EQ(StatusOf(unreachable), TargetStatus::kMissed);
  EXPECT_EQ(TargetHowFar(unreachable),
            "0.270 over the bound; the true shape gives 0.62, also over the bound: no calibration reaches it with "
            "per-frame fits");
  m["hands"]["markers"]["L5.0mm"]["oracle_over_default_unmarked"] = 0.4;
  EXPECT_EQ(find(CollectTargets(m)).note, "the true shape gives 0.40");
}

// A quick run's smaller sample is neither met nor missed: the measurement stays, the status says why.
TEST(TargetMet, NotMeasuredInThisModeKeepsTheMeasurement) {
  Target trials{"t", "trials", "", TargetKind::kAtLeast, 1000, 0.0, 100, "", "", "100 trials where 1000 are required"};
  EXPECT_FALSE(TargetMet(trials).has_value());
  EXPECT_EQ(StatusOf(trials), TargetStatus::kNotMeasuredInThisMode);
  EXPECT_EQ(TargetHowFar(trials), "not measured in this mode: 100 trials where 1000 are required");
  const Json j = TargetsToJson({trials});
  EXPECT_EQ(j["t"]["status"], "not_measured_in_this_mode");
  EXPECT_EQ(j["t"]["measured"], 100.0);
  const HtmlTable table = TargetsTable({trials});
  EXPECT_EQ(table.rows[0][5], "not measured in this mode");
  EXPECT_EQ(table.row_classes[0], "note");
  Target met{"m", "m", "deg", TargetKind::kAtMost, 2.0, 0.0, 1.0, "", "", ""};
  Target missed{"x", "x", "deg", TargetKind::kAtMost, 2.0, 0.0, 3.0, "", "", ""};
  EXPECT_EQ(TargetCounts({trials, met, missed, missed}), "1 met, 2 missed, 1 not measured in this mode");
}

// The page reads top-down: the run, the count, the front sections and the headline figures before the
// contents; a section's lead before its figures; a long table folded, a short one not.
TEST(RenderReportHtml, FrontSectionsHeadlineLeadAndFoldedTables) {
  ReportMeta meta;
  meta.targets_counts = "3 met, 1 missed";
  ReportSection targets;
  targets.id = "targets";
  targets.title = "Targets";
  targets.front = true;
  HtmlTable long_table{"long", {"k", "v"}, {}, {}};
  for (size_t i = 0; i <= kFoldRows; ++i) long_table.rows.push_back({std::to_string(i), "x"});
  targets.tables.push_back(long_table);
  ReportSection s;
  s.id = "noise";
  s.title = "Noise";
  s.lead = "What it is; what the paper found; what we find.";
  s.figures.push_back({"plots/fig10.png", "Fig. 10", kNothingClipped});
  s.tables = {long_table, {"short", {"k"}, {{"1"}}, {}}};
  meta.headline.push_back({"noise", s.figures[0]});
  const std::string html = RenderReportHtml(meta, {targets, s});
  const size_t counts = html.find("3 met, 1 missed"), front = html.find("<section id=\"targets\">");
  const size_t headline = html.find("<a href=\"#noise\"><img src=\"plots/fig10.png\""), nav = html.find("<nav>");
  const size_t lead = html.find("<p class=\"lead\">What it is"), section = html.find("<section id=\"noise\">");
  ASSERT_NE(counts, std::string::npos);
  ASSERT_NE(front, std::string::npos);
  ASSERT_NE(headline, std::string::npos);
  ASSERT_NE(lead, std::string::npos);
  EXPECT_LT(counts, front);
  EXPECT_LT(front, headline);
  EXPECT_LT(headline, nav);
  EXPECT_LT(nav, section);
  EXPECT_LT(section, lead);
  EXPECT_LT(lead, html.find("<img src=\"plots/fig10.png\"", section));
  // The front section's long table is shown, the section's folds; the short one does not.
  EXPECT_EQ(html.find("<details>"), html.find("<details>", section));
  EXPECT_NE(html.find("<details><summary>long (13 rows)</summary>", section), std::string::npos);
  EXPECT_EQ(html.find("<details><summary>short"), std::string::npos);
  EXPECT_EQ(html.find("<li><a href=\"#targets\">"), std::string::npos);  // front sections are not in the contents
}

// Per-gesture 7.5 mm targets: a gesture is "met" only when its max is strictly below the bound.
TEST(NoiseGestureTargets, SplitsGesturesByTheirMaxima) {
  Json m = Json::object();
  auto stats = [](double wrist_max, double little_max) {
    return Json{{"wrist_max_deg", {{"max", wrist_max}}}, {"little_max_deg", {{"max", little_max}}}};
  };
  m["noise"]["fixed_gesture"]["trials_per_gesture"] = 30;
  m["noise"]["fixed_gesture"]["refined"]["L7.5mm"]["ok"] = stats(11.9, 18.0);
  m["noise"]["fixed_gesture"]["refined"]["L7.5mm"]["open"] = stats(12.0, 17.0);
  m["noise"]["fixed_gesture"]["refined"]["L7.5mm"]["all"] = stats(12.0, 18.0);
  m["noise"]["refined"]["L7.5mm"]["per_gesture"]["ok"] = stats(5.0, 5.0);
  const Json t = NoiseGestureTargets(m);
  ASSERT_TRUE(t.contains("refined"));
  const Json& fixed = t["refined"]["fixed_gesture"];
  EXPECT_EQ(fixed["wrist_max_deg"]["met_for"], Json::array({"ok"}));
  EXPECT_EQ(fixed["wrist_max_deg"]["missed_for"], Json({{"open", 12.0}}));  // "all" is not a gesture
  EXPECT_EQ(fixed["little_max_deg"]["met_for"], Json::array({"open"}));
  EXPECT_EQ(fixed["little_max_deg"]["missed_for"], Json({{"ok", 18.0}}));
  EXPECT_EQ(t["refined"]["mixed"]["wrist_max_deg"]["met_for"], Json::array({"ok"}));
  const HtmlTable table = NoiseGestureTargetsTable(t);
  ASSERT_EQ(table.rows.size(), 2u);
  EXPECT_EQ(table.rows[0][3], "open (12.0)");
  EXPECT_EQ(table.row_classes[0], "missed");
  EXPECT_EQ(table.row_classes[1], "met");
  EXPECT_TRUE(NoiseGestureTargets(Json::object()).empty());
}

}  // namespace
}  // namespace handfit
