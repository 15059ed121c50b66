// handfit detect / track on synthetic stereo pairs written to disk, and the bad-input cases.
#include <fstream>
#include <regex>
#include <sstream>
#include <string>

#include <gmock/gmock.h>
#include <gtest/gtest.h>

#include "core/json_io.h"
#include "core/rng.h"
#include "tests/test_util.h"
#include "tests/vision/synthetic_stereo.h"
#include "vision/calibration_io.h"
#include "vision/image_io.h"

namespace handfit {
namespace {

using ::testing::HasSubstr;

struct Fixture {
  std::filesystem::path dir;
  std::string left, right, calib;
};

Fixture MakeFixture() {
  Fixture f;
  f.dir = testing::CreateTestDir();
  StereoCalibration calib;
  Rng rng(41);
  const auto pair = testing::RenderSyntheticStereo(calib, testing::RandomMarkers(rng, calib, DefaultPalette()));
  f.left = (f.dir / "left.png").string();
  f.right = (f.dir / "right.png").string();
  f.calib = (f.dir / "calib.yml").string();
  WriteImageRgb(f.left, pair.left);
  WriteImageRgb(f.right, pair.right);
  WriteStereoCalibration(f.calib, calib);
  return f;
}

std::string ReadText(const std::string& path) {
  std::ifstream in(path);
  std::stringstream s;
  s << in.rdbuf();
  return s.str();
}

// Replaces the data of matrix `name` in an OpenCV YAML file.
std::string WithMatrix(const Fixture& f, const std::string& name, const std::string& data) {
  std::string yaml = ReadText(f.calib);
  const std::regex re(name + ": !!opencv-matrix([^\\]]*)data: \\[[^\\]]*\\]");
  yaml = std::regex_replace(yaml, re, name + ": !!opencv-matrix$1data: [ " + data + " ]");
  const std::string path = (f.dir / ("bad_" + name + ".yml")).string();
  std::ofstream(path) << yaml;
  return path;
}

std::string Args(const Fixture& f, const std::string& left, const std::string& right, const std::string& calib) {
  return "detect --left " + left + " --right " + right + " --calib " + calib + " --out " + (f.dir / "m.json").string();
}

TEST(CmdDetect, WritesMarkersWithDiagnostics) {
  const Fixture f = MakeFixture();
  const auto r = testing::RunCli(Args(f, f.left, f.right, f.calib));
  ASSERT_EQ(r.exit_code, 0) << r.output;
  const Json json = ReadJsonFile((f.dir / "m.json").string());
  EXPECT_EQ(json["units"], "mm");
  EXPECT_EQ(json["frame"], "camera1");
  // The fixture's markers are scattered over the view, not on one hand, so the one-hand
  // extent check may reject the outermost ones; each marker is measured or says why not.
  int measured = 0;
  for (const auto& name : MarkerNames()) {
    ASSERT_TRUE(json["markers"].contains(name)) << name;
    const bool ok = json["diagnostics"][name]["status"] == "ok";
    EXPECT_EQ(json["markers"][name].is_array(), ok) << name;
    measured += ok;
  }
  EXPECT_GE(measured, 4);
}

TEST(CmdDetect, MissingImage) {
  const Fixture f = MakeFixture();
  const auto r = testing::RunCli(Args(f, (f.dir / "nope.png").string(), f.right, f.calib));
  EXPECT_NE(r.exit_code, 0);
  EXPECT_THAT(r.output, HasSubstr("nope.png"));
}

TEST(CmdDetect, UnreadableImage) {
  const Fixture f = MakeFixture();
  const std::string junk = (f.dir / "junk.png").string();
  std::ofstream(junk) << "not a png";
  const auto r = testing::RunCli(Args(f, junk, f.right, f.calib));
  EXPECT_NE(r.exit_code, 0);
  EXPECT_THAT(r.output, HasSubstr("junk.png"));
}

TEST(CmdDetect, LeftRightSizeMismatch) {
  const Fixture f = MakeFixture();
  const std::string small = (f.dir / "small.png").string();
  WriteImageRgb(small, ImageRgb8(320, 240, 40));
  const auto r = testing::RunCli(Args(f, f.left, small, f.calib));
  EXPECT_NE(r.exit_code, 0);
  EXPECT_THAT(r.output, HasSubstr("320x240"));
}

TEST(CmdDetect, ImageSizeDiffersFromCalibration) {
  const Fixture f = MakeFixture();
  const std::string small = (f.dir / "small.png").string();
  WriteImageRgb(small, ImageRgb8(320, 240, 40));
  const auto r = testing::RunCli(Args(f, small, small, f.calib));
  EXPECT_NE(r.exit_code, 0);
  EXPECT_THAT(r.output, HasSubstr("calibration says 640x480"));
}

TEST(CmdDetect, NonOrthonormalR) {
  const Fixture f = MakeFixture();
  const auto r = testing::RunCli(Args(f, f.left, f.right, WithMatrix(f, "R", "1., 0.3, 0., 0., 1., 0., 0., 0., 1.")));
  EXPECT_NE(r.exit_code, 0);
  EXPECT_THAT(r.output, HasSubstr("orthonormal"));
}

TEST(CmdDetect, ZeroBaseline) {
  const Fixture f = MakeFixture();
  const auto r = testing::RunCli(Args(f, f.left, f.right, WithMatrix(f, "T", "0., 0., 0.")));
  EXPECT_NE(r.exit_code, 0);
  EXPECT_THAT(r.output, HasSubstr("baseline"));
}

TEST(CmdTrack, DetectsAndFits) {
  const Fixture f = MakeFixture();
  const auto r = testing::RunCli("track --left " + f.left + " --right " + f.right + " --calib " + f.calib +
                                 " --out " + (f.dir / "fit.json").string());
  // The synthetic markers are scattered, not a hand: the fit may be poor, but it runs and
  // writes its result with the detection.
  const Json json = ReadJsonFile((f.dir / "fit.json").string());
  EXPECT_TRUE(json.contains("detection")) << r.output;
  EXPECT_TRUE(json.contains("status")) << r.output;
}

}  // namespace
}  // namespace handfit
