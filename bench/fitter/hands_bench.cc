// Hands that are not the model: the time of a subject calibration (fitter/calibration.h) from a
// 200-frame range of motion, and the per-frame cost of fitting with a calibrated hand against the
// default hand on the same markers (measured in the same run; the target is at most 1.2x).
//   build/bin/hands_bench [--benchmark_filter=...]   (read cpu_s / cpu_us_per_fit and the ratio)
// Markers: a hand drawn from the shape sampler (seed 7), 1 mm Gaussian noise per coordinate; the
// range of motion starts with its flat-hand hold, which the calibration is told of.

#include <time.h>
#include <vector>

#include <benchmark/benchmark.h>

#include "core/rng.h"
#include "core/units.h"
#include "fitter/calibration.h"
#include "fitter/fitter.h"
#include "hand/hand_shape_sampler.h"
#include "hand/kinematics.h"
#include "hand/range_of_motion.h"

namespace handfit {
namespace {

// Thread CPU time, s: the machine may be shared, and the targets are per core.
double CpuSeconds() {
  timespec ts{};
  clock_gettime(CLOCK_THREAD_CPUTIME_ID, &ts);
  return static_cast<double>(ts.tv_sec) + 1e-9 * static_cast<double>(ts.tv_nsec);
}

constexpr double kNoiseMm = 1.0;

const HandShape& Subject() {
  static const HandShape shape = [] {
    Rng rng(7);
    return SampleHandShape(rng).shape;
  }();
  return shape;
}

MarkerSet Noisy(const HandModel& model, const HandPose& pose, Rng& rng) {
  const HandKinematics kin = ForwardKinematics(model, pose);
  MarkerSet m;
  for (int i = 0; i < kNumMarkers; ++i) {
    m.position_mm[i] =
        kin.markers[i] + kNoiseMm * Eigen::Vector3d(StandardNormal(rng), StandardNormal(rng), StandardNormal(rng));
  }
  return m;
}

const std::vector<MarkerSet>& RangeOfMotionFrames(int frames) {
  static std::vector<MarkerSet> out;
  if (static_cast<int>(out.size()) == frames) return out;
  out.clear();
  const HandModel model(Subject());
  RangeOfMotionOptions options;
  options.frames = frames;
  Rng rng(11);
  for (const HandPose& pose : RangeOfMotionSequence(model, options, rng)) out.push_back(Noisy(model, pose, rng));
  return out;
}

void BM_Calibrate(benchmark::State& state) {
  const std::vector<MarkerSet>& frames = RangeOfMotionFrames(static_cast<int>(state.range(0)));
  CalibrationOptions options;
  options.marker_noise_mm = kNoiseMm;
  options.flat_frames = RangeOfMotionOptions().flat_frames;
  SampledShapePopulation();  // the prior, built once per process, outside the timing
  double cpu = 0.0;
  int runs = 0, iterations = 0;
  bool converged = true;
  for (auto _ : state) {
    const double start = CpuSeconds();
    const CalibrationResult r = CalibrateHandShape(frames, options);
    cpu += CpuSeconds() - start;
    ++runs;
    iterations = r.iterations;
    converged = converged && r.converged;
    benchmark::DoNotOptimize(r);
  }
  state.counters["cpu_s"] = cpu / runs;
  state.counters["solver_iterations"] = iterations;
  state.counters["converged"] = converged;
}

// Refined fits of the same 256 marker sets of the subject with `fitter`, CPU us per fit.
double MicrosPerFit(const HandFitter& fitter, const std::vector<MarkerSet>& sets) {
  FitOptions options;
  options.method = FitMethod::kRefined;
  options.record_error_steps = false;
  const double start = CpuSeconds();
  for (const MarkerSet& m : sets) benchmark::DoNotOptimize(fitter.Fit(m, options));
  return 1e6 * (CpuSeconds() - start) / static_cast<double>(sets.size());
}

void BM_FitCalibratedVsDefault(benchmark::State& state) {
  const HandModel model(Subject());
  Rng rng(13);
  std::vector<MarkerSet> sets;
  for (int i = 0; i < 256; ++i) {
    HandPose pose = SampleFingerPose(model, rng);
    pose[kWristTz] = 450;
    pose[kWristRx] = UniformReal(rng, -kPi, kPi);
    pose[kWristRy] = UniformReal(rng, -1.4, 1.4);
    sets.push_back(Noisy(model, pose, rng));
  }
  CalibrationOptions options;
  options.marker_noise_mm = kNoiseMm;
  options.flat_frames = RangeOfMotionOptions().flat_frames;
  const HandFitter fitter_default{HandModel()};
  const HandFitter fitter_calibrated{HandModel(CalibrateHandShape(RangeOfMotionFrames(200), options).shape)};
  double default_us = 0.0, calibrated_us = 0.0;
  int rounds = 0;
  for (auto _ : state) {  // interleaved, so both see the same machine
    default_us += MicrosPerFit(fitter_default, sets);
    calibrated_us += MicrosPerFit(fitter_calibrated, sets);
    ++rounds;
  }
  state.counters["default_cpu_us_per_fit"] = default_us / rounds;
  state.counters["calibrated_cpu_us_per_fit"] = calibrated_us / rounds;
  state.counters["ratio"] = calibrated_us / default_us;
}

BENCHMARK(BM_Calibrate)->Arg(200)->Unit(benchmark::kMillisecond)->Iterations(5);
BENCHMARK(BM_FitCalibratedVsDefault)->Unit(benchmark::kMillisecond)->Iterations(10);

}  // namespace
}  // namespace handfit

BENCHMARK_MAIN();
