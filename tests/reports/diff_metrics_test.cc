// scripts/diff-metrics.py: equal metrics (timings and provenance aside) pass, any other change fails.

#include <filesystem>
#include <string>

#include <gtest/gtest.h>

#include "core/json_io.h"
#include "tests/test_util.h"

namespace handfit {
namespace {

Json Metrics() {
  Json m = Json::object();
  m["format"] = "handfit.report_metrics/1";
  m["version"] = "v1";
  m["date_utc"] = "2026-01-01T00:00:00Z";
  m["run_time_s"] = 61.5;
  m["sections"]["noise"]["refined"]["L7.5mm"]["wrist_max_deg"] = {{"median", 4.25}, {"max", 31.5}};
  m["sections"]["noise"]["refined"]["L7.5mm"]["mean_fit_time_us"] = 120.0;
  m["sections"]["timing"]["exact"]["total_median_us"] = 14.0;
  m["sections"]["timing"]["exact"]["speedup_vs_paper"] = 63065.0;
  m["sections"]["e2e_accuracy"]["refined_silhouette"]["ms_per_frame"] = 1800.6;
  m["sections"]["e2e_speed"]["msaa4"]["two_workers"]["frames_per_s"] = 99.3;
  m["sections"]["e2e_speed"]["msaa4"]["two_workers"]["target_met"] = true;
  m["sections"]["gestures"]["target_met"] = true;
  m["sections"]["hands"]["speed"]["fit_time_ratio_calibrated_to_default"] = 1.24;
  m["sections"]["hands"]["markers"]["L0.0mm"]["calibrated_over_default_unmarked"] = 0.61;
  m["sections"]["gestures"]["labels"] = {"fist", "open"};
  m["targets"]["e2e_frames_per_s_msaa0"] = {{"unit", "frames/s"}, {"target", 60.0}, {"measured", 120.0}};
  m["targets"]["noise_7_5_wrist_max_refined"] = {{"unit", "deg"}, {"target", 12.0}, {"measured", 31.5}};
  return m;
}

class DiffMetrics : public ::testing::Test {
 protected:
  // The script's exit code and output for `before` against `after`.
  testing::CliResult Diff(const Json& before, const Json& after, const std::string& flags = "") {
    const std::filesystem::path dir = testing::CreateTestDir();
    WriteJsonFile((dir / "before.json").string(), before);
    WriteJsonFile((dir / "after.json").string(), after);
    return testing::RunCommand("python3 " HANDFIT_SOURCE_DIR "/scripts/diff-metrics.py " + flags + " " +
                               (dir / "before.json").string() + " " + (dir / "after.json").string());
  }
};

TEST_F(DiffMetrics, IdenticalFilesAreEqual) {
  const testing::CliResult r = Diff(Metrics(), Metrics());
  EXPECT_EQ(r.exit_code, 0) << r.output;
  EXPECT_NE(r.output.find("equal"), std::string::npos) << r.output;
}

TEST_F(DiffMetrics, TimingsAndProvenanceAreIgnored) {
  Json after = Metrics();
  after["version"] = "v2";
  after["date_utc"] = "2027-01-01T00:00:00Z";
  after["run_time_s"] = 70.0;
  after["sections"]["noise"]["refined"]["L7.5mm"]["mean_fit_time_us"] = 99.0;
  after["sections"]["timing"]["exact"]["total_median_us"] = 15.0;
  after["sections"]["timing"]["exact"]["speedup_vs_paper"] = 60000.0;
  after["sections"]["e2e_accuracy"]["refined_silhouette"]["ms_per_frame"] = 1237.0;
  after["sections"]["e2e_speed"]["msaa4"]["two_workers"]["frames_per_s"] = 50.0;
  after["sections"]["e2e_speed"]["msaa4"]["two_workers"]["target_met"] = false;
  after["targets"]["e2e_frames_per_s_msaa0"]["measured"] = 59.0;
  after["sections"]["hands"]["speed"]["fit_time_ratio_calibrated_to_default"] = 1.9;  // a ratio of two times
  const testing::CliResult r = Diff(Metrics(), after);
  EXPECT_EQ(r.exit_code, 0) << r.output;
}

TEST_F(DiffMetrics, ChangedNumberIsADifferenceNamedByItsPointer) {
  Json after = Metrics();
  after["sections"]["noise"]["refined"]["L7.5mm"]["wrist_max_deg"]["max"] = 31.500000000001;
  const testing::CliResult r = Diff(Metrics(), after);
  EXPECT_EQ(r.exit_code, 1) << r.output;
  EXPECT_NE(r.output.find("/sections/noise/refined/L7.5mm/wrist_max_deg/max"), std::string::npos) << r.output;
  // Within a stated relative tolerance it is equal.
  EXPECT_EQ(Diff(Metrics(), after, "--rel-tol 1e-9").exit_code, 0);
}

TEST_F(DiffMetrics, MissingKeyChangedStringAndAccuracyTargetAreDifferences) {
  Json missing = Metrics();
  missing["sections"]["noise"]["refined"]["L7.5mm"].erase("wrist_max_deg");
  EXPECT_EQ(Diff(Metrics(), missing).exit_code, 1);
  Json label = Metrics();
  label["sections"]["gestures"]["labels"][1] = "fist";
  EXPECT_EQ(Diff(Metrics(), label).exit_code, 1);
  Json target = Metrics();
  target["targets"]["noise_7_5_wrist_max_refined"]["measured"] = 31.4;
  EXPECT_EQ(Diff(Metrics(), target).exit_code, 1);
  Json ratio = Metrics();  // a ratio of two errors is a result
  ratio["sections"]["hands"]["markers"]["L0.0mm"]["calibrated_over_default_unmarked"] = 0.62;
  EXPECT_EQ(Diff(Metrics(), ratio).exit_code, 1);
  Json met = Metrics();  // not beside a timing: a result
  met["sections"]["gestures"]["target_met"] = false;
  EXPECT_EQ(Diff(Metrics(), met).exit_code, 1);
}

TEST_F(DiffMetrics, NotAMetricsFileIsAnError) {
  Json other = Metrics();
  other["format"] = "something/1";
  const testing::CliResult r = Diff(Metrics(), other);
  EXPECT_EQ(r.exit_code, 2) << r.output;
  EXPECT_NE(r.output.find("not a handfit.report_metrics/1 file"), std::string::npos) << r.output;
}

}  // namespace
}  // namespace handfit
