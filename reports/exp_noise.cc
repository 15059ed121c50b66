// Figs. 9-11: the paper's marker-noise protocol (§3.3) for every fitting method.

#include <cmath>
#include <functional>
#include <sstream>

#include "core/units.h"
#include "hand/pose_io.h"
#include "reports/experiments.h"
#include "reports/gnuplot.h"
#include "reports/stats.h"

namespace handfit {
namespace {

constexpr double kMaxWristRotationDeg = 30.0;
constexpr std::array<double, 3> kPaperLevelsMm = {2.5, 5.0, 7.5};
constexpr std::array<const char*, 3> kWristNames = {"phi_x", "phi_y", "phi_z"};
constexpr std::array<const char*, 4> kLittleNames = {"little_mcp_abd", "little_mcp_flex", "little_pip", "little_dip"};

struct LevelRun {
  double level_mm = 0;
  std::vector<PoseErrors> errors;
  int failed = 0;  // FitStatus::kFailed
  double mean_total_us = 0;
};

// Trial i of level L uses the same pose and noise for every method (paired comparison).
LevelRun RunLevel(const ExperimentContext& ctx, const HandFitter& fitter, FitMethod method, double level_mm, int trials,
                  uint64_t stream) {
  std::vector<HandPose> gestures;
  for (const std::string& name : GestureNames()) gestures.push_back(LoadGesture(ctx.model, name));
  LevelRun run;
  run.level_mm = level_mm;
  FitOptions options;
  options.method = method;
  options.record_error_steps = false;
  double total_us = 0;
  for (int i = 0; i < trials; ++i) {
    Rng rng = RngForItem(ctx.options.seed ^ (stream * 0x9E3779B97F4A7C15ull), static_cast<uint64_t>(i));
    const HandPose& gesture = gestures[static_cast<size_t>(i) % gestures.size()];
    const HandPose truth = JitterPose(ctx.model, gesture, 0.0, DegToRad(kMaxWristRotationDeg), rng);
    const MarkerSet markers = PerturbMarkers(MarkersOf(ctx.model, truth), level_mm, NoiseDistribution::kUniformCube, rng);
    const FitResult fit = fitter.Fit(markers, options);
    if (fit.status == FitStatus::kFailed) ++run.failed;
    run.errors.push_back(ComparePoses(truth, fit.pose));
    total_us += fit.time.total_us;
  }
  run.mean_total_us = trials > 0 ? total_us / trials : 0;
  return run;
}

std::vector<double> Column(const LevelRun& run, const std::function<double(const PoseErrors&)>& get) {
  std::vector<double> out;
  out.reserve(run.errors.size());
  for (const PoseErrors& e : run.errors) out.push_back(get(e));
  return out;
}

// Records median, p95, max of a sample; returns "median / p95 / max".
std::string RecordStats(Json& metrics, const std::string& key, const std::vector<double>& values) {
  const SummaryStats st = Summarize(values);
  metrics[Json::json_pointer(key)] = SummaryToJson(st);
  return FormatNumber(st.median, 2) + " / " + FormatNumber(st.p95, 2) + " / " + FormatNumber(st.max, 2);
}

}  // namespace

ReportSection RunMarkerNoiseFigures(const ExperimentContext& ctx, const HandFitter& fitter) {
  ReportSection s;
  s.id = "noise";
  s.title = "Figs. 9-11 - wrist and little-finger errors under marker noise (paper's protocol, markers)";
  const int trials = ctx.options.NoiseTrials();
  const int sweep_trials = ctx.options.SweepTrials();
  std::vector<double> sweep_levels;
  for (int l = 0; l <= 10; ++l) sweep_levels.push_back(l);

  // Fig. 9: the cube of the index tip's noisy positions at 7.5 mm.
  {
    Rng rng = RngForItem(ctx.options.seed, 9);
    const HandPose pose = SampleTestPose(ctx.model, rng, DegToRad(kMaxWristRotationDeg));
    const MarkerSet clean = MarkersOf(ctx.model, pose);
    DataBlock cube{"index tip - true tip, mm, 7.5 mm uniform noise", {"dx_mm", "dy_mm", "dz_mm"}, {}};
    for (int i = 0; i < 500; ++i) {
      const MarkerSet noisy = PerturbMarkers(clean, 7.5, NoiseDistribution::kUniformCube, rng);
      const Eigen::Vector3d d = *noisy.position_mm[kIndexTip] - *clean.position_mm[kIndexTip];
      cube.rows.push_back({d.x(), d.y(), d.z()});
    }
    WriteDataFile(ctx.DataPath("fig9_cube.dat"), {cube});
    const std::string script =
        "set title 'Fig. 9: noise distribution of the index tip marker (uniform, +-7.5 mm per axis)'\n"
        "set xlabel 'dx (mm)'\nset ylabel 'dy (mm)'\nset zlabel 'dz (mm)'\nset xrange [-8:8]\nset yrange [-8:8]\n"
        "set zrange [-8:8]\nset view 60, 30\nset ticslevel 0\n"
        "splot 'data/fig9_cube.dat' using 1:2:3 with points pt 7 ps 0.4 lc rgb '#1f77b4' title '500 draws'\n";
    s.figures.push_back({RenderGnuplotFigure(ctx.Dir(), {"fig9_noise_cube", script, 700, 600}),
                         "Fig. 9: 500 draws of the 7.5 mm uniform per-axis noise around the index tip"});
  }

  HtmlTable headline;
  headline.caption = "At 7.5 mm (" + std::to_string(trials) + " trials per method): median / 95th percentile / max "
                     "absolute error, deg. Paper: max wrist error about 12 deg (in phi_x), max little-finger joint "
                     "error about 18 deg";
  headline.header = {"method", "phi_x", "phi_y", "phi_z", "wrist (max of 3)", "little finger (max of 4 joints)",
                     "all finger joints, mean", "failed fits"};
  std::vector<HtmlTable> per_method_tables;
  std::vector<DataBlock> sweep_blocks;
  std::vector<DataBlock> scatter_blocks;  // paper method's signed errors at the three levels
  for (FitMethod method : kAllFitMethods) {
    const std::string mname = FitMethodName(method);
    ctx.log.Line("noise: method " + mname + ", " + std::to_string(trials) + " trials at 2.5/5/7.5 mm, " +
                 std::to_string(sweep_trials) + " per sweep level");
    HtmlTable t;
    t.caption = mname + ": median / p95 / max absolute error (deg) per noise level, " + std::to_string(trials) +
                " trials each";
    t.header = {"noise (mm)", "phi_x", "phi_y", "phi_z", "little abd", "little mcp flex", "little pip", "little dip",
                "failed", "mean fit time (us)"};
    for (int li = 0; li < 3; ++li) {
      const double level = kPaperLevelsMm[li];
      const LevelRun run = RunLevel(ctx, fitter, method, level, trials, 100 + li);
      const std::string base = "/" + mname + "/" + LevelKey(level);
      std::vector<std::string> row = {FormatNumber(level, 1)};
      for (int a = 0; a < 3; ++a) {
        row.push_back(RecordStats(s.metrics, base + "/" + kWristNames[a] + "_deg",
                                  Column(run, [a](const PoseErrors& e) { return e.wrist_deg[a]; })));
      }
      for (int j = 0; j < 4; ++j) {
        row.push_back(RecordStats(s.metrics, base + "/" + kLittleNames[j] + "_deg",
                                  Column(run, [j](const PoseErrors& e) { return e.little_deg[j]; })));
      }
      const std::string wrist = RecordStats(s.metrics, base + "/wrist_max_deg",
                                            Column(run, [](const PoseErrors& e) { return e.WristMaxDeg(); }));
      const std::string little = RecordStats(s.metrics, base + "/little_max_deg",
                                             Column(run, [](const PoseErrors& e) { return e.LittleMaxDeg(); }));
      const std::string fingers = RecordStats(s.metrics, base + "/finger_mean_deg",
                                              Column(run, [](const PoseErrors& e) { return e.finger_mean_deg; }));
      row.push_back(Record(s.metrics, base + "/failed", run.failed, 0));
      row.push_back(Record(s.metrics, base + "/mean_fit_time_us", run.mean_total_us, 1));
      t.rows.push_back(row);
      if (li == 2) {
        headline.rows.push_back({mname, row[1], row[2], row[3], wrist, little, fingers, row[8]});
      }
      if (method == FitMethod::kPaper) {
        DataBlock b{"paper method, " + FormatNumber(level, 1) + " mm: signed errors per trial",
                    {"trial", "phi_x", "phi_y", "phi_z", "abd", "mcp_flex", "pip", "dip"}, {}};
        for (size_t i = 0; i < run.errors.size() && i < 300; ++i) {
          const PoseErrors& e = run.errors[i];
          b.rows.push_back({static_cast<double>(i), e.wrist_signed_deg[0], e.wrist_signed_deg[1], e.wrist_signed_deg[2],
                            e.little_signed_deg[0], e.little_signed_deg[1], e.little_signed_deg[2],
                            e.little_signed_deg[3]});
        }
        scatter_blocks.push_back(b);
      }
    }
    per_method_tables.push_back(t);
    DataBlock sweep{mname + " sweep", {"noise_mm", "wrist_median", "wrist_p95", "wrist_max", "little_median",
                                       "little_p95", "little_max"}, {}};
    for (double level : sweep_levels) {
      const LevelRun run = RunLevel(ctx, fitter, method, level, sweep_trials, 200 + static_cast<uint64_t>(level));
      const SummaryStats w = Summarize(Column(run, [](const PoseErrors& e) { return e.WristMaxDeg(); }));
      const SummaryStats l = Summarize(Column(run, [](const PoseErrors& e) { return e.LittleMaxDeg(); }));
      const std::string base = "/sweep/" + mname + "/" + LevelKey(level);
      s.metrics[Json::json_pointer(base + "/wrist_max_deg")] = SummaryToJson(w);
      s.metrics[Json::json_pointer(base + "/little_max_deg")] = SummaryToJson(l);
      sweep.rows.push_back({level, w.median, w.p95, w.max, l.median, l.p95, l.max});
    }
    sweep_blocks.push_back(sweep);
  }
  WriteDataFile(ctx.DataPath("fig10_11_paper_signed.dat"), scatter_blocks);
  WriteDataFile(ctx.DataPath("noise_sweep.dat"), sweep_blocks);

  std::ostringstream f10, f11;
  f10 << "set multiplot layout 1,3 title 'Fig. 10: wrist angle errors (paper method), signed, per trial'\n"
      << "set xlabel 'trial'\nset ylabel 'error (deg)'\nset key top right font ',8'\nset yrange [-25:25]\n";
  f11 << "set multiplot layout 1,3 title 'Fig. 11: little-finger joint errors (paper method), signed, per trial'\n"
      << "set xlabel 'trial'\nset ylabel 'error (deg)'\nset key top right font ',8'\nset yrange [-40:40]\n";
  for (int li = 0; li < 3; ++li) {
    const std::string title = GnuplotQuote("(" + std::string(1, static_cast<char>('a' + li)) + ") " +
                                           FormatNumber(kPaperLevelsMm[li], 1) + " mm");
    f10 << "set title " << title << "\nplot 'data/fig10_11_paper_signed.dat' index " << li
        << " using 1:2 with points pt 7 ps 0.3 title 'phi_x', '' index " << li
        << " using 1:3 with points pt 7 ps 0.3 title 'phi_y', '' index " << li
        << " using 1:4 with points pt 7 ps 0.3 title 'phi_z', 12 with lines dt 2 lc rgb '#555555' title 'paper max 12', "
           "-12 with lines dt 2 lc rgb '#555555' notitle\n";
    f11 << "set title " << title << "\nplot 'data/fig10_11_paper_signed.dat' index " << li
        << " using 1:5 with points pt 7 ps 0.3 title 'abd', '' index " << li
        << " using 1:6 with points pt 7 ps 0.3 title 'mcp flex', '' index " << li
        << " using 1:7 with points pt 7 ps 0.3 title 'pip', '' index " << li
        << " using 1:8 with points pt 7 ps 0.3 title 'dip', 18 with lines dt 2 lc rgb '#555555' title 'paper max 18', "
           "-18 with lines dt 2 lc rgb '#555555' notitle\n";
  }
  f10 << "unset multiplot\n";
  f11 << "unset multiplot\n";
  s.figures.push_back({RenderGnuplotFigure(ctx.Dir(), {"fig10_wrist_errors", f10.str(), 1350, 450}),
                       "Fig. 10: signed wrist angle errors of the paper method at (a) 2.5, (b) 5.0, (c) 7.5 mm "
                       "(first 300 trials); dashed: the paper's 12 deg maximum"});
  s.figures.push_back({RenderGnuplotFigure(ctx.Dir(), {"fig11_little_errors", f11.str(), 1350, 450}),
                       "Fig. 11: signed little-finger joint errors of the paper method at (a) 2.5, (b) 5.0, (c) 7.5 mm; "
                       "dashed: the paper's 18 deg maximum"});
  std::ostringstream sw;
  sw << "set multiplot layout 1,2 title 'Noise sweep 0-10 mm (" << sweep_trials
     << " trials per level): 95th percentile (solid) and max (dashed)'\n"
     << "set xlabel 'uniform noise half-width per axis (mm)'\nset ylabel 'error (deg)'\nset key top left font ',8'\n"
     << "set title 'wrist (max of phi_x, phi_y, phi_z)'\nplot";
  for (int m = 0; m < 4; ++m) {
    const std::string name = FitMethodName(kAllFitMethods[m]);
    sw << (m ? "," : "") << " 'data/noise_sweep.dat' index " << m << " using 1:3 with linespoints lc " << m + 1
       << " title " << GnuplotQuote(name + " p95") << ", '' index " << m << " using 1:4 with lines dt 2 lc " << m + 1
       << " title " << GnuplotQuote(name + " max");
  }
  sw << "\nset title 'little finger (max of 4 joints)'\nplot";
  for (int m = 0; m < 4; ++m) {
    const std::string name = FitMethodName(kAllFitMethods[m]);
    sw << (m ? "," : "") << " 'data/noise_sweep.dat' index " << m << " using 1:6 with linespoints lc " << m + 1
       << " title " << GnuplotQuote(name + " p95") << ", '' index " << m << " using 1:7 with lines dt 2 lc " << m + 1
       << " title " << GnuplotQuote(name + " max");
  }
  sw << "\nunset multiplot\n";
  s.figures.push_back({RenderGnuplotFigure(ctx.Dir(), {"noise_sweep", sw.str(), 1350, 520}),
                       "Noise sweep from 0 to 10 mm, every method: 95th percentile and maximum of the wrist and "
                       "little-finger errors"});
  s.tables.push_back(headline);
  for (const HtmlTable& t : per_method_tables) s.tables.push_back(t);
  s.metrics["trials"] = trials;
  s.metrics["sweep_trials"] = sweep_trials;
  s.paragraphs.push_back(
      "Protocol (§3.3): trial i poses gesture i mod 9 (scenes/gestures/, the paper's 'arbitrary gesture') with the "
      "wrist rotated by a random angle of up to +-30 deg about each axis, moves its seven markers by independent "
      "uniform noise in [-L, +L] on x, y and z, fits, and compares the wrist angles (phi_x, phi_y, phi_z of Eq. 11) "
      "and the little finger's joint angles with the truth. Trial i uses the same pose and noise for every method. "
      "Note that in the fist-like gestures the little finger is curled, so its abduction is weakly observable from "
      "the tip: the worst little-finger errors come from there.");
  s.paragraphs.push_back(
      "End to end, the measurement noise comes from rendering, detection and triangulation instead; that "
      "attribution is in the end-to-end section.");
  return s;
}

}  // namespace handfit
