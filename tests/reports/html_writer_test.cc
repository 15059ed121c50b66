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
  s.figures.push_back({"fig13.png", "error per finger"});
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
}

TEST(TargetMet, KindsAndMissing) {
  Target at_most{"a", "a", "deg", TargetKind::kAtMost, 2.0, 0.0, 1.5, "", ""};
  EXPECT_TRUE(*TargetMet(at_most));
  at_most.measured = 2.5;
  EXPECT_FALSE(*TargetMet(at_most));
  EXPECT_NE(TargetHowFar(at_most).find("0.500 deg over"), std::string::npos) << TargetHowFar(at_most);
  Target near{"b", "b", "deg", TargetKind::kNear, 1.5, 0.5, 1.9, "", ""};
  EXPECT_TRUE(*TargetMet(near));
  Target at_least{"c", "c", "%", TargetKind::kAtLeast, 99.0, 0.0, std::nullopt, "", "renderer not built"};
  EXPECT_FALSE(TargetMet(at_least).has_value());
  EXPECT_NE(TargetHowFar(at_least).find("renderer not built"), std::string::npos);
  const Json j = TargetsToJson({at_most, near, at_least});
  EXPECT_EQ(j["a"]["met"], false);
  EXPECT_TRUE(j["c"]["measured"].is_null());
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
