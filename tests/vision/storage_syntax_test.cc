#include "vision/storage_syntax.h"

#include <stdexcept>
#include <string>

#include <gmock/gmock.h>
#include <gtest/gtest.h>

namespace handfit {
namespace {

using ::testing::HasSubstr;

std::string ErrorOf(const std::string& text) {
  try {
    CheckStorageSyntax(text, "calibration 'c'");
  } catch (const std::runtime_error& e) {
    return e.what();
  }
  return "accepted";
}

std::string Repeated(const std::string& piece, int times) {
  std::string out;
  for (int i = 0; i < times; ++i) out += piece;
  return out;
}

// Nested lists `depth` levels deep below a top-level map (which is level 1).
std::string NestedYaml(int depth) {
  return "%YAML:1.0\n---\nimageSize: " + Repeated("[", depth - 1) + Repeated("]", depth - 1) + "\n";
}
std::string NestedJson(int depth) { return "{\"a\": " + Repeated("[", depth - 1) + Repeated("]", depth - 1) + "}"; }
std::string NestedXml(int depth) {
  return "<?xml version=\"1.0\"?>\n<opencv_storage>" + Repeated("<a>", depth - 1) + Repeated("</a>", depth - 1) +
         "</opencv_storage>\n";
}

TEST(StorageSyntax, TellsTheFormatsApartAsOpenCvDoes) {
  EXPECT_EQ(CheckStorageSyntax("%YAML:1.0\n---\nimageSize: [ 640, 480 ]\n", "c"), StorageFormat::kYaml);
  EXPECT_EQ(CheckStorageSyntax("\xEF\xBB\xBF%YAML:1.0\n---\na: !!opencv-matrix\n   rows: 1\n", "c"),
            StorageFormat::kYaml);
  EXPECT_EQ(CheckStorageSyntax("{\n  \"imageSize\": [640, 480]\n}\n", "c"), StorageFormat::kJson);
  EXPECT_EQ(CheckStorageSyntax("<?xml version=\"1.0\"?>\n<opencv_storage><a>1</a></opencv_storage>\n", "c"),
            StorageFormat::kXml);
  EXPECT_THAT(ErrorOf(""), HasSubstr("calibration 'c' is empty"));
  EXPECT_THAT(ErrorOf("imageSize: [ 640, 480 ]\n"),
              HasSubstr("it must start with \"%YAML:1.0\" (YAML), \"{\" (JSON) or \"<?xml\" (XML)"));
}

// A fuzzer's finding: `cv::FileStorage::open` never returns on this text.
TEST(StorageSyntax, RefusesTheYamlThatHangsOpenCv) {
  EXPECT_EQ(ErrorOf("%YAML:1.0\n---imageSize: [ 6400 ]\ncam-3\n   dt:   rows: 3\n"),
            "calibration 'c' is not valid YAML: line 4, column 6: could not find expected ':'");
}

TEST(StorageSyntax, NamesTheLineOfAnError) {
  EXPECT_THAT(ErrorOf("%YAML:1.0\n---\na: [ 1, 2\nb: 3\n"), HasSubstr("is not valid YAML: line 4, column"));
  EXPECT_THAT(ErrorOf("%YAML:1.0\n---\na: \x81\n"),
              HasSubstr("is not valid YAML: byte 18: invalid leading UTF-8 octet"));
  EXPECT_THAT(ErrorOf("{\"a\": [1, 2}"),
              HasSubstr("is not valid JSON: parse error at line 1, column 12: syntax error while parsing array"));
  EXPECT_THAT(ErrorOf("{\"a\": 1} trailing"), HasSubstr("is not valid JSON"));
  EXPECT_THAT(ErrorOf("<?xml version=\"1.0\"?>\n<opencv_storage>\n<a>1</b>\n</opencv_storage>\n"),
              HasSubstr("is not valid XML: line 3: Opening and ending tag mismatch"));
}

// OpenCV's readers recurse once per level: deep text is refused before it reaches them.
TEST(StorageSyntax, RefusesNestingPastTheLimitInEveryFormat) {
  EXPECT_EQ(ErrorOf(NestedYaml(kMaxStorageDepth)), "accepted");
  EXPECT_EQ(ErrorOf(NestedJson(kMaxStorageDepth)), "accepted");
  EXPECT_EQ(ErrorOf(NestedXml(kMaxStorageDepth)), "accepted");
  EXPECT_THAT(ErrorOf(NestedYaml(kMaxStorageDepth + 1)), HasSubstr("nests YAML maps and lists more than 8 levels"));
  EXPECT_THAT(ErrorOf(NestedJson(kMaxStorageDepth + 1)), HasSubstr("nests JSON objects and arrays more than 8"));
  EXPECT_THAT(ErrorOf(NestedXml(kMaxStorageDepth + 1)), HasSubstr("nests XML elements more than 8 levels"));
  EXPECT_THAT(ErrorOf(NestedYaml(60000)), HasSubstr("more than 8 levels"));
  EXPECT_THAT(ErrorOf(NestedJson(60000)), HasSubstr("more than 8 levels"));
}

TEST(StorageSyntax, RefusesWhatOpenCvCannotReadSafely) {
  EXPECT_THAT(ErrorOf("%YAML:1.0\n---\na: &x [ 1 ]\nb: *x\n"), HasSubstr("line 4: a YAML alias (*name)"));
  const std::string laughs =
      "<?xml version=\"1.0\"?>\n<!DOCTYPE l [<!ENTITY a \"aaaaaaaa\"><!ENTITY b \"&a;&a;&a;&a;&a;&a;\">]>\n"
      "<opencv_storage><T>&b;</T></opencv_storage>\n";
  EXPECT_THAT(ErrorOf(laughs), HasSubstr("an XML document type declaration"));
  const std::string big = "%YAML:1.0\n---\na: \"" + std::string(kMaxStorageBytes, 'x') + "\"\n";
  EXPECT_THAT(ErrorOf(big), HasSubstr("holds 1048596 bytes; a calibration is a few kilobytes (at most 1048576"));
}

}  // namespace
}  // namespace handfit
