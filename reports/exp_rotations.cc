// The nine gestures under random rigid motions, per method: whether a fit depends on the frame
// the markers are given in, and where the paper's wrist search fails on the gestures themselves
// (docs/fitter.md, "Frame independence" and "Where the paper's wrist fails").

#include <algorithm>
#include <cmath>
#include <optional>

#include "core/units.h"
#include "fitter/paper_alignment.h"
#include "hand/kinematics.h"
#include "hand/pose_io.h"
#include "reports/experiments.h"
#include "reports/registry.h"
#include "reports/stats.h"
#include "scenes/pose_sampling.h"

namespace handfit {
namespace {

// A uniformly random rotation (quaternion from four normals) and a translation in a 1 m cube.
Eigen::Isometry3d RandomMotion(Rng& rng) {
  Eigen::Quaterniond q(StandardNormal(rng), StandardNormal(rng), StandardNormal(rng), StandardNormal(rng));
  q.normalize();
  Eigen::Isometry3d x = Eigen::Isometry3d::Identity();
  x.linear() = q.toRotationMatrix();
  x.translation() =
      Eigen::Vector3d(UniformReal(rng, -500, 500), UniformReal(rng, -500, 500), UniformReal(rng, -500, 500));
  return x;
}

MarkerSet Moved(const MarkerSet& markers, const Eigen::Isometry3d& motion) {
  MarkerSet out = markers;
  for (auto& p : out.position_mm) {
    if (p) p = motion * *p;
  }
  return out;
}

// The 3-D view: the fit with the largest fingertip error over every gesture, method and motion (a
// failed fit is worst of all), moved back to the gesture's frame.
struct WorstRotationFit {
  double tip_mm = -INFINITY;
  SkeletonCase c;
};
void OfferWorstRotationFit(const Keypoints3d& truth, const MarkerSet& markers, const FitResult& fit,
                           const Keypoints3d& back, double tip_mm, const std::string& what, WorstRotationFit* shown) {
  const double error = fit.status == FitStatus::kFailed ? INFINITY : tip_mm;
  if (!shown->c.name.empty() && !(error > shown->tip_mm)) return;
  shown->tip_mm = error;
  shown->c.name = "rotations_worst";
  shown->c.frame = CaseFrame::kWorld;
  shown->c.truth_mm = truth;
  shown->c.fits_mm = {fit.status == FitStatus::kFailed ? std::nullopt : std::optional(back)};
  shown->c.markers_mm = markers.position_mm;
  shown->c.caption =
      "The worst fit under the rigid motions (the largest fingertip error over every gesture, method and motion): " +
      what +
      (fit.status == FitStatus::kFailed ? std::string(", the fit failed (only the truth is drawn)")
                                        : ", largest fingertip error " + FormatNumber(tip_mm, 1) + " mm") +
      ". Green: the true skeleton; orange: the fit, moved back by the inverse motion; spheres in the marker colours: "
      "the noise-free markers. The gesture's wrist frame, seen first from the palm side, fingers up.";
}

// One gesture and one method over the motions: E, the fingertip error against the truth, the
// keypoints' largest spread from the first motion's fit (moved back), the wrist error.
void GestureUnderMotions(const ExperimentInputs& in, const std::string& gesture, FitMethod method, int motions,
                         ExperimentData* d, WorstRotationFit* shown) {
  const HandPose truth = LoadGesture(in.ctx.model, gesture);
  const HandKinematics kin = ForwardKinematics(in.ctx.model, truth);
  const MarkerSet markers = MarkersOf(in.ctx.model, truth);
  FitOptions options;
  options.method = method;
  options.record_error_steps = false;
  Rng rng = RngForItem(in.ctx.options.seed ^ 0x2101, 0);  // the same motions for every gesture and method
  std::vector<double> e, tip_mm, wrist_deg;
  double spread_mm = 0.0, ok = 0.0;
  std::optional<std::array<Eigen::Vector3d, kNumKeypoints>> first;
  for (int k = 0; k < motions; ++k) {
    const Eigen::Isometry3d motion = RandomMotion(rng);
    const FitResult fit = in.fitter.Fit(Moved(markers, motion), options);
    std::array<Eigen::Vector3d, kNumKeypoints> back;
    double worst_tip = 0.0;
    for (int p = 0; p < kNumKeypoints; ++p) back[p] = motion.inverse() * fit.keypoints[p];
    for (Finger f : kAllFingers)
      worst_tip = std::max(worst_tip, (back[TipKeypoint(f)] - kin.keypoints[TipKeypoint(f)]).norm());
    if (!first) first = back;
    for (int p = 0; p < kNumKeypoints; ++p) spread_mm = std::max(spread_mm, (back[p] - (*first)[p]).norm());
    const Eigen::Matrix3d fitted = motion.linear().transpose() * fit.pose.WorldFromWrist().linear();
    wrist_deg.push_back(RadToDeg(Eigen::AngleAxisd(truth.WorldFromWrist().linear().transpose() * fitted).angle()));
    e.push_back(fit.error_rate);
    tip_mm.push_back(worst_tip);
    ok += fit.error_rate <= 0.013 ? 1.0 : 0.0;
    OfferWorstRotationFit(kin.keypoints, markers, fit, back, worst_tip,
                          FitMethodName(method) + ", " + gesture + ", motion " + std::to_string(k + 1), shown);
  }
  const std::string key = "/" + FitMethodName(method) + "/" + gesture;
  d->metrics[Json::json_pointer(key + "/E")] = SummaryToJson(Summarize(e));
  d->metrics[Json::json_pointer(key + "/worst_tip_mm")] = SummaryToJson(Summarize(tip_mm));
  d->metrics[Json::json_pointer(key + "/wrist_deg")] = SummaryToJson(Summarize(wrist_deg));
  d->metrics[Json::json_pointer(key + "/keypoint_spread_mm")] = spread_mm;
  d->metrics[Json::json_pointer(key + "/fraction_E_at_most_0.013")] = ok / motions;
}

// The paper's alignment measure U (Eq. 13) at the true wrist and at the wrist the paper's search
// found: when U is lower at the found wrist, the measure itself prefers the wrong orientation.
void AlignmentAtTruthAndFit(const ExperimentInputs& in, const std::string& gesture, ExperimentData* d) {
  const HandPose truth = LoadGesture(in.ctx.model, gesture);
  const MarkerSet markers = MarkersOf(in.ctx.model, truth);
  FitOptions options;
  options.method = FitMethod::kPaper;
  const FitResult fit = in.fitter.Fit(markers, options);
  const std::string key = "/paper_alignment/" + gesture;
  d->metrics[Json::json_pointer(key + "/U_at_truth")] =
      PaperAlignmentMeasure(in.ctx.model, markers, truth.WorldFromWrist().linear());
  d->metrics[Json::json_pointer(key + "/U_at_fit")] =
      PaperAlignmentMeasure(in.ctx.model, markers, fit.pose.WorldFromWrist().linear());
}

}  // namespace

ExperimentData ComputeRotations(const ExperimentInputs& in) {
  const int motions = in.ctx.options.quick ? 10 : 100;
  ExperimentData d;
  d.page["gestures"] = GestureNames();
  d.page["motions"] = motions;
  WorstRotationFit shown;
  for (FitMethod m : kAllFitMethods) {
    for (const std::string& g : GestureNames()) GestureUnderMotions(in, g, m, motions, &d, &shown);
  }
  for (const std::string& g : GestureNames()) AlignmentAtTruthAndFit(in, g, &d);
  if (!shown.c.name.empty()) d.models.push_back(shown.c);
  return d;
}

namespace {

HtmlTable RotationTable(const ExperimentData& d, const std::vector<std::string>& gestures) {
  HtmlTable t;
  t.caption =
      "Noise-free markers of each gesture under random rigid motions: E (Eq. 20) median / max, the "
      "largest fingertip error against the truth (mm, max), the keypoints' largest spread between "
      "motions (mm, after moving back: 0 for a frame-independent method)";
  t.header = {"gesture"};
  for (FitMethod m : kAllFitMethods) {
    t.header.push_back(FitMethodName(m) + ": E");
    t.header.push_back(FitMethodName(m) + ": tip / spread mm");
  }
  for (const std::string& g : gestures) {
    std::vector<std::string> row = {g};
    for (FitMethod m : kAllFitMethods) {
      const std::string key = "/" + FitMethodName(m) + "/" + g;
      row.push_back(Cell(d.metrics, key + "/E/median", 4) + " / " + Cell(d.metrics, key + "/E/max", 4));
      row.push_back(Cell(d.metrics, key + "/worst_tip_mm/max", 1) + " / " +
                    Cell(d.metrics, key + "/keypoint_spread_mm", 4));
    }
    t.rows.push_back(row);
  }
  return t;
}

HtmlTable AlignmentTable(const ExperimentData& d, const std::vector<std::string>& gestures) {
  HtmlTable t;
  t.caption =
      "paper: the alignment measure U (Eq. 13) at the true wrist and at the wrist its search found, the "
      "wrist error and E (Fig. 15's target: E 0.013); U lower at the found wrist than at the truth means "
      "the measure, not the search, prefers the wrong orientation";
  t.header = {"gesture", "U at the truth", "U at the fit", "wrist error deg (median)", "E (median)", "E <= 0.013"};
  for (const std::string& g : gestures) {
    const std::string a = "/paper_alignment/" + g, p = "/paper/" + g;
    t.rows.push_back({g, Cell(d.metrics, a + "/U_at_truth", 4), Cell(d.metrics, a + "/U_at_fit", 4),
                      Cell(d.metrics, p + "/wrist_deg/median", 1), Cell(d.metrics, p + "/E/median", 4),
                      Cell(d.metrics, p + "/fraction_E_at_most_0.013", 2)});
  }
  return t;
}

}  // namespace

ReportSection PresentRotations(const ExperimentInputs& in, const ExperimentData& d) {
  ReportSection s;
  s.title = "Gestures under rigid motions - frame independence, and the paper's wrist on the gestures";
  PresentViews(in.ctx, d, &s);
  const std::vector<std::string> gestures = d.page.at("gestures").get<std::vector<std::string>>();
  s.paragraphs.push_back(
      "Each gesture's noise-free markers moved by " + std::to_string(d.page.at("motions").get<int>()) +
      " uniformly random rigid motions (rotation uniform on SO(3), translation within 500 mm) and fitted by every "
      "method. paper, exact and refined give the same fit, moved, under every motion (spread 0 to rounding): "
      "their wrist decisions are taken in a frame the markers define. generic starts from a fixed pose in the "
      "input frame, the naive baseline, and depends on it.");
  s.tables.push_back(RotationTable(d, gestures));
  s.paragraphs.push_back(
      "Where the paper's wrist fails (docs/fitter.md): U measures how far each measured fingertip lies from its "
      "finger's flexion plane in the initial model, whose fingers have no abduction. The tips of spread fingers "
      "(open, four, three) lie off those planes at the true wrist, so U is higher there than at a wrist rolled "
      "about a-b, and the search, which finds U's minimum, finds the wrong wrist: the measure, not the search, "
      "fails. A straight finger's tip lies along the finger, so a roll about it moves the tip out of its plane "
      "only to second order, which leaves U nearly flat along that roll.");
  s.tables.push_back(AlignmentTable(d, gestures));
  return s;
}

}  // namespace handfit
