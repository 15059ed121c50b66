#include "reports/experiment.h"

#include <algorithm>
#include <array>
#include <cmath>
#include <cstdio>
#include <iostream>
#include <stdexcept>
#include <string>

#include "core/check.h"
#include "core/units.h"
#include "hand/pose_io.h"
#include "reports/stats.h"

namespace handfit {

void ReportOptions::Check() const {
  HANDFIT_CHECK(!out_dir.empty(), "report: --out must name a folder");
  HANDFIT_CHECK(noise_trials >= 0 && noise_trials <= 1000000, "report: noise trials " << noise_trials << " outside [0, 1e6]");
  HANDFIT_CHECK(sweep_trials >= 0 && sweep_trials <= 1000000, "report: sweep trials " << sweep_trials << " outside [0, 1e6]");
  HANDFIT_CHECK(fixed_gesture_trials >= 0 && fixed_gesture_trials <= 1000000,
                "report: fixed-gesture trials " << fixed_gesture_trials << " outside [0, 1e6]");
  HANDFIT_CHECK(e2e_frames >= 0 && e2e_frames <= 100000, "report: e2e frames " << e2e_frames << " outside [0, 1e5]");
  for (const std::string& id : only) {
    std::string known;
    for (const std::string& k : kReportSectionIds) known += " " + k;
    HANDFIT_CHECK(std::find(kReportSectionIds.begin(), kReportSectionIds.end(), id) != kReportSectionIds.end(),
                  "report: unknown section '" << id << "' (known:" << known << ")");
  }
}

bool ReportOptions::Selected(const std::string& section_id) const {
  return only.empty() || std::find(only.begin(), only.end(), section_id) != only.end();
}

ProgressLog::ProgressLog() : start_(std::chrono::steady_clock::now()) {}

double ProgressLog::ElapsedS() const {
  return std::chrono::duration<double>(std::chrono::steady_clock::now() - start_).count();
}

void ProgressLog::Line(const std::string& text) const {
  char stamp[32];
  std::snprintf(stamp, sizeof(stamp), "[report %7.1f s] ", ElapsedS());
  std::cerr << stamp << text << std::endl;
}

HandPose SampleTestPose(const HandModel& model, Rng& rng, double max_wrist_rotation_rad) {
  HandPose pose = SampleFingerPose(model, rng);
  for (int dof : {kWristRx, kWristRy, kWristRz}) {
    pose[dof] = UniformReal(rng, -max_wrist_rotation_rad, max_wrist_rotation_rad);
  }
  return pose;
}

MarkerSet MarkersOf(const HandModel& model, const HandPose& pose) {
  const HandKinematics kin = ForwardKinematics(model, pose);
  MarkerSet markers;
  for (int i = 0; i < kNumMarkers; ++i) markers.position_mm[i] = kin.markers[i];
  return markers;
}

std::string NoiseDistributionName(NoiseDistribution distribution) {
  switch (distribution) {
    case NoiseDistribution::kUniformCube: return "cube";
    case NoiseDistribution::kUniformHalfCube: return "half-cube";
    case NoiseDistribution::kUniformBall: return "ball";
    case NoiseDistribution::kGaussian: return "gaussian";
  }
  return "?";
}

NoiseDistribution NoiseDistributionFromName(const std::string& name) {
  std::string known;
  for (NoiseDistribution d : kAllNoiseDistributions) {
    if (NoiseDistributionName(d) == name) return d;
    known += (known.empty() ? "" : ", ") + NoiseDistributionName(d);
  }
  throw std::invalid_argument("unknown marker noise '" + name + "' (known: " + known + ")");
}

double NoiseSigmaMm(NoiseDistribution distribution, double level_mm) {
  switch (distribution) {
    case NoiseDistribution::kUniformCube: return level_mm / std::sqrt(3.0);
    case NoiseDistribution::kUniformHalfCube: return 0.5 * level_mm / std::sqrt(3.0);
    case NoiseDistribution::kUniformBall: return level_mm / std::sqrt(5.0);
    case NoiseDistribution::kGaussian: return level_mm;
  }
  return level_mm;
}

namespace {

Eigen::Vector3d UniformInCube(Rng& rng, double half_width) {
  return {UniformReal(rng, -half_width, half_width), UniformReal(rng, -half_width, half_width),
          UniformReal(rng, -half_width, half_width)};
}

Eigen::Vector3d NoiseSample(NoiseDistribution distribution, double level_mm, Rng& rng) {
  switch (distribution) {
    case NoiseDistribution::kUniformCube: return UniformInCube(rng, level_mm);
    case NoiseDistribution::kUniformHalfCube: return UniformInCube(rng, 0.5 * level_mm);
    case NoiseDistribution::kUniformBall:
      // Rejection from the cube: accepts pi/6 of the draws, so a few draws per marker on average.
      for (;;) {
        const Eigen::Vector3d v = UniformInCube(rng, level_mm);
        if (v.squaredNorm() <= level_mm * level_mm) return v;
      }
    case NoiseDistribution::kGaussian: {
      const double x = StandardNormal(rng), y = StandardNormal(rng), z = StandardNormal(rng);
      return level_mm * Eigen::Vector3d(x, y, z);
    }
  }
  return Eigen::Vector3d::Zero();
}

}  // namespace

MarkerSet PerturbMarkers(const MarkerSet& markers, double level_mm, NoiseDistribution distribution, Rng& rng) {
  HANDFIT_CHECK(std::isfinite(level_mm) && level_mm >= 0, "marker noise level " << level_mm << " mm must be >= 0");
  MarkerSet out = markers;
  for (auto& p : out.position_mm) {
    if (p) *p += NoiseSample(distribution, level_mm, rng);
  }
  return out;
}

double WrapAngle(double rad) {
  double a = std::remainder(rad, 2 * kPi);
  if (a <= -kPi) a += 2 * kPi;
  return a;
}

double PoseErrors::WristMaxDeg() const { return std::max({wrist_deg[0], wrist_deg[1], wrist_deg[2]}); }
double PoseErrors::LittleMaxDeg() const {
  return std::max({little_deg[0], little_deg[1], little_deg[2], little_deg[3]});
}

PoseErrors ComparePoses(const HandPose& truth, const HandPose& fit, const Eigen::Isometry3d& fit_world_from_truth_world) {
  PoseErrors e;
  const Eigen::Matrix3d r_truth = fit_world_from_truth_world.linear() * truth.WorldFromWrist().linear();
  const Eigen::Matrix3d r_fit = fit.WorldFromWrist().linear();
  const Eigen::Vector3d phi_truth = EulerXyzFromRotation(r_truth);
  const Eigen::Vector3d phi_fit = EulerXyzFromRotation(r_fit);
  for (int i = 0; i < 3; ++i) {
    e.wrist_signed_deg[i] = RadToDeg(WrapAngle(phi_fit[i] - phi_truth[i]));
    e.wrist_deg[i] = std::abs(e.wrist_signed_deg[i]);
  }
  const Eigen::AngleAxisd relative(r_truth.transpose() * r_fit);
  e.wrist_geodesic_deg = RadToDeg(std::abs(relative.angle()));
  for (int i = 0; i < 4; ++i) {
    const int dof = kLittleMcpAbd + i;
    e.little_signed_deg[i] = RadToDeg(WrapAngle(fit[dof] - truth[dof]));
    e.little_deg[i] = std::abs(e.little_signed_deg[i]);
  }
  double sum = 0.0;
  for (int dof = kThumbCmcRot; dof < kNumDofs; ++dof) {
    const double d = RadToDeg(std::abs(WrapAngle(fit[dof] - truth[dof])));
    sum += d;
    e.finger_max_deg = std::max(e.finger_max_deg, d);
  }
  e.finger_mean_deg = sum / (kNumDofs - kThumbCmcRot);
  return e;
}

HandPose JitterPose(const HandModel& model, const HandPose& base, double jitter_rad, double max_wrist_rotation_rad,
                    Rng& rng) {
  ReducedPose reduced = ToReduced(model, base, 1e-6);
  const std::array<JointLimit, kNumReduced> limits = ReducedLimits(model);
  for (int i = kRThumbCmcRot; i < kNumReduced; ++i) {
    reduced[i] = std::clamp(reduced[i] + UniformReal(rng, -jitter_rad, jitter_rad), limits[i].lower, limits[i].upper);
  }
  for (int i : {kRWristRx, kRWristRy, kRWristRz}) {
    reduced[i] = UniformReal(rng, -max_wrist_rotation_rad, max_wrist_rotation_rad);
  }
  return ToFull(model, reduced);
}

std::string MotionKindName(MotionKind kind) {
  switch (kind) {
    case MotionKind::kEasedKeys: return "eased_keys";
    case MotionKind::kSplineKeys: return "spline_keys";
    case MotionKind::kGestureHolds: return "gesture_holds";
  }
  return "?";
}

namespace {

// A key of a motion sequence: a noise-protocol pose moved within the translation cube.
ReducedPose MotionKey(const HandModel& model, const MotionSequenceSpec& spec, Rng& rng) {
  HandPose pose = SampleTestPose(model, rng, spec.max_wrist_rotation_rad);
  for (int dof : {kWristTx, kWristTy, kWristTz}) {
    pose[dof] = UniformReal(rng, -spec.max_translation_mm, spec.max_translation_mm);
  }
  return ToReduced(model, pose, 1e-6);
}

Eigen::Quaterniond WristRotation(const ReducedPose& p) {
  return Eigen::Quaterniond(RotationFromEulerXyz({p[kRWristRx], p[kRWristRy], p[kRWristRz]}));
}

// `from` eased to `to` by w in [0, 1]: the parameters linearly, the rotation slerped.
HandPose Eased(const HandModel& model, const ReducedPose& from, const ReducedPose& to, double w) {
  ReducedPose p;
  for (int i = 0; i < kNumReduced; ++i) p[i] = (1.0 - w) * from[i] + w * to[i];
  const Eigen::Vector3d phi = EulerXyzFromRotation(WristRotation(from).slerp(w, WristRotation(to)).toRotationMatrix());
  p[kRWristRx] = phi.x();
  p[kRWristRy] = phi.y();
  p[kRWristRz] = phi.z();
  return ToFull(model, p);
}

double Easing(double u) { return 0.5 * (1.0 - std::cos(kPi * u)); }

// The uniform Catmull-Rom segment from p1 to p2 at u in [0, 1], fingers clamped to their limits.
HandPose CatmullRom(const HandModel& model, const std::array<ReducedPose, 4>& k, double u) {
  const std::array<JointLimit, kNumReduced> limits = ReducedLimits(model);
  ReducedPose p;
  for (int i = 0; i < kNumReduced; ++i) {
    const double p0 = k[0][i], p1 = k[1][i], p2 = k[2][i], p3 = k[3][i];
    p[i] = 0.5 * (2 * p1 + (p2 - p0) * u + (2 * p0 - 5 * p1 + 4 * p2 - p3) * u * u +
                  (3 * p1 - p0 - 3 * p2 + p3) * u * u * u);
    if (i >= kRThumbCmcRot) p[i] = std::clamp(p[i], limits[i].lower, limits[i].upper);
  }
  return ToFull(model, p);
}

std::vector<HandPose> EasedKeys(const HandModel& model, const MotionSequenceSpec& spec, Rng& rng) {
  std::vector<HandPose> out;
  out.reserve(static_cast<size_t>(spec.frames));
  ReducedPose from = MotionKey(model, spec, rng);
  ReducedPose to = MotionKey(model, spec, rng);
  for (int frame = 0; frame < spec.frames; ++frame) {
    const int phase = frame % spec.frames_per_key;
    if (frame > 0 && phase == 0) {
      from = to;
      to = MotionKey(model, spec, rng);
    }
    out.push_back(Eased(model, from, to, Easing(static_cast<double>(phase) / spec.frames_per_key)));
  }
  return out;
}

std::vector<HandPose> SplineKeys(const HandModel& model, const MotionSequenceSpec& spec, Rng& rng) {
  const int segments = (spec.frames + spec.frames_per_key - 1) / spec.frames_per_key;
  std::vector<ReducedPose> keys;
  for (int k = 0; k < segments + 3; ++k) keys.push_back(MotionKey(model, spec, rng));  // one before, two after
  std::vector<HandPose> out;
  for (int frame = 0; frame < spec.frames; ++frame) {
    const int segment = frame / spec.frames_per_key;
    const double u = static_cast<double>(frame % spec.frames_per_key) / spec.frames_per_key;
    out.push_back(CatmullRom(model, {keys[segment], keys[segment + 1], keys[segment + 2], keys[segment + 3]}, u));
  }
  return out;
}

std::vector<HandPose> GestureHolds(const HandModel& model, const MotionSequenceSpec& spec, Rng& rng) {
  static const std::vector<std::string> names = GestureNames();
  int last = -1;
  const auto key = [&]() {
    int g = last;
    while (g == last) g = static_cast<int>(UniformIndex(rng, names.size()));
    last = g;
    ReducedPose k = MotionKey(model, spec, rng);
    const ReducedPose fingers = ToReduced(model, LoadGesture(model, names[static_cast<size_t>(g)]), 1e-6);
    for (int i = kRThumbCmcRot; i < kNumReduced; ++i) k[i] = fingers[i];
    return k;
  };
  std::vector<HandPose> out;
  ReducedPose from = key(), to = key();
  const int moving = spec.frames_per_key - spec.hold_frames;
  for (int frame = 0; frame < spec.frames; ++frame) {
    const int phase = frame % spec.frames_per_key;
    if (frame > 0 && phase == 0) {
      from = to;
      to = key();
    }
    const double u = phase < spec.hold_frames ? 0.0 : static_cast<double>(phase - spec.hold_frames) / moving;
    out.push_back(Eased(model, from, to, Easing(u)));
  }
  return out;
}

}  // namespace

std::vector<HandPose> SampleMotionSequence(const HandModel& model, const MotionSequenceSpec& spec, Rng& rng) {
  HANDFIT_CHECK(spec.frames >= 1 && spec.frames_per_key >= 1, "motion sequence: " << spec.frames << " frames, "
                                                                 << spec.frames_per_key << " per key");
  switch (spec.kind) {
    case MotionKind::kEasedKeys: return EasedKeys(model, spec, rng);
    case MotionKind::kSplineKeys: return SplineKeys(model, spec, rng);
    case MotionKind::kGestureHolds:
      HANDFIT_CHECK(spec.hold_frames >= 0 && spec.hold_frames < spec.frames_per_key,
                    "motion sequence: " << spec.hold_frames << " hold frames of " << spec.frames_per_key << " per key");
      return GestureHolds(model, spec, rng);
  }
  return {};
}

std::string LevelKey(double level_mm) {
  // Appended piecewise: GCC 12 warns (-Wrestrict, a false positive) on "L" + std::string.
  std::string key = "L";
  key.append(FormatNumber(level_mm, 1));
  key.append("mm");
  return key;
}

std::string MedianP95Max(const SummaryStats& st) {
  return FormatNumber(st.median, 2) + " / " + FormatNumber(st.p95, 2) + " / " + FormatNumber(st.max, 2);
}

std::string RecordStats(Json& metrics, const std::string& key, const std::vector<double>& values) {
  const SummaryStats st = Summarize(values);
  metrics[Json::json_pointer(key)] = SummaryToJson(st);
  return MedianP95Max(st);
}

std::string Record(Json& metrics, const std::string& key, double value, int digits) {
  HANDFIT_CHECK(!key.empty() && key[0] == '/', "metrics key '" << key << "' must be a JSON pointer");
  metrics[Json::json_pointer(key)] = std::isfinite(value) ? Json(value) : Json(nullptr);
  return FormatNumber(value, digits);
}

}  // namespace handfit
