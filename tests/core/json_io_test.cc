#include "core/json_io.h"

#include <cstdlib>
#include <malloc.h>
#include <new>
#include <string>

#include <gmock/gmock.h>
#include <gtest/gtest.h>

#include "core/check.h"
#include "core/json_error.h"

// Every allocation of this test program, counted, so that a parse's peak can be compared with
// JsonParsedBytes: the bytes malloc hands out for the blocks alive at once.
namespace {
size_t g_live_bytes = 0;
size_t g_peak_bytes = 0;
}  // namespace

void* operator new(size_t size) {
  void* p = std::malloc(size == 0 ? 1 : size);  // NOLINT(cppcoreguidelines-no-malloc)
  if (p == nullptr) throw std::bad_alloc();
  g_live_bytes += malloc_usable_size(p);
  g_peak_bytes = std::max(g_peak_bytes, g_live_bytes);
  return p;
}
void operator delete(void* p) noexcept {
  if (p == nullptr) return;
  g_live_bytes -= malloc_usable_size(p);
  std::free(p);  // NOLINT(cppcoreguidelines-no-malloc)
}
void operator delete(void* p, size_t /*unused*/) noexcept { operator delete(p); }

namespace handfit {
namespace {

using ::testing::EndsWith;
using ::testing::HasSubstr;
using ::testing::StartsWith;

TEST(Quoted, ShortValuesWhole) {
  EXPECT_EQ(Quoted("furlong"), "'furlong'");
  EXPECT_EQ(Quoted(""), "''");
  EXPECT_EQ(Quoted(std::string(kMaxShownBytes, 'x')), "'" + std::string(kMaxShownBytes, 'x') + "'");
  EXPECT_EQ(Abbreviated("[1, 2]"), "[1, 2]");
}

TEST(Quoted, LongValuesCutWithTheirLength) {
  const std::string big(40 << 20, 'x');  // 40 MiB
  const std::string quoted = Quoted(big);
  EXPECT_EQ(quoted, "'" + std::string(kMaxShownBytes, 'x') + "...' (41943040 bytes)");
  EXPECT_EQ(Abbreviated(big), std::string(kMaxShownBytes, 'x') + "... (41943040 bytes)");
  EXPECT_EQ(Quoted(std::string(kMaxShownBytes + 1, 'y')),
            StrCat("'", std::string(kMaxShownBytes, 'y'), "...' (65 bytes)"));
}

TEST(Quoted, CutsBetweenCharactersNotInsideOne) {
  // "é" is two bytes: 63 ASCII bytes, then characters straddling the cut at byte 64.
  const std::string text = std::string(kMaxShownBytes - 1, 'a') + "ééé";
  const std::string shown = Abbreviated(text);
  EXPECT_THAT(shown, StartsWith(std::string(kMaxShownBytes - 1, 'a') + "..."));  // é would not fit whole
  const std::string two_byte = std::string(kMaxShownBytes - 2, 'a') + "ééé";
  EXPECT_THAT(Abbreviated(two_byte), StartsWith(std::string(kMaxShownBytes - 2, 'a') + "é..."));
}

TEST(ShownJson, DumpsShortAndCutsLong) {
  EXPECT_EQ(ShownJson(Json("a")), "\"a\"");
  EXPECT_EQ(ShownJson(Json(std::string(1000, 'z'))),
            StrCat('"', std::string(kMaxShownBytes - 1, 'z'), "... (1002 bytes)"));
}

std::string SyntaxErrorOf(const std::string& text) {
  try {
    ParseJson(text);
  } catch (const JsonSyntaxError& e) {
    return e.what();
  }
  return "";
}

TEST(ParseJson, ParsesWhatTheLibraryParses) {
  const std::string text = R"({"units": "mm", "markers": {"wrist": [0, 1.5, -2e3], "palm": null}, "ok": true})";
  EXPECT_EQ(ParseJson(text), Json::parse(text));
  EXPECT_EQ(ParseJson("[]"), Json::array());
  EXPECT_EQ(ParseJson("  7 "), Json(7));
}

TEST(ParseJson, ReasonWithoutTheLibraryTag) {
  EXPECT_EQ(SyntaxErrorOf(R"({"a": 1e999})"), "number overflow parsing '1e999'");
  EXPECT_THAT(SyntaxErrorOf(R"({"a": })"),
              StartsWith("parse error at line 1, column 7: syntax error while parsing value"));
  EXPECT_THAT(SyntaxErrorOf(""), HasSubstr("unexpected end of input"));
  EXPECT_THAT(SyntaxErrorOf("[1] 2"), HasSubstr("expected end of input"));
}

TEST(ParseJson, AnUnterminatedHugeStringGivesAShortReason) {
  // The library's message quotes the token it stopped at: here the rest of a 40 MiB text.
  const std::string text = R"({"markers": ")" + std::string(40 << 20, 'x');
  const std::string reason = SyntaxErrorOf(text);
  EXPECT_THAT(reason, HasSubstr("missing closing quote"));
  EXPECT_THAT(reason, EndsWith("...' (41943041 bytes)"));  // the token: its opening quote and the rest
  EXPECT_LT(reason.size(), 250U) << reason.substr(0, 300);
}

// The bytes alive at the peak of a parse and the destruction of its result, above what was alive before.
size_t PeakParseBytes(const std::string& text) {
  const size_t before = g_live_bytes;
  g_peak_bytes = before;
  { const Json parsed = Json::parse(text); }
  return g_peak_bytes - before;
}

std::string Repeated(const std::string& item, int count, const std::string& open, const std::string& close) {
  std::string text = open;
  for (int i = 0; i < count; ++i) text += (i == 0 ? "" : ",") + item;
  return text + close;
}

TEST(JsonParsedBytes, BoundsWhatAParseAllocates) {
  std::string members = "{";
  for (int i = 0; i < 20000; ++i) members += StrCat(i == 0 ? "" : ",", "\"key_number_", i, "\": ", i);
  members += "}";
  const std::string shapes[] = {
      Repeated("0", 200000, "[", "]"),    // a flat array
      Repeated("[0]", 100000, "[", "]"),  // many one-element arrays
      Repeated("{}", 100000, "[", "]"),   // many empty objects
      Repeated("\"a string of forty bytes, not in place\"", 20000, "[", "]"),
      "[\"" + std::string(4 << 20, 's') + "\"]",          // one 4 MiB string
      members,                                            // an object of 20000 members
      Repeated("[[[[1.5]]]]", 20000, "{\"a\": [", "]}"),  // nesting
  };
  for (const std::string& text : shapes) {
    const size_t peak = PeakParseBytes(text);
    const size_t estimate = JsonParsedBytes(text);
    EXPECT_GE(estimate, peak) << text.substr(0, 40);
    EXPECT_LE(estimate, 12 * peak + 4096) << "an estimate far above the need refuses what fits: " << text.substr(0, 40);
  }
}

}  // namespace
}  // namespace handfit
