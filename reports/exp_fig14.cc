// Fig. 14 end to end: the nine gestures rendered by the report's rig, detected, triangulated and
// fitted by every method; the refined fit's skeleton over the left image; E(j) end to end.

#include <algorithm>
#include <cmath>
#include <sstream>

#include "hand/pose_io.h"
#include "reports/e2e_common.h"
#include "reports/experiments.h"
#include "reports/gnuplot.h"

namespace handfit {
namespace {

// The overlay of gesture `g`'s refined fit on the left image.
OverlayFigure Fig14Overlay(const FrameView& view, const FitResult& shown, const std::string& gesture, size_t g) {
  const std::string letter = "(" + std::string(1, static_cast<char>('a' + g)) + ") ";
  return FitOverlay(
      view, shown, "fig14/" + gesture + ".png",
      letter + gesture +
          ": fitted skeleton (refined method, in colour) over the true one (thin, white) on the rendered "
          "left image; crosses: detected marker centroids",
      letter + gesture +
          (shown.status == FitStatus::kFailed ? std::string(": the refined fit failed")
                                              : ": refined fit, E = " + FormatNumber(shown.error_rate, 4)));
}

// The 3-D view of the gesture whose refined fit is worst (largest mean finger joint error; a
// failed fit is worst of all).
void KeepWorstCase(const FrameView& view, const FitResult& fit, const E2eFrameErrors& e, const std::string& gesture,
                   double* worst_deg, ExperimentData* d) {
  const double error_deg = fit.status == FitStatus::kFailed ? INFINITY : e.pose.finger_mean_deg;
  if (!d->models.empty() && !(error_deg > *worst_deg)) return;
  *worst_deg = error_deg;
  const std::string how = fit.status == FitStatus::kFailed
                              ? std::string("the refined fit failed (only the truth is drawn)")
                              : "refined fit, mean finger joint error " + FormatNumber(error_deg, 2) + " deg";
  d->models.assign(1, FitCase(view, fit, "fig14_worst",
                              "The worst of the nine gestures end to end: " + gesture + ", " + how +
                                  ". Green: the true skeleton; orange: the fit; spheres in the marker colours: "
                                  "the triangulated markers. Camera-1 frame, seen first from camera 1."));
}

// E(j) of a phase method's fit (E = 0 drawn at 1e-9; a fit without steps as its final E).
DataBlock ErrorSteps(const std::string& title, const FitResult& fit) {
  DataBlock b{title, {"step", "E"}, {}};
  for (size_t j = 0; j < fit.error_rate_per_step.size(); ++j) {
    b.rows.push_back({static_cast<double>(j + 1), std::max(fit.error_rate_per_step[j], 1e-9)});
  }
  if (b.rows.empty()) b.rows.push_back({1, std::max(fit.error_rate, 1e-9)});
  return b;
}

}  // namespace

ExperimentData ComputeFig14(const ExperimentInputs& in) {
  const ExperimentContext& ctx = in.ctx;
  Renderer& renderer = in.RendererOrThrow();
  ExperimentData d;
  const std::vector<std::string> gestures = GestureNames();
  std::vector<DataBlock> steps;  // block index = g * 2 + (0 paper, 1 exact)
  double worst_deg = 0;
  for (size_t g = 0; g < gestures.size(); ++g) {
    const SceneSpec spec = MakeReportScene(ctx.model, PresentedGesture(ctx.model, gestures[g]), ctx.options.seed + g);
    const Rendered r = RenderAndMeasure(renderer, *in.detector, spec);
    d.page["markers_found"].push_back(r.markers.markers_in_cam1.NumPresent());
    FitResult shown;
    E2eFrameErrors shown_errors;
    const MarkerObservations obs = r.markers.Observations();
    for (const E2eVariant& v : E2eVariants(false)) {
      const FitResult fit = FitVariant(in.fitter, v, obs, FitOptions());
      const E2eFrameErrors e = Score(r.scene.truth, fit, r.markers.markers_in_cam1);
      const std::string key = "/" + gestures[g] + "/" + FitMethodName(v.method);
      Record(d.metrics, key + "/E", e.E, 4);
      Record(d.metrics, key + "/finger_mean_deg", e.pose.finger_mean_deg, 2);
      d.metrics[Json::json_pointer(key + "/recognised")] = ClassifyVariant(in.classifier, v, fit, obs).name;
      d.metrics[Json::json_pointer(key + "/status")] = FitStatusName(fit.status);
      if (v.method == FitMethod::kRefined) {
        shown = fit;
        shown_errors = e;
      }
      if (v.method == FitMethod::kPaper || v.method == FitMethod::kExact) {
        steps.push_back(ErrorSteps(FitMethodName(v.method) + " " + gestures[g], fit));
      }
    }
    const FrameView view = ViewOf(r);
    d.overlays.push_back(Fig14Overlay(view, shown, gestures[g], g));
    KeepWorstCase(view, shown, shown_errors, gestures[g], &worst_deg, &d);
  }
  d.series.push_back({"fig15_e2e_error_rate.dat", steps});
  d.page["gestures"] = gestures;
  return d;
}

namespace {

// A failed fit has no pose: its E and joint errors are not measurements.
bool Failed(const Json& metrics, const std::string& key) {
  return metrics.at(Json::json_pointer(key + "/status")).get<std::string>() == "failed";
}

// Fig. 15 end to end, the phase methods' E(j); a failed fit (no steps) is not drawn.
std::string E2eErrorRateScript(const Json& metrics, const std::vector<std::string>& gestures) {
  std::ostringstream p;
  p << "set multiplot layout 1,2 title 'Fig. 15 end to end: E(j) per adjustment step on rendered gestures'\n"
    << "set xlabel 'adjustment step j'\nset ylabel 'E(j)'\nset logscale y\nset format y '10^{%L}'\n"
    << "set key outside right top font ',8'\n";
  for (int m = 0; m < 2; ++m) {
    const std::string method = m == 0 ? "paper" : "exact";
    p << "set title " << GnuplotQuote(method + " method") << "\nplot";
    for (size_t g = 0; g < gestures.size(); ++g) {
      if (Failed(metrics, "/" + gestures[g] + "/" + method)) continue;
      p << " 'data/fig15_e2e_error_rate.dat' index " << 2 * g + m << " using 1:2 with linespoints pt 7 ps 0.5 title "
        << GnuplotQuote(gestures[g]) << ",";
    }
    p << " 0.013 with lines dt 2 lc rgb '#555555' title 'paper 0.013'\n";
  }
  p << "unset multiplot\n";
  return p.str();
}

HtmlTable Fig14Table(const ExperimentData& d, const std::vector<std::string>& gestures) {
  HtmlTable t;
  t.caption =
      "Per gesture, end to end (noise-free rendering): E (Eq. 20) / mean finger joint error (deg) / "
      "recognised as, per method";
  t.header = {"gesture", "markers found"};
  for (FitMethod m : kAllFitMethods) t.header.push_back(FitMethodName(m));
  for (size_t g = 0; g < gestures.size(); ++g) {
    std::vector<std::string> row = {gestures[g], std::to_string(d.page.at("markers_found")[g].get<int>()) + " / 7"};
    for (FitMethod m : kAllFitMethods) {
      const std::string key = "/" + gestures[g] + "/" + FitMethodName(m);
      if (Failed(d.metrics, key)) {
        row.push_back("fit failed (recognised as none)");
        continue;
      }
      row.push_back(Cell(d.metrics, key + "/E", 4) + " / " + Cell(d.metrics, key + "/finger_mean_deg", 2) + " / " +
                    d.metrics.at(Json::json_pointer(key + "/recognised")).get<std::string>());
    }
    t.rows.push_back(row);
  }
  return t;
}

}  // namespace

ReportSection PresentFig14(const ExperimentInputs& in, const ExperimentData& d) {
  ReportSection s;
  s.title = "Fig. 14 - the nine gestures rendered, fitted, skeleton over the left image (end to end)";
  const std::vector<std::string> gestures = d.page.at("gestures").get<std::vector<std::string>>();
  PresentViews(in.ctx, d, &s);
  WriteSeries(in.ctx, d);
  std::string not_drawn;
  for (const std::string& g : gestures) {
    for (const char* method : {"paper", "exact"}) {
      if (Failed(d.metrics, "/" + g + "/" + method))
        not_drawn += (not_drawn.empty() ? "" : ", ") + g + " (" + method + ")";
    }
  }
  s.figures.push_back(
      {RenderGnuplotFigure(in.ctx.Dir(), {"fig15_e2e_error_rate", E2eErrorRateScript(d.metrics, gestures), 1300, 520}),
       "Fig. 15 end to end: E(j) per adjustment step on the rendered, detected and triangulated markers of each "
       "gesture; E = 0 is drawn at 1e-9. Not drawn, their fit failed (a marker it needs was not found): " +
           (not_drawn.empty() ? std::string("none") : not_drawn),
       "Nothing clipped: the log axis covers every E above 1e-9 (E = 0 is drawn at 1e-9)."});
  s.tables.push_back(Fig14Table(d, gestures));
  s.paragraphs.push_back(
      "Each gesture is posed with the wrist at phi = (10, -15, 20) deg, rendered by the default stereo rig "
      "(scenes/rigs/default.json, 640x480) tilted by " +
      FormatNumber(kReportRigElevationDeg, 0) +
      " deg towards the wrist, its markers detected and triangulated (camera-1 frame), and fitted by "
      "every method. The overlay projects the fitted 21 keypoints with the calibration of camera 1.");
  return s;
}

}  // namespace handfit
