#include "reports/html_writer.h"

#include <cmath>
#include <cstdio>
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
nav li { margin: 0.1em 0; } #image-check { color: #666; font-size: 0.85em; }
p.lead { font-size: 1.05em; background: #f6f8fa; border-left: 4px solid #4a7ab5; padding: 0.5em 0.8em; }
p.counts { font-size: 1.15em; } details { margin: 0.5em 0 1em 0; } summary { cursor: pointer; color: #335; }
figure.headline { width: 48%; margin: 0.5em 1% 0.5em 0; } figure.headline img { width: 100%; }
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
      << HtmlEscape(f.caption) << "</figcaption></figure>\n";
}

void WriteSection(std::ostringstream& out, const ReportSection& s) {
  out << "<section id=\"" << HtmlEscape(s.id) << "\">\n<h2>" << HtmlEscape(s.title) << "</h2>\n";
  if (!s.unavailable.empty()) {
    out << "<p class=\"unavailable\">Section unavailable: " << HtmlEscape(s.unavailable) << "</p>\n";
  }
  if (!s.lead.empty()) out << "<p class=\"lead\">" << HtmlEscape(s.lead) << "</p>\n";
  for (const HtmlFigure& f : s.figures) WriteFigure(out, f);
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
  out << "</div>\n<div id=\"image-check\">images: not checked (JavaScript off)</div>\n";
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
      << "<script>" << kImageCheckScript << "</script>\n</head>\n<body>\n"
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
         "figures' data and gnuplot scripts are under data/ and plots/.</p>\n</body>\n</html>\n";
  return out.str();
}

}  // namespace handfit
