// The dataset's PNG files decode exactly as they were encoded (libpng), and a corrupt or
// oversized one is refused quietly: false from the decoder, nothing printed on stderr.

#include "dataset/png_codec.h"

#include <algorithm>
#include <cmath>
#include <filesystem>
#include <fstream>

#include <gmock/gmock.h>
#include <gtest/gtest.h>

#include "core/rng.h"
#include "tests/test_util.h"
#include "vision/image_io.h"

namespace handfit::dataset {
namespace {

using ::testing::HasSubstr;

ImageRgb8 NoiseRgb(int width, int height, uint64_t seed) {
  Rng rng = RngForItem(seed, 0);
  ImageRgb8 image(width, height);
  for (uint8_t& v : image.data) v = static_cast<uint8_t>(UniformReal(rng, 0.0, 256.0));
  return image;
}

TEST(PngCodec, RgbGreyAndDepthRoundTripExactly) {
  const ImageRgb8 rgb = NoiseRgb(37, 23, 1);
  ImageRgb8 rgb_back;
  ASSERT_TRUE(DecodePngRgb(EncodePngRgb(rgb, 6), &rgb_back));
  EXPECT_EQ(rgb_back.width, 37);
  EXPECT_EQ(rgb_back.height, 23);
  EXPECT_EQ(rgb_back.data, rgb.data);

  ImageGray8 mask(19, 11);
  for (size_t i = 0; i < mask.data.size(); ++i) mask.data[i] = static_cast<uint8_t>(i % 3);
  ImageGray8 mask_back;
  ASSERT_TRUE(DecodePngGray8(EncodePngGray8(mask, 6), &mask_back));
  EXPECT_EQ(mask_back.data, mask.data);

  // 16-bit depth is stored linearly: no gamma may touch it. Values span 0..65535.
  ImageDepth32f depth_mm(5, 6);
  const std::vector<float> mm = {
      0,     0.25F,   1,      255.5F, 256,        1000, 4095.75F, 16383.75F,
      16000, 123.25F, 0.125F, 2.625F, 16383.875F, -1,   20000};  // exact halves, below 0, above 65535
  for (size_t i = 0; i < depth_mm.data.size(); ++i) depth_mm.data[i] = mm[i % mm.size()];
  int w = 0, h = 0;
  std::vector<uint16_t> units;
  ASSERT_TRUE(DecodePng16(EncodePngDepth16(depth_mm, 4.0, 6), &w, &h, &units));
  ASSERT_EQ(units.size(), depth_mm.data.size());
  for (size_t i = 0; i < units.size(); ++i) {
    EXPECT_EQ(units[i], static_cast<uint16_t>(std::clamp(std::round(depth_mm.data[i] * 4.0), 0.0, 65535.0))) << i;
  }
}

TEST(PngCodec, AWrongKindIsRefused) {
  const std::string rgb = EncodePngRgb(NoiseRgb(8, 8, 2), 6);
  ImageGray8 grey;
  int w = 0, h = 0;
  std::vector<uint16_t> units;
  EXPECT_FALSE(DecodePngGray8(rgb, &grey));
  EXPECT_FALSE(DecodePng16(rgb, &w, &h, &units));
}

TEST(PngCodec, ACorruptFileIsRefusedWithoutPrinting) {
  std::string png = EncodePngRgb(NoiseRgb(64, 48, 3), 6);
  for (size_t at : {size_t{40}, png.size() / 2, png.size() - 20}) {
    std::string bad = png;
    bad[at] = static_cast<char>(bad[at] ^ 0x5a);
    ImageRgb8 image;
    ::testing::internal::CaptureStderr();
    const bool decoded = DecodePngRgb(bad, &image);
    const std::string printed = ::testing::internal::GetCapturedStderr();
    EXPECT_FALSE(decoded) << "byte " << at;
    EXPECT_EQ(printed, "") << "byte " << at;
  }
}

TEST(PngCodec, AHeaderBeyondTheBudgetIsRefusedBeforeDecoding) {
  std::string png = EncodePngRgb(NoiseRgb(8, 8, 4), 6);
  // IHDR width (bytes 16-19) set to 2^20: 8 rows of a million pixels, over 25 Mpx only if
  // inflated; the header alone must refuse it (its CRC is then wrong too, which is checked later).
  png[17] = 0x10;
  png[18] = 0;
  png[19] = 0;
  ImageRgb8 image;
  EXPECT_FALSE(DecodePngRgb(png, &image));
}

TEST(ReadImageRgb, ACorruptPngNamesTheFileAndPrintsNothing) {
  const std::filesystem::path dir = testing::CreateTestDir();
  std::string png = EncodePngRgb(NoiseRgb(64, 48, 5), 6);
  png[png.size() / 2] = static_cast<char>(png[png.size() / 2] ^ 0x5a);
  const std::string path = (dir / "corrupt.png").string();
  std::ofstream(path, std::ios::binary) << png;
  ::testing::internal::CaptureStderr();
  try {
    ReadImageRgb(path);
    ADD_FAILURE() << "a corrupt PNG was read";
  } catch (const std::runtime_error& e) {
    EXPECT_THAT(e.what(), HasSubstr("image file '" + path + "' is not a valid PNG"));
  }
  EXPECT_EQ(::testing::internal::GetCapturedStderr(), "");
}

}  // namespace
}  // namespace handfit::dataset
