// The hand commands end to end (runs the CLI): `handfit hand sample`, `pose --range-of-motion`,
// `calibrate`, and `--hand` / `--hand-model` on pose and fit, against the library.

#include <filesystem>
#include <fstream>
#include <sstream>
#include <string>

#include <gmock/gmock.h>
#include <gtest/gtest.h>

#include "core/json_io.h"
#include "core/marker_set.h"
#include "fitter/fitter.h"
#include "hand/hand_file.h"
#include "hand/hand_shape_sampler.h"
#include "hand/kinematics.h"
#include "hand/pose_io.h"
#include "tests/matchers.h"
#include "tests/test_util.h"

namespace handfit {
namespace {

using testing::CreateTestDir;
using ::testing::HasSubstr;
using ::testing::Not;
using testing::RunCli;

std::string Path(const std::filesystem::path& p) { return p.string(); }

// A sampled hand, its range of motion through the CLI, its calibration: the hand file recovers
// the hand well enough that its fit of a new pose is closer to the truth than the default hand's, at
// the model's size or at a size fitted to the markers.
TEST(CmdHands, SampleRangeOfMotionCalibrateFit) {
  const auto dir = CreateTestDir();
  const auto hand = dir / "hand.json", rom = dir / "rom.jsonl", calibrated = dir / "calibrated.json";
  ASSERT_EQ(RunCli("hand sample --seed 5 --out " + Path(hand)).exit_code, 0);
  Rng rng(5);
  EXPECT_TRUE(ReadHandFile(Path(hand)).shape == SampleHandShape(rng).shape);  // the same draw as the library's
  auto r = RunCli("pose --hand-model " + Path(hand) +
                  " --range-of-motion 120 --seed 3 --marker-noise-mm 0.2 --markers-out " + Path(rom));
  ASSERT_EQ(r.exit_code, 0) << r.output;
  r = RunCli("calibrate --markers " + Path(rom) + " --flat-frames 10 --marker-noise-mm 0.2 --name subject --out " +
             Path(calibrated));
  ASSERT_EQ(r.exit_code, 0) << r.output;
  EXPECT_THAT(r.output, HasSubstr("calibrated the right hand from 120 of 120 frames"));
  EXPECT_THAT(r.output, HasSubstr("the solver converged in"));
  EXPECT_THAT(r.output, Not(HasSubstr("did not converge")));
  EXPECT_THAT(r.output, HasSubstr("site.palm.x_mm"));
  const HandFile file = ReadHandFile(Path(calibrated));
  EXPECT_EQ(file.name, "subject");
  EXPECT_EQ(file.calibration.at("frames_used").get<int>(), 120);
  EXPECT_TRUE(file.calibration.at("dimensions").contains("index.proximal_mm"));
  EXPECT_TRUE(file.calibration.at("converged").get<bool>());
  EXPECT_EQ(file.calibration.at("flat_frames").get<int>(), 10);
  // Stopped at an iteration limit it never reaches on its own, the calibration says it did not
  // converge, on stderr and in the file, and still writes its last iterate.
  const auto capped = dir / "capped.json";
  r = RunCli("calibrate --markers " + Path(rom) + " --flat-frames 10 --max-iterations 3 --out " + Path(capped));
  ASSERT_EQ(r.exit_code, 0) << r.output;
  EXPECT_THAT(r.output, HasSubstr("warning: the calibration did not converge: the solver stopped after 3 iterations at "
                                  "its limit, --max-iterations"));
  EXPECT_FALSE(ReadHandFile(Path(capped)).calibration.at("converged").get<bool>());

  // A new pose of the sampled hand: fitted with the calibrated hand and with the default hand.
  const HandModel truth_model(ReadHandFile(Path(hand)).shape);
  HandPose pose = LoadGesture(truth_model, "three");
  pose[kWristRx] = 0.4;
  const HandKinematics kin = ForwardKinematics(truth_model, pose);
  MarkerSet markers;
  for (int m = 0; m < kNumMarkers; ++m) markers.position_mm[m] = kin.markers[m];
  const auto frame = dir / "frame.json", with = dir / "with.json", without = dir / "without.json";
  WriteJsonFile(Path(frame), MarkerSetToJson(markers));
  ASSERT_EQ(RunCli("fit --markers " + Path(frame) + " --method refined --hand-model " + Path(calibrated) + " --out " +
                   Path(with))
                .exit_code,
            0);
  ASSERT_EQ(
      RunCli("fit --markers " + Path(frame) + " --method refined --hand-scale model --out " + Path(without)).exit_code,
      0);
  const auto fitted_size = dir / "fitted_size.json";  // the default: the default hand at a fitted size
  ASSERT_EQ(RunCli("fit --markers " + Path(frame) + " --out " + Path(fitted_size)).exit_code, 0);
  const auto keypoint_error = [&](const Json& fit) {
    double e = 0;
    for (int k = 0; k < kNumKeypoints; ++k) {
      const Json& p = fit.at("keypoints_mm").at(KeypointNames()[k]);
      e += (Eigen::Vector3d(p[0], p[1], p[2]) - kin.keypoints[k]).norm();
    }
    return e / kNumKeypoints;
  };
  const double e_with = keypoint_error(ReadJsonFile(Path(with))),
               e_without = keypoint_error(ReadJsonFile(Path(without)));
  EXPECT_LT(e_with, 1.5);
  EXPECT_LT(e_with, 0.5 * e_without);
  EXPECT_LT(e_with, keypoint_error(ReadJsonFile(Path(fitted_size))));
}

// fit --hand left on the mirrored markers of a right hand: the mirrored fit, named left.
TEST(CmdHands, FitLeftHandIsTheMirroredRightFit) {
  const auto dir = CreateTestDir();
  const auto markers = dir / "markers.json", mirrored = dir / "mirrored.json";
  ASSERT_EQ(RunCli("pose --gesture ok --markers-out " + Path(markers)).exit_code, 0);
  MarkerSet m = MarkerSetFromJson(ReadJsonFile(Path(markers)), "markers");
  WriteJsonFile(Path(mirrored), MarkerSetToJson(MirrorMarkers(m)));
  for (const std::string method : {"paper", "exact", "refined", "generic"}) {
    const auto right = dir / ("right_" + method + ".json"), left = dir / ("left_" + method + ".json");
    ASSERT_EQ(RunCli("fit --markers " + Path(markers) + " --method " + method + " --out " + Path(right)).exit_code, 0);
    const auto r =
        RunCli("fit --markers " + Path(mirrored) + " --hand left --method " + method + " --out " + Path(left));
    ASSERT_EQ(r.exit_code, 0) << r.output;
    const Json jr = ReadJsonFile(Path(right)), jl = ReadJsonFile(Path(left));
    EXPECT_EQ(jl.at("hand"), "left");
    EXPECT_EQ(jr.at("hand"), "right");
    for (int k = 0; k < kNumKeypoints; ++k) {
      const Json& a = jr.at("keypoints_mm").at(KeypointNames()[k]);
      const Json& b = jl.at("keypoints_mm").at(KeypointNames()[k]);
      EXPECT_THAT(Eigen::Vector3d(b[0], b[1], b[2]), EigenNear(MirrorPoint(Eigen::Vector3d(a[0], a[1], a[2])), 1e-6))
          << method << " " << KeypointNames()[k];
    }
  }
  // pose --hand left writes the left hand's markers, named.
  const auto left_markers = dir / "left_markers.json";
  ASSERT_EQ(RunCli("pose --gesture ok --hand left --markers-out " + Path(left_markers)).exit_code, 0);
  const Json jl = ReadJsonFile(Path(left_markers));
  EXPECT_EQ(jl.at("hand"), "left");
  EXPECT_LT(jl.at("markers").at("thumb")[2].get<double>(), 0.0);
}

TEST(CmdHands, BadInputFailsClearly) {
  const auto dir = CreateTestDir();
  const auto rom = dir / "rom.jsonl", out = dir / "out.json";
  // Too few frames.
  ASSERT_EQ(RunCli("pose --range-of-motion 12 --flat-frames 0 --markers-out " + Path(rom)).exit_code, 0);
  auto r = RunCli("calibrate --markers " + Path(rom) + " --out " + Path(out));
  EXPECT_NE(r.exit_code, 0);
  EXPECT_THAT(r.output, HasSubstr("at least 20 frames"));
  EXPECT_FALSE(std::filesystem::exists(out));
  // More flat-hand frames than the sequence has.
  r = RunCli("calibrate --markers " + Path(rom) + " --flat-frames 500 --out " + Path(out));
  EXPECT_NE(r.exit_code, 0);
  EXPECT_THAT(r.output, HasSubstr("500 flat-hand frames asked for"));
  // A negative outlier threshold.
  r = RunCli("calibrate --markers " + Path(rom) + " --outlier-sd -1 --out " + Path(out));
  EXPECT_NE(r.exit_code, 0);
  EXPECT_THAT(r.output, HasSubstr("outlier_sd -1 outside [0, 100]"));
  // A malformed line is named, not skipped.
  std::ofstream(Path(rom), std::ios::app) << "{\"units\": \"mm\", \"markers\": 3}\n";
  r = RunCli("calibrate --markers " + Path(rom) + " --out " + Path(out));
  EXPECT_NE(r.exit_code, 0);
  EXPECT_THAT(r.output, HasSubstr("line 13"));
  // A missing file, a bad side, a hand file in cm.
  r = RunCli("calibrate --markers " + Path(dir / "nope.jsonl") + " --out " + Path(out));
  EXPECT_NE(r.exit_code, 0);
  EXPECT_THAT(r.output, HasSubstr("nope.jsonl"));
  r = RunCli("fit --markers " + Path(rom) + " --hand both --out " + Path(out));
  EXPECT_NE(r.exit_code, 0);
  EXPECT_THAT(r.output, HasSubstr("unknown hand 'both'"));
  HandFile file;
  file.name = "cm";
  Json json = HandFileToJson(file);
  json["phalanges_mm"]["index"] = Json::array({4.4, 2.64, 1.76});
  const auto cm = dir / "cm.json";
  WriteJsonFile(Path(cm), json);
  r = RunCli("pose --gesture open --hand-model " + Path(cm) + " --markers-out " + Path(out));
  EXPECT_NE(r.exit_code, 0);
  EXPECT_THAT(r.output, HasSubstr("phalanges_mm.index[0] (proximal) = 4.4 mm outside [20, 70] mm"));
  // The WebXR hand is a right hand.
  r = RunCli("pose --gesture open --hand left --mesh webxr-right --out " + Path(dir / "x.glb"));
  EXPECT_NE(r.exit_code, 0);
  EXPECT_THAT(r.output, HasSubstr("right hand"));
}

}  // namespace
}  // namespace handfit
