#include "gestures/gesture_classifier.h"

#include <cmath>
#include <limits>
#include <set>

#include "core/check.h"
#include "core/palette.h"
#include "core/units.h"
#include "hand/pose_io.h"

namespace handfit {
namespace {

constexpr int kFirstFingerReduced = kRThumbCmcRot;  // 6
// Flexion chains (mcp_flex, pip) in GestureAngles indices: thumb (1, 2), index (4, 5), middle
// (6, 7), ring (9, 10), little (12, 13).
constexpr std::array<std::array<int, 2>, kNumFingers> kFlexionPairs = {{{1, 2}, {4, 5}, {6, 7}, {9, 10}, {12, 13}}};
// The finger (thumb 0 ... little 4) of each GestureAngles index.
constexpr std::array<int, kNumGestureAngles> kAngleFinger = {0, 0, 0, 1, 1, 1, 2, 2, 3, 3, 3, 4, 4, 4};

}  // namespace

GestureAngles GestureAnglesOf(const HandPose& pose) {
  GestureAngles a{};
  const std::array<int, kNumReduced>& to_dof = ReducedToDof();
  for (int i = 0; i < kNumGestureAngles; ++i) a[i] = pose[to_dof[kFirstFingerReduced + i]];
  return a;
}

double GestureDistanceDeg(const GestureAngles& a, const GestureAngles& b, const FingerMask& fingers) {
  double sum_sq = 0.0;
  int terms = 0;
  for (int i = 0; i < kNumGestureAngles; ++i) {
    if (!fingers[kAngleFinger[i]]) continue;
    sum_sq += std::pow(a[i] - b[i], 2);
    ++terms;
  }
  for (size_t f = 0; f < kFlexionPairs.size(); ++f) {
    if (!fingers[f]) continue;
    const auto& pair = kFlexionPairs[f];
    sum_sq += std::pow((a[pair[0]] + a[pair[1]]) - (b[pair[0]] + b[pair[1]]), 2);
    ++terms;
  }
  return terms == 0 ? 0.0 : RadToDeg(std::sqrt(sum_sq / terms));
}

FingerMask MeasuredFingers(const MarkerSet& markers) {
  FingerMask mask{};
  for (int f = 0; f < kNumFingers; ++f) {
    const auto& p = markers.position_mm[kThumbTip + f];
    mask[f] = p.has_value() && p->allFinite();
  }
  return mask;
}

GestureClassifier::GestureClassifier(std::vector<std::string> names, const std::vector<HandPose>& poses,
                                     double rejection_threshold_deg)
    : names_(std::move(names)), rejection_threshold_deg_(rejection_threshold_deg) {
  HANDFIT_CHECK(!names_.empty(), "gesture classifier: no templates");
  HANDFIT_CHECK(names_.size() == poses.size(),
                "gesture classifier: " << names_.size() << " names but " << poses.size() << " poses");
  HANDFIT_CHECK(std::isfinite(rejection_threshold_deg) && rejection_threshold_deg > 0,
                "gesture classifier: rejection threshold " << rejection_threshold_deg << " deg must be positive");
  std::set<std::string> seen;
  for (const std::string& n : names_) {
    HANDFIT_CHECK(n != "none", "gesture classifier: 'none' is reserved for rejected poses");
    HANDFIT_CHECK(seen.insert(n).second, "gesture classifier: duplicate template name " << Quoted(n));
  }
  for (const HandPose& p : poses) {
    HANDFIT_CHECK(p.AllFinite(), "gesture classifier: a template pose is not finite");
    templates_.push_back(GestureAnglesOf(p));
  }
}

GestureClassifier GestureClassifier::FromGestureFiles(const HandModel& model, double rejection_threshold_deg) {
  std::vector<std::string> names = GestureNames();
  std::vector<HandPose> poses;
  for (const std::string& n : names) poses.push_back(LoadGesture(model, n));
  return GestureClassifier(std::move(names), poses, rejection_threshold_deg);
}

GestureMatch GestureClassifier::Classify(const HandPose& pose) const { return Classify(pose, kAllFingersMask); }

GestureMatch GestureClassifier::Classify(const HandPose& pose, const FingerMask& measured) const {
  GestureMatch match;
  match.fingers_used = 0;
  for (bool b : measured) match.fingers_used += b ? 1 : 0;
  if (!pose.AllFinite() || match.fingers_used < kMinGestureFingers) {
    match.distance_deg = match.second_distance_deg = std::numeric_limits<double>::max();
    return match;
  }
  const GestureAngles a = GestureAnglesOf(pose);
  double best = std::numeric_limits<double>::max(), second = best;
  int best_index = -1;
  for (size_t i = 0; i < templates_.size(); ++i) {
    const double d = GestureDistanceDeg(a, templates_[i], measured);
    if (d < best) {
      second = best;
      best = d;
      best_index = static_cast<int>(i);
    } else if (d < second) {
      second = d;
    }
  }
  match.distance_deg = best;
  match.second_distance_deg = templates_.size() > 1 ? second : best;
  if (best <= rejection_threshold_deg_) {
    match.index = best_index;
    match.name = names_[best_index];
  }
  return match;
}

double GestureClassifier::MinTemplateDistanceDeg() const {
  double best = std::numeric_limits<double>::max();
  for (size_t i = 0; i < templates_.size(); ++i) {
    for (size_t j = i + 1; j < templates_.size(); ++j) best = std::min(best, GestureDistanceDeg(templates_[i], templates_[j]));
  }
  return best;
}

ConfusionMatrix::ConfusionMatrix(const std::vector<std::string>& gesture_names) : labels(gesture_names) {
  labels.push_back("none");
  counts.assign(labels.size(), std::vector<int>(labels.size(), 0));
}

void ConfusionMatrix::Add(int truth_index, int predicted_index) {
  const int none = static_cast<int>(labels.size()) - 1;
  HANDFIT_CHECK(truth_index >= -1 && truth_index < none, "confusion matrix: truth index " << truth_index);
  HANDFIT_CHECK(predicted_index >= -1 && predicted_index < none, "confusion matrix: predicted index " << predicted_index);
  counts[truth_index < 0 ? none : truth_index][predicted_index < 0 ? none : predicted_index] += 1;
}

int ConfusionMatrix::Total() const {
  int total = 0;
  for (const auto& row : counts) {
    for (int c : row) total += c;
  }
  return total;
}

double ConfusionMatrix::Accuracy() const {
  const int total = Total();
  if (total == 0) return 0.0;
  int diag = 0;
  for (size_t i = 0; i < counts.size(); ++i) diag += counts[i][i];
  return static_cast<double>(diag) / total;
}

double ConfusionMatrix::GestureAccuracy() const {
  int total = 0, diag = 0;
  for (size_t i = 0; i + 1 < counts.size(); ++i) {
    for (int c : counts[i]) total += c;
    diag += counts[i][i];
  }
  return total == 0 ? 0.0 : static_cast<double>(diag) / total;
}

Json ConfusionMatrix::ToJson() const {
  return Json{{"labels", labels}, {"counts", counts}, {"accuracy", Accuracy()}, {"gesture_accuracy", GestureAccuracy()},
              {"total", Total()}};
}

ConfusionMatrix ConfusionMatrix::FromJson(const Json& json) {
  HANDFIT_CHECK(json.is_object() && json.contains("labels") && json.contains("counts"),
                "confusion matrix: expected an object with labels and counts, got " << ShownJson(json));
  const std::vector<std::string> labels = json.at("labels").get<std::vector<std::string>>();
  HANDFIT_CHECK(!labels.empty() && labels.back() == "none", "confusion matrix: the last label must be 'none'");
  ConfusionMatrix m(std::vector<std::string>(labels.begin(), labels.end() - 1));
  m.counts = json.at("counts").get<std::vector<std::vector<int>>>();
  HANDFIT_CHECK(m.counts.size() == labels.size(), "confusion matrix: " << m.counts.size() << " rows for "
                                                                         << labels.size() << " labels");
  for (const std::vector<int>& row : m.counts) {
    HANDFIT_CHECK(row.size() == labels.size(), "confusion matrix: a row of " << row.size() << " counts for "
                                                                               << labels.size() << " labels");
  }
  return m;
}

}  // namespace handfit
