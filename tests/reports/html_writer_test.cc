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

}  // namespace
}  // namespace handfit
