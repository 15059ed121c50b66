// The quick report, run once for the whole suite: its headline numbers against the versioned
// thresholds (tests/reports/report_thresholds.json), its page in headless Chromium (every image
// must load), its structure (every section, every target, metrics behind the tables) and its
// words (no project history).

#include <array>
#include <cmath>
#include <cstdio>
#include <cstdlib>
#include <filesystem>
#include <fstream>
#include <iostream>
#include <regex>
#include <sstream>
#include <string>
#include <sys/wait.h>
#include <vector>

#include <gtest/gtest.h>

#include "core/json_io.h"
#include "reports/compare.h"
#include "reports/html_writer.h"
#include "reports/registry.h"
#include "reports/report.h"

#ifndef HANDFIT_THRESHOLDS_FILE
#error "HANDFIT_THRESHOLDS_FILE must name tests/reports/report_thresholds.json"
#endif

namespace handfit {
namespace {

std::filesystem::path ReportDir() {
  return std::filesystem::temp_directory_path() / "handfit_tests" / "report_quick";
}

// Runs the quick report once per process (the tests below share it).
const ReportSummary& QuickReport() {
  static const ReportSummary summary = [] {
    std::filesystem::remove_all(ReportDir());
    ReportOptions options;
    options.out_dir = ReportDir();
    options.quick = true;
    options.seed = 1;
    options.command = "report_quick_test";
    return RunReport(options);
  }();
  return summary;
}

std::string ReadText(const std::filesystem::path& path) {
  std::ifstream in(path);
  std::stringstream s;
  s << in.rdbuf();
  return s.str();
}

// gtest_discover_tests runs every TEST in its own process, so the quick report (the expensive
// part) is run by one TEST that makes all the checks below.
void CheckNoExperimentFails() {
  const ReportSummary& s = QuickReport();
  for (const std::string& f : s.failed_sections) ADD_FAILURE() << "failed section: " << f;
  EXPECT_TRUE(std::filesystem::exists(s.index_html));
  EXPECT_TRUE(std::filesystem::exists(s.metrics_json));
}

void CheckHeadlineNumbersWithinVersionedThresholds() {
  const ReportSummary& s = QuickReport();
  const Thresholds thresholds = ReadThresholds(HANDFIT_THRESHOLDS_FILE);
  ASSERT_EQ(thresholds.seed, 1) << "thresholds were measured with --seed 1";
  for (const BoundCheck& check : CheckThresholds(ReadReportMetrics(s.metrics_json), thresholds)) {
    const ThresholdRow& row = check.row;
    const std::string bound = row.max ? "<= " + std::to_string(*row.max) : ">= " + std::to_string(*row.min);
    EXPECT_EQ(check.status, BoundStatus::kWithin)
        << row.pointer << ": " << (check.value ? std::to_string(*check.value) : "missing or not a number")
        << ", bound " << bound << " (measured when set: " << row.measured.value_or(NAN) << ")";
  }
  EXPECT_GT(thresholds.rows.size(), 10u);
}

void CheckEveryTargetAndSectionPresent() {
  const ReportSummary& s = QuickReport();
  const Json metrics = ReadJsonFile(s.metrics_json);
  EXPECT_EQ(metrics.at("format"), "handfit.report_metrics/1");
  EXPECT_GE(metrics.at("targets").size(), 10u);
  const std::string html = ReadText(s.index_html);
  for (const char* id : {"targets", "fig3", "fig12", "fig13", "noise", "fig15", "timing", "gestures", "tracking"}) {
    EXPECT_NE(html.find(std::string("<section id=\"") + id + "\">"), std::string::npos) << id;
  }
  for (const char* id : {"fig14", "e2e_accuracy", "e2e_gestures", "e2e_tracking", "e2e_speed"}) {
    EXPECT_NE(html.find(std::string("<section id=\"") + id + "\">"), std::string::npos) << id;
  }
  // Every section opens with its lead, right under its heading.
  for (const std::string& id : ReportExperimentIds()) {
    const size_t at = html.find("<section id=\"" + id + "\">");
    ASSERT_NE(at, std::string::npos) << id;
    const size_t heading_end = html.find("</h2>\n", at);
    EXPECT_EQ(html.compare(heading_end + 6, 16, "<p class=\"lead\">"), 0) << id << " has no lead";
  }
  // The five headline figures: Figs. 10 and the noise sweep, a Fig. 14 overlay, tracking, hands.
  int headline = 0;
  for (size_t pos = html.find("<figure class=\"headline\">"); pos != std::string::npos;
       pos = html.find("<figure class=\"headline\">", pos + 1))
    ++headline;
  EXPECT_EQ(headline, 5);
}

// The oracle fits of the noise section (true fingers given / true wrist given) know more than any
// fitter: their median errors must be below refined's on the same trials, at every level and for
// every reading of the paper's noise, and above zero. A broken frozen-parameter solve, a swapped
// mask or a trial mismatch fails here.
void CheckOraclesBeatTheFitOnTheSameTrials() {
  const Json metrics = ReadJsonFile(QuickReport().metrics_json);
  EXPECT_EQ(metrics.at("marker_noise"), "cube");
  const Json& noise = metrics.at("sections").at("noise");
  std::vector<const Json*> runs;
  for (const char* level : {"L2.5mm", "L5.0mm", "L7.5mm"}) runs.push_back(&noise.at("given_half").at(level));
  for (const char* reading : {"cube", "half-cube", "ball", "gaussian"}) {
    runs.push_back(&noise.at("readings").at(reading).at("L7.5mm"));
  }
  for (const Json* run : runs) {
    const Json& wrist = run->at("wrist_max_deg");
    const Json& little = run->at("little_max_deg");
    EXPECT_LT(wrist.at("fingers_given").at("median").get<double>(), wrist.at("refined").at("median").get<double>())
        << run->dump().substr(0, 300);
    EXPECT_LT(little.at("wrist_given").at("median").get<double>(), little.at("refined").at("median").get<double>())
        << run->dump().substr(0, 300);
    // ... and they fit what they are not given: a swapped mask would give zero errors.
    EXPECT_GT(wrist.at("fingers_given").at("median").get<double>(), 0.1) << run->dump().substr(0, 300);
    EXPECT_GT(little.at("wrist_given").at("median").get<double>(), 0.1) << run->dump().substr(0, 300);
  }
}

// The tracking section fits the same frames per frame and with the tracker: at every level the
// tracker's medians must be below refined's, and its prior must hold on smooth motion (almost no
// rejections). A prior that is never applied, or one that drags the fit away, fails here; so does a
// smoother that does not use the later frames.
void CheckTheTrackerBeatsPerFrameFitsOnTheSameFrames() {
  const Json metrics = ReadJsonFile(QuickReport().metrics_json);
  const Json& tracking = metrics.at("sections").at("tracking");
  for (const char* level : {"L2.5mm", "L5.0mm", "L7.5mm"}) {
    const Json& refined = tracking.at("refined").at(level);
    const Json& tracked = tracking.at("tracked").at(level);
    EXPECT_EQ(refined.at("frames"), tracked.at("frames"));
    for (const char* error : {"wrist_max_deg", "little_max_deg", "finger_mean_deg"}) {
      EXPECT_LT(tracked.at(error).at("median").get<double>(), 0.8 * refined.at(error).at("median").get<double>())
          << level << " " << error;
    }
    EXPECT_LE(tracked.at("prior_rejected").get<double>(), 0.01 * tracked.at("frames").get<double>()) << level;
    // Smoothing adds the frames after each one: on the same frames its medians must be below the
    // filter's, for the random walk and both velocity models; the wrist's and the finger mean's by 10 %
    // (the little finger gains least, 0.84-0.89 of the filter's in the quick run: its abduction is
    // what the markers fix worst, before or after).
    for (const auto& [filter, smoothed] : {std::pair{"tracked", "tracked_smoothed"},
                                           {"tracked_constant_velocity", "tracked_constant_velocity_smoothed"},
                                           {"tracked_constant_velocity_wrist",
                                            "tracked_constant_velocity_wrist_smoothed"}}) {
      const Json& f = tracking.at(filter).at(level);
      const Json& sm = tracking.at(smoothed).at(level);
      EXPECT_EQ(f.at("frames"), sm.at("frames"));
      for (const auto& [error, factor] : {std::pair{"wrist_max_deg", 0.9}, {"finger_mean_deg", 0.9},
                                          {"little_max_deg", 1.0}}) {
        EXPECT_LT(sm.at(error).at("median").get<double>(), factor * f.at(error).at("median").get<double>())
            << level << " " << smoothed << " " << error;
      }
    }
  }
  // The other motion generators (7.5 mm): every tracker and smoother beats refined there too, so the
  // comparison of motion models is made between methods that work.
  for (const char* motion : {"spline_keys", "gesture_holds"}) {
    const Json& runs = tracking.at("motion").at(motion);
    const Json& refined = runs.at("refined").at("L7.5mm");
    for (const char* method : {"tracked", "tracked_constant_velocity", "tracked_constant_velocity_wrist",
                               "tracked_smoothed", "tracked_constant_velocity_smoothed"}) {
      const Json& m = runs.at(method).at("L7.5mm");
      EXPECT_EQ(m.at("frames"), refined.at("frames")) << motion << " " << method;
      for (const char* error : {"wrist_max_deg", "finger_mean_deg"}) {
        EXPECT_LT(m.at(error).at("median").get<double>(), 0.8 * refined.at(error).at("median").get<double>())
            << motion << " " << method << " " << error;
      }
    }
  }
}

// End to end, a fingertip seen in one view gives its camera ray: per frame it must take that finger's
// error far below the triangulated markers' fit (which leaves it at the initial pose), and over frames
// the ray tracker's finger mean must be below the points-only tracker's on the same frames.
void CheckRaysInformTheEndToEndTrack() {
  const Json metrics = ReadJsonFile(QuickReport().metrics_json);
  const Json& e2e = metrics.at("sections").at("e2e_tracking");
  ASSERT_GT(e2e.at("fingers_tip_one_view").get<int>(), 0);
  const auto mean = [&](const char* run, const char* what) { return e2e.at(run).at(what).at("mean").get<double>(); };
  EXPECT_LT(mean("refined_rays", "tip_one_view_finger_deg"), 0.5 * mean("refined", "tip_one_view_finger_deg"));
  EXPECT_LT(mean("tracked_rays", "finger_mean_deg"), mean("tracked", "finger_mean_deg"));
  EXPECT_EQ(e2e.at("tracked_rays").at("finger_mean_deg").at("count"),
            e2e.at("tracked").at("finger_mean_deg").at("count"));
}

// The page is a reference for the system as it is: no word of how its development was organised
// (issues, sessions, numbered rounds or stages, sprints), in any text of it.
void CheckNoProjectHistoryWords() {
  const std::string html = ReadText(QuickReport().index_html);
  const std::regex history(R"((\bissues?\b|\bsessions?\b|\b[Rr]ound [0-9]|\b[Ss]tage [0-9]|\bsprint\b|earlier work))",
                           std::regex::icase);
  for (std::sregex_iterator it(html.begin(), html.end(), history), end; it != end; ++it) {
    const size_t at = static_cast<size_t>(it->position());
    ADD_FAILURE() << "project-history word '" << it->str() << "' in the page: ..."
                  << html.substr(at > 60 ? at - 60 : 0, 120) << "...";
  }
}

// Every figure's caption says what its axes (or its crop) leave out, or that they leave out nothing.
void CheckEveryFigureStatesItsClipping() {
  const std::string html = ReadText(QuickReport().index_html);
  const std::regex figure(R"re(<figure( class="(headline|view)")?><(a|img)[\s\S]*?</figure>)re");
  int figures = 0;
  for (std::sregex_iterator it(html.begin(), html.end(), figure), end; it != end; ++it) {
    ++figures;
    const std::string f = it->str();
    const size_t clip = f.find("<span class=\"clip\">");
    EXPECT_TRUE(clip != std::string::npos && f.find("</span>", clip) > clip + 22)
        << "no clipping stated: " << f.substr(0, 300);
  }
  EXPECT_GT(figures, 20);
}

// The 3-D views: the worst case of every section that fits a hand to markers (timing and
// e2e_speed time the noise section's and the end-to-end sections' fits).
constexpr std::array<const char*, 10> kChosenModels = {
    "noise_worst", "fig15_worst",        "rotations_worst",    "gestures_worst",     "tracking_worst",
    "fig14_worst", "e2e_accuracy_worst", "e2e_gestures_worst", "e2e_tracking_worst", "hands_worst"};

// The chosen cases: overlays of the fit over the truth, the animated tracked sequence, and the
// 3-D views (a .glb per case, embedded in the page).
void CheckChosenCasesAreShown() {
  const ReportSummary& s = QuickReport();
  const std::string html = ReadText(s.index_html);
  for (const char* file : {"fig14/fist.png", "e2e_accuracy/first.png", "e2e_tracking/worst_filter.png",
                           "e2e_tracking/worst_smoother.png", "e2e_tracking/sequence.webp"}) {
    EXPECT_TRUE(std::filesystem::exists(ReportDir() / file)) << file;
    EXPECT_NE(html.find(file), std::string::npos) << file << " not in the page";
  }
  for (const char* name : kChosenModels) {
    const std::string glb = "models/" + std::string(name) + ".glb";
    EXPECT_TRUE(std::filesystem::exists(ReportDir() / glb)) << glb;
    EXPECT_NE(html.find(glb), std::string::npos) << glb << " not in the page";
    EXPECT_NE(html.find("<model-viewer id=\"model-" + std::string(name) + "\" src=\"data:model/gltf-binary;base64,"),
              std::string::npos)
        << name;
  }
}

// Runs `command`, returns its stdout and exit code.
int RunCapture(const std::string& command, std::string& output) {
  FILE* pipe = popen(command.c_str(), "r");
  if (pipe == nullptr) return -1;
  char buffer[4096];
  size_t n;
  while ((n = std::fread(buffer, 1, sizeof(buffer), pipe)) > 0) output.append(buffer, n);
  const int status = pclose(pipe);
  return WIFEXITED(status) ? WEXITSTATUS(status) : -1;
}

// The value of attribute `name` of the element with id `id` in a dumped DOM; "" when absent.
std::string AttributeText(const std::string& dom, const std::string& id, const std::string& name) {
  const std::regex element("<[a-z]+ id=\"" + id + "\"[^>]*>");
  std::smatch e;
  if (!std::regex_search(dom, e, element)) return "";
  const std::string tag = e.str();
  const std::regex re(" " + name + "=\"([^\"]*)\"");
  std::smatch m;
  return std::regex_search(tag, m, re) ? m[1].str() : "";
}

int Attribute(const std::string& dom, const std::string& name, const std::string& id = "image-check") {
  const std::string text = AttributeText(dom, id, name);
  return text.empty() ? -1 : std::stoi(text);
}

// The 3-D views: with the viewer fetched (assets/fetch-model-viewer.sh, as `make test` does)
// every model must load; without it each view must say how to get it.
void CheckModelsLoad(const std::string& dom, const std::string& html) {
  int models = 0;
  for (size_t pos = html.find("<model-viewer "); pos != std::string::npos; pos = html.find("<model-viewer ", pos + 1))
    ++models;
  EXPECT_EQ(models, static_cast<int>(kChosenModels.size()));
  if (!std::filesystem::exists(std::filesystem::path(HANDFIT_ASSETS_DIR) / "external/model-viewer" /
                               kModelViewerScript)) {
    std::cout << "SKIPPED the 3-D viewer check: run assets/fetch-model-viewer.sh (npm)\n";
    EXPECT_EQ(AttributeText(dom, "model-check", "data-viewer"), "absent");
    EXPECT_NE(html.find("Run assets/fetch-model-viewer.sh"), std::string::npos);
    return;
  }
  EXPECT_TRUE(std::filesystem::exists(ReportDir() / kModelViewerScript));
  EXPECT_EQ(AttributeText(dom, "model-check", "data-viewer"), "present");
  EXPECT_EQ(Attribute(dom, "data-total", "model-check"), models);
  EXPECT_EQ(Attribute(dom, "data-loaded", "model-check"), models) << "dumped: " << dom.substr(0, 300);
  EXPECT_EQ(Attribute(dom, "data-failed", "model-check"), 0);
}

void CheckEveryImageLoadsInHeadlessChromium() {
  const ReportSummary& s = QuickReport();
  if (std::system("command -v chromium > /dev/null 2>&1") != 0) {
    std::cout << "SKIPPED the browser check: chromium not installed (apt-get install chromium)\n";
    return;
  }
  const std::filesystem::path profile = ReportDir().parent_path() / "chromium_profile";
  std::filesystem::remove_all(profile);
  std::filesystem::create_directories(profile);
  // WebGL (the 3-D views) on SwiftShader, the CPU; the virtual time lets the models load before
  // the DOM is dumped.
  const std::string command =
      "timeout 180 chromium --headless --no-sandbox --disable-gpu --enable-unsafe-swiftshader "
      "--disable-quic --no-first-run --disable-background-networking "
      "--disable-component-update --disable-sync --virtual-time-budget=30000 "
      "--user-data-dir=" +
      profile.string() + " --dump-dom 'file://" + std::filesystem::absolute(s.index_html).string() + "' 2>/dev/null";
  std::string dom;
  const int code = RunCapture(command, dom);
  ASSERT_EQ(code, 0) << "chromium exited with " << code;
  const std::string html = ReadText(s.index_html);
  int images = 0;
  for (size_t pos = html.find("<img "); pos != std::string::npos; pos = html.find("<img ", pos + 1)) ++images;
  const int total = Attribute(dom, "data-total");
  const int loaded = Attribute(dom, "data-loaded");
  const int failed = Attribute(dom, "data-failed");
  ASSERT_GE(total, 0) << "the page's load script did not run; dumped DOM starts: " << dom.substr(0, 400);
  EXPECT_EQ(total, images);
  EXPECT_EQ(loaded, images);
  EXPECT_EQ(failed, 0);
  EXPECT_GT(images, 10);
  // Name the failed images, if any.
  const std::regex bad("<img src=\"([^\"]+)\"[^>]*data-load=\"failed\"");
  for (std::sregex_iterator it(dom.begin(), dom.end(), bad), end; it != end; ++it) ADD_FAILURE() << "not loaded: " << (*it)[1];
  CheckModelsLoad(dom, html);
  // No uncaught error, unhandled rejection or console.error on the page (its error check's count).
  const size_t errors = dom.find("id=\"error-check\"");
  EXPECT_EQ(Attribute(dom, "data-errors", "error-check"), 0)
      << "the page logged errors: " << (errors == std::string::npos ? "(no error check)" : dom.substr(errors, 600));
  std::filesystem::remove_all(profile);
}

TEST(QuickReport, MeetsThresholdsAndEveryImageLoadsInChromium) {
  {
    SCOPED_TRACE("no experiment fails");
    CheckNoExperimentFails();
  }
  {
    SCOPED_TRACE("headline numbers within tests/reports/report_thresholds.json");
    CheckHeadlineNumbersWithinVersionedThresholds();
  }
  {
    SCOPED_TRACE("every section and target present");
    CheckEveryTargetAndSectionPresent();
  }
  {
    SCOPED_TRACE("the noise section's oracles beat refined on the same trials");
    CheckOraclesBeatTheFitOnTheSameTrials();
  }
  {
    SCOPED_TRACE("the tracker beats per-frame fits on the same frames");
    CheckTheTrackerBeatsPerFrameFitsOnTheSameFrames();
  }
  {
    SCOPED_TRACE("end to end, one-view rays inform the fit and the track");
    CheckRaysInformTheEndToEndTrack();
  }
  {
    SCOPED_TRACE("no project-history words in the page");
    CheckNoProjectHistoryWords();
  }
  {
    SCOPED_TRACE("every figure states its clipping");
    CheckEveryFigureStatesItsClipping();
  }
  {
    SCOPED_TRACE("the chosen cases: overlays, animation, 3-D views");
    CheckChosenCasesAreShown();
  }
  {
    SCOPED_TRACE("headless Chromium: every image and model loads, no error logged");
    CheckEveryImageLoadsInHeadlessChromium();
  }
}

}  // namespace
}  // namespace handfit
