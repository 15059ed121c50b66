#include "hand/range_of_motion.h"

#include <algorithm>
#include <array>
#include <cmath>

#include "core/check.h"
#include "core/units.h"

namespace handfit {
namespace {

// A key pose of the fingers in the reduced parameters (degrees, hand/hand_pose.h order from 6).
using KeyAngles = std::array<double, kNumReduced - 6>;

// thumb cmc_rot, mcp_flex, ip | index abd, flex, pip | middle flex, pip | ring abd, flex, pip |
// little abd, flex, pip. The thumb's keys are six corners of its ranges (cmc_rot [-15, 60] once
// narrowed by its couplings, MP [0, 45], IP [0, 90]), where the fingers' keys leave it free.
constexpr KeyAngles kOpen = {0, 0, 0, 0, 0, 0, 0, 0, 0, 0, 0, 0, 0, 0};
constexpr KeyAngles kMpOnly = {-15, 0, 0, 0, 90, 0, 90, 0, 0, 90, 0, 0, 90, 0};
constexpr KeyAngles kPipOnly = {60, 0, 0, 0, 0, 90, 0, 90, 0, 0, 90, 0, 0, 90};
constexpr KeyAngles kFist = {60, 45, 90, 0, 90, 90, 90, 90, 0, 90, 90, 0, 90, 90};
constexpr KeyAngles kSpread = {-15, 0, 90, 20, 0, 0, 0, 0, -20, 0, 0, -20, 0, 0};
constexpr KeyAngles kThumbAcross = {60, 45, 0, 0, 20, 20, 20, 20, 0, 20, 20, 0, 20, 20};
constexpr KeyAngles kThumbBent = {-15, 45, 90, 0, 20, 20, 20, 20, 0, 20, 20, 0, 20, 20};
constexpr std::array<const KeyAngles*, 11> kKeys = {&kOpen, &kMpOnly, &kOpen,        &kPipOnly,   &kOpen, &kFist,
                                                    &kOpen, &kSpread, &kThumbAcross, &kThumbBent, &kOpen};

double Ease(double t) { return 0.5 - 0.5 * std::cos(kPi * t); }

}  // namespace

void RangeOfMotionOptions::Check() const {
  HANDFIT_CHECK(flat_frames >= 0 && flat_frames <= 1000,
                "range of motion: flat_frames " << flat_frames << " outside [0, 1000]");
  HANDFIT_CHECK(frames >= flat_frames + 10,
                "range of motion: frames " << frames << " < flat_frames + 10 = " << flat_frames + 10);
  HANDFIT_CHECK(std::isfinite(flat_jitter_deg) && flat_jitter_deg >= 0 && flat_jitter_deg <= 5,
                "range of motion: flat_jitter_deg " << flat_jitter_deg << " outside [0, 5]");
  HANDFIT_CHECK(std::isfinite(jitter_deg) && jitter_deg >= 0 && jitter_deg <= 10,
                "range of motion: jitter_deg " << jitter_deg << " outside [0, 10]");
  HANDFIT_CHECK(std::isfinite(wrist_turn_deg) && wrist_turn_deg >= 0 && wrist_turn_deg <= 90,
                "range of motion: wrist_turn_deg " << wrist_turn_deg << " outside [0, 90]");
  HANDFIT_CHECK(world_from_start.matrix().allFinite(), "range of motion: world_from_start is not finite");
}

std::vector<HandPose> RangeOfMotionSequence(const HandModel& model, const RangeOfMotionOptions& options, Rng& rng) {
  options.Check();
  const std::array<JointLimit, kNumReduced> limits = ReducedLimits(model);
  const int segments = static_cast<int>(kKeys.size()) - 1;
  std::vector<HandPose> poses;
  poses.reserve(options.frames);
  for (int k = 0; k < options.flat_frames; ++k) {
    ReducedPose reduced;
    for (int i = kRThumbCmcRot; i < kNumReduced; ++i) {
      reduced[i] =
          std::clamp(DegToRad(options.flat_jitter_deg * StandardNormal(rng)), limits[i].lower, limits[i].upper);
    }
    HandPose pose = ToFull(model, reduced);
    pose.SetWorldFromWrist(options.world_from_start);
    poses.push_back(pose);
  }
  const int moving = options.frames - options.flat_frames;
  for (int k = 0; k < moving; ++k) {
    const double u = static_cast<double>(k) / (moving - 1);  // 0..1 over the motion
    const double position = u * segments;
    const int seg = std::min(static_cast<int>(position), segments - 1);
    const double w = Ease(position - seg);
    ReducedPose reduced;
    for (int i = kRThumbCmcRot; i < kNumReduced; ++i) {
      const double a = (*kKeys[seg])[i - kRThumbCmcRot], b = (*kKeys[seg + 1])[i - kRThumbCmcRot];
      const double deg = a + w * (b - a) + options.jitter_deg * StandardNormal(rng);
      reduced[i] = std::clamp(DegToRad(deg), limits[i].lower, limits[i].upper);
    }
    // The hand turns about all three wrist axes at different rates and drifts by a few cm.
    const double turn = DegToRad(options.wrist_turn_deg);
    const Eigen::Matrix3d turning =
        (Eigen::AngleAxisd(turn * std::sin(2 * kPi * u), Eigen::Vector3d::UnitX()) *
         Eigen::AngleAxisd(0.75 * turn * std::sin(4 * kPi * u + 1.0), Eigen::Vector3d::UnitY()) *
         Eigen::AngleAxisd(0.5 * turn * std::sin(6 * kPi * u + 2.0), Eigen::Vector3d::UnitZ()))
            .toRotationMatrix();
    Eigen::Isometry3d world_from_wrist = options.world_from_start;
    world_from_wrist.linear() = world_from_wrist.linear() * turning;
    world_from_wrist.translation() += Eigen::Vector3d(30 * std::sin(2 * kPi * u), 20 * std::sin(4 * kPi * u), 0);
    HandPose pose = ToFull(model, reduced);
    pose.SetWorldFromWrist(world_from_wrist);
    poses.push_back(pose);
  }
  return poses;
}

}  // namespace handfit
