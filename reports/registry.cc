#include "reports/registry.h"

#include <stdexcept>

#include "reports/e2e_experiments.h"
#include "reports/experiments.h"

namespace handfit {

Renderer& ExperimentInputs::RendererOrThrow() const {
  if (renderer == nullptr || detector == nullptr) {
    throw std::runtime_error("OSMesa is not available on this machine");
  }
  return *renderer;
}

const DataSeries& ExperimentData::Series(const std::string& file) const {
  for (const DataSeries& s : series) {
    if (s.file == file) return s;
  }
  throw std::out_of_range("experiment data has no series '" + file + "'");
}

void WriteSeries(const ExperimentContext& ctx, const ExperimentData& data) {
  for (const DataSeries& s : data.series) WriteDataFile(ctx.DataPath(s.file), s.blocks);
}

void PresentViews(const ExperimentContext& ctx, const ExperimentData& data, ReportSection* section) {
  for (const OverlayFigure& f : data.overlays) {
    WriteOverlayFigure(ctx.Dir(), f);
    section->views.push_back({f.png, f.caption, kWholeView});
  }
  for (const AnimationFigure& a : data.animations) {
    const std::string clipping = WriteAnimationFigure(ctx.Dir(), a);
    section->views.push_back({a.webp, a.caption, clipping});
  }
  for (const SkeletonCase& c : data.models) section->models.push_back(WriteSkeletonCase(ctx.Dir(), c));
}

const std::vector<Experiment>& ReportExperiments() {
  static const std::vector<Experiment> experiments = {
      {"fig3", "Fig. 3", ComputeSolutionFunctions, PresentSolutionFunctions},
      {"fig12", "Fig. 12", ComputeReachableRegion, PresentReachableRegion},
      {"fig13", "Fig. 13", ComputeIkAccuracy, PresentIkAccuracy},
      {"noise", "Figs. 9-11", ComputeNoise, PresentNoise},
      {"fig15", "Fig. 15", ComputeErrorRate, PresentErrorRate},
      {"rotations", "Gestures under rigid motions", ComputeRotations, PresentRotations},
      {"timing", "Timing", ComputeTiming, PresentTiming},
      {"gestures", "Gesture recognition", ComputeGestureRecognition, PresentGestureRecognition},
      {"tracking", "Tracking", ComputeTracking, PresentTracking},
      {"fig14", "Fig. 14 (end to end)", ComputeFig14, PresentFig14},
      {"e2e_accuracy", "End to end - accuracy", ComputeE2eAccuracy, PresentE2eAccuracy},
      {"e2e_gestures", "End to end - gesture recognition", ComputeE2eGestures, PresentE2eGestures},
      {"e2e_tracking", "End to end - tracking", ComputeE2eTracking, PresentE2eTracking},
      {"hands", "Hands that are not the model", ComputeHands, PresentHands},
      {"e2e_speed", "End to end - frames per second", ComputeE2eSpeed, PresentE2eSpeed},
  };
  return experiments;
}

std::vector<std::string> ReportExperimentIds() {
  std::vector<std::string> ids;
  for (const Experiment& e : ReportExperiments()) ids.push_back(e.id);
  return ids;
}

}  // namespace handfit
