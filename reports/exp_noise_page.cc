// Figs. 9-11, present: the noise section's figures, tables and paragraphs, from the metrics and
// series of ComputeNoise (reports/exp_noise.cc) alone.

#include <algorithm>
#include <cmath>
#include <sstream>

#include "reports/experiments.h"
#include "reports/gnuplot.h"
#include "reports/noise_trials.h"

namespace handfit {
namespace {

std::vector<std::string> VariantNames(const ExperimentData& d) {
  std::vector<std::string> names;
  for (const Json& v : d.page.at("variants")) names.push_back(v.at("name").get<std::string>());
  return names;
}

// "p95 / max" of a summary (reports/stats.h SummaryToJson), "-" when it has no samples.
std::string P95Max(const Json& summary) {
  if (summary.at("count").get<int>() == 0) return "-";
  return FormatNumber(summary.at("p95").get<double>(), 2) + " / " + FormatNumber(summary.at("max").get<double>(), 2);
}

HtmlFigure NoiseCubeFigure(const ExperimentInputs& in, const ExperimentData& d) {
  const std::string reading = d.page.at("reading_7_5").get<std::string>();
  const double extent = d.page.at("fig9_extent_mm").get<double>();
  const std::string half = FormatNumber(std::ceil(extent + 0.5), 0);
  const std::string range = "[-" + half + ":" + half + "]";
  const std::string script =
      "set title " + GnuplotQuote("Fig. 9: noise distribution of the index tip marker (" + reading + ")") +
      "\nset xlabel 'dx (mm)'\nset ylabel 'dy (mm)'\nset zlabel 'dz (mm)'\nset xrange " + range + "\nset yrange " +
      range + "\nset zrange " + range +
      "\nset view 60, 30\nset ticslevel 0\n"
      "splot 'data/fig9_cube.dat' using 1:2:3 with points pt 7 ps 0.4 lc rgb '#1f77b4' title '500 draws'\n";
  return {RenderGnuplotFigure(in.ctx.Dir(), {"fig9_noise_cube", script, 700, 600}),
          "Fig. 9: 500 draws of the 7.5 mm marker noise around the index tip (" + reading + ")",
          "Nothing clipped: each axis spans +-" + half + " mm, beyond the largest draw."};
}

// Figs. 10 (wrist) and 11 (little finger): the paper method's signed errors per trial at each level.
std::string SignedErrorsScript(bool wrist) {
  std::ostringstream f;
  f << "set multiplot layout 1,3 title "
    << (wrist ? "'Fig. 10: wrist angle errors (paper method), signed, per trial'\n"
              : "'Fig. 11: little-finger joint errors (paper method), signed, per trial'\n")
    << "set xlabel 'trial'\nset ylabel 'error (deg)'\nset key below horizontal font ',8'\nset yrange "
    << (wrist ? "[-25:25]" : "[-40:40]") << "\n";
  const std::vector<std::string> names = wrist ? std::vector<std::string>{"phi_x", "phi_y", "phi_z"}
                                               : std::vector<std::string>{"abd", "mcp flex", "pip", "dip"};
  const int first_column = wrist ? 2 : 5;
  const std::string bound = wrist ? "12" : "18";
  for (int li = 0; li < 3; ++li) {
    f << "set title "
      << GnuplotQuote("(" + std::string(1, static_cast<char>('a' + li)) + ") " + FormatNumber(kPaperLevelsMm[li], 1) +
                      " mm")
      << "\nplot";
    for (size_t k = 0; k < names.size(); ++k) {
      f << (k == 0 ? " 'data/fig10_11_paper_signed.dat'" : ", ''") << " index " << li
        << " using 1:" << first_column + static_cast<int>(k) << " with points pt 7 ps 0.3 title '" << names[k] << "'";
    }
    f << ", " << bound << " with lines dt 2 lc rgb '#555555' title 'paper max " << bound << "', -" << bound
      << " with lines dt 2 lc rgb '#555555' notitle\n";
  }
  f << "unset multiplot\n";
  return f.str();
}

std::string SweepScript(const std::vector<std::string>& variants, int sweep_trials) {
  std::ostringstream sw;
  sw << "set multiplot layout 1,2 title 'Noise sweep 0-10 mm (" << sweep_trials
     << " trials per level): 95th percentile (solid) and max (dashed)'\n"
     << "set xlabel 'uniform noise half-width per axis (mm)'\nset ylabel 'error (deg)'\nset key below font ',8'\n";
  for (const bool wrist : {true, false}) {
    sw << (wrist ? "set title 'wrist (max of phi_x, phi_y, phi_z)'\nplot"
                 : "\nset title 'little finger (max of 4 joints)'\nplot");
    const int p95 = wrist ? 3 : 6;
    for (int m = 0; m < static_cast<int>(variants.size()); ++m) {
      const std::string& name = variants[static_cast<size_t>(m)];
      sw << (m ? "," : "") << " 'data/noise_sweep.dat' index " << m << " using 1:" << p95 << " with linespoints lc "
         << m + 1 << " title " << GnuplotQuote(name + " p95") << ", '' index " << m << " using 1:" << p95 + 1
         << " with lines dt 2 lc " << m + 1 << " title " << GnuplotQuote(name + " max");
    }
  }
  sw << "\nunset multiplot\n";
  return sw.str();
}

std::string MaximaScript() {
  std::ostringstream mx;
  mx << "set multiplot layout 1,2 title 'refined, 7.5 mm: wrist roll error (about the a-b line) per trial'\n"
     << "set ylabel 'roll error (deg)'\nset key below font ',8'\nset yrange [0:*]\n"
     << "set title 'against the middle tip marker''s distance from the a-b line'\n"
     << "set xlabel 'distance of the true middle tip from the a-b line (mm)'\nset xrange [0:*]\n"
     << "plot 'data/noise_maxima.dat' index 0 using 1:3 with points pt 7 ps 0.3 lc rgb '#1f77b4' title 'random poses', "
        "'' index 1 using 1:3 with points pt 7 ps 0.5 lc rgb '#ff7f0e' title 'the nine gestures', "
        "(x > 1 ? atan(7.5/x)*180/pi : 1/0) with lines lw 2 lc rgb '#d62728' title 'atan(7.5 mm / distance)', "
        "12 with lines dt 2 lc rgb '#555555' title 'paper max 12'\n"
     << "set title 'against the middle finger''s flexion (mcp + pip + dip)'\n"
     << "set xlabel 'middle finger flexion (deg)'\n"
     << "plot 'data/noise_maxima.dat' index 0 using 2:3 with points pt 7 ps 0.3 lc rgb '#1f77b4' title 'random poses', "
        "'' index 1 using 2:3 with points pt 7 ps 0.5 lc rgb '#ff7f0e' title 'the nine gestures', 12 with lines dt 2 "
        "lc rgb '#555555' title 'paper max 12'\nunset multiplot\n";
  return mx.str();
}

// What a y range of +-`bound` leaves out of columns [first, last] of every block of `series`.
std::string ClippingText(const DataSeries& series, size_t first, size_t last, double bound) {
  int beyond = 0, points = 0;
  double largest = 0.0;
  for (const DataBlock& block : series.blocks) {
    for (const std::vector<double>& row : block.rows) {
      for (size_t c = first; c <= last && c < row.size(); ++c) {
        ++points;
        largest = std::max(largest, std::abs(row[c]));
        if (std::abs(row[c]) > bound) ++beyond;
      }
    }
  }
  const std::string range = "The y axis is clipped at +-" + FormatNumber(bound, 0) + " deg: ";
  if (beyond == 0) return range + "no point lies beyond it.";
  return range + std::to_string(beyond) + " of " + std::to_string(points) +
         " points lie beyond it and are not drawn (largest |error| " + FormatNumber(largest, 1) + " deg).";
}

std::vector<HtmlFigure> NoiseFigures(const ExperimentInputs& in, const ExperimentData& d) {
  const Json& m = d.metrics;
  const std::filesystem::path dir = in.ctx.Dir();
  std::vector<HtmlFigure> figures = {NoiseCubeFigure(in, d)};
  const DataSeries& signed_errors = d.Series("fig10_11_paper_signed.dat");
  // The trials drawn per level: the first 300, fewer in a quick run.
  const std::string drawn =
      signed_errors.blocks.empty() ? std::string("no") : std::to_string(signed_errors.blocks.front().rows.size());
  figures.push_back({RenderGnuplotFigure(dir, {"fig10_wrist_errors", SignedErrorsScript(true), 1350, 450}),
                     "Fig. 10: signed wrist angle errors of the paper method at (a) 2.5, (b) 5.0, (c) 7.5 mm "
                     "(the first " +
                         drawn + " trials); dashed: the paper's 12 deg maximum.",
                     ClippingText(signed_errors, 1, 3, 25.0)});
  figures.push_back({RenderGnuplotFigure(dir, {"fig11_little_errors", SignedErrorsScript(false), 1350, 450}),
                     "Fig. 11: signed little-finger joint errors of the paper method at (a) 2.5, (b) 5.0, (c) 7.5 mm "
                     "(the first " +
                         drawn + " trials); dashed: the paper's 18 deg maximum.",
                     ClippingText(signed_errors, 4, 7, 40.0)});
  figures.push_back(
      {RenderGnuplotFigure(dir,
                           {"noise_sweep", SweepScript(VariantNames(d), m.at("sweep_trials").get<int>()), 1350, 520}),
       "Noise sweep from 0 to 10 mm, every method: 95th percentile and maximum of the wrist and "
       "little-finger errors",
       kNothingClipped});
  figures.push_back({RenderGnuplotFigure(dir, {"noise_maxima", MaximaScript(), 1350, 500}),
                     "What sets the maxima: refined at 7.5 mm, wrist roll error about the a-b line against the "
                     "middle tip's distance from that line (left, with atan(7.5 mm / distance) as a guide) and "
                     "against the middle finger's flexion (right)",
                     kNothingClipped});
  return figures;
}

HtmlTable HeadlineTable(const Json& m, const std::vector<std::string>& variants) {
  HtmlTable t;
  t.caption = "At 7.5 mm (" + std::to_string(m.at("trials").get<int>()) +
              " trials per method): median / 95th percentile / max absolute error, deg. Paper: max wrist error about "
              "12 deg (in phi_x), max little-finger joint error about 18 deg";
  t.header = {"method",
              "phi_x",
              "phi_y",
              "phi_z",
              "wrist (max of 3)",
              "little finger (max of 4 joints)",
              "all finger joints, mean",
              "failed fits"};
  for (const std::string& name : variants) {
    const std::string base = "/" + name + "/L7.5mm";
    t.rows.push_back({name, StatsCell(m, base + "/phi_x_deg"), StatsCell(m, base + "/phi_y_deg"),
                      StatsCell(m, base + "/phi_z_deg"), StatsCell(m, base + "/wrist_max_deg"),
                      StatsCell(m, base + "/little_max_deg"), StatsCell(m, base + "/finger_mean_deg"),
                      Cell(m, base + "/failed", 0)});
  }
  return t;
}

HtmlTable MethodTable(const Json& m, const std::string& name) {
  HtmlTable t;
  t.caption = name + ": median / p95 / max absolute error (deg) per noise level, " +
              std::to_string(m.at("trials").get<int>()) + " trials each";
  t.header = {"noise (mm)",      "phi_x",      "phi_y",      "phi_z",  "little abd",
              "little mcp flex", "little pip", "little dip", "failed", "mean fit time (us)"};
  for (const double level : kPaperLevelsMm) {
    const std::string base = "/" + name + "/" + LevelKey(level);
    std::vector<std::string> row = {FormatNumber(level, 1)};
    for (const char* a : kWristNames) row.push_back(StatsCell(m, base + "/" + a + "_deg"));
    for (const char* j : kLittleNames) row.push_back(StatsCell(m, base + "/" + j + "_deg"));
    row.push_back(Cell(m, base + "/failed", 0));
    row.push_back(Cell(m, base + "/mean_fit_time_us", 1));
    t.rows.push_back(row);
  }
  return t;
}

std::vector<std::string> CostSplitRow(const std::string& protocol, const std::string& method, const Json& c) {
  const bool basin = c.contains("truth_basin_lower");
  return {protocol,
          method,
          c.at("own_cost").get<std::string>() == "marker_residual" ? "marker residual" : "E (Eq. 20)",
          std::to_string(c.at("trials").get<int>()),
          std::to_string(c.at("optimiser_failures").get<int>()),
          std::to_string(c.at("residual_failures").get<int>()) + " / " + std::to_string(c.at("e_failures").get<int>()),
          P95Max(c.at("wrist_max_deg_all")),
          P95Max(c.at("wrist_max_deg_intrinsic")),
          P95Max(c.at("little_max_deg_all")),
          P95Max(c.at("little_max_deg_intrinsic")),
          P95Max(c.at("wrist_max_deg_failures")) + "; " + P95Max(c.at("little_max_deg_failures")),
          basin ? std::to_string(c.at("truth_basin_lower").get<int>()) : "-",
          basin ? P95Max(c.at("wrist_max_deg_lowest_cost")) + "; " + P95Max(c.at("little_max_deg_lowest_cost")) : "-"};
}

HtmlTable CostSplitTable(const Json& m, const ExperimentData& d) {
  HtmlTable t;
  t.caption =
      "Optimiser failures and intrinsic error at 7.5 mm. For every trial the method's own cost (refined, generic: "
      "the marker residual, 0.5 x sum of squared distances over the seven markers; paper, exact: E of Eq. 20 over "
      "the tips) is evaluated at the fitted pose and at the true pose against the same noisy markers. A fit that "
      "costs more than the truth is an optimiser failure (a better explanation of the data existed); the others "
      "are intrinsic: the truth is no better explanation, so no fitter of that cost can do better without a prior. "
      "For the marker-residual methods the least squares is also started at the true pose: when its local minimum "
      "costs less than the fit, a better minimum near the truth was missed (a weaker failure: the fit still costs "
      "less than the truth); the last column keeps, per trial, the lower-cost of the fit and that minimum - what "
      "an optimiser finding the lower of the two would give. p95 / max, deg";
  t.header = {"protocol",
              "method",
              "own cost",
              "trials",
              "optimiser failures (own cost)",
              "failures by residual / by E",
              "wrist, all trials",
              "wrist, intrinsic only",
              "little finger, all trials",
              "little finger, intrinsic only",
              "failures only: wrist; little",
              "minimum from the truth lower than the fit",
              "lower-cost of fit and truth's minimum: wrist; little"};
  for (const bool fixed : {false, true}) {
    for (const Json& v : d.page.at("variants")) {
      if (!v.at("diagnosed").get<bool>()) continue;
      const std::string name = v.at("name").get<std::string>();
      const std::string key =
          fixed ? "/fixed_gesture/" + name + "/L7.5mm/all/cost_split" : "/" + name + "/L7.5mm/cost_split";
      t.rows.push_back(CostSplitRow(fixed ? "one fixed pose per gesture" : "mixed", name, MetricAt(m, key)));
    }
  }
  return t;
}

}  // namespace

ReportSection PresentNoise(const ExperimentInputs& in, const ExperimentData& d) {
  ReportSection s;
  s.title = "Figs. 9-11 - wrist and little-finger errors under marker noise (paper's protocol, markers)";
  WriteSeries(in.ctx, d);
  s.figures = NoiseFigures(in, d);
  PresentViews(in.ctx, d, &s);
  const std::vector<std::string> variants = VariantNames(d);
  s.tables = {HeadlineTable(d.metrics, variants), NoiseGivenHalfTable(d.metrics), NoiseReadingsTable(in.ctx, d.metrics),
              CostSplitTable(d.metrics, d)};
  for (const std::string& name : variants) s.tables.push_back(MethodTable(d.metrics, name));
  for (HtmlTable& t : NoiseGestureTables(d)) s.tables.push_back(std::move(t));
  for (HtmlTable& t : NoiseMaximaTables(d)) s.tables.push_back(std::move(t));
  s.paragraphs = NoiseParagraphs(d);
  return s;
}

}  // namespace handfit
