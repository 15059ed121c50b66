// reports/compare.h and `handfit compare` on a synthetic baseline / current pair with known changes:
// the marks, the margins, a crossed bound, a missing metric, malformed inputs named, the exit codes.

#include "reports/compare.h"

#include <filesystem>
#include <fstream>
#include <regex>
#include <sstream>
#include <string>

#include <gtest/gtest.h>

#include "core/json_io.h"
#include "tests/test_util.h"

namespace handfit {
namespace {

constexpr double kTolDeg = 1e-12;

Json Row(const std::string& pointer, const char* kind, double bound, double measured) {
  return Json{{"pointer", pointer}, {kind, bound}, {"measured", measured}};
}

// Five bounds, one for each outcome: unchanged, better, worse but within, crossed, missing.
Json SyntheticThresholds() {
  Json t = {{"format", "handfit.report_thresholds/1"}, {"version", 1}, {"seed", 1}, {"mode", "quick"}};
  t["thresholds"] = Json::array({Row("/sections/a/same_deg", "max", 2.0, 1.0),
                                 Row("/sections/a/better_deg", "max", 5.0, 4.0),
                                 Row("/sections/a/worse_deg", "max", 10.0, 8.0),
                                 Row("/sections/b/accuracy_percent", "min", 90.0, 95.0),
                                 Row("/sections/c/gone_mm", "max", 1.0, 0.5)});
  return t;
}

Json Metrics(double same, double better, double worse, double accuracy) {
  Json m = {{"format", "handfit.report_metrics/1"}, {"version", "v"}, {"quick", true}, {"seed", 1}};
  m["sections"]["a"] = {{"same_deg", same}, {"better_deg", better}, {"worse_deg", worse}};
  m["sections"]["b"]["accuracy_percent"] = accuracy;
  return m;
}

Json Baseline() {
  Json m = Metrics(1.0, 4.0, 8.0, 95.0);
  m["sections"]["c"]["gone_mm"] = 0.5;
  return m;
}
Json Current() { return Metrics(1.0, 3.0, 9.0, 85.0); }  // gone_mm is missing

TEST(CompareMetrics, EachKnownChangeGetsItsMarkAndMargin) {
  const Thresholds t = ParseThresholds(SyntheticThresholds(), "synthetic.json");
  const Json baseline = Baseline();
  const Comparison c = CompareMetrics(&baseline, Current(), t);
  ASSERT_EQ(c.rows.size(), 5u);
  EXPECT_EQ(ComparisonMark(c.rows[0]), "same");
  EXPECT_EQ(ComparisonMark(c.rows[1]), "better");
  EXPECT_EQ(ComparisonMark(c.rows[2]), "WORSE");
  EXPECT_EQ(ComparisonMark(c.rows[3]), "CROSSED");
  EXPECT_EQ(ComparisonMark(c.rows[4]), "MISSING");
  EXPECT_NEAR(*c.rows[0].check.margin, 1.0, kTolDeg);  // 2 - 1
  EXPECT_NEAR(*c.rows[2].check.margin, 1.0, kTolDeg);  // 10 - 9
  EXPECT_NEAR(*c.rows[3].check.margin, -5.0, kTolDeg);  // 85 - 90: crossed by 5 points
  EXPECT_FALSE(c.rows[4].check.margin.has_value());
  EXPECT_EQ(c.rows[3].change, Change::kWorse);  // a lower accuracy is worse
  EXPECT_EQ(c.within, 3);
  EXPECT_EQ(c.crossed, 1);
  EXPECT_EQ(c.missing, 1);
  EXPECT_EQ(c.worse, 2);
  EXPECT_EQ(c.better, 1);
  EXPECT_TRUE(c.Failed());
}

TEST(CompareMetrics, WithoutABaselineTheValuesTheBoundsWereSetFromAreTheBaseline) {
  const Thresholds t = ParseThresholds(SyntheticThresholds(), "synthetic.json");
  const Comparison c = CompareMetrics(nullptr, Current(), t);
  ASSERT_TRUE(c.rows[1].baseline.has_value());
  EXPECT_EQ(*c.rows[1].baseline, 4.0);
  EXPECT_EQ(c.rows[1].change, Change::kBetter);
}

TEST(CompareMetrics, ABoundIsHeldAtItsValueAndNullIsNotANumber) {
  const Thresholds t = ParseThresholds(SyntheticThresholds(), "synthetic.json");
  Json at_bounds = Metrics(2.0, 5.0, 10.0, 90.0);
  at_bounds["sections"]["c"]["gone_mm"] = nullptr;
  const std::vector<BoundCheck> checks = CheckThresholds(at_bounds, t);
  for (size_t i = 0; i < 4; ++i) EXPECT_EQ(checks[i].status, BoundStatus::kWithin) << checks[i].row.pointer;
  EXPECT_EQ(checks[4].status, BoundStatus::kNotANumber);
}

TEST(CompareMetrics, ARelativeToleranceMakesRoundingTheSame) {
  const Thresholds t = ParseThresholds(SyntheticThresholds(), "synthetic.json");
  const Json baseline = Baseline();
  Json current = Baseline();
  current["sections"]["a"]["worse_deg"] = 8.0 * (1.0 + 1e-12);
  EXPECT_EQ(CompareMetrics(&baseline, current, t).rows[2].change, Change::kSame);
  CompareOptions exact;
  exact.same_rel_tol = 0.0;
  EXPECT_EQ(CompareMetrics(&baseline, current, t, exact).rows[2].change, Change::kWorse);
  CompareOptions bad;
  bad.same_rel_tol = -1.0;
  EXPECT_THROW(CompareMetrics(&baseline, current, t, bad), std::invalid_argument);
}

// Every versioned bound holds for the value it was set from: a bound tighter than its own
// measurement would fail every run.
TEST(ReadThresholds, TheVersionedBoundsHoldTheirMeasuredValues) {
  const Thresholds t = ReadThresholds(HANDFIT_SOURCE_DIR "/tests/reports/report_thresholds.json");
  EXPECT_EQ(t.seed, 1);
  EXPECT_EQ(t.mode, "quick");
  EXPECT_GT(t.rows.size(), 10u);
  Json measured = {{"format", "handfit.report_metrics/1"}, {"quick", true}, {"seed", 1}};
  for (const ThresholdRow& row : t.rows) {
    ASSERT_TRUE(row.measured.has_value()) << row.pointer;
    measured[Json::json_pointer(row.pointer)] = *row.measured;
  }
  const Comparison c = CompareMetrics(nullptr, measured, t);
  EXPECT_EQ(c.within, static_cast<int>(t.rows.size()));
  EXPECT_EQ(c.worse + c.better, 0);
  EXPECT_FALSE(c.Failed());
}

TEST(ParseThresholds, MalformedRowsAreNamed) {
  const auto message = [](const Json& document) {
    try {
      ParseThresholds(document, "t.json");
    } catch (const std::invalid_argument& e) {
      return std::string(e.what());
    }
    return std::string("no error");
  };
  Json t = SyntheticThresholds();
  t["thresholds"][2].erase("max");
  EXPECT_NE(message(t).find("t.json: thresholds[2] (/sections/a/worse_deg): needs exactly one of 'max' and 'min'"),
            std::string::npos) << message(t);
  t = SyntheticThresholds();
  t["thresholds"][1]["max"] = "5";
  EXPECT_NE(message(t).find("thresholds[1]: 'max' must be a number, got \"5\""), std::string::npos) << message(t);
  t = SyntheticThresholds();
  t["thresholds"][0]["pointer"] = "sections/a";
  EXPECT_NE(message(t).find("is not a JSON pointer"), std::string::npos) << message(t);
  t = SyntheticThresholds();
  t["thresholds"][4]["pointer"] = "/sections/a/same_deg";
  EXPECT_NE(message(t).find("listed twice"), std::string::npos) << message(t);
  t = SyntheticThresholds();
  t["format"] = "handfit.report_metrics/1";
  EXPECT_NE(message(t).find("not a handfit.report_thresholds/1 file"), std::string::npos) << message(t);
  t = SyntheticThresholds();
  t["thresholds"][0]["maximum"] = 3;
  EXPECT_NE(message(t).find("unknown key 'maximum'"), std::string::npos) << message(t);
}

// The CLI on files: OLD and NEW as report folders or metrics.json files.
class CompareCli : public ::testing::Test {
 protected:
  void SetUp() override {
    dir_ = testing::CreateTestDir();
    std::filesystem::create_directories(dir_ / "old");
    WriteJsonFile((dir_ / "old" / "metrics.json").string(), Baseline());
    WriteJsonFile((dir_ / "new.json").string(), Current());
    WriteJsonFile((dir_ / "t.json").string(), SyntheticThresholds());
  }
  testing::CliResult Compare(const std::string& args) {
    return testing::RunCli("compare --thresholds " + (dir_ / "t.json").string() + " " + args);
  }
  std::string Path(const char* name) const { return (dir_ / name).string(); }
  std::filesystem::path dir_;
};

// The table row of `pointer` starts with `mark`.
bool Marked(const std::string& output, const std::string& mark, const std::string& pointer) {
  return std::regex_search(output, std::regex("(^|\n)" + mark + " +" + pointer + " "));
}

TEST_F(CompareCli, ACrossedBoundAndAMissingMetricExitOneAndAreMarked) {
  const testing::CliResult r = Compare(Path("old") + " " + Path("new.json"));
  EXPECT_EQ(r.exit_code, 1) << r.output;
  EXPECT_TRUE(Marked(r.output, "better", "/sections/a/better_deg")) << r.output;
  EXPECT_TRUE(Marked(r.output, "WORSE", "/sections/a/worse_deg")) << r.output;
  EXPECT_TRUE(Marked(r.output, "CROSSED", "/sections/b/accuracy_percent")) << r.output;
  EXPECT_TRUE(Marked(r.output, "MISSING", "/sections/c/gone_mm")) << r.output;
  EXPECT_FALSE(Marked(r.output, "same", "/sections/a/same_deg")) << "unchanged rows only with --all\n" << r.output;
  EXPECT_NE(r.output.find("5 bounds: 3 within, 1 crossed, 1 missing or not a number; against the baseline 2 worse, "
                          "1 better"),
            std::string::npos)
      << r.output;
  EXPECT_TRUE(Marked(Compare("--all " + Path("old") + " " + Path("new.json")).output, "same", "/sections/a/same_deg"));
}

TEST_F(CompareCli, WorseButWithinEveryBoundExitsZero) {
  Json current = Baseline();
  current["sections"]["a"]["worse_deg"] = 9.5;
  WriteJsonFile(Path("within.json"), current);
  const testing::CliResult r = Compare(Path("old/metrics.json") + " " + Path("within.json"));
  EXPECT_EQ(r.exit_code, 0) << r.output;
  EXPECT_TRUE(Marked(r.output, "WORSE", "/sections/a/worse_deg")) << r.output;
  // One argument: against the values the bounds were set from, which this run equals but for one.
  const testing::CliResult alone = Compare(Path("within.json"));
  EXPECT_EQ(alone.exit_code, 0) << alone.output;
  EXPECT_NE(alone.output.find("baseline: the values the bounds were set from"), std::string::npos) << alone.output;
}

TEST_F(CompareCli, ARunTheBoundsWereNotSetOnIsNoted) {
  Json full = Baseline();
  full["quick"] = false;
  full["seed"] = 7;
  WriteJsonFile(Path("full.json"), full);
  const testing::CliResult r = Compare(Path("full.json"));
  EXPECT_EQ(r.exit_code, 0) << r.output;
  EXPECT_NE(r.output.find("note: current: v, full, seed 7 run; the bounds were set on quick runs with seed 1"),
            std::string::npos)
      << r.output;
}

TEST_F(CompareCli, MalformedInputsAreNamedAndExitTwo) {
  WriteTextFile(Path("broken.json"), "{\"format\": \"handfit.report_metrics/1\", ");
  WriteJsonFile(Path("other.json"), Json{{"format", "handfit.scene/1"}});
  std::filesystem::create_directories(dir_ / "empty");
  const struct {
    std::string args, message;
  } cases[] = {
      {Path("old") + " " + Path("broken.json"), "malformed JSON in '" + Path("broken.json") + "'"},
      {Path("old") + " " + Path("other.json"), "'" + Path("other.json") + "' is not a handfit.report_metrics/1 file"},
      {Path("empty") + " " + Path("new.json"), "report folder '" + Path("empty") + "' has no metrics.json"},
      {Path("nothing.json"), Path("nothing.json")},
      {"--rel-tol -1 " + Path("new.json"), "relative tolerance -1 outside [0, 1)"},
  };
  for (const auto& c : cases) {
    const testing::CliResult r = Compare(c.args);
    EXPECT_EQ(r.exit_code, 2) << c.args << "\n" << r.output;
    EXPECT_NE(r.output.find("handfit: error: "), std::string::npos) << r.output;
    EXPECT_NE(r.output.find(c.message), std::string::npos) << c.message << "\n" << r.output;
  }
  const testing::CliResult bad_thresholds =
      testing::RunCli("compare --thresholds " + Path("new.json") + " " + Path("new.json"));
  EXPECT_EQ(bad_thresholds.exit_code, 2) << bad_thresholds.output;
  EXPECT_NE(bad_thresholds.output.find(Path("new.json") + ": not a handfit.report_thresholds/1 file"),
            std::string::npos)
      << bad_thresholds.output;
}

// `report --baseline`: the comparison printed and opening the page, a crossed bound exits non-zero,
// a bad baseline is refused before any experiment runs. On the fig3 section only (seconds).
TEST_F(CompareCli, ReportBaselineOpensThePageWithTheChangesAndFailsOnACrossedBound) {
  Json t = SyntheticThresholds();
  t["thresholds"] = Json::array({Row("/sections/fig3/index/r_max_residual_mm", "max", 0.01, 0.005),
                                 Row("/sections/fig3/little/r_max_residual_mm", "max", 100.0, 1.0)});
  WriteJsonFile(Path("fig3_bounds.json"), t);
  Json baseline = Baseline();
  baseline["sections"]["fig3"]["index"]["r_max_residual_mm"] = 0.005;
  baseline["sections"]["fig3"]["little"]["r_max_residual_mm"] = 1000.0;
  WriteJsonFile(Path("fig3_baseline.json"), baseline);
  const std::string run = "report --quick --seed 1 --only fig3 --out " + Path("rep") + " --thresholds " +
                          Path("fig3_bounds.json") + " --baseline ";
  const testing::CliResult r = testing::RunCli(run + Path("fig3_baseline.json"));
  EXPECT_EQ(r.exit_code, 1) << r.output;
  EXPECT_TRUE(Marked(r.output, "CROSSED", "/sections/fig3/index/r_max_residual_mm")) << r.output;
  EXPECT_TRUE(Marked(r.output, "better", "/sections/fig3/little/r_max_residual_mm")) << r.output;
  EXPECT_NE(r.output.find("report: 1 regression bound(s) crossed, 0 bounded metric(s) missing"), std::string::npos)
      << r.output;
  std::string html;
  {
    std::ifstream in(dir_ / "rep" / "index.html");
    std::stringstream buffer;
    buffer << in.rdbuf();
    html = buffer.str();
  }
  const size_t changes = html.find("<section id=\"changes\">");
  ASSERT_NE(changes, std::string::npos);
  EXPECT_LT(changes, html.find("<section id=\"targets\">"));
  EXPECT_NE(html.find("CROSSED", changes), std::string::npos);

  std::filesystem::remove_all(dir_ / "rep");
  const testing::CliResult bad = testing::RunCli(run + Path("absent.json"));
  EXPECT_EQ(bad.exit_code, 1) << bad.output;
  EXPECT_NE(bad.output.find("cannot open JSON file '" + Path("absent.json") + "'"), std::string::npos) << bad.output;
  EXPECT_FALSE(std::filesystem::exists(dir_ / "rep" / "metrics.json")) << "the run started despite the bad baseline";
}

}  // namespace
}  // namespace handfit
