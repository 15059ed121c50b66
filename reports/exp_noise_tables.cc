// Figs. 9-11, present: the noise section's tables of the oracles, the readings, the gestures and the
// maxima, and its paragraphs, from ComputeNoise's metrics and page data (reports/noise_trials.h).

#include "reports/experiments.h"
#include "reports/noise_trials.h"

namespace handfit {
namespace {

const std::string kMaxima = "/maxima/refined/L7.5mm";

std::string Percent(double a, double b) { return FormatNumber(100 * a, 1) + " / " + FormatNumber(100 * b, 1) + " %"; }

const std::vector<std::string> kGivenHalfHeader = {"trials",
                                                   "wrist: refined",
                                                   "wrist: true fingers given",
                                                   "little: refined",
                                                   "little: true wrist given",
                                                   "wrist < 12: refined / fingers given",
                                                   "little < 18: refined / wrist given"};

// The oracle columns recorded at `base` (exp_noise.cc RecordGivenHalf); empty when none were.
std::vector<std::string> GivenHalfCells(const Json& m, const std::string& base) {
  if (!m.contains(Json::json_pointer(base + "/trials"))) return {};
  const auto share = [&](const std::string& key) { return MetricAt(m, base + "/" + key).get<double>(); };
  return {std::to_string(MetricAt(m, base + "/trials").get<int>()),
          StatsCell(m, base + "/wrist_max_deg/refined"),
          StatsCell(m, base + "/wrist_max_deg/fingers_given"),
          StatsCell(m, base + "/little_max_deg/refined"),
          StatsCell(m, base + "/little_max_deg/wrist_given"),
          Percent(share("share_wrist_under_12/refined"), share("share_wrist_under_12/fingers_given")),
          Percent(share("share_little_under_18/refined"), share("share_little_under_18/wrist_given"))};
}

std::string StatsOf(const Json& summary) {
  return FormatNumber(summary.at("median").get<double>(), 2) + " / " +
         FormatNumber(summary.at("p95").get<double>(), 2) + " / " + FormatNumber(summary.at("max").get<double>(), 2);
}

// Per gesture at 7.5 mm: the literal protocol's runs (`fixed`) or the mixed protocol's trials of each gesture.
HtmlTable GestureTable(const ExperimentData& d, const std::string& caption, bool fixed) {
  HtmlTable t;
  t.caption = caption;
  t.header = {"gesture",        "method",         "trials", "phi_x", "phi_y", "phi_z", "little finger (max of 4)",
              "wrist max < 12", "little max < 18"};
  for (const std::string& g : d.page.at("gestures").get<std::vector<std::string>>()) {
    for (const Json& v : d.page.at("variants")) {
      const std::string name = v.at("name").get<std::string>();
      const Json& st = MetricAt(
          d.metrics, fixed ? "/fixed_gesture/" + name + "/L7.5mm/" + g : "/" + name + "/L7.5mm/per_gesture/" + g);
      const bool wrist_ok = st.at("wrist_max_deg").at("max").get<double>() < 12.0;
      const bool little_ok = st.at("little_max_deg").at("max").get<double>() < 18.0;
      t.rows.push_back({g, name, std::to_string(st.at("trials").get<int>()), StatsOf(st.at("phi_x_deg")),
                        StatsOf(st.at("phi_y_deg")), StatsOf(st.at("phi_z_deg")), StatsOf(st.at("little_max_deg")),
                        wrist_ok ? "met" : "MISSED", little_ok ? "met" : "MISSED"});
      t.row_classes.push_back(wrist_ok && little_ok ? "met" : "missed");
    }
  }
  return t;
}

HtmlTable LowLevelsTable(const ExperimentData& d) {
  HtmlTable t;
  t.caption = "Per gesture at 2.5 and 5 mm: max wrist error / max little-finger error (deg); literal protocol (" +
              std::to_string(d.metrics.at("fixed_gesture").at("trials_per_gesture").get<int>()) +
              " trials per gesture) and mixed protocol";
  t.header = {"protocol", "noise (mm)", "gesture"};
  for (const Json& v : d.page.at("variants")) t.header.push_back(v.at("name").get<std::string>());
  for (const bool fixed : {true, false}) {
    for (int li = 0; li < 2; ++li) {
      const std::string level = LevelKey(kPaperLevelsMm[li]);
      for (const std::string& g : d.page.at("gestures").get<std::vector<std::string>>()) {
        std::vector<std::string> row = {fixed ? "one fixed pose" : "mixed", FormatNumber(kPaperLevelsMm[li], 1), g};
        for (const Json& v : d.page.at("variants")) {
          const std::string name = v.at("name").get<std::string>();
          const Json& st = MetricAt(d.metrics, fixed ? "/fixed_gesture/" + name + "/" + level + "/" + g
                                                     : "/" + name + "/" + level + "/per_gesture/" + g);
          row.push_back(FormatNumber(st.at("wrist_max_deg").at("max").get<double>(), 1) + " / " +
                        FormatNumber(st.at("little_max_deg").at("max").get<double>(), 1));
        }
        t.rows.push_back(row);
      }
    }
  }
  return t;
}

std::vector<std::string> LeverRow(const std::string& label, const Json& st, double flex_median) {
  return {label,
          std::to_string(st.at("trials").get<int>()),
          FormatNumber(flex_median, 0),
          StatsOf(st.at("roll_about_ab_deg")),
          StatsOf(st.at("tilt_deg")),
          StatsOf(st.at("wrist_max_deg")),
          StatsOf(st.at("little_max_deg"))};
}

HtmlTable LeverTable(const ExperimentData& d) {
  const Json& page = d.page.at("maxima");
  HtmlTable t;
  t.caption = "refined at 7.5 mm, " + std::to_string(page.at("random_trials").get<int>()) +
              " uniformly random poses (wrist within +-30 deg), by the true middle tip's distance from the a-b line: "
              "wrist rotation error about the a-b line (roll) and about the two axes normal to it (tilt), median / p95 "
              "/ max, deg";
  t.header = {"middle tip from a-b line (mm)",    "trials",           "middle flexion (median, deg)", "roll", "tilt",
              "wrist max of phi_x, phi_y, phi_z", "little finger max"};
  const Json& bins = MetricAt(d.metrics, kMaxima + "/lever_bins");
  for (size_t b = 0; b < bins.size(); ++b) {
    if (bins[b].at("trials").get<int>() == 0) continue;
    const Json& edges = bins[b].at("lever_mm");
    const double lo = edges[0].get<double>(), hi = edges[1].get<double>();
    const std::string label = hi < 0 ? ">= " + FormatNumber(lo, 0) : FormatNumber(lo, 0) + " - " + FormatNumber(hi, 0);
    t.rows.push_back(LeverRow(label, bins[b], page.at("lever_flex_median_deg")[b].get<double>()));
  }
  for (const char* shape : {"straight", "bent"}) {
    const Json::json_pointer key(kMaxima + "/gestures_middle_" + shape);
    if (!d.metrics.contains(key)) continue;
    const Json& st = d.metrics.at(key);
    const std::string label = std::string("gestures, middle ") + (shape[0] == 'b' ? "curled" : "straight") + ": " +
                              FormatNumber(st.at("lever_mm").get<double>(), 1);
    t.rows.push_back(LeverRow(label, st, page.at("middle_flex_median_deg").at(shape).get<double>()));
  }
  return t;
}

HtmlTable WorstTable(const ExperimentData& d) {
  HtmlTable t;
  t.caption = "refined at 7.5 mm: the 10 trials with the largest wrist error (deg), and what failed";
  t.header = {"protocol",
              "gesture",
              "phi_x",
              "phi_y",
              "phi_z",
              "roll (about a-b)",
              "tilt",
              "middle tip from a-b (mm)",
              "middle flexion (deg)",
              "little max"};
  for (const Json& r : d.page.at("maxima").at("worst")) {
    const Json& w = r.at("wrist_deg");
    t.rows.push_back({r.at("fixed").get<bool>() ? "one fixed pose" : "mixed", r.at("gesture").get<std::string>(),
                      FormatNumber(w[0].get<double>(), 1), FormatNumber(w[1].get<double>(), 1),
                      FormatNumber(w[2].get<double>(), 1), FormatNumber(r.at("roll_deg").get<double>(), 1),
                      FormatNumber(r.at("tilt_deg").get<double>(), 1), FormatNumber(r.at("lever_mm").get<double>(), 1),
                      FormatNumber(r.at("middle_flex_deg").get<double>(), 0),
                      FormatNumber(r.at("little_max_deg").get<double>(), 1)});
  }
  return t;
}

HtmlTable AttributionTable(const ExperimentData& d) {
  HtmlTable t;
  t.caption = "refined at 7.5 mm, the same " + std::to_string(d.page.at("maxima").at("random_trials").get<int>()) +
              " random poses and noise draws, with only some markers disturbed (the others exact): median / p95 / "
              "max, deg";
  t.header = {"markers disturbed", "roll (about a-b)", "tilt", "wrist max of phi_x, phi_y, phi_z", "little finger max"};
  const std::array<std::pair<const char*, const char*>, 4> masks = {
      std::pair<const char*, const char*>{"all seven", "all"},
      {"a, b and the middle tip only", "a_b_middle"},
      {"the middle tip only", "middle"},
      {"the other four tips only (thumb, index, ring, little)", "other_tips"}};
  for (const auto& [label, key] : masks) {
    const Json& st = MetricAt(d.metrics, kMaxima + "/noisy_markers/" + key);
    t.rows.push_back({label, StatsOf(st.at("roll_about_ab_deg")), StatsOf(st.at("tilt_deg")),
                      StatsOf(st.at("wrist_max_deg")), StatsOf(st.at("little_max_deg"))});
  }
  return t;
}

std::string MaximaParagraph(const Json& metrics) {
  const Json& mx = MetricAt(metrics, kMaxima);
  const Json& nm = mx.at("noisy_markers");
  const auto p95_max = [&nm](const char* k, const char* error) {
    return FormatNumber(nm.at(k).at(error).at("p95").get<double>(), 1) + " / " +
           FormatNumber(nm.at(k).at(error).at("max").get<double>(), 1);
  };
  const auto roll_of = [&](const char* k) { return p95_max(k, "roll_about_ab_deg"); };
  const auto little_of = [&](const char* k) { return p95_max(k, "little_max_deg"); };
  const auto count = [&mx](const char* k) { return std::to_string(mx.at(k).get<int>()); };
  return "What limits the maxima (refined, 7.5 mm). Over the " + count("trials") +
         " gesture trials of both protocols, " + count("wrist_over_12") + " have a wrist error of 12 deg or more; in " +
         count("wrist_over_12_roll_dominant") +
         " of them the larger part of the error is the roll about the a-b line (wrist marker a to palm marker b, "
         "the forearm axis: phi_x), and the worst trials above are all roll. The roll is fixed by the plane of a, b "
         "and the middle tip: disturbing only those three markers gives a roll error p95 / max of " +
         roll_of("a_b_middle") + " deg on random poses, the middle tip alone " + roll_of("middle") +
         ", the other four tips alone " + roll_of("other_tips") +
         " (they reach the wrist through the joint limits in the least-squares fit), all seven " + roll_of("all") +
         ". a and b are only " + FormatNumber(mx.at("a_b_distance_mm").get<double>(), 0) +
         " mm apart, so their noise turns the a-b line itself, and the middle tip's noise turns the plane by about "
         "atan(noise / distance of the tip from the line) (the curve in the figure). On random poses the roll error "
         "depends only weakly on that distance (" +
         StatsOf(mx.at("random_lever_under_20mm").at("roll_about_ab_deg")) + " deg within 20 mm, " +
         StatsOf(mx.at("random_lever_over_40mm").at("roll_about_ab_deg")) +
         " deg at 40 mm or more: a's and b's share does not shrink with it). The nine gestures sit at the short end: "
         "their middle finger is either straight (open, four, three, victory: the tip almost on the extension of the "
         "a-b line) or curled back towards the palm (fist, ok, point, thumbs_up, y), both within about 20 mm of the "
         "line (table above). The wrist error carries into the fingers, as the paper says: with only the middle tip "
         "disturbed (the little tip exact) the little-finger error is still " +
         little_of("middle") + " deg (p95 / max) on random poses, against " + little_of("all") + " with all seven; " +
         count("little_over_18_roll_over_6") + " of the " + count("little_over_18") +
         " gesture trials with a little-finger error of 18 deg or more have a roll error of 6 deg or more. Why no "
         "fit averages it out: after the paper's constraints the model has 20 independent parameters (6 wrist, 14 "
         "finger angles: the 27 DOF less 7 constraints - DIP = 2/3 PIP on four fingers, two thumb couplings, no "
         "middle abduction) for 21 measured coordinates, and the only redundancy is the a-b distance. Each "
         "fingertip's 3 coordinates are matched exactly by that finger's 3 angles and the middle tip's by the roll "
         "and the middle finger's 2 flexions, so the noise goes straight into the angles; only the joint limits "
         "bound it. What would close it: a prior on the pose (refined_gesture_prior: a MAP fit with the nine "
         "gestures as finger prior, stated with the marker noise; the oracles below bound what any finger prior can "
         "do), more markers (a second palm marker off the a-b line, or a longer a-b baseline, fixes the roll "
         "independently of the fingers), or temporal tracking (smoothing the wrist over the frames of a moving "
         "hand).";
}

}  // namespace

// The reading of GivenHalfTable at 7.5 mm; empty when it did not run.
std::string NoiseGivenHalfParagraph(const Json& metrics) {
  const Json::json_pointer p("/given_half/L7.5mm");
  if (!metrics.contains(p)) return "";
  const Json& g = metrics.at(p);
  auto stat = [&g](const char* key, const char* who, const char* which) {
    return FormatNumber(g.at(key).at(who).at(which).get<double>(), 1);
  };
  const bool wrist_over = g.at("wrist_max_deg").at("fingers_given").at("max").get<double>() >= 12.0;
  const bool little_over = g.at("little_max_deg").at("wrist_given").at("max").get<double>() >= 18.0;
  const std::string verdict =
      wrist_over && little_over
          ? "Neither gets its maximum under the paper's 12 / 18 deg over this many trials: with the noise read as "
            "uniform in [-7.5, +7.5] mm per axis, no fit of the markers alone reaches the paper's maxima, and no "
            "knowledge of the finger angles brings the wrist under 12 deg; the paper's numbers must come from "
            "fewer trials or a narrower noise. A prior on the finger angles can still bring the little finger "
            "under 18 deg (refined_gesture_prior)."
          : std::string("Over this many trials the ") +
                (wrist_over    ? "little-finger oracle is under 18 deg, the wrist oracle is not"
                 : little_over ? "wrist oracle is under 12 deg, the little-finger oracle is not"
                               : "oracles are under the paper's 12 / 18 deg") +
                "; the maximum grows with the number of trials (the full report has 1000 per level).";
  return "The oracle fits (table 'What the seven markers allow'). At 7.5 mm, given the 14 true finger angles, the "
         "least squares of the 6 wrist parameters on the " +
         std::to_string(g.at("trials").get<int>()) + " trials' noisy markers still has a wrist error p95 / max of " +
         stat("wrist_max_deg", "fingers_given", "p95") + " / " + stat("wrist_max_deg", "fingers_given", "max") +
         " deg; given the true wrist, the little finger's is " + stat("little_max_deg", "wrist_given", "p95") + " / " +
         stat("little_max_deg", "wrist_given", "max") +
         " deg. Each oracle knows more than any fitter of these markers can. " + verdict +
         " What a better fitter "
         "can still win is the distance from refined to the oracles in the median and p95 (wrist median " +
         stat("wrist_max_deg", "refined", "median") + " against " + stat("wrist_max_deg", "fingers_given", "median") +
         " deg): the room a prior on the finger angles has. The oracles are least squares; "
         "for bounded (uniform) noise an estimator of the centre of the set of poses consistent with the noise "
         "bound could have a lower maximum (not tried).";
}

HtmlTable NoiseGivenHalfTable(const Json& metrics) {
  HtmlTable t;
  t.caption =
      "What the seven markers allow (mixed protocol, the headline's trials): refined against two oracle "
      "least-squares fits started at the truth, one given the 14 true finger angles (only the 6 wrist "
      "parameters fitted), one given the true wrist (only the finger angles fitted). Median / p95 / max, "
      "deg, and the share of trials under the paper's maxima";
  t.header = {"noise (mm)"};
  t.header.insert(t.header.end(), kGivenHalfHeader.begin(), kGivenHalfHeader.end());
  for (const double level : kPaperLevelsMm) {
    std::vector<std::string> cells = GivenHalfCells(metrics, "/given_half/" + LevelKey(level));
    if (cells.empty()) continue;
    cells.insert(cells.begin(), FormatNumber(level, 1));
    t.rows.push_back(cells);
  }
  return t;
}

HtmlTable NoiseReadingsTable(const ExperimentContext& ctx, const Json& metrics) {
  HtmlTable t;
  t.caption =
      "The paper's noise 'within the ranges of 7.5 mm' read four ways: refined, the oracles (as above) and "
      "refined with the gesture prior, on the mixed protocol's 7.5 mm poses: median / p95 / max, deg, and "
      "the share of trials under the paper's maxima";
  t.header = {"reading", "per-axis sigma (mm)"};
  t.header.insert(t.header.end(), kGivenHalfHeader.begin(), kGivenHalfHeader.end());
  t.header.insert(t.header.end(), {"wrist: gesture prior", "little: gesture prior", "< 12 / < 18: gesture prior"});
  for (const NoiseDistribution reading : kAllNoiseDistributions) {
    const std::string base = "/readings/" + NoiseDistributionName(reading) + "/L7.5mm";
    std::vector<std::string> cells = GivenHalfCells(metrics, base);
    if (cells.empty()) continue;
    const bool current = reading == ctx.options.marker_noise;
    cells.insert(cells.begin(), {NoiseReadingText(reading, 7.5) + (current ? " (this report's)" : ""),
                                 FormatNumber(NoiseSigmaMm(reading, 7.5), 2)});
    cells.push_back(StatsCell(metrics, base + "/wrist_max_deg/gesture_prior"));
    cells.push_back(StatsCell(metrics, base + "/little_max_deg/gesture_prior"));
    cells.push_back(Percent(MetricAt(metrics, base + "/share_wrist_under_12/gesture_prior").get<double>(),
                            MetricAt(metrics, base + "/share_little_under_18/gesture_prior").get<double>()));
    t.rows.push_back(cells);
  }
  return t;
}

std::vector<HtmlTable> NoiseGestureTables(const ExperimentData& d) {
  const int fixed_trials = d.metrics.at("fixed_gesture").at("trials_per_gesture").get<int>();
  const int per_gesture = d.metrics.at("trials").get<int>() / static_cast<int>(d.page.at("gestures").size());
  return {GestureTable(d,
                       "The literal protocol at 7.5 mm: one fixed pose per gesture (wrist angles in metrics.json "
                       "fixed_gesture/poses), " +
                           std::to_string(fixed_trials) +
                           " noise trials each, every gesture its own run: median / p95 / max absolute error, deg",
                       true),
          GestureTable(d,
                       "The mixed protocol's 7.5 mm trials split by gesture (about " + std::to_string(per_gesture) +
                           " per gesture, each with its own random wrist): median / p95 / max absolute error, deg",
                       false),
          LowLevelsTable(d)};
}

std::vector<HtmlTable> NoiseMaximaTables(const ExperimentData& d) {
  std::vector<HtmlTable> out;
  for (HtmlTable t : {LeverTable(d), WorstTable(d), AttributionTable(d)}) {
    if (!t.rows.empty()) out.push_back(std::move(t));
  }
  return out;
}

std::vector<std::string> NoiseParagraphs(const ExperimentData& d) {
  std::vector<std::string> p;
  p.push_back(
      "Protocol (§3.3), mixed: trial i poses gesture i mod 9 (assets/gestures/) with the "
      "wrist rotated by a random angle of up to +-30 deg about each axis, moves its seven markers by independent "
      "uniform noise in [-L, +L] on x, y and z, fits, and compares the wrist angles (phi_x, phi_y, phi_z of Eq. 11) "
      "and the little finger's joint angles with the truth. Trial i uses the same pose and noise for every method. "
      "The headline table and the targets are over all these trials.");
  p.push_back(
      "The literal protocol: the paper 'simulates an arbitrary gesture' - one pose - and disturbs its markers many "
      "times. It does not say which gesture, so each of the nine gestures is its own run (" +
      std::to_string(d.metrics.at("fixed_gesture").at("trials_per_gesture").get<int>()) +
      " noise trials per gesture and level), with one wrist rotation drawn once per "
      "gesture from the seed (uniform within +-30 deg per axis, so the pose is not aligned with the camera axes); "
      "all nine are reported, none is picked. The per-gesture tables show how much the maxima depend on the pose: "
      "the maxima differ by gesture, and none of the nine is a well-conditioned pose for the wrist roll (below).");
  p.push_back(MaximaParagraph(d.metrics));
  if (const std::string given_half = NoiseGivenHalfParagraph(d.metrics); !given_half.empty()) p.push_back(given_half);
  p.push_back(
      "In the fist-like gestures the little finger is curled, so its abduction is weakly observable from the tip. "
      "End to end, the measurement noise comes from rendering, detection and triangulation instead; that "
      "attribution is in the end-to-end section.");
  return p;
}

}  // namespace handfit
