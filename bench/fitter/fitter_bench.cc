// µs per fit for each method on the same seeded marker sets, with accuracy beside speed and
// the speed ratio to `generic` (measured in the same run); µs per frame of the tracker on a smooth
// sequence, beside refined per frame on the same frames.
//   build-x/bin/fitter_bench [--benchmark_filter=...]   (read the CPU column / cpu_us_per_fit)
// Marker sets: 256 random valid poses (SampleFingerPose + a uniformly random wrist rotation
// and translation), seed 2024, either noise-free or with uniform +-5 mm noise per axis
// (the paper's stereo error, §3.3).

#include <time.h>

#include <algorithm>
#include <climits>
#include <cmath>
#include <map>
#include <optional>
#include <string>
#include <vector>

#include <Eigen/Geometry>
#include <benchmark/benchmark.h>

#include "core/rng.h"
#include "core/units.h"
#include "fitter/fitter.h"
#include "fitter/tracker.h"
#include "hand/kinematics.h"
#include "hand/pose_io.h"

namespace handfit {
namespace {

// Thread CPU time, µs: the machine may be shared, and the targets are per core.
double CpuMicros() {
  timespec ts{};
  clock_gettime(CLOCK_THREAD_CPUTIME_ID, &ts);
  return 1e6 * static_cast<double>(ts.tv_sec) + 1e-3 * static_cast<double>(ts.tv_nsec);
}

constexpr int kNumSets = 256;
constexpr uint64_t kSeed = 2024;

struct Dataset {
  std::vector<HandPose> truth;
  std::vector<MarkerSet> markers;
};

const HandFitter& Fitter() {
  static const HandFitter* fitter = new HandFitter(HandModel());
  return *fitter;
}

const Dataset& Sets(double noise_mm) {
  static std::map<double, Dataset> cache;
  auto it = cache.find(noise_mm);
  if (it != cache.end()) return it->second;
  Dataset d;
  const HandModel& model = Fitter().model();
  for (int i = 0; i < kNumSets; ++i) {
    Rng rng = RngForItem(kSeed, static_cast<uint64_t>(i));
    HandPose pose = SampleFingerPose(model, rng);
    Eigen::Quaterniond q(StandardNormal(rng), StandardNormal(rng), StandardNormal(rng), StandardNormal(rng));
    Eigen::Isometry3d x = Eigen::Isometry3d::Identity();
    x.linear() = q.normalized().toRotationMatrix();
    x.translation() = Eigen::Vector3d(UniformReal(rng, -300, 300), UniformReal(rng, -300, 300), UniformReal(rng, 300, 900));
    pose.SetWorldFromWrist(x);
    const HandKinematics kin = ForwardKinematics(model, pose);
    MarkerSet m;
    for (int k = 0; k < kNumMarkers; ++k) {
      Eigen::Vector3d p = kin.markers[k];
      for (int c = 0; c < 3; ++c) p[c] += noise_mm > 0 ? UniformReal(rng, -noise_mm, noise_mm) : 0.0;
      m.position_mm[k] = p;
    }
    d.truth.push_back(pose);
    d.markers.push_back(m);
  }
  return cache.emplace(noise_mm, std::move(d)).first->second;
}

FitOptions Options(FitMethod method) {
  FitOptions o;
  o.method = method;
  return o;
}

// refined with the nine gestures as finger prior (docs/fitter.md, "Finger prior"), the marker noise
// stated as the sets' per-axis sigma: one least squares per template on top of refined. The sets
// are random poses, so this times the prior's cost, not its benefit (the report measures that).
FitOptions GesturePriorOptions(double noise_mm) {
  FitOptions o = Options(FitMethod::kRefined);
  FingerPrior prior;
  for (const std::string& name : GestureNames()) {
    prior.templates.push_back(LoadGesture(Fitter().model(), name));
    prior.names.push_back(name);
  }
  prior.marker_noise_mm = std::max(noise_mm / std::sqrt(3.0), 0.1);
  o.finger_prior = prior;
  return o;
}

double MicrosPerFit(FitMethod method, double noise_mm) {
  const Dataset& d = Sets(noise_mm);
  const FitOptions options = Options(method);
  const double start = CpuMicros();
  for (const MarkerSet& m : d.markers) benchmark::DoNotOptimize(Fitter().Fit(m, options));
  return (CpuMicros() - start) / kNumSets;
}

double GenericMicros(double noise_mm) {
  static std::map<double, double> cache;
  auto it = cache.find(noise_mm);
  if (it == cache.end()) it = cache.emplace(noise_mm, MicrosPerFit(FitMethod::kGeneric, noise_mm)).first;
  return it->second;
}

void BM_Fit(benchmark::State& state, const FitOptions& options, double noise_mm) {
  const Dataset& d = Sets(noise_mm);
  // Accuracy over all sets (outside the timed loop).
  double wrist_sum = 0, wrist_max = 0, finger_sum = 0, finger_max = 0, e_sum = 0;
  int failures = 0, not_converged = 0;
  for (int i = 0; i < kNumSets; ++i) {
    const FitResult r = Fitter().Fit(d.markers[static_cast<size_t>(i)], options);
    const HandPose& t = d.truth[static_cast<size_t>(i)];
    const double w = RadToDeg(Eigen::AngleAxisd(r.pose.WorldFromWrist().linear().transpose() * t.WorldFromWrist().linear()).angle());
    double f = 0;
    for (int dof = kThumbCmcRot; dof < kNumDofs; ++dof) f = std::max(f, std::abs(RadToDeg(r.pose[dof] - t[dof])));
    wrist_sum += w;
    wrist_max = std::max(wrist_max, w);
    finger_sum += f;
    finger_max = std::max(finger_max, f);
    e_sum += r.error_rate;
    if (r.status == FitStatus::kFailed) ++failures;
    // Non-convergence: the solver gave up, or it settled in a wrong minimum (E > 0.01 where
    // noise-free markers allow E = 0).
    if (!r.converged || (noise_mm == 0.0 && r.error_rate > 0.01)) ++not_converged;
  }
  size_t i = 0;
  const double start = CpuMicros();
  int64_t fits = 0;
  for (auto _ : state) {
    benchmark::DoNotOptimize(Fitter().Fit(d.markers[i], options));
    i = (i + 1) % d.markers.size();
    ++fits;
  }
  const double us = (CpuMicros() - start) / static_cast<double>(fits);
  state.counters["cpu_us_per_fit"] = us;
  state.counters["x_vs_generic"] = GenericMicros(noise_mm) / us;
  state.counters["wrist_err_mean_deg"] = wrist_sum / kNumSets;
  state.counters["wrist_err_max_deg"] = wrist_max;
  state.counters["finger_err_mean_deg"] = finger_sum / kNumSets;  // per fit: the worst of 21 finger DOF
  state.counters["finger_err_max_deg"] = finger_max;
  state.counters["E_mean"] = e_sum / kNumSets;
  state.counters["not_converged_pct"] = 100.0 * not_converged / kNumSets;
  state.counters["failed_pct"] = 100.0 * failures / kNumSets;
}

// A smooth motion of kNumSets frames for the tracker: the reduced parameters eased between two of
// the random poses above (fingers and translation linearly, the rotation by slerp), +-5 mm noise.
const Dataset& Sequence() {
  static const Dataset* sequence = [] {
    auto* d = new Dataset;
    const HandModel& model = Fitter().model();
    const Dataset& poses = Sets(0.0);
    const ReducedPose a = ToReduced(model, poses.truth[0]), b = ToReduced(model, poses.truth[1]);
    const Eigen::Quaterniond qa(poses.truth[0].WorldFromWrist().linear());
    const Eigen::Quaterniond qb(poses.truth[1].WorldFromWrist().linear());
    Rng rng(kSeed + 1);
    for (int i = 0; i < kNumSets; ++i) {
      const double w = 0.5 * (1 - std::cos(kPi * i / (kNumSets - 1)));
      ReducedPose p;
      for (int k = 0; k < kNumReduced; ++k) p[k] = (1 - w) * a[k] + w * b[k];
      HandPose pose = ToFull(model, p);
      Eigen::Isometry3d x = pose.WorldFromWrist();
      x.linear() = qa.slerp(w, qb).toRotationMatrix();
      pose.SetWorldFromWrist(x);
      const HandKinematics kin = ForwardKinematics(model, pose);
      MarkerSet m;
      for (int k = 0; k < kNumMarkers; ++k) {
        Eigen::Vector3d q = kin.markers[k];
        for (int c = 0; c < 3; ++c) q[c] += UniformReal(rng, -5.0, 5.0);
        m.position_mm[k] = q;
      }
      d->truth.push_back(pose);
      d->markers.push_back(m);
    }
    return d;
  }();
  return *sequence;
}

// µs per frame of HandTracker (fitter/tracker.h) on Sequence(), against refined per frame on the
// same frames timed in the same run; mean wrist and finger errors of both. `lag`: none (kNoSmoothing),
// or each frame smoothed over that many later frames (FixedLagSmoother, its time included), with its
// covariance when `sd` (what fit --track --smooth-lag writes).
constexpr int kNoSmoothing = -1;
void BM_Track(benchmark::State& state, MotionModel model, int lag, bool sd) {
  const Dataset& d = Sequence();
  TrackerOptions options;
  options.fit = Options(FitMethod::kRefined);
  options.marker_noise_mm = 5.0 / std::sqrt(3.0);
  options.model = model;
  const auto errors = [&](const HandPose& p, const HandPose& t, double* wrist, double* finger) {
    const Eigen::AngleAxisd relative(p.WorldFromWrist().linear().transpose() * t.WorldFromWrist().linear());
    *wrist += RadToDeg(relative.angle());
    for (int dof = kThumbCmcRot; dof < kNumDofs; ++dof) *finger += std::abs(RadToDeg(p[dof] - t[dof])) / 21.0;
  };
  double wrist = 0, finger = 0, plain_wrist = 0, plain_finger = 0;
  const double plain_start = CpuMicros();
  std::vector<FitResult> plain;
  for (const MarkerSet& m : d.markers) plain.push_back(Fitter().Fit(m, options.fit));
  const double plain_us = (CpuMicros() - plain_start) / kNumSets;
  double us = 0;
  int64_t frames = 0;
  for (auto _ : state) {
    HandTracker tracker(Fitter(), options);
    std::optional<FixedLagSmoother> smoother;
    if (lag != kNoSmoothing) smoother.emplace(Fitter().model(), lag, sd);
    std::vector<HandPose> poses;
    const double start = CpuMicros();
    for (const MarkerSet& m : d.markers) {
      TrackedFrame frame;
      const FitResult r = tracker.Track(m, smoother ? &frame : nullptr);
      if (!smoother) {
        poses.push_back(r.pose);
      } else if (r.status == FitStatus::kFailed) {
        for (const FixedLagSmoother::Released& p : smoother->Flush()) poses.push_back(p.pose);
        poses.push_back(r.pose);
      } else {
        for (const FixedLagSmoother::Released& p : smoother->Add(frame)) poses.push_back(p.pose);
      }
    }
    if (smoother) {
      for (const FixedLagSmoother::Released& p : smoother->Flush()) poses.push_back(p.pose);
    }
    us += CpuMicros() - start;
    frames += kNumSets;
    wrist = finger = plain_wrist = plain_finger = 0;
    for (size_t i = 0; i < d.markers.size(); ++i) {
      errors(poses[i], d.truth[i], &wrist, &finger);
      errors(plain[i].pose, d.truth[i], &plain_wrist, &plain_finger);
    }
  }
  state.counters["cpu_us_per_frame"] = us / static_cast<double>(frames);
  state.counters["refined_cpu_us_per_frame"] = plain_us;
  state.counters["wrist_err_mean_deg"] = wrist / kNumSets;
  state.counters["refined_wrist_err_mean_deg"] = plain_wrist / kNumSets;
  state.counters["finger_err_mean_deg"] = finger / kNumSets;
  state.counters["refined_finger_err_mean_deg"] = plain_finger / kNumSets;
}

void RegisterAll() {
  for (double noise : {0.0, 5.0}) {
    const std::string suffix = noise == 0.0 ? "/noise_free" : "/noise_5mm";
    for (FitMethod m : kAllFitMethods) {
      const std::string name = "Fit/" + FitMethodName(m) + suffix;
      benchmark::RegisterBenchmark(name.c_str(), BM_Fit, Options(m), noise)->Unit(benchmark::kMicrosecond);
    }
    const std::string prior_name = "Fit/refined_gesture_prior" + suffix;
    benchmark::RegisterBenchmark(prior_name.c_str(), BM_Fit, GesturePriorOptions(noise), noise)
        ->Unit(benchmark::kMicrosecond);
  }
  for (MotionModel m :
       {MotionModel::kRandomWalk, MotionModel::kConstantVelocity, MotionModel::kConstantVelocityWrist}) {
    struct Variant {
      const char* suffix;
      int lag;
      bool sd;
    };
    for (const Variant& v : {Variant{"", kNoSmoothing, false}, Variant{"/lag_5", 5, false},
                             Variant{"/lag_5_sd", 5, true}, Variant{"/smoothed", INT_MAX, false}}) {
      const std::string name = "Track/" + MotionModelName(m) + "/noise_5mm" + v.suffix;
      benchmark::RegisterBenchmark(name.c_str(), BM_Track, m, v.lag, v.sd)->Unit(benchmark::kMillisecond);
    }
  }
}

}  // namespace
}  // namespace handfit

int main(int argc, char** argv) {
  handfit::RegisterAll();
  benchmark::Initialize(&argc, argv);
  if (benchmark::ReportUnrecognizedArguments(argc, argv)) return 1;
  benchmark::RunSpecifiedBenchmarks();
  benchmark::Shutdown();
  return 0;
}
