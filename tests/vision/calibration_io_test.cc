#include "vision/calibration_io.h"

#include <fstream>
#include <iterator>
#include <stdexcept>
#include <string>

#include <gmock/gmock.h>
#include <gtest/gtest.h>

#include "tests/matchers.h"
#include "tests/test_util.h"

namespace handfit {
namespace {

using ::testing::HasSubstr;

StereoCalibration MakeCalibration() {
  StereoCalibration calib;
  calib.camera1.fx_px = 612.5;
  calib.camera1.fy_px = 611.25;
  calib.camera1.cx_px = 320.25;
  calib.camera1.cy_px = 241.0;
  calib.camera1.distortion = {-0.12, 0.03, 0.0005, -0.0004, 0.001};
  calib.camera2 = calib.camera1;
  calib.camera2.fx_px = 605.0;
  calib.R = Eigen::AngleAxisd(0.1, Eigen::Vector3d(0.2, 1.0, 0.1).normalized()).toRotationMatrix();
  calib.T = Eigen::Vector3d(-118.5, 1.5, 4.0);
  return calib;
}

void ExpectSameCalibration(const StereoCalibration& a, const StereoCalibration& b) {
  constexpr double kTol = 1e-12;
  for (const auto& [ca, cb] : {std::pair{&a.camera1, &b.camera1}, std::pair{&a.camera2, &b.camera2}}) {
    EXPECT_EQ(ca->width_px, cb->width_px);
    EXPECT_EQ(ca->height_px, cb->height_px);
    EXPECT_THAT(ca->K(), EigenNear(cb->K(), kTol));
    for (int i = 0; i < 5; ++i) EXPECT_NEAR(ca->distortion[i], cb->distortion[i], kTol);
  }
  EXPECT_THAT(a.R, EigenNear(b.R, kTol));
  EXPECT_THAT(a.T, EigenNear(b.T, kTol));
}

std::string WriteText(const std::filesystem::path& path, const std::string& text) {
  std::ofstream(path) << text;
  return path.string();
}

// A file as a user's own cv::stereoCalibrate script writes it.
std::string ValidYaml(const std::string& r_row0 = "1., 0., 0.", const std::string& t = "-120., 0., 0.") {
  return "%YAML:1.0\n---\n"
         "imageSize: [ 640, 480 ]\n"
         "cameraMatrix1: !!opencv-matrix\n   rows: 3\n   cols: 3\n   dt: d\n"
         "   data: [ 600., 0., 319.5, 0., 600., 239.5, 0., 0., 1. ]\n"
         "distCoeffs1: !!opencv-matrix\n   rows: 1\n   cols: 5\n   dt: d\n   data: [ 0., 0., 0., 0., 0. ]\n"
         "cameraMatrix2: !!opencv-matrix\n   rows: 3\n   cols: 3\n   dt: d\n"
         "   data: [ 600., 0., 319.5, 0., 600., 239.5, 0., 0., 1. ]\n"
         "distCoeffs2: !!opencv-matrix\n   rows: 1\n   cols: 4\n   dt: d\n   data: [ 0.01, 0., 0., 0. ]\n"
         "R: !!opencv-matrix\n   rows: 3\n   cols: 3\n   dt: d\n   data: [ " +
         r_row0 +
         ", 0., 1., 0., 0., 0., 1. ]\n"
         "T: !!opencv-matrix\n   rows: 3\n   cols: 1\n   dt: d\n   data: [ " +
         t + " ]\n";
}

TEST(StereoCalibrationIo, RoundTripsYamlAndJson) {
  const auto dir = testing::CreateTestDir();
  const StereoCalibration calib = MakeCalibration();
  for (const char* name : {"calib.yml", "calib.yaml", "calib.json", "calib.xml"}) {
    const std::string path = (dir / name).string();
    WriteStereoCalibration(path, calib);
    ExpectSameCalibration(ReadStereoCalibration(path), calib);
  }
}

TEST(StereoCalibrationIo, ReadsStereoCalibrateStyleYaml) {
  const auto dir = testing::CreateTestDir();
  const StereoCalibration calib = ReadStereoCalibration(WriteText(dir / "c.yml", ValidYaml()));
  EXPECT_EQ(calib.camera1.width_px, 640);
  EXPECT_EQ(calib.camera2.height_px, 480);
  EXPECT_DOUBLE_EQ(calib.camera2.distortion[0], 0.01);
  EXPECT_DOUBLE_EQ(calib.BaselineMm(), 120.0);
}

TEST(StereoCalibrationIo, WritesDifferingImageSizes) {
  const auto dir = testing::CreateTestDir();
  StereoCalibration calib = MakeCalibration();
  calib.camera2.width_px = 1280;
  calib.camera2.height_px = 960;
  WriteStereoCalibration((dir / "c.yml").string(), calib);
  ExpectSameCalibration(ReadStereoCalibration((dir / "c.yml").string()), calib);
}

TEST(StereoCalibrationIo, MissingFileNamesThePath) {
  try {
    ReadStereoCalibration("/nonexistent/calib.yml");
    FAIL() << "expected an exception";
  } catch (const std::runtime_error& e) {
    EXPECT_THAT(e.what(), HasSubstr("/nonexistent/calib.yml"));
  }
}

TEST(StereoCalibrationIo, RejectsNonOrthonormalR) {
  const auto dir = testing::CreateTestDir();
  const std::string path = WriteText(dir / "c.yml", ValidYaml("1., 0.2, 0."));
  try {
    ReadStereoCalibration(path);
    FAIL() << "expected an exception";
  } catch (const std::invalid_argument& e) {
    EXPECT_THAT(e.what(), HasSubstr(path));
    EXPECT_THAT(e.what(), HasSubstr("orthonormal"));
  }
}

TEST(StereoCalibrationIo, RejectsZeroBaseline) {
  const auto dir = testing::CreateTestDir();
  const std::string path = WriteText(dir / "c.yml", ValidYaml("1., 0., 0.", "0., 0., 0."));
  EXPECT_THAT([&] { ReadStereoCalibration(path); },
              ::testing::ThrowsMessage<std::invalid_argument>(HasSubstr("baseline")));
}

TEST(StereoCalibrationIo, MissingFieldIsNamed) {
  const auto dir = testing::CreateTestDir();
  std::string yaml = ValidYaml();
  yaml = yaml.substr(0, yaml.find("T: !!opencv"));
  const std::string path = WriteText(dir / "c.yml", yaml);
  EXPECT_THAT([&] { ReadStereoCalibration(path); },
              ::testing::ThrowsMessage<std::invalid_argument>(HasSubstr("'T' is missing")));
}

TEST(StereoCalibrationIo, RejectsNonPositiveFocalLength) {
  const auto dir = testing::CreateTestDir();
  std::string yaml = ValidYaml();
  yaml.replace(yaml.find("600., 0., 319.5"), 4, "-600");
  const std::string path = WriteText(dir / "c.yml", yaml);
  EXPECT_THAT([&] { ReadStereoCalibration(path); },
              ::testing::ThrowsMessage<std::invalid_argument>(HasSubstr("focal")));
}

TEST(StereoCalibrationIo, RejectsGarbage) {
  const auto dir = testing::CreateTestDir();
  const std::string path = WriteText(dir / "c.yml", "this is : not [ a calibration");
  EXPECT_ANY_THROW(ReadStereoCalibration(path));
  EXPECT_THROW(WriteStereoCalibration((dir / "c.txt").string(), MakeCalibration()), std::invalid_argument);
}

// A matrix's declared size is checked before it is read: OpenCV would allocate what "cols" says.
TEST(StereoCalibrationIo, RefusesAMatrixSizeBeforeReadingIt) {
  const std::string valid = ValidYaml();
  const auto with = [&valid](const std::string& from, const std::string& to) {
    std::string text = valid;
    text.replace(text.find(from), from.size(), to);
    return text;
  };
  const auto error_of = [](const std::string& text) {
    try {
      ParseStereoCalibration(text, "c.yml");
    } catch (const std::invalid_argument& e) {
      return std::string(e.what());
    }
    return std::string("accepted");
  };
  EXPECT_THAT(error_of(with("rows: 3\n   cols: 3", "rows: 3\n   cols: 2147483647")),
              HasSubstr("c.yml: calibration field 'cameraMatrix1' declares 3 x 2147483647 values: a calibration matrix "
                        "has 1 to 64"));
  EXPECT_THAT(error_of(with("rows: 3\n   cols: 3", "rows: 3\n   cols: \"x\"")),
              HasSubstr("'cameraMatrix1': 'rows' and 'cols' must be integers"));
  EXPECT_THAT(error_of(with("rows: 1\n   cols: 5", "rows: 1\n   cols: 6")),
              HasSubstr("'distCoeffs1' declares 1 x 6 values but 'data' holds 5"));
}

// The text of a file parses to what the file reads as, in each format; bad text names the context.
TEST(StereoCalibrationIo, ParsesTheTextOfAFile) {
  const auto dir = testing::CreateTestDir();
  const StereoCalibration calib = MakeCalibration();
  for (const char* name : {"calib.yml", "calib.json", "calib.xml"}) {
    const std::string path = (dir / name).string();
    WriteStereoCalibration(path, calib);
    std::ifstream in(path);
    const std::string text((std::istreambuf_iterator<char>(in)), std::istreambuf_iterator<char>());
    ExpectSameCalibration(ParseStereoCalibration(text, name), ReadStereoCalibration(path));
  }
  try {
    ParseStereoCalibration(ValidYaml("2., 0., 0."), "000003.calib.yml");
    FAIL() << "a non-orthonormal R was accepted";
  } catch (const std::invalid_argument& e) {
    EXPECT_NE(std::string(e.what()).find("000003.calib.yml"), std::string::npos) << e.what();
  }
  EXPECT_ANY_THROW(ParseStereoCalibration("this is : not [ a calibration", "garbage"));
  // A top level that is not a map of fields (here a list): OpenCV asserts on fs["imageSize"].
  EXPECT_THAT([&] { ParseStereoCalibration("%YAML:1.0\n---\n- 1\n- 2\n", "list.yml"); },
              ::testing::ThrowsMessage<std::invalid_argument>(HasSubstr("list.yml: not a calibration: the top level")));
  // A key split over two lines, which OpenCV's YAML reader takes as a string of negative length.
  std::string split_key = ValidYaml();
  split_key.replace(split_key.rfind("   data: ["), 10, "   data dt: d\n   : [");
  EXPECT_THAT([&] { ParseStereoCalibration(split_key, "split.yml"); },
              ::testing::ThrowsMessage<std::runtime_error>(HasSubstr("calibration 'split.yml' is not valid YAML")));
}

// Text on which OpenCV's reader never returns is refused by the syntax check, from a file too.
TEST(StereoCalibrationIo, RefusesTextThatHangsOpenCvsReader) {
  const auto dir = testing::CreateTestDir();
  const std::string path = WriteText(dir / "hang.yml", "%YAML:1.0\n---imageSize: [ 6400 ]\ncam-3\n   dt:   rows: 3\n");
  EXPECT_THAT([&] { ReadStereoCalibration(path); },
              ::testing::ThrowsMessage<std::runtime_error>(
                  HasSubstr("calibration file '" + path + "' is not valid YAML: line 4, column 6")));
}

TEST(CheckImageSizesMatch, NamesBothSizes) {
  const StereoCalibration calib;  // 640x480
  EXPECT_NO_THROW(CheckImageSizesMatch(calib, {640, 480}, {640, 480}));
  EXPECT_THAT([&] { CheckImageSizesMatch(calib, {640, 480}, {640, 479}); },
              ::testing::ThrowsMessage<std::invalid_argument>(HasSubstr("640x479")));
  EXPECT_THAT([&] { CheckImageSizesMatch(calib, {1280, 960}, {1280, 960}); },
              ::testing::ThrowsMessage<std::invalid_argument>(HasSubstr("calibration says 640x480")));
}

TEST(UndistortPixel, InvertsProjectionWithDistortion) {
  const StereoCalibration calib = MakeCalibration();
  constexpr double kTolPx = 1e-8;
  for (double x = -150; x <= 150; x += 50) {
    for (double y = -100; y <= 100; y += 50) {
      const Eigen::Vector3d p(x, y, 500);
      const Eigen::Vector2d pixel = *ProjectToPixel(calib.camera1, p);
      const Eigen::Vector2d xy = PixelToNormalized(calib.camera1, pixel);
      ASSERT_THAT(xy, EigenNear(Eigen::Vector2d(x / 500, y / 500), kTolPx / 600));
      CameraIntrinsics ideal = calib.camera1;
      ideal.distortion = {0, 0, 0, 0, 0};
      ASSERT_THAT(UndistortPixel(calib.camera1, pixel), EigenNear(*ProjectToPixel(ideal, p), kTolPx));
    }
  }
}

}  // namespace
}  // namespace handfit
