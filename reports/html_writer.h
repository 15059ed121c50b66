#pragma once
// The report page: DIR/index.html, read top-down. First what was run (mode, seed, version, machine,
// date, run time), the count of targets met and missed, the front sections (changes since a
// baseline, the targets table) and the headline figures; then the contents and one section per
// experiment: its lead (what it is, what the paper found, what we find), its figures, its notes and
// its tables (a table of more than kFoldRows rows folds into <details>). The page is self-contained (inline CSS, no
// network) and carries a small inline script that, on window load, marks every <img> data-load="ok"/"failed" and fills
// <div id="image-check" data-total data-loaded data-failed>; with 3-D views, as each
// <model-viewer> loads its model (or fails), it fills <div id="model-check" data-viewer
// data-total data-loaded data-failed>; and every uncaught error or console.error call counts in
// <div id="error-check" data-errors>. So a headless browser's dumped DOM shows whether every
// figure and model loaded and whether the page logged an error (tests/reports/report_quick_test.cc).

#include <cstdint>
#include <string>
#include <vector>

#include "core/json_io.h"

namespace handfit {

struct HtmlTable {
  std::string caption;
  std::vector<std::string> header;
  std::vector<std::vector<std::string>> rows;  // plain text cells (escaped on output)
  // Optional CSS class per row ("met", "missed", "note"); empty or shorter: no class.
  std::vector<std::string> row_classes;
};

struct HtmlFigure {
  std::string src;      // path relative to index.html
  std::string caption;  // plain text
  // What the figure leaves out: the axis ranges that clip data (and how many points lie beyond
  // them), or kNothingClipped. Shown after the caption; every figure of the page states one.
  std::string clipping;
};

// The clipping of a figure whose axes are autoscaled to its data (or fixed to cover all of it).
inline constexpr const char* kNothingClipped = "Nothing clipped: the axes cover every point.";
// The clipping of an image drawn over a rendered view.
inline constexpr const char* kWholeView =
    "Nothing clipped: the whole rendered view; a point projected outside it is not drawn.";

// A model of the page's 3-D view (reports/skeleton_model.h), shown by <model-viewer>.
struct HtmlModel {
  std::string src;       // the .glb, relative to index.html (a download link)
  std::string data_uri;  // the same bytes, embedded: what the viewer loads (file:// blocks fetch)
  std::string caption;   // plain text
};

// The viewer's script, copied next to the page by the report when assets/fetch-model-viewer.sh
// has fetched it; without it each 3-D view says so and how to get it.
inline constexpr const char* kModelViewerScript = "model-viewer-umd.min.js";

// Tables with more rows than this fold into <details> (not in front sections).
inline constexpr size_t kFoldRows = 12;

struct ReportSection {
  std::string id;     // HTML anchor and metrics.json key
  std::string title;  // "Fig. 13 - closed-form IK error"
  // Two or three plain sentences opening the section: what the experiment is, what the paper found,
  // what this run finds.
  std::string lead;
  std::vector<std::string> paragraphs;  // plain text, escaped on output
  std::vector<HtmlFigure> figures;
  std::vector<HtmlFigure> views;  // pictures of fits (overlays, animations): a grid after the figures
  std::vector<HtmlModel> models;  // the 3-D views, after the pictures
  std::vector<HtmlTable> tables;
  // Non-empty: the section could not run (e.g. "renderer not built"); shown as a warning.
  std::string unavailable;
  Json metrics = Json::object();  // every number the section's tables show
  bool front = false;             // shown before the contents (changes since a baseline, the targets)
};

// A figure shown near the top of the page, linking to its section.
struct HeadlineFigure {
  std::string section_id;
  HtmlFigure figure;
};

struct ReportMeta {
  std::string title = "handfit: Lien & Huang (1998) reproduced";
  uint64_t seed = 0;
  bool quick = false;
  std::string version;   // git describe
  std::string cpu_model;
  int cores = 0;
  std::string date_utc;  // ISO 8601
  double run_time_s = 0.0;
  std::string command;
  std::string targets_counts;            // "14 met, 12 missed, ..." (reports/targets.h TargetCounts)
  std::vector<HeadlineFigure> headline;  // shown after the front sections
};

std::string HtmlEscape(const std::string& text);
// Fixed-point with `digits` decimals; "n/a" for a non-finite value.
std::string FormatNumber(double value, int digits);

std::string RenderReportHtml(const ReportMeta& meta, const std::vector<ReportSection>& sections);

}  // namespace handfit
