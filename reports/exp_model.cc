// Figs. 3, 12 and 13: the solution functions, the reachable region and the closed-form IK
// accuracy, all on the hand model alone (no markers).

#include <algorithm>
#include <cmath>
#include <sstream>

#include "core/units.h"
#include "fitter/solution_functions.h"
#include "hand/kinematics.h"
#include "reports/experiments.h"
#include "reports/gnuplot.h"
#include "reports/registry.h"

namespace handfit {
namespace {

struct GridSample {
  double t2_deg, t3_deg, r_mm, eta_deg, x_mm, y_mm;
};


GridSample SampleAt(const HandModel& model, Finger f, double t2_rad, double t3_rad) {
  const std::array<double, 3> flex = f == Finger::kThumb
                                         ? std::array<double, 3>{t2_rad, t3_rad, 0.0}
                                         : std::array<double, 3>{t2_rad, t3_rad, model.constraints().dip_from_pip * t3_rad};
  // The tip marker site (c-g), which the solution functions and the IK model (hand/kinematics.h).
  const Eigen::Vector3d tip = TipMarkerInMpFrame(model, f, flex);
  const REta re = REtaFromTip(tip.x(), tip.y());
  return {RadToDeg(t2_rad), RadToDeg(t3_rad), re.r_mm, re.eta_deg, tip.x(), tip.y()};
}

// The §4.2 grid over the model's flexion limits (which are the paper's ranges), `step_deg` apart.
std::vector<GridSample> Grid(const HandModel& model, Finger f, double step_deg) {
  const JointLimit l2 = Theta2Limit(model, f), l3 = Theta3Limit(model, f);
  const int n2 = std::max(1, static_cast<int>(std::lround(RadToDeg(l2.upper - l2.lower) / step_deg)));
  const int n3 = std::max(1, static_cast<int>(std::lround(RadToDeg(l3.upper - l3.lower) / step_deg)));
  std::vector<GridSample> out;
  for (int i = 0; i <= n2; ++i) {
    for (int j = 0; j <= n3; ++j) {
      out.push_back(SampleAt(model, f, l2.lower + (l2.upper - l2.lower) * i / n2, l3.lower + (l3.upper - l3.lower) * j / n3));
    }
  }
  return out;
}

double GridStepDeg(const ExperimentContext& ctx) { return ctx.options.quick ? 2.0 : 1.0; }

double EvalEq8(const FingerSolutionFunction& s, double t3_deg) {
  return s.r_quadratic[0] * t3_deg * t3_deg + s.r_quadratic[1] * t3_deg + s.r_quadratic[2];
}
double EvalEq9(const FingerSolutionFunction& s, double t2_deg, double r_mm) {
  const auto& c = s.eta_coeffs;
  return c[0] * t2_deg * t2_deg + c[1] * t2_deg * r_mm + c[2] * r_mm * r_mm + c[3] * t2_deg + c[4] * r_mm + c[5];
}
double Poly2(const std::array<double, 3>& c, double r) { return c[0] + c[1] * r + c[2] * r * r; }

std::string Multiplot(const std::string& title) {
  return "set multiplot layout 2,3 title " + GnuplotQuote(title) + "\n";
}

// ---- Fig. 3 -----------------------------------------------------------------------------------

// Fig. 3(b)'s samples of one finger: eta against theta2 at four PIP angles, and Eq. 9 at each
// sample's r.
void AppendEtaBlocks(const HandModel& model, Finger f, const FingerSolutionFunction& fn,
                     std::vector<DataBlock>* eta_blocks) {
  const std::string name = FingerName(f);
  for (double t3 : {0.0, 30.0, 60.0, 90.0}) {
    DataBlock pts{name + " theta3=" + std::to_string(static_cast<int>(t3)), {"theta2_deg", "eta_deg", "eq9_deg"}, {}};
    const JointLimit l2 = Theta2Limit(model, f);
    for (int k = 0; k <= 18; ++k) {
      const double t2 = l2.lower + (l2.upper - l2.lower) * k / 18.0;
      const GridSample g = SampleAt(model, f, t2, std::min(DegToRad(t3), Theta3Limit(model, f).upper));
      pts.rows.push_back({g.t2_deg, g.eta_deg, EvalEq9(fn, g.t2_deg, g.r_mm)});
    }
    eta_blocks->push_back(pts);
  }
}

}  // namespace

ExperimentData ComputeSolutionFunctions(const ExperimentInputs& in) {
  const HandModel& model = in.ctx.model;
  const SolutionFunctions& sf = in.fitter.solution_functions();
  const double step = GridStepDeg(in.ctx);
  ExperimentData d;
  std::vector<DataBlock> r_blocks, eta_blocks;
  for (Finger f : kAllFingers) {
    const FingerSolutionFunction& fn = sf.finger(f);
    const std::string name = FingerName(f);
    const std::vector<GridSample> grid = Grid(model, f, step);
    DataBlock samples{name + " samples", {"theta3_deg", "r_mm"}, {}};
    DataBlock curve{name + " Eq. 8", {"theta3_deg", "r_mm"}, {}};
    double max_r = 0, sum_r = 0, max_eta = 0, sum_eta = 0;
    for (const GridSample& g : grid) {
      const double dr = g.r_mm - EvalEq8(fn, g.t3_deg);
      const double de = g.eta_deg - EvalEq9(fn, g.t2_deg, g.r_mm);
      max_r = std::max(max_r, std::abs(dr));
      max_eta = std::max(max_eta, std::abs(de));
      sum_r += dr * dr;
      sum_eta += de * de;
      if (std::abs(g.t2_deg - Theta2Limit(model, f).lower * 180 / kPi) < 1e-9) samples.rows.push_back({g.t3_deg, g.r_mm});
    }
    const double t3_max = RadToDeg(Theta3Limit(model, f).upper);
    for (int k = 0; k <= 100; ++k) {
      const double t3 = t3_max * k / 100.0;
      curve.rows.push_back({t3, EvalEq8(fn, t3)});
    }
    r_blocks.push_back(samples);
    r_blocks.push_back(curve);
    AppendEtaBlocks(model, f, fn, &eta_blocks);
    const double n = static_cast<double>(grid.size());
    Json& m = d.metrics[name];
    m["eq8_A"] = fn.r_quadratic[0];
    m["eq8_B"] = fn.r_quadratic[1];
    m["eq8_C"] = fn.r_quadratic[2];
    m["r_max_residual_mm"] = max_r;
    m["r_rms_residual_mm"] = std::sqrt(sum_r / n);
    m["eta_max_residual_deg"] = max_eta;
    m["eta_rms_residual_deg"] = std::sqrt(sum_eta / n);
  }
  d.series = {{"fig3a_r.dat", r_blocks}, {"fig3b_eta.dat", eta_blocks}};
  return d;
}

namespace {

// Fig. 3(a) and (b): one panel per finger, from the data files of ComputeSolutionFunctions.
std::array<std::string, 2> SolutionFunctionScripts() {
  std::ostringstream a, b;
  a << Multiplot("Fig. 3(a): r = f(theta3), Eq. (8), against forward-kinematics samples")
    << "set xlabel 'theta3 (deg)'\nset ylabel 'r (mm)'\nset key outside right top\n";
  b << Multiplot("Fig. 3(b): eta = g(r, theta2), Eq. (9), against samples at theta3 = 0, 30, 60, 90 deg")
    << "set xlabel 'theta2 (deg)'\nset ylabel 'eta (deg)'\nset key outside right top font ',8'\n";
  for (int fi = 0; fi < kNumFingers; ++fi) {
    const std::string name = FingerName(kAllFingers[fi]);
    a << "set title " << GnuplotQuote(name) << "\nplot 'data/fig3a_r.dat' index " << 2 * fi
      << " using 1:2 with points pt 7 ps 0.5 lc rgb '#1f77b4' title 'samples', '' index " << 2 * fi + 1
      << " using 1:2 with lines lw 2 lc rgb '#d62728' title 'Eq. (8)'\n";
    b << "set title " << GnuplotQuote(name) << "\nplot";
    for (int t = 0; t < 4; ++t) {
      const int block = 4 * fi + t;
      b << (t ? "," : "") << " 'data/fig3b_eta.dat' index " << block << " using 1:2 with points pt 7 ps 0.5 lc " << t + 1
        << " title 'theta3=" << 30 * t << "', '' index " << block << " using 1:3 with lines lc " << t + 1 << " notitle";
    }
    b << "\n";
  }
  a << "unset multiplot\n";
  b << "unset multiplot\n";
  return {a.str(), b.str()};
}

}  // namespace

ReportSection PresentSolutionFunctions(const ExperimentInputs& in, const ExperimentData& d) {
  ReportSection s;
  s.title = "Fig. 3 - solution functions against their samples";
  WriteSeries(in.ctx, d);
  const std::array<std::string, 2> scripts = SolutionFunctionScripts();
  s.figures.push_back(
      {RenderGnuplotFigure(in.ctx.Dir(), {"fig3a_solution_r", scripts[0], 1200, 720}),
       "Fig. 3(a): the first solution function r(theta3) (Eq. 8, red) and the forward-kinematics samples",
       kNothingClipped});
  s.figures.push_back({RenderGnuplotFigure(in.ctx.Dir(), {"fig3b_solution_eta", scripts[1], 1200, 720}),
                       "Fig. 3(b): the second solution function eta(r, theta2) (Eq. 9, lines) and samples (points)",
                       kNothingClipped});
  HtmlTable table;
  table.caption = "Regression fit of the solution functions on the §4.2 grid (paper: Appendix A, no residuals given)";
  table.header = {"finger", "Eq. (8) A", "B", "C", "max |r - Eq. 8| (mm)", "RMS r (mm)", "max |eta - Eq. 9| (deg)",
                  "RMS eta (deg)"};
  for (Finger f : kAllFingers) {
    const std::string k = "/" + FingerName(f);
    table.rows.push_back({FingerName(f), Cell(d.metrics, k + "/eq8_A", 6), Cell(d.metrics, k + "/eq8_B", 4),
                          Cell(d.metrics, k + "/eq8_C", 2), Cell(d.metrics, k + "/r_max_residual_mm", 3),
                          Cell(d.metrics, k + "/r_rms_residual_mm", 3), Cell(d.metrics, k + "/eta_max_residual_deg", 3),
                          Cell(d.metrics, k + "/eta_rms_residual_deg", 3)});
  }
  s.tables.push_back(table);
  s.paragraphs.push_back(
      "The coefficients are fitted by least squares on the project's own hand model (fitter/solution_functions.h); "
      "the paper's Appendix A table is for its own geometry and eta origin, so the coefficients are not expected "
      "to match it. This figure is model-only: no markers or images are involved, so there is no end-to-end variant.");
  return s;
}

// ---- Fig. 12 ----------------------------------------------------------------------------------

ExperimentData ComputeReachableRegion(const ExperimentInputs& in) {
  const SolutionFunctions& sf = in.fitter.solution_functions();
  ExperimentData d;
  std::vector<DataBlock> blocks;
  for (Finger f : kAllFingers) {
    const FingerSolutionFunction& fn = sf.finger(f);
    const std::string name = FingerName(f);
    const std::vector<GridSample> grid = Grid(in.ctx.model, f, GridStepDeg(in.ctx));
    DataBlock pts{name + " samples", {"r_mm", "eta_deg"}, {}};
    int outside = 0;
    double max_violation = 0;
    for (const GridSample& g : grid) {
      pts.rows.push_back({g.r_mm, g.eta_deg});
      const double lo = Poly2(fn.eta_lower, g.r_mm), hi = Poly2(fn.eta_upper, g.r_mm);
      const double v = std::max({0.0, lo - g.eta_deg, g.eta_deg - hi});
      if (v > 1e-9) ++outside;
      max_violation = std::max(max_violation, v);
    }
    DataBlock bounds{name + " bounds", {"r_mm", "lower_deg", "upper_deg"}, {}};
    for (int k = 0; k <= 100; ++k) {
      const double r = fn.r_min_mm + (fn.r_max_mm - fn.r_min_mm) * k / 100.0;
      bounds.rows.push_back({r, Poly2(fn.eta_lower, r), Poly2(fn.eta_upper, r)});
    }
    blocks.push_back(pts);
    blocks.push_back(bounds);
    Json& m = d.metrics[name];
    m["eta_lower"] = fn.eta_lower;
    m["eta_upper"] = fn.eta_upper;
    m["r_min_mm"] = fn.r_min_mm;
    m["r_max_mm"] = fn.r_max_mm;
    m["outside_percent"] = 100.0 * outside / grid.size();
    m["max_violation_deg"] = max_violation;
  }
  d.series = {{"fig12_region.dat", blocks}};
  return d;
}

ReportSection PresentReachableRegion(const ExperimentInputs& in, const ExperimentData& d) {
  ReportSection s;
  s.title = "Fig. 12 - reachable (r, eta) region and its polynomial bounds";
  WriteSeries(in.ctx, d);
  std::ostringstream p;
  p << Multiplot("Fig. 12: reachable (r, eta) per finger and its second-order bounds")
    << "set xlabel 'r (mm)'\nset ylabel 'eta (deg)'\nset key outside right top font ',8'\n";
  for (int fi = 0; fi < kNumFingers; ++fi) {
    p << "set title " << GnuplotQuote(FingerName(kAllFingers[fi])) << "\nplot 'data/fig12_region.dat' index " << 2 * fi
      << " using 1:2 with dots lc rgb '#7f7f7f' title 'samples', '' index " << 2 * fi + 1
      << " using 1:2 with lines lw 2 lc rgb '#1f77b4' title 'lower(r)', '' index " << 2 * fi + 1
      << " using 1:3 with lines lw 2 lc rgb '#d62728' title 'upper(r)'\n";
  }
  p << "unset multiplot\n";
  s.figures.push_back({RenderGnuplotFigure(in.ctx.Dir(), {"fig12_reachable_region", p.str(), 1200, 720}),
                       "Fig. 12: (a) the (r, eta) values of the grid (grey) and (b) their lower and upper second-order "
                       "bounds; targets outside are clamped by the fitter and reported",
                       kNothingClipped});
  HtmlTable table;
  table.caption = "Reachable region per finger: r range and how well the second-order bounds enclose the samples";
  table.header = {"finger", "r min (mm)", "r max (mm)", "samples outside bounds (%)", "max violation (deg)",
                  "lower(r) c0, c1, c2", "upper(r) c0, c1, c2"};
  auto coeffs = [&d](const std::string& k) {
    return Cell(d.metrics, k + "/0", 2) + ", " + Cell(d.metrics, k + "/1", 4) + ", " + Cell(d.metrics, k + "/2", 6);
  };
  for (Finger f : kAllFingers) {
    const std::string k = "/" + FingerName(f);
    table.rows.push_back({FingerName(f), Cell(d.metrics, k + "/r_min_mm", 2), Cell(d.metrics, k + "/r_max_mm", 2),
                          Cell(d.metrics, k + "/outside_percent", 2), Cell(d.metrics, k + "/max_violation_deg", 3),
                          coeffs(k + "/eta_lower"), coeffs(k + "/eta_upper")});
  }
  s.tables.push_back(table);
  s.paragraphs.push_back("Model-only figure (no end-to-end variant). Samples are the §4.2 grid at " +
                         FormatNumber(GridStepDeg(in.ctx), 0) + " deg spacing.");
  return s;
}

// ---- Fig. 13 ----------------------------------------------------------------------------------

namespace {

// The regression (paper) and exact IK errors over one finger's grid: sums and maxima of |error|
// over both angles (deg), and the map of the larger of the two per sample.
struct IkErrors {
  double sum = 0, max = 0, exact_sum = 0, exact_max = 0;
  int n = 0;
  DataBlock map;
};

IkErrors FingerIkErrors(const HandModel& model, const SolutionFunctions& sf, Finger f, double step) {
  IkErrors out;
  out.map = {FingerName(f) + " |error| map", {"theta2_deg", "theta3_deg", "max_abs_error_deg"}, {}};
  for (const GridSample& g : Grid(model, f, step)) {
    const PlanarIkResult p = sf.Solve(f, g.r_mm, g.eta_deg);
    const PlanarIkResult e = ExactPlanarIk(model, f, g.x_mm, g.y_mm);
    const double p2 = std::abs(RadToDeg(p.theta2_rad) - g.t2_deg), p3 = std::abs(RadToDeg(p.theta3_rad) - g.t3_deg);
    const double e2 = std::abs(RadToDeg(e.theta2_rad) - g.t2_deg), e3 = std::abs(RadToDeg(e.theta3_rad) - g.t3_deg);
    out.sum += p2 + p3;
    out.exact_sum += e2 + e3;
    out.max = std::max({out.max, p2, p3});
    out.exact_max = std::max({out.exact_max, e2, e3});
    out.n += 2;
    out.map.rows.push_back({g.t2_deg, g.t3_deg, std::max(p2, p3)});
  }
  return out;
}

}  // namespace

ExperimentData ComputeIkAccuracy(const ExperimentInputs& in) {
  const SolutionFunctions& sf = in.fitter.solution_functions();
  const double step = GridStepDeg(in.ctx);
  ExperimentData d;
  std::vector<DataBlock> maps;
  double all_sum = 0, all_max = 0, ex_sum = 0, ex_max = 0;
  int all_n = 0;
  const RegressionAccuracy own = EvaluateRegressionIk(in.ctx.model, sf, step);
  DataBlock bars{"per finger", {"finger", "paper_mean", "paper_max", "exact_mean", "exact_max"}, {}};
  for (Finger f : kAllFingers) {
    const std::string name = FingerName(f);
    IkErrors e = FingerIkErrors(in.ctx.model, sf, f, step);
    maps.push_back(std::move(e.map));
    all_sum += e.sum;
    ex_sum += e.exact_sum;
    all_n += e.n;
    all_max = std::max(all_max, e.max);
    ex_max = std::max(ex_max, e.exact_max);
    d.metrics[name] = {{"paper_mean_deg", e.sum / e.n}, {"paper_max_deg", e.max}, {"exact_mean_deg", e.exact_sum / e.n},
                       {"exact_max_deg", e.exact_max}};
    d.page["own"][name] = {own.finger_mean_deg[FingerIndex(f)], own.finger_max_deg[FingerIndex(f)]};
    bars.rows.push_back({static_cast<double>(FingerIndex(f)), e.sum / e.n, e.max, e.exact_sum / e.n, e.exact_max});
  }
  d.metrics["all"] = {{"paper_mean_deg", all_sum / all_n}, {"paper_max_deg", all_max},
                      {"exact_mean_deg", ex_sum / all_n}, {"exact_max_deg", ex_max}};
  d.page["own"]["all"] = {own.mean_abs_error_deg, own.max_abs_error_deg};
  d.metrics["grid_step_deg"] = step;
  d.series = {{"fig13_error_maps.dat", maps}, {"fig13_per_finger.dat", {bars}}};
  return d;
}

namespace {

// The error-map panels and the per-finger bar chart of Fig. 13.
std::array<std::string, 2> IkAccuracyScripts() {
  std::ostringstream m;
  m << Multiplot("Fig. 13: |error| of the regression IK (paper method) over the grid, max of theta2/theta3, deg")
    << "set xlabel 'theta2 (deg)'\nset ylabel 'theta3 (deg)'\nset palette rgbformulae 33,13,10\nset cbrange [0:*]\n"
    << "unset key\n";
  for (int fi = 0; fi < kNumFingers; ++fi) {
    m << "set title " << GnuplotQuote(FingerName(kAllFingers[fi])) << "\nplot 'data/fig13_error_maps.dat' index " << fi
      << " using 1:2:3 with image\n";
  }
  m << "unset multiplot\n";
  std::ostringstream b;
  b << "set title 'Fig. 13: mean and max |joint error| per finger (Eq. 19), regression (paper) vs exact IK'\n"
    << "set style data histograms\nset style histogram clustered gap 1\nset style fill solid 0.8 border -1\n"
    << "set ylabel 'deg'\nset xtics ('thumb' 0, 'index' 1, 'middle' 2, 'ring' 3, 'little' 4)\nset yrange [0:*]\n"
    << "set arrow from graph 0, first 1.5 to graph 1, first 1.5 nohead dt 2 lc rgb '#555555'\n"
    << "set arrow from graph 0, first 3 to graph 1, first 3 nohead dt 3 lc rgb '#555555'\n"
    << "plot 'data/fig13_per_finger.dat' using 2 title 'paper mean', '' using 3 title 'paper max', "
    << "'' using 4 title 'exact mean', '' using 5 title 'exact max'\n";
  return {m.str(), b.str()};
}

std::vector<std::string> IkAccuracyRow(const ExperimentData& d, const std::string& key, const std::string& label) {
  const Json& own = d.page.at("own").at(key);
  const std::string k = "/" + key;
  return {label,
          Cell(d.metrics, k + "/paper_mean_deg", 3),
          Cell(d.metrics, k + "/paper_max_deg", 3),
          Cell(d.metrics, k + "/exact_mean_deg", 6),
          Cell(d.metrics, k + "/exact_max_deg", 6),
          FormatNumber(own[0].get<double>(), 3) + " / " + FormatNumber(own[1].get<double>(), 3)};
}

}  // namespace

ReportSection PresentIkAccuracy(const ExperimentInputs& in, const ExperimentData& d) {
  ReportSection s;
  s.title = "Fig. 13 - closed-form IK error per finger (Eq. 19), regression against exact";
  WriteSeries(in.ctx, d);
  const std::array<std::string, 2> scripts = IkAccuracyScripts();
  s.figures.push_back({RenderGnuplotFigure(in.ctx.Dir(), {"fig13_error_maps", scripts[0], 1200, 760}),
                       "Fig. 13: error maps of the paper's closed-form (regression) IK per finger",
                       "Nothing clipped: the colour scale runs from 0 to the largest error."});
  s.figures.push_back(
      {RenderGnuplotFigure(in.ctx.Dir(), {"fig13_per_finger", scripts[1], 900, 500}),
       "Fig. 13: mean and max error per finger; dashed: the paper's 1.5 deg mean, dotted: its 3 deg max",
       kNothingClipped});
  HtmlTable table;
  table.caption = "Mean and max absolute joint error over the §4.2 grid (Eq. 19, both angles theta2, theta3); "
                  "paper: mean about 1.5 deg, max about 3 deg";
  table.header = {"finger", "paper mean (deg)", "paper max (deg)", "exact mean (deg)", "exact max (deg)",
                  "fitter's own evaluation: mean / max (deg)"};
  for (Finger f : kAllFingers) table.rows.push_back(IkAccuracyRow(d, FingerName(f), FingerName(f)));
  table.rows.push_back(IkAccuracyRow(d, "all", "all fingers"));
  table.rows.push_back({"paper (§4.2)", "~1.5", "~3", "-", "-", "-"});
  table.row_classes = {"", "", "", "", "", "", "note"};
  s.tables.push_back(table);
  s.paragraphs.push_back(
      "Every (theta2, theta3) of the §4.2 ranges on a " + FormatNumber(d.metrics.at("grid_step_deg").get<double>(), 0) +
      " deg grid is posed by forward kinematics, converted to (r, eta) in the MP frame (Eq. 17) and solved back "
      "with the regression solution functions (the paper's method) and with the exact planar IK (beyond the paper). "
      "Model-only: no end-to-end variant.");
  return s;
}

}  // namespace handfit
