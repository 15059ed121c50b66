#include "reports/registry.h"

#include <stdexcept>
#include <utility>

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

Experiment Unsplit(const std::string& id, const std::string& title,
                   std::function<ReportSection(const ExperimentInputs&)> run) {
  Experiment e;
  e.id = id;
  e.title = title;
  e.compute = [run = std::move(run)](const ExperimentInputs& in) {
    ExperimentData d;
    d.unsplit = run(in);
    d.metrics = d.unsplit->metrics;
    return d;
  };
  e.present = [](const ExperimentInputs&, const ExperimentData& d) { return *d.unsplit; };
  return e;
}

const std::vector<Experiment>& ReportExperiments() {
  static const std::vector<Experiment> experiments = {
      {"fig3", "Fig. 3", ComputeSolutionFunctions, PresentSolutionFunctions},
      {"fig12", "Fig. 12", ComputeReachableRegion, PresentReachableRegion},
      {"fig13", "Fig. 13", ComputeIkAccuracy, PresentIkAccuracy},
      Unsplit("noise", "Figs. 9-11",
              [](const ExperimentInputs& in) { return RunMarkerNoiseFigures(in.ctx, in.fitter); }),
      {"fig15", "Fig. 15", ComputeErrorRate, PresentErrorRate},
      {"timing", "Timing", ComputeTiming, PresentTiming},
      {"gestures", "Gesture recognition", ComputeGestureRecognition, PresentGestureRecognition},
      Unsplit("tracking", "Tracking",
              [](const ExperimentInputs& in) { return RunTrackingExperiment(in.ctx, in.fitter); }),
      Unsplit("fig14", "Fig. 14 (end to end)",
              [](const ExperimentInputs& in) {
                return RunFig14(in.ctx, in.fitter, in.classifier, in.RendererOrThrow(), *in.detector);
              }),
      Unsplit("e2e_accuracy", "End to end - accuracy",
              [](const ExperimentInputs& in) {
                return RunAccuracy(in.ctx, in.fitter, in.RendererOrThrow(), *in.detector);
              }),
      Unsplit("e2e_gestures", "End to end - gesture recognition",
              [](const ExperimentInputs& in) {
                return RunE2eGestures(in.ctx, in.fitter, in.classifier, in.RendererOrThrow(), *in.detector);
              }),
      Unsplit("e2e_tracking", "End to end - tracking",
              [](const ExperimentInputs& in) {
                return RunE2eTracking(in.ctx, in.fitter, in.RendererOrThrow(), *in.detector);
              }),
      {"hands", "Hands that are not the model", ComputeHands, PresentHands},
      Unsplit("e2e_speed", "End to end - frames per second",
              [](const ExperimentInputs& in) {
                in.RendererOrThrow();
                return RunSpeed(in.ctx, in.fitter);
              }),
  };
  return experiments;
}

std::vector<std::string> ReportExperimentIds() {
  std::vector<std::string> ids;
  for (const Experiment& e : ReportExperiments()) ids.push_back(e.id);
  return ids;
}

}  // namespace handfit
