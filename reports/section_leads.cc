#include "reports/section_leads.h"

#include <algorithm>
#include <functional>
#include <map>
#include <stdexcept>

#include "reports/metrics.h"

namespace handfit {
namespace {

const std::array<const char*, 5> kFingers = {"thumb", "index", "middle", "ring", "little"};

double Num(const Json& m, const std::string& key) {
  const Json& v = m.at(Json::json_pointer(key));
  if (!v.is_number()) throw std::out_of_range("'" + key + "' is not a number");
  return v.get<double>();
}

// The largest value of /<finger><key> over the five fingers.
double MaxOverFingers(const Json& m, const std::string& key) {
  double out = 0.0;
  for (const char* f : kFingers) out = std::max(out, Num(m, "/" + std::string(f) + key));
  return out;
}

std::string N(const Json& m, const std::string& key, int digits) { return FormatNumber(Num(m, key), digits); }

std::string Fig3(const Json& m) {
  return "The paper replaces each finger's inverse kinematics by two fitted solution functions, r(theta3) and "
         "eta(theta2) (Eqs. 8-9), and shows them against their samples without residuals. Here the largest residual "
         "over the five fingers is " +
         FormatNumber(MaxOverFingers(m, "/r_max_residual_mm"), 2) + " mm for r and " +
         FormatNumber(MaxOverFingers(m, "/eta_max_residual_deg"), 2) + " deg for eta.";
}

std::string Fig12(const Json& m) {
  return "The reachable (r, eta) region of each finger and the polynomial bounds the paper fits to it (Fig. 12), which "
         "the fitter uses as its constraint. The paper draws the region; here " +
         FormatNumber(MaxOverFingers(m, "/outside_percent"), 2) +
         " % of a finger's sampled poses fall outside its "
         "bounds at most (largest violation " +
         FormatNumber(MaxOverFingers(m, "/max_violation_deg"), 2) + " deg).";
}

std::string Fig13(const Json& m) {
  return "The error of the paper's closed-form finger inverse kinematics over the §4.2 grid, against the exact "
         "solution. The paper reports about 1.5 deg mean and 3 deg max; here the paper method's error is " +
         N(m, "/all/paper_mean_deg", 2) + " deg mean and " + N(m, "/all/paper_max_deg", 2) +
         " deg max, the exact method's " + N(m, "/all/exact_max_deg", 6) + " deg max.";
}

// The largest keypoint spread between motions of `method` over the nine gestures (mm).
double MaxSpreadMm(const Json& m, const std::string& method) {
  double out = 0.0;
  for (const auto& [gesture, v] : m.at(method).items()) out = std::max(out, Num(v, "/keypoint_spread_mm"));
  return out;
}

std::string Rotations(const Json& m) {
  double paper_wrist_deg = 0.0;
  for (const auto& [gesture, v] : m.at("paper").items())
    paper_wrist_deg = std::max(paper_wrist_deg, Num(v, "/wrist_deg/median"));
  return "Each gesture's noise-free markers moved by random rigid motions and fitted again by every method: a fit that "
         "depends on the markers alone moves with them. The paper has no such experiment. Here the keypoints of "
         "paper, exact and refined spread by at most " +
         FormatNumber(std::max({MaxSpreadMm(m, "paper"), MaxSpreadMm(m, "exact"), MaxSpreadMm(m, "refined")}), 4) +
         " mm between motions, generic's (which starts from a fixed pose) by " +
         FormatNumber(MaxSpreadMm(m, "generic"), 1) + " mm; the paper method's median wrist error reaches " +
         FormatNumber(paper_wrist_deg, 1) + " deg on the worst gesture.";
}

std::string Noise(const Json& m) {
  return "The seven markers are disturbed by uniform noise of up to 2.5, 5 and 7.5 mm per axis and the pose is fitted "
         "again, " +
         N(m, "/trials", 0) +
         " times per method and level. The paper finds the wrist error under about 12 "
         "deg and the little finger's under about 18 deg at 7.5 mm. Here, at 7.5 mm, the largest wrist error is " +
         N(m, "/paper/L7.5mm/wrist_max_deg/max", 1) + " deg for the paper method and " +
         N(m, "/refined/L7.5mm/wrist_max_deg/max", 1) + " deg for refined, the little finger's " +
         N(m, "/paper/L7.5mm/little_max_deg/max", 1) + " and " + N(m, "/refined/L7.5mm/little_max_deg/max", 1) +
         " deg: what the seven markers allow is analysed below.";
}

std::string Fig15(const Json& m) {
  return "The fitting error rate E(j) (Eq. 20, the tips' distance over the finger lengths) after each adjustment step, "
         "for the nine gestures on markers. The paper's E falls to about 0.013 on real images. Here the final E on "
         "noise-free markers is " +
         N(m, "/paper/L0.0mm/final_E_summary/mean", 4) + " (paper method, mean) and " +
         N(m, "/exact/L0.0mm/final_E_summary/mean", 4) + " (exact); at 5 mm noise " +
         N(m, "/paper/L5.0mm/final_E_summary/mean", 4) + " and " + N(m, "/exact/L5.0mm/final_E_summary/mean", 4) + ".";
}

std::string Timing(const Json& m) {
  return "How long one fit takes on markers, per phase and method, beside the paper's 12 s per frame and Lee and "
         "Kunii's 45 min. Here the paper method takes " +
         N(m, "/paper/total_mean_us", 1) + " us per fit and refined " + N(m, "/refined/total_mean_us", 1) +
         " us (mean, one core).";
}

std::string Gestures(const Json& m) {
  return "Each of the nine gestures, jittered and rotated, and random poses that are none of them, fitted on markers "
         "and classified against the templates. The paper shows recognised gestures without an accuracy. Here refined "
         "recognises " +
         N(m, "/refined/L0.0mm/accuracy_percent", 1) + " % on noise-free markers and " +
         N(m, "/refined/L5.0mm/accuracy_percent", 1) + " % at 5 mm.";
}

std::string Tracking(const Json& m) {
  return "Smooth motion sequences with fresh marker noise in every frame, fitted frame by frame and with the previous "
         "frames as a prior (beyond the paper, whose fits are per frame). At 7.5 mm the tracker's median wrist error "
         "is " +
         N(m, "/tracked/L7.5mm/wrist_max_deg/median", 2) + " deg against " +
         N(m, "/refined/L7.5mm/wrist_max_deg/median", 2) + " deg per frame, the smoother's " +
         N(m, "/tracked_smoothed/L7.5mm/wrist_max_deg/median", 2) + " deg.";
}

std::string Fig14(const Json& m) {
  int recognised = 0, failed = 0, fits = 0;
  for (const auto& [gesture, methods] : m.items()) {
    for (const auto& [method, r] : methods.items()) {
      ++fits;
      if (r.value("status", "") == "failed") ++failed;
      if (method == "refined" && r.at("recognised").get<std::string>() == gesture) ++recognised;
    }
  }
  return "The nine gestures rendered by the stereo rig, their markers detected and triangulated, and fitted by every "
         "method; the paper shows its fits drawn over real images. Here refined recognises " +
         std::to_string(recognised) + " of " + std::to_string(m.size()) + " gestures; " + std::to_string(failed) +
         " of the " + std::to_string(fits) +
         " fits failed (a marker the method needs was not found) and are shown "
         "as failed.";
}

std::string E2eAccuracy(const Json& m) {
  const std::string k = "/report_rig_noise_free/refined";
  return "Random poses rendered, detected, triangulated and fitted, with the finger error split between the fitter, "
         "the markers vision missed and vision's position error; the paper has no such measurement. Noise-free from "
         "the report's rig, refined's mean finger joint error is " +
         N(m, k + "/finger_mean_deg/mean", 2) + " deg, of which " + N(m, k + "/attribution/fitter_deg", 2) +
         " deg is the fitter's own and " + N(m, k + "/attribution/missing_markers_deg", 2) +
         " deg the markers not found.";
}

std::string E2eGestures(const Json& m) {
  return "Gesture recognition on rendered images: jittered instances of the nine gestures through rendering, "
         "detection, triangulation and the fit. The paper reports recognition on real images without a count. Here "
         "refined recognises " +
         N(m, "/refined/accuracy_percent", 1) + " % of the instances from the report's rig and " +
         N(m, "/default_rig/refined/accuracy_percent", 1) + " % from the default rig.";
}

std::string E2eTracking(const Json& m) {
  return "Tracking over rendered sequences (beyond the paper). Refined per frame has a mean finger joint error of " +
         N(m, "/refined/finger_mean_deg/mean", 2) + " deg, the tracker " + N(m, "/tracked/finger_mean_deg/mean", 2) +
         " deg, the tracker with the one-view rays " + N(m, "/tracked_rays/finger_mean_deg/mean", 2) + " deg.";
}

std::string Hands(const Json& m) {
  return "Sampled hands, half of them left, fitted with the default hand, a fitted scale, a calibrated shape and the "
         "true shape (beyond the paper, which names hand size as its main open problem, §5, without numbers). At 5 mm "
         "noise the calibrated hand's error on the 14 unmarked joints is " +
         N(m, "/markers/L5.0mm/calibrated_over_default_unmarked", 2) + " of the default hand's; the true shape's is " +
         N(m, "/markers/L5.0mm/oracle_over_default_unmarked", 2) + ", the best a calibration can reach.";
}

std::string E2eSpeed(const Json& m) {
  return "Whole stereo frames per second: render both views, detect, triangulate, fit. The paper fits in 12 s per "
         "frame; the target here is 60 frames/s. This run: " +
         N(m, "/msaa0/two_workers/frames_per_s", 1) + " frames/s without multisampling and " +
         N(m, "/msaa4/two_workers/frames_per_s", 1) + " with 4x MSAA (two render workers, on a shared machine).";
}

}  // namespace

std::string SectionLead(const std::string& id, const Json& metrics) {
  static const std::map<std::string, std::function<std::string(const Json&)>> leads = {{"fig3", Fig3},
                                                                                       {"fig12", Fig12},
                                                                                       {"fig13", Fig13},
                                                                                       {"noise", Noise},
                                                                                       {"fig15", Fig15},
                                                                                       {"rotations", Rotations},
                                                                                       {"timing", Timing},
                                                                                       {"gestures", Gestures},
                                                                                       {"tracking", Tracking},
                                                                                       {"fig14", Fig14},
                                                                                       {"e2e_accuracy", E2eAccuracy},
                                                                                       {"e2e_gestures", E2eGestures},
                                                                                       {"e2e_tracking", E2eTracking},
                                                                                       {"hands", Hands},
                                                                                       {"e2e_speed", E2eSpeed}};
  const auto it = leads.find(id);
  if (it == leads.end()) return "";
  return it->second(metrics);
}

}  // namespace handfit
