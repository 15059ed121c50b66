#include "reports/html_writer.h"

#include <algorithm>
#include <cmath>
#include <cstdio>
#include <filesystem>
#include <sstream>

namespace handfit {
namespace {

constexpr const char* kStyle = R"(
body { font-family: "DejaVu Sans", Arial, sans-serif; margin: 2em auto; max-width: 1100px; color: #222; line-height: 1.45; }
h1 { font-size: 1.6em; } h2 { border-bottom: 1px solid #ccc; padding-bottom: 0.2em; margin-top: 2em; }
table { border-collapse: collapse; margin: 0.8em 0 1.2em 0; font-size: 0.92em; }
caption { text-align: left; font-weight: bold; padding-bottom: 0.3em; }
th, td { border: 1px solid #ccc; padding: 0.25em 0.6em; text-align: right; }
th { background: #f0f0f0; } td:first-child, th:first-child { text-align: left; }
tr.met td { background: #eef8ee; } tr.missed td { background: #fbeaea; } tr.note td { color: #666; }
figure { display: inline-block; margin: 0.5em 1em 0.5em 0; vertical-align: top; }
figure img { max-width: 100%; border: 1px solid #ddd; }
figcaption { font-size: 0.85em; color: #555; max-width: 900px; }
.meta td { text-align: left; } .unavailable { background: #fff4d6; border: 1px solid #e0b84a; padding: 0.6em; }
nav li { margin: 0.1em 0; }
p.lead { font-size: 1.05em; background: #f6f8fa; border-left: 4px solid #4a7ab5; padding: 0.5em 0.8em; }
p.counts { font-size: 1.15em; } details { margin: 0.5em 0 1em 0; } summary { cursor: pointer; color: #335; }
figure.headline { width: 48%; margin: 0.5em 1% 0.5em 0; } figure.headline img { width: 100%; }
div.views { display: flex; flex-wrap: wrap; gap: 0.6em; } figure.view { width: 32%; margin: 0; }
figure.view img { width: 100%; }
figure.model model-viewer { width: 540px; height: 420px; background: #f4f4f4; border: 1px solid #ddd; display: block; }
figure.model model-viewer:not(:defined) { display: none; }
p.viewer-missing { width: 520px; background: #fff4d6; border: 1px solid #e0b84a; padding: 0.5em; font-size: 0.9em; }
#image-check, #model-check, #error-check { color: #666; font-size: 0.85em; }
)";

// Installed first: counts every uncaught error, unhandled rejection and console.error call into
// <div id="error-check" data-errors>, so a headless browser's dumped DOM shows them.
constexpr const char* kErrorCheckScript = R"(
var handfitErrors = [];
(function () {
  function show() {
    var check = document.getElementById('error-check');
    if (!check) return;
    check.setAttribute('data-errors', handfitErrors.length);
    check.textContent = handfitErrors.length === 0 ? 'errors logged: none' : 'errors logged: ' + handfitErrors.join('; ');
  }
  function note(text) { handfitErrors.push(String(text)); show(); }
  window.addEventListener('error', function (e) { note(e.message || 'error'); });
  window.addEventListener('unhandledrejection', function (e) {
    note('unhandled rejection: ' + (e.reason && e.reason.message ? e.reason.message : e.reason));
  });
  var original = console.error;
  console.error = function () { note(Array.prototype.join.call(arguments, ' ')); return original.apply(console, arguments); };
  document.addEventListener('DOMContentLoaded', show);
})();
)";

// Run at the end of the body: counts the 3-D views' models as they load (or fail) into
// <div id="model-check">, and hides the "viewer missing" notes when the viewer is there.
constexpr const char* kModelCheckScript = R"(
(function () {
  var check = document.getElementById('model-check');
  var viewers = document.getElementsByTagName('model-viewer');
  var present = !!(window.customElements && window.customElements.get('model-viewer'));
  var loaded = 0, failed = 0;
  function show() {
    check.setAttribute('data-viewer', present ? 'present' : 'absent');
    check.setAttribute('data-total', viewers.length);
    check.setAttribute('data-loaded', loaded);
    check.setAttribute('data-failed', failed);
    check.textContent = !present ? '3-D views: the viewer is absent (see the notes in the sections)' :
        '3-D views: ' + loaded + ' of ' + viewers.length + ' models loaded, ' + failed + ' failed';
  }
  if (present) {
    var notes = document.querySelectorAll('p.viewer-missing');
    for (var i = 0; i < notes.length; ++i) notes[i].style.display = 'none';
    Array.prototype.forEach.call(viewers, function (v) {
      if (v.loaded) { ++loaded; v.setAttribute('data-load', 'ok'); return; }
      v.addEventListener('load', function () { ++loaded; v.setAttribute('data-load', 'ok'); show(); });
      v.addEventListener('error', function () {
        ++failed;
        v.setAttribute('data-load', 'failed');
        show();
        console.error('3-D view: ' + v.id + ' did not load its model');
      });
    });
  }
  show();
})();
)";

// Marks every image once the page (and so every image) has finished loading.
constexpr const char* kImageCheckScript = R"(
window.addEventListener('load', function () {
  var images = document.getElementsByTagName('img');
  var loaded = 0, failed = 0;
  for (var i = 0; i < images.length; ++i) {
    var ok = images[i].complete && images[i].naturalWidth > 0;
    images[i].setAttribute('data-load', ok ? 'ok' : 'failed');
    if (ok) { ++loaded; } else { ++failed; }
  }
  var check = document.getElementById('image-check');
  check.setAttribute('data-total', images.length);
  check.setAttribute('data-loaded', loaded);
  check.setAttribute('data-failed', failed);
  check.textContent = 'images: ' + loaded + ' of ' + images.length + ' loaded, ' + failed + ' failed';
});
)";

void WriteTable(std::ostringstream& out, const HtmlTable& table) {
  out << "<table>\n";
  if (!table.caption.empty()) out << "<caption>" << HtmlEscape(table.caption) << "</caption>\n";
  if (!table.header.empty()) {
    out << "<tr>";
    for (const std::string& h : table.header) out << "<th>" << HtmlEscape(h) << "</th>";
    out << "</tr>\n";
  }
  for (size_t r = 0; r < table.rows.size(); ++r) {
    const bool has_class = r < table.row_classes.size() && !table.row_classes[r].empty();
    out << (has_class ? "<tr class=\"" + HtmlEscape(table.row_classes[r]) + "\">" : std::string("<tr>"));
    for (const std::string& cell : table.rows[r]) out << "<td>" << HtmlEscape(cell) << "</td>";
    out << "</tr>\n";
  }
  out << "</table>\n";
}

// A long table folds away, its caption as the summary.
void WriteFoldedTable(std::ostringstream& out, const HtmlTable& table) {
  out << "<details><summary>" << HtmlEscape(table.caption.empty() ? "table" : table.caption) << " ("
      << table.rows.size() << " rows)</summary>\n";
  WriteTable(out, table);
  out << "</details>\n";
}

void WriteFigure(std::ostringstream& out, const HtmlFigure& f, const std::string& css_class = "",
                 const std::string& link = "") {
  out << "<figure" << (css_class.empty() ? "" : " class=\"" + css_class + "\"") << ">"
      << (link.empty() ? "" : "<a href=\"#" + HtmlEscape(link) + "\">") << "<img src=\"" << HtmlEscape(f.src)
      << "\" alt=\"" << HtmlEscape(f.caption) << "\">" << (link.empty() ? "" : "</a>") << "<figcaption>"
      << HtmlEscape(f.caption);
  if (!f.clipping.empty()) {
    const bool full_stop = !f.caption.empty() && f.caption.back() == '.';
    out << (full_stop ? " " : ". ") << "<span class=\"clip\">" << HtmlEscape(f.clipping) << "</span>";
  }
  out << "</figcaption></figure>\n";
}

// A 3-D view: the viewer with the model embedded, the note shown when the viewer is absent (or
// JavaScript off), and the caption with a link to the .glb.
void WriteModel(std::ostringstream& out, const HtmlModel& m) {
  const std::string id = "model-" + std::filesystem::path(m.src).stem().string();
  out << "<figure class=\"model\"><model-viewer id=\"" << HtmlEscape(id) << "\" src=\"" << HtmlEscape(m.data_uri)
      << "\" alt=\"" << HtmlEscape(m.caption)
      << "\" camera-controls loading=\"eager\" interaction-prompt=\"none\" shadow-intensity=\"0\"></model-viewer>\n"
      << "<p class=\"viewer-missing\">3-D view not shown: it needs JavaScript and the viewer component "
      << kModelViewerScript
      << " (npm package @google/model-viewer) next to this page. Run assets/fetch-model-viewer.sh in the source tree "
         "and write the report again, or open <a href=\""
      << HtmlEscape(m.src) << "\">" << HtmlEscape(m.src) << "</a> in any glTF viewer.</p>\n<figcaption>"
      << HtmlEscape(m.caption) << " Drag to turn, scroll to zoom. Model: <a href=\"" << HtmlEscape(m.src) << "\">"
      << HtmlEscape(m.src) << "</a>.</figcaption></figure>\n";
}

void WriteSection(std::ostringstream& out, const ReportSection& s) {
  out << "<section id=\"" << HtmlEscape(s.id) << "\">\n<h2>" << HtmlEscape(s.title) << "</h2>\n";
  if (!s.unavailable.empty()) {
    out << "<p class=\"unavailable\">Section unavailable: " << HtmlEscape(s.unavailable) << "</p>\n";
  }
  if (!s.lead.empty()) out << "<p class=\"lead\">" << HtmlEscape(s.lead) << "</p>\n";
  for (const HtmlFigure& f : s.figures) WriteFigure(out, f);
  if (!s.views.empty()) {
    out << "<div class=\"views\">\n";
    for (const HtmlFigure& f : s.views) WriteFigure(out, f, "view");
    out << "</div>\n";
  }
  for (const HtmlModel& m : s.models) WriteModel(out, m);
  for (const std::string& p : s.paragraphs) out << "<p>" << HtmlEscape(p) << "</p>\n";
  for (const HtmlTable& t : s.tables) {
    if (!s.front && t.rows.size() > kFoldRows) {
      WriteFoldedTable(out, t);
    } else {
      WriteTable(out, t);
    }
  }
  out << "</section>\n";
}

void WriteRunTable(std::ostringstream& out, const ReportMeta& meta) {
  HtmlTable info;
  info.caption = "What was run";
  info.rows = {{"mode", meta.quick ? "quick (--quick: fewer trials, same code)" : "full"},
               {"seed", std::to_string(meta.seed)},
               {"version (git describe)", meta.version},
               {"machine", meta.cpu_model + ", " + std::to_string(meta.cores) + " cores"},
               {"date (UTC)", meta.date_utc},
               {"run time", FormatNumber(meta.run_time_s, 1) + " s"},
               {"command", meta.command}};
  out << "<div class=\"meta\">";
  WriteTable(out, info);
  out << "</div>\n<div id=\"image-check\">images: not checked (JavaScript off)</div>\n"
      << "<div id=\"model-check\">3-D views: not checked (JavaScript off)</div>\n"
      << "<div id=\"error-check\" data-errors=\"0\">errors logged: not checked (JavaScript off)</div>\n";
}

}  // namespace

std::string HtmlEscape(const std::string& text) {
  std::string out;
  out.reserve(text.size());
  for (char c : text) {
    switch (c) {
      case '&': out += "&amp;"; break;
      case '<': out += "&lt;"; break;
      case '>': out += "&gt;"; break;
      case '"': out += "&quot;"; break;
      case '\'': out += "&#39;"; break;
      default: out += c;
    }
  }
  return out;
}

std::string FormatNumber(double value, int digits) {
  if (!std::isfinite(value)) return "n/a";
  char buffer[64];
  std::snprintf(buffer, sizeof(buffer), "%.*f", digits, value);
  std::string s = buffer;
  if (s == "-0" || s.rfind("-0.", 0) == 0) {
    // "-0.000" reads as a sign error in a table; print zero without sign.
    bool all_zero = true;
    for (char c : s.substr(1)) all_zero = all_zero && (c == '0' || c == '.');
    if (all_zero) s = s.substr(1);
  }
  return s;
}

std::string RenderReportHtml(const ReportMeta& meta, const std::vector<ReportSection>& sections) {
  std::ostringstream out;
  out << "<!DOCTYPE html>\n<html lang=\"en\">\n<head>\n<meta charset=\"utf-8\">\n"
      << "<title>" << HtmlEscape(meta.title) << "</title>\n<style>" << kStyle << "</style>\n"
      << "<script>" << kErrorCheckScript << "</script>\n<script>" << kImageCheckScript << "</script>\n";
  const bool has_models =
      std::any_of(sections.begin(), sections.end(), [](const ReportSection& s) { return !s.models.empty(); });
  // A missing viewer is a failed script load, not a script error: the notes say what to do.
  if (has_models) out << "<script src=\"" << kModelViewerScript << "\"></script>\n";
  out << "</head>\n<body>\n"
      << "<h1>" << HtmlEscape(meta.title) << "</h1>\n";
  WriteRunTable(out, meta);
  if (!meta.targets_counts.empty()) {
    out << "<p class=\"counts\"><b>Targets:</b> " << HtmlEscape(meta.targets_counts) << "</p>\n";
  }
  for (const ReportSection& s : sections) {
    if (s.front) WriteSection(out, s);
  }
  if (!meta.headline.empty()) {
    out << "<section id=\"headline\">\n<h2>Headline figures</h2>\n";
    for (const HeadlineFigure& h : meta.headline) WriteFigure(out, h.figure, "headline", h.section_id);
    out << "</section>\n";
  }
  out << "<nav><h2>Contents</h2><ol>\n";
  for (const ReportSection& s : sections) {
    if (s.front) continue;
    out << "<li><a href=\"#" << HtmlEscape(s.id) << "\">" << HtmlEscape(s.title) << "</a>"
        << (s.unavailable.empty() ? "" : " (unavailable)") << "</li>\n";
  }
  out << "</ol></nav>\n";
  for (const ReportSection& s : sections) {
    if (!s.front) WriteSection(out, s);
  }
  out << "<p style=\"color:#888;font-size:0.8em\">Every number in these tables is also in metrics.json; the "
         "figures' data and gnuplot scripts are under data/ and plots/.</p>\n"
      << "<script>" << kModelCheckScript << "</script>\n</body>\n</html>\n";
  return out.str();
}

}  // namespace handfit
