// handfit detect / track on synthetic stereo pairs written to disk, and the bad-input cases.
#include <fstream>
#include <regex>
#include <sstream>
#include <string>
#include <vector>

#include <gmock/gmock.h>
#include <gtest/gtest.h>
#include <opencv2/core.hpp>
#include <opencv2/imgcodecs.hpp>
#include <opencv2/imgproc.hpp>

#include "core/json_io.h"
#include "core/rng.h"
#include "tests/test_util.h"
#include "tests/vision/synthetic_stereo.h"
#include "vision/calibration_io.h"
#include "vision/image_io.h"
#include "vision/input_checks.h"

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
  EXPECT_THAT(r.output, HasSubstr("1/2 of the calibrated size"));
}

// ---- hints that find the user's mistake -------------------------------------------------------

// The fixture's left image as a cv::Mat (BGR) for writing in other formats.
cv::Mat LeftBgr(const Fixture& f) { return cv::imread(f.left, cv::IMREAD_COLOR); }

TEST(CmdDetect, TInMetresIsRefusedNamingTheUnit) {
  const Fixture f = MakeFixture();
  const auto r = testing::RunCli(Args(f, f.left, f.right, WithMatrix(f, "T", "-0.12, 0., 0.")));
  EXPECT_NE(r.exit_code, 0);
  EXPECT_THAT(r.output, HasSubstr("stereo baseline |T| = 0.12"));
  EXPECT_THAT(r.output, HasSubstr("is T in metres?"));
}

TEST(CmdDetect, GreyImagesAreRefused) {
  const Fixture f = MakeFixture();
  cv::Mat grey;
  cv::cvtColor(LeftBgr(f), grey, cv::COLOR_BGR2GRAY);
  const std::string one_channel = (f.dir / "grey1.png").string();
  ASSERT_TRUE(cv::imwrite(one_channel, grey));
  auto r = testing::RunCli(Args(f, one_channel, f.right, f.calib));
  EXPECT_NE(r.exit_code, 0);
  EXPECT_THAT(r.output, HasSubstr("grey1.png' is a grey image (one channel)"));
  EXPECT_THAT(r.output, HasSubstr("told apart by colour"));
  cv::Mat grey3;
  cv::cvtColor(grey, grey3, cv::COLOR_GRAY2BGR);
  const std::string three_channels = (f.dir / "grey3.png").string();
  ASSERT_TRUE(cv::imwrite(three_channels, grey3));
  r = testing::RunCli(Args(f, f.left, three_channels, f.calib));
  EXPECT_NE(r.exit_code, 0);
  EXPECT_THAT(r.output, HasSubstr("grey3.png' holds no colour"));
}

TEST(CmdDetect, SixteenBitImagesAreReadWithANote) {
  const Fixture f = MakeFixture();
  cv::Mat wide;
  LeftBgr(f).convertTo(wide, CV_16U, 257.0);  // the full 16-bit range: detected as the 8-bit image
  const std::string full = (f.dir / "left16.png").string();
  ASSERT_TRUE(cv::imwrite(full, wide));
  auto r = testing::RunCli(Args(f, full, f.right, f.calib));
  ASSERT_EQ(r.exit_code, 0) << r.output;
  EXPECT_THAT(r.output, HasSubstr("left16.png' is a 16-bit image, read as 8 bits"));
  const Json json = ReadJsonFile((f.dir / "m.json").string());
  ASSERT_TRUE(json.contains("hints"));
  EXPECT_THAT(json["hints"][0].get<std::string>(), HasSubstr("16-bit"));
  // 12-bit data in a 16-bit file reads dark: said, beside the failure it causes.
  LeftBgr(f).convertTo(wide, CV_16U, 4095.0 / 255.0);
  const std::string dark = (f.dir / "left12.png").string();
  ASSERT_TRUE(cv::imwrite(dark, wide));
  cv::Mat right_wide;
  cv::imread(f.right, cv::IMREAD_COLOR).convertTo(right_wide, CV_16U, 4095.0 / 255.0);
  const std::string dark_right = (f.dir / "right12.png").string();
  ASSERT_TRUE(cv::imwrite(dark_right, right_wide));
  r = testing::RunCli(Args(f, dark, dark_right, f.calib));
  EXPECT_THAT(r.output, HasSubstr("largest value is"));
  EXPECT_THAT(r.output, HasSubstr("(10- or 12-bit data?)"));
}

