// End to end, frames per second: whole stereo frames (render both views, detect, triangulate, fit)
// through the threaded pipeline (scenes/stereo_pipeline.h), per renderer configuration.

#include "core/units.h"
#include "reports/e2e_common.h"
#include "reports/experiments.h"

namespace handfit {
namespace {

constexpr double kTargetFps = 60.0;

struct SpeedConfig {
  int msaa, workers;
  bool per_pixel_lighting;  // the per-pixel lighting baseline (RendererOptions::lighting_per_pixel)
  bool triangle_spheres;    // the icosphere-marker baseline (RendererOptions::spheres_as_triangles)
  std::string Key() const {
    return "/msaa" + std::to_string(msaa) + (workers == 1 ? "/one_worker" : "/two_workers") +
           (per_pixel_lighting ? "_lit_per_pixel" : "") + (triangle_spheres ? "_icosphere_markers" : "");
  }
};

const std::vector<SpeedConfig>& SpeedConfigs() {
  static const std::vector<SpeedConfig> configs = {{0, 1, false, false}, {0, 2, false, false}, {4, 1, false, false},
                                                   {4, 2, false, false}, {4, 2, false, true},  {4, 2, true, true}};
  return configs;
}

// `frames` frames (after 3 of warm-up: mesh cache, GL buffers) through one pipeline configuration.
void MeasureConfig(const ExperimentContext& ctx, const HandFitter& fitter, const SpeedConfig& config, int frames,
                   Json& m) {
  PipelineOptions po;
  po.render_workers = config.workers;
  po.renderer.lighting_per_pixel = config.per_pixel_lighting;
  po.renderer.spheres_as_triangles = config.triangle_spheres;
  StereoPipeline pipeline(po);
  FitOptions o;
  o.method = FitMethod::kRefined;
  o.record_error_steps = false;
  StageTimes sum;
  int complete = 0;
  const auto run_frame = [&](int i, bool record) {
    Rng rng = RngForItem(ctx.options.seed ^ 0x5eed, static_cast<uint64_t>(i));
    SceneSpec spec = MakeReportScene(ctx.model, SampleTestPose(ctx.model, rng, DegToRad(15)), i);
    spec.msaa_samples = config.msaa;
    const StereoFrame f = pipeline.Run(spec, fitter, o);
    if (!record) return;
    if (f.markers.markers_in_cam1.Complete()) ++complete;
    sum += f.times;
  };
  for (int i = 0; i < 3; ++i) run_frame(i, false);
  for (int i = 0; i < frames; ++i) run_frame(i, true);
  const std::string k = config.Key();
  const double n = frames;
  const double fps = n / sum.total_s;
  m[Json::json_pointer(k + "/target_met")] = fps >= kTargetFps;
  Record(m, k + "/pose_ms", 1e3 * sum.pose_s / n, 2);
  Record(m, k + "/render_ms", 1e3 * sum.render_s / n, 2);
  Record(m, k + "/detect_ms", 1e3 * sum.detect_s / n, 2);
  Record(m, k + "/triangulate_ms", 1e3 * sum.triangulate_s / n, 3);
  Record(m, k + "/fit_ms", 1e3 * sum.fit_s / n, 3);
  Record(m, k + "/total_ms", 1e3 * sum.total_s / n, 2);
  Record(m, k + "/frames_per_s", fps, 1);
  Record(m, k + "/complete_fraction", complete / n, 2);
}

}  // namespace

ExperimentData ComputeE2eSpeed(const ExperimentInputs& in) {
  in.RendererOrThrow();  // the pipeline makes its own renderers; this one says whether OSMesa works
  ExperimentData d;
  const int frames = in.ctx.options.quick ? 20 : 100;
  for (const SpeedConfig& config : SpeedConfigs()) {
    in.ctx.log.Line("e2e speed: msaa " + std::to_string(config.msaa) + ", " + std::to_string(config.workers) +
                    " render worker(s)" + (config.per_pixel_lighting ? ", lit per pixel" : "") +
                    (config.triangle_spheres ? ", icosphere markers" : ""));
    MeasureConfig(in.ctx, in.fitter, config, frames, d.metrics);
  }
  d.page["frames"] = frames;
  return d;
}

ReportSection PresentE2eSpeed(const ExperimentInputs&, const ExperimentData& d) {
  ReportSection s;
  s.title = "End to end - whole stereo frames per second (render both views, detect, triangulate, fit)";
  const Json& m = d.metrics;
  HtmlTable t;
  t.caption =
      "Mean wall time per stage (ms) and frames per second, 640x480, the report's rig (the default scene "
      "seen from " +
      FormatNumber(kReportRigElevationDeg, 0) + " deg elevation), refined fit, " +
      std::to_string(d.page.at("frames").get<int>()) +
      " frames per row; target >= 60 frames/s. The accuracy "
      "and recognition sections render with 4x MSAA (the default scene)";
  t.header = {
      "MSAA samples",        "render workers", "lighting", "marker spheres", "pose mesh", "render (both views)",
      "detect (both views)", "triangulate",    "fit",      "total",          "frames/s",  "frames with 7/7 markers",
      "target 60 frames/s"};
  for (const SpeedConfig& config : SpeedConfigs()) {
    const std::string k = config.Key();
    const bool met = m.at(Json::json_pointer(k + "/target_met")).get<bool>();
    t.rows.push_back({std::to_string(config.msaa), std::to_string(config.workers),
                      config.per_pixel_lighting ? "per pixel (before)" : "per vertex",
                      config.triangle_spheres ? "icospheres (before)" : "exact", Cell(m, k + "/pose_ms", 2),
                      Cell(m, k + "/render_ms", 2), Cell(m, k + "/detect_ms", 2), Cell(m, k + "/triangulate_ms", 3),
                      Cell(m, k + "/fit_ms", 3), Cell(m, k + "/total_ms", 2), Cell(m, k + "/frames_per_s", 1),
                      Cell(m, k + "/complete_fraction", 2), met ? "met" : "missed"});
    t.row_classes.push_back(met ? "met" : "missed");
  }
  s.tables.push_back(t);
  s.paragraphs.push_back(
      "Sequential frames on this machine (see the header; the machine is shared, so these are measured under "
      "whatever load it had), measured while nothing else of the report runs. With two workers the right view is "
      "rendered and detected on a second thread with its own OSMesa context; both contexts share llvmpipe's "
      "rasteriser threads, which already use both cores, so the two renders overlap only partly. MSAA 0 renders "
      "without multisampling (what a real-time user would pick); MSAA 4 is the default scene that the accuracy "
      "sections use. The lighting is evaluated per vertex and the marker spheres are ray-cast exactly "
      "(docs/renderer.md); the last two rows draw the markers as 1280-triangle icospheres, the last one also lit "
      "per pixel: baselines measured in the same run. bench/reports/e2e_bench.cc measures the same pipeline with "
      "Google Benchmark.");
  return s;
}

}  // namespace handfit
