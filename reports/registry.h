#pragma once
// The report's experiments as units, and the one registry the driver (reports/report.cc) runs.
//
// An experiment is one section of the page in two steps:
//   compute(inputs) -> ExperimentData   runs its trials and returns plain data: every number of the
//                                       section in `metrics` (metrics.json) and the series its
//                                       figures plot. It writes no file and formats no text.
//   present(inputs, data) -> ReportSection
//                                       writes the series under DIR/data/, renders the figures
//                                       (reports/gnuplot.h) and builds the tables and paragraphs
//                                       from `data` alone (cells through Cell(), so a table and
//                                       metrics.json cannot disagree).
// The driver runs compute then present for every selected experiment in registry order; a throw
// in either becomes a failed section, and the others still run.
//
// Adding an experiment:
//   1. In a reports/exp_*.cc file, write `ExperimentData ComputeX(const ExperimentInputs&)` and
//      `ReportSection PresentX(const ExperimentInputs&, const ExperimentData&)` (keep each step's
//      functions under ~80 lines: one per table or figure), and declare the two in
//      reports/experiments.h.
//   2. Add `{"x", "Title", ComputeX, PresentX}` to ReportExperiments() in reports/registry.cc, at
//      its place on the page. Its id is the metrics.json key, the HTML anchor and the `--only` name.
//   3. Optionally a target row in reports/targets.cc (CollectTargets reads the metrics by pointer)
//      and regression bounds in tests/reports/report_thresholds.json (tests/reports/make_thresholds.py).
//   4. A paragraph for it in docs/reports.md.

#include <functional>
#include <string>
#include <vector>

#include "core/json_io.h"
#include "fitter/fitter.h"
#include "gestures/gesture_classifier.h"
#include "renderer/renderer.h"
#include "reports/gnuplot.h"
#include "reports/html_writer.h"
#include "reports/metrics.h"
#include "reports/report_options.h"
#include "reports/skeleton_model.h"
#include "reports/skeleton_overlay.h"
#include "vision/marker_detection.h"

namespace handfit {

// What every experiment is given: the run's context (model, options, output folder, progress log),
// one fitter of the model, the gesture classifier, and for the end-to-end experiments one OSMesa
// renderer and marker detector (renderer is null when no OSMesa context can be made: those
// experiments then fail with that reason).
struct ExperimentInputs {
  const ExperimentContext& ctx;
  const HandFitter& fitter;
  const GestureClassifier& classifier;
  Renderer* renderer = nullptr;
  const MarkerDetector* detector = nullptr;
  // The renderer and detector; throws std::runtime_error when OSMesa is not available.
  Renderer& RendererOrThrow() const;
};

// A data file of a figure: DIR/data/<file>, its blocks selected with gnuplot's `index`.
struct DataSeries {
  std::string file;
  std::vector<DataBlock> blocks;
};

// The plain result of a compute step.
struct ExperimentData {
  Json metrics = Json::object();   // every number of the section, by JSON pointer (metrics.json)
  Json page = Json::object();      // what the page shows besides, not part of metrics.json
  std::vector<DataSeries> series;  // what its figures plot
  std::vector<OverlayFigure> overlays;  // the images its figures draw on, and what they draw
  std::vector<AnimationFigure> animations;  // animated figures, the same way
  std::vector<SkeletonCase> models;         // chosen cases for the 3-D view
  // The series named `file`; throws std::out_of_range naming it when there is none.
  const DataSeries& Series(const std::string& file) const;
};

struct Experiment {
  std::string id;     // metrics.json key, HTML anchor, --only name
  std::string title;  // the section's heading
  std::function<ExperimentData(const ExperimentInputs&)> compute;
  std::function<ReportSection(const ExperimentInputs&, const ExperimentData&)> present;
};

// Every experiment, in page order.
const std::vector<Experiment>& ReportExperiments();

// The ids of ReportExperiments(), in page order.
std::vector<std::string> ReportExperimentIds();

// Writes every series of `data` under DIR/data/ (reports/gnuplot.h WriteDataFile).
void WriteSeries(const ExperimentContext& ctx, const ExperimentData& data);

// Writes the overlays and animations of `data` (the pictures of `section`, in that order) and its
// chosen cases (DIR/models/*.glb, the 3-D views of `section`).
void PresentViews(const ExperimentContext& ctx, const ExperimentData& data, ReportSection* section);

}  // namespace handfit
