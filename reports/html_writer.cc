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
  HtmlTable info;
  info.caption = "Run";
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
  out << "<nav><h2>Contents</h2><ol>\n";
  for (const ReportSection& s : sections) {
    out << "<li><a href=\"#" << HtmlEscape(s.id) << "\">" << HtmlEscape(s.title) << "</a>"
        << (s.unavailable.empty() ? "" : " (unavailable)") << "</li>\n";
  }
  out << "</ol></nav>\n";
  for (const ReportSection& s : sections) {
    out << "<section id=\"" << HtmlEscape(s.id) << "\">\n<h2>" << HtmlEscape(s.title) << "</h2>\n";
    if (!s.unavailable.empty()) {
      out << "<p class=\"unavailable\">Section unavailable: " << HtmlEscape(s.unavailable) << "</p>\n";
    }
    for (const std::string& p : s.paragraphs) out << "<p>" << HtmlEscape(p) << "</p>\n";
    for (const HtmlFigure& f : s.figures) {
      out << "<figure><img src=\"" << HtmlEscape(f.src) << "\" alt=\"" << HtmlEscape(f.caption) << "\">"
          << "<figcaption>" << HtmlEscape(f.caption) << "</figcaption></figure>\n";
    }
    for (const HtmlTable& t : s.tables) WriteTable(out, t);
    out << "</section>\n";
  }
  out << "<p style=\"color:#888;font-size:0.8em\">Every number in these tables is also in metrics.json; the "
         "figures' data and gnuplot scripts are under data/ and plots/.</p>\n</body>\n</html>\n";
  return out.str();
}

}  // namespace handfit
