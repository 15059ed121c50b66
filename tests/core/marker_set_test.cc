#include "core/marker_set.h"

#include <gmock/gmock.h>
#include <gtest/gtest.h>

namespace handfit {
namespace {

using ::testing::HasSubstr;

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

}  // namespace
}  // namespace handfit
