#include "reports/gnuplot.h"

#include <fstream>
#include <limits>

#include <gtest/gtest.h>

#include "tests/test_util.h"

namespace handfit {
namespace {

TEST(WriteDataFile, BlocksSeparatedByTwoBlankLines) {
  const auto dir = testing::CreateTestDir();
  WriteDataFile(dir / "a.dat", {{"first", {"x", "y"}, {{0, 1}, {1, 2}}}, {"second", {"x", "y"}, {{2, 3}}}});
  std::ifstream in(dir / "a.dat");
  const std::string text((std::istreambuf_iterator<char>(in)), std::istreambuf_iterator<char>());
  EXPECT_EQ(text, "# first\n# x y\n0 1\n1 2\n\n\n# second\n# x y\n2 3\n");
}

TEST(WriteDataFile, RefusesNonFiniteAndRaggedRows) {
  const auto dir = testing::CreateTestDir();
  EXPECT_THROW(WriteDataFile(dir / "nan.dat", {{"", {"x"}, {{std::numeric_limits<double>::quiet_NaN()}}}}),
               std::invalid_argument);
  EXPECT_THROW(WriteDataFile(dir / "ragged.dat", {{"", {"x", "y"}, {{1.0}}}}), std::invalid_argument);
}

TEST(GnuplotQuote, DoublesQuotes) { EXPECT_EQ(GnuplotQuote("it's"), "'it''s'"); }

TEST(RenderGnuplotFigure, WritesPngWithPngSignature) {
  if (!GnuplotAvailable()) GTEST_SKIP() << "gnuplot with pngcairo not installed";
  const auto dir = testing::CreateTestDir();
  WriteDataFile(dir / "data" / "line.dat", {{"", {"x", "y"}, {{0, 0}, {1, 1}, {2, 4}}}});
  const std::string png =
      RenderGnuplotFigure(dir, {"line", "plot 'data/line.dat' using 1:2 with linespoints title 'y = x^2'", 400, 300});
  EXPECT_EQ(png, "line.png");
  std::ifstream in(dir / png, std::ios::binary);
  char signature[8] = {};
  in.read(signature, 8);
  EXPECT_EQ(std::string(signature + 1, 3), "PNG");
  EXPECT_TRUE(std::filesystem::exists(dir / "plots" / "line.gp"));
}

TEST(RenderGnuplotFigure, ScriptErrorThrowsWithGnuplotMessage) {
  if (!GnuplotAvailable()) GTEST_SKIP() << "gnuplot with pngcairo not installed";
  const auto dir = testing::CreateTestDir();
  try {
    RenderGnuplotFigure(dir, {"broken", "plot 'data/does_not_exist.dat' using 1:2", 400, 300});
    FAIL() << "expected a throw";
  } catch (const std::runtime_error& e) {
    EXPECT_NE(std::string(e.what()).find("broken.gp"), std::string::npos) << e.what();
  }
}

TEST(RenderGnuplotFigure, BadNameThrows) {
  const auto dir = testing::CreateTestDir();
  EXPECT_THROW(RenderGnuplotFigure(dir, {"a/b", "plot x", 400, 300}), std::invalid_argument);
  EXPECT_THROW(RenderGnuplotFigure(dir, {"tiny", "plot x", 10, 10}), std::invalid_argument);
}

}  // namespace
}  // namespace handfit
