#include "core/marker_set.h"

#include <sstream>

#include <gmock/gmock.h>
#include <gtest/gtest.h>

#include "tests/test_util.h"

namespace handfit {
namespace {

using ::testing::HasSubstr;
using ::testing::ThrowsMessage;

Json Valid() {
  return Json::parse(R"({"units":"mm","markers":{"wrist":[0,0,0],"palm":[50,14,0],"thumb":[1,2,3],
    "index":[4,5,6],"middle":[7,8,9],"ring":[10,11,12],"little":null}})");
}

std::string ErrorOf(const Json& j) {
  try {
    MarkerSetFromJson(j, "m");
  } catch (const std::invalid_argument& e) {
    return e.what();
  }
  return "";
}

TEST(MarkerSetFromJson, ParsesAndRoundTrips) {
  const MarkerSet set = MarkerSetFromJson(Valid(), "m");
  EXPECT_EQ(set.NumPresent(), 6);
  EXPECT_FALSE(set.position_mm[kLittleTip].has_value());
  EXPECT_EQ(MarkerSetToJson(set), Valid());
}

TEST(MarkerSetFromJson, ConvertsUnitsAndRejectsUnknownOnes) {
  Json j = Valid();
  j["units"] = "cm";
  EXPECT_DOUBLE_EQ((*MarkerSetFromJson(j, "m").position_mm[kPalmMarker]).x(), 500.0);
  j["units"] = "inch";
  EXPECT_THAT(ErrorOf(j), HasSubstr("unsupported units 'inch'"));
}

TEST(MarkerSetFromJson, RejectsBadMarkers) {
  Json j = Valid();
  j["markers"].erase("ring");
  EXPECT_THAT(ErrorOf(j), HasSubstr("'ring' is absent"));
  j = Valid();
  j["markers"]["ring"] = {1, 2};
  EXPECT_THAT(ErrorOf(j), HasSubstr("must be [x, y, z] or null"));
  j = Valid();
  j["markers"]["ring"] = {1, "NaN", 2};
  EXPECT_THAT(ErrorOf(j), HasSubstr("not a number"));
  j = Valid();
  j["markers"]["pinky"] = {1, 2, 3};
  EXPECT_THAT(ErrorOf(j), HasSubstr("unknown marker 'pinky'"));
}

Json WithRay() {
  Json j = Valid();
  j["rays"] = Json::parse(R"({"little": {"origin": [-12, 0, 0], "direction": [0, 3, 4]}})");
  return j;
}

std::string ObservationsErrorOf(const Json& j) {
  try {
    MarkerObservationsFromJson(j, "m");
  } catch (const std::invalid_argument& e) {
    return e.what();
  }
  return "";
}

TEST(MarkerObservationsFromJson, ParsesRaysAndRoundTrips) {
  Json j = WithRay();
  j["units"] = "cm";
  const MarkerObservations o = MarkerObservationsFromJson(j, "m");
  EXPECT_EQ(o.points.NumPresent(), 6);
  ASSERT_TRUE(o.HasRay(kLittleTip));
  EXPECT_EQ(o.NumRays(), 1);
  EXPECT_DOUBLE_EQ(o.rays[kLittleTip]->origin_mm.x(), -120.0);  // the units apply to the origin
  EXPECT_DOUBLE_EQ(o.rays[kLittleTip]->direction.y(), 0.6);     // normalised, unitless
  const MarkerObservations back = MarkerObservationsFromJson(MarkerObservationsToJson(o), "back");
  EXPECT_EQ(back.rays[kLittleTip]->origin_mm, o.rays[kLittleTip]->origin_mm);
  EXPECT_EQ(back.rays[kLittleTip]->direction, o.rays[kLittleTip]->direction);
  EXPECT_EQ(back.points.position_mm, o.points.position_mm);
  // Without "rays" it is the marker set; the writer always writes the object.
  const MarkerObservations plain = MarkerObservationsFromJson(Valid(), "m");
  EXPECT_EQ(plain.NumRays(), 0);
  EXPECT_TRUE(MarkerObservationsToJson(plain)["rays"].empty());
}

TEST(MarkerObservationsFromJson, RejectsBadRays) {
  Json j = WithRay();
  j["rays"]["ring"] = j["rays"]["little"];
  EXPECT_THAT(ObservationsErrorOf(j), HasSubstr("marker 'ring' has both a point and a ray"));
  j = WithRay();
  j["rays"]["little"]["direction"] = Json::array({0, 0, 0});
  EXPECT_THAT(ObservationsErrorOf(j), HasSubstr("ray of 'little' has a zero direction"));
  j = WithRay();
  j["rays"]["little"]["origin"] = Json::array({0, "nan", 0});
  EXPECT_THAT(ObservationsErrorOf(j), HasSubstr("ray of 'little' origin coordinate 1 is not a number"));
  j = WithRay();
  j["rays"]["little"].erase("direction");
  EXPECT_THAT(ObservationsErrorOf(j), HasSubstr("\"direction\""));
  j = WithRay();
  j["rays"]["pinky"] = j["rays"]["little"];
  EXPECT_THAT(ObservationsErrorOf(j), HasSubstr("unknown marker 'pinky'"));
  j = WithRay();
  j["rays"] = Json::array();
  EXPECT_THAT(ObservationsErrorOf(j), HasSubstr("'rays' must be an object"));
}

TEST(MarkerSetsFromJsonLines, ReadsEveryLineAndSkipsBlankOnes) {
  const std::string line = Valid().dump();
  std::istringstream in(line + "\n\n  \r\n" + line + "\r\n" + line);
  const std::vector<MarkerSet> frames = MarkerSetsFromJsonLines(in, "seq.jsonl");
  ASSERT_EQ(frames.size(), 3U);
  for (const MarkerSet& f : frames) EXPECT_EQ(MarkerSetToJson(f), Valid());
}

TEST(MarkerSetsFromJsonLines, NamesTheLineThatFails) {
  const auto error_of = [](const std::string& text) {
    std::istringstream in(text);
    try {
      MarkerSetsFromJsonLines(in, "seq.jsonl");
    } catch (const std::invalid_argument& e) {
      return std::string(e.what());
    }
    return std::string();
  };
  const std::string line = Valid().dump() + "\n";
  EXPECT_THAT(error_of(line + "\n{\"units\": \"mm\"\n"), HasSubstr("seq.jsonl line 3: not JSON"));
  EXPECT_THAT(error_of(line + "[1, 2]\n"), HasSubstr("seq.jsonl line 2: expected a JSON object, got array"));
  // nlohmann reports a number beyond double's range as out_of_range, not as a parse error.
  EXPECT_THAT(error_of(line + R"({"units": "mm", "markers": {"wrist": [1e999, 0, 0]}})"),
              HasSubstr("seq.jsonl line 2: not JSON"));
  Json far = Valid();
  far["markers"]["wrist"] = Json::array({0, 0, 1e300});
  EXPECT_THAT(error_of(line + line + far.dump()),
              HasSubstr("seq.jsonl line 3: marker 'wrist' coordinate 2 is 1e+300 mm"));
}

TEST(ReadMarkerSetLines, RefusesADirectoryAndAMissingFile) {
  const auto dir = testing::CreateTestDir();
  EXPECT_THAT([&] { ReadMarkerSetLines(dir.string()); },
              ThrowsMessage<std::runtime_error>(HasSubstr("is a directory")));
  EXPECT_THAT([&] { ReadMarkerSetLines((dir / "absent.jsonl").string()); },
              ThrowsMessage<std::runtime_error>(HasSubstr("cannot open marker file")));
}

}  // namespace
}  // namespace handfit
