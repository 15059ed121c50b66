#include "core/palette.h"

#include "core/check.h"
#include "core/json_io.h"

namespace handfit {

const std::array<std::string, kNumMarkers>& MarkerNames() {
  static const std::array<std::string, kNumMarkers> kNames = {"wrist", "palm",  "thumb", "index",
                                                             "middle", "ring", "little"};
  return kNames;
}

Palette LoadPalette(const std::string& path) {
  const Json root = ReadJsonFile(path);
  const std::string context = "palette '" + path + "'";
  HANDFIT_CHECK(root.contains("markers") && root["markers"].is_array(), context << ": missing array 'markers'");
  const Json& list = root["markers"];
  HANDFIT_CHECK(list.size() == kNumMarkers, context << ": expected " << kNumMarkers << " markers, got " << list.size());
  Palette palette;
  for (int i = 0; i < kNumMarkers; ++i) {
    const Json& m = list[i];
    CheckKnownKeys(m, {"id", "letter", "name", "srgb"}, context);
    HANDFIT_CHECK(m.value("id", -1) == i, context << ": marker " << i << " has id " << m.value("id", -1));
    HANDFIT_CHECK(m.value("name", "") == MarkerNames()[i],
                  context << ": marker " << i << " must be named '" << MarkerNames()[i] << "'");
    const Json& rgb = m.at("srgb");
    HANDFIT_CHECK(rgb.is_array() && rgb.size() == 3, context << ": marker " << i << " srgb must be [r, g, b]");
    palette[i].id = i;
    palette[i].name = MarkerNames()[i];
    palette[i].letter = static_cast<char>('a' + i);
    for (int c = 0; c < 3; ++c) {
      HANDFIT_CHECK(rgb[c].is_number_integer() && rgb[c].get<int>() >= 0 && rgb[c].get<int>() <= 255,
                    context << ": marker " << i << " colour component must be an integer in 0..255");
      palette[i].srgb[c] = static_cast<uint8_t>(rgb[c].get<int>());
    }
  }
  return palette;
}

std::string DefaultPalettePath() { return std::string(HANDFIT_ASSETS_DIR) + "/markers.json"; }

const Palette& DefaultPalette() {
  static const Palette kPalette = LoadPalette(DefaultPalettePath());
  return kPalette;
}

}  // namespace handfit
