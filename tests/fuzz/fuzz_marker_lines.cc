// The JSON Lines marker sequence reader (`handfit calibrate --markers`, core/marker_set.h): every
// accepted frame has finite markers within 1 km of the origin, and a blank line is the only line
// not turned into a frame.

#include <sstream>

#include "core/marker_set.h"
#include "tests/fuzz/fuzz_util.h"

extern "C" int LLVMFuzzerTestOneInput(const uint8_t* data, size_t size) {
  using namespace handfit;
  const std::string text = fuzz::AsText(data, size);
  std::istringstream in(text);
  const auto frames = fuzz::Accepted([&] { return MarkerSetsFromJsonLines(in, "fuzz"); });
  if (!frames) return 0;
  std::istringstream lines(text);
  size_t non_blank = 0;
  for (std::string line; std::getline(lines, line);) {
    non_blank += line.find_first_not_of(" \t\r") != std::string::npos ? 1 : 0;
  }
  FUZZ_EXPECT(frames->size() == non_blank);
  for (const MarkerSet& frame : *frames) {
    for (const auto& p : frame.position_mm) {
      if (p) FUZZ_EXPECT(p->allFinite() && p->cwiseAbs().maxCoeff() <= kMaxMarkerCoordinateMm);
    }
  }
  return 0;
}