TEST(CmdDetect, SwappedImagesAreSaid) {
  const Fixture f = MakeFixture();
  const auto r = testing::RunCli(Args(f, f.right, f.left, f.calib));
  ASSERT_EQ(r.exit_code, 0) << r.output;
  EXPECT_THAT(r.output, HasSubstr("left and right look swapped"));
  const Json json = ReadJsonFile((f.dir / "m.json").string());
  ASSERT_TRUE(json.contains("hints"));
  EXPECT_THAT(json["hints"][0].get<std::string>(), HasSubstr("swapped"));
  // As given, no hint.
  ASSERT_EQ(testing::RunCli(Args(f, f.left, f.right, f.calib)).exit_code, 0);
  EXPECT_FALSE(ReadJsonFile((f.dir / "m.json").string()).contains("hints"));
}

TEST(CmdDetect, NoMarkerColourExitsNonZeroNamingThePaletteAndTheNearestColours) {
  const Fixture f = MakeFixture();
  ImageRgb8 skin(640, 480, 0);
  for (int y = 0; y < 480; ++y) {
    for (int x = 0; x < 640; ++x) {
      uint8_t* p = skin.Pixel(x, y);
      p[0] = 200;
      p[1] = static_cast<uint8_t>(150 + x % 20);  // skin tones: hue 20-40 deg, saturation 0.2-0.3
      p[2] = 140;
    }
  }
  const std::string file = (f.dir / "skin.png").string();
  WriteImageRgb(file, skin);
  const auto r = testing::RunCli(Args(f, file, file, f.calib));
  EXPECT_NE(r.exit_code, 0);
  EXPECT_THAT(r.output, HasSubstr("no marker colour found in either image"));
  for (const std::string& name : MarkerNames()) EXPECT_THAT(r.output, HasSubstr("\n  " + name + " rgb("));
  EXPECT_THAT(r.output, HasSubstr("nearest seen in the left image rgb(200, "));
}

// --overlay: the pictures exist, both views side by side, drawn over the images (not blank).
TEST(CmdDetect, OverlayPicturesOfDetectionTrackAndFit) {
  const Fixture f = MakeFixture();
  const std::string dir = (f.dir / "pictures").string();
  auto r = testing::RunCli(Args(f, f.left, f.right, f.calib) + " --overlay " + dir);
  ASSERT_EQ(r.exit_code, 0) << r.output;
  const ImageRgb8 picture = ReadImageRgb(dir + "/detect.png");
  EXPECT_EQ(picture.width, 1280);
  EXPECT_GT(picture.height, 480);  // the title band
  const ImageRgb8 left = ReadImageRgb(f.left);
  const int band = picture.height - 480;
  long changed = 0;
  for (int y = 0; y < 480; ++y) {
    for (int x = 0; x < 640; ++x) changed += picture.Pixel(x, y + band)[1] != left.Pixel(x, y)[1];
  }
  EXPECT_GT(changed, 500);     // circles, labels, epipolar curves
  EXPECT_LT(changed, 100000);  // over the image, which shows through
  // The detection records its files; fit draws on them.
  const Json markers = ReadJsonFile((f.dir / "m.json").string());
  EXPECT_TRUE(markers["images"]["left"].get<std::string>().find("left.png") != std::string::npos);
  r = testing::RunCli("fit --markers " + (f.dir / "m.json").string() + " --out " + (f.dir / "fit.json").string() +
                      " --overlay " + dir);
  EXPECT_TRUE(std::filesystem::exists(dir + "/fit.png")) << r.output;
  // A marker file without images: refused, naming what --overlay needs.
  const std::string bare = (f.dir / "bare.json").string();
  Json without = markers;
  without.erase("images");
  WriteJsonFile(bare, without);
  r = testing::RunCli("fit --markers " + bare + " --out " + (f.dir / "fit2.json").string() + " --overlay " + dir);
  EXPECT_NE(r.exit_code, 0);
  EXPECT_THAT(r.output, HasSubstr("--overlay needs each line's images and calibration"));
}

TEST(InputChecks, EachCheckSaysNothingOnGoodInput) {
  ImageFileFormat eight;
  eight.max_value = 255;
  EXPECT_FALSE(SixteenBitNote(eight, "x.png"));
  ImageFileFormat sixteen;
  sixteen.bits = 16;
  sixteen.max_value = 65535;
  ASSERT_TRUE(SixteenBitNote(sixteen, "x.png"));
  EXPECT_THAT(*SixteenBitNote(sixteen, "x.png"), ::testing::Not(HasSubstr("dark")));
  ImageRgb8 colour(4, 4, 0);
  colour.Pixel(1, 1)[0] = 255;
  EXPECT_FALSE(GreyImageProblem(colour, eight, "x.png"));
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
