// handfit detect / track on synthetic stereo pairs written to disk, and the bad-input cases.
#include <fstream>
#include <regex>
#include <sstream>
#include <string>
#include <vector>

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

// --pairs: a list of pairs gives JSON Lines in the list's order, a bad pair an error line, and the
// output is fit's batch input.
TEST(CmdDetect, PairListWritesOneLinePerPairAndFitReadsIt) {
  const Fixture f = MakeFixture();
  const std::string list = (f.dir / "pairs.txt").string(), out = (f.dir / "frames.jsonl").string();
  std::ofstream(list) << "left.png right.png\n# a comment\n\nmissing.png right.png\nleft.png\n"
                      << f.left << " " << f.right << "\n";
  const auto r = testing::RunCli("detect --pairs " + list + " --calib " + f.calib + " --out " + out);
  ASSERT_EQ(r.exit_code, 0) << r.output;
  EXPECT_THAT(r.output, HasSubstr("detected 2 pairs"));
  std::istringstream lines(ReadText(out));
  std::vector<Json> records;
  for (std::string line; std::getline(lines, line);) records.push_back(Json::parse(line));
  ASSERT_EQ(records.size(), 4u);
  EXPECT_EQ(records[0]["line"], 1);
  EXPECT_TRUE(records[0]["markers"].is_object());
  EXPECT_TRUE(records[0]["rays"].is_object());
  EXPECT_EQ(records[1]["line"], 4);
  EXPECT_EQ(records[1]["status"], "error");
  EXPECT_THAT(records[1]["message"].get<std::string>(), HasSubstr("missing.png"));
  EXPECT_EQ(records[2]["line"], 5);
  EXPECT_THAT(records[2]["message"].get<std::string>(), HasSubstr("expected two image paths"));
  EXPECT_EQ(records[3]["markers"], records[0]["markers"]);  // absolute paths, the same pair
  // One pair alone gives the same detection.
  ASSERT_EQ(testing::RunCli(Args(f, f.left, f.right, f.calib)).exit_code, 0);
  EXPECT_EQ(ReadJsonFile((f.dir / "m.json").string())["markers"], records[0]["markers"]);
  // fit reads it line by line: the error lines stay errors there.
  const auto fit = testing::RunCli("fit --markers " + out + " --out " + (f.dir / "fits.jsonl").string());
  ASSERT_EQ(fit.exit_code, 0) << fit.output;
  EXPECT_THAT(fit.output, HasSubstr("2 bad lines"));
  // Either one pair or a list.
  for (const std::string& bad : {"detect --calib " + f.calib + " --out " + out,
                                 "detect --pairs " + list + " --left " + f.left + " --calib " + f.calib +
                                     " --out " + out,
                                 "detect --left " + f.left + " --calib " + f.calib + " --out " + out,
                                 "detect --pairs " + (f.dir / "none.txt").string() + " --calib " + f.calib +
                                     " --out " + out}) {
    const auto b = testing::RunCli(bad);
    EXPECT_NE(b.exit_code, 0) << bad;
    EXPECT_THAT(b.output, HasSubstr("detect: ")) << bad;
  }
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
