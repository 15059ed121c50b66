// The marker palette reader (--palette, core/palette.h): an accepted palette names the markers in
// their order.

#include "core/palette.h"
#include "tests/fuzz/fuzz_util.h"

extern "C" int LLVMFuzzerTestOneInput(const uint8_t* data, size_t size) {
  using namespace handfit;
  const std::filesystem::path path = fuzz::FreshScratchDir() / "palette.json";
  fuzz::WriteFile(path, fuzz::AsText(data, size));
  const auto palette = fuzz::Accepted([&] { return LoadPalette(path.string()); });
  if (!palette) return 0;
  for (int i = 0; i < kNumMarkers; ++i) FUZZ_EXPECT((*palette)[i].name == MarkerNames()[i]);
  return 0;
}
