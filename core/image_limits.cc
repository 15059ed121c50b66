#include "core/image_limits.h"

#include "core/check.h"

namespace handfit {

void CheckImageSize(int64_t width_px, int64_t height_px, const std::string& context) {
  HANDFIT_CHECK(width_px >= 1 && height_px >= 1 && width_px <= kMaxImageSidePx && height_px <= kMaxImageSidePx,
                context << ": image size " << width_px << " x " << height_px << " px outside [1, " << kMaxImageSidePx
                        << "] per side");
  HANDFIT_CHECK(width_px * height_px <= kMaxImagePixels,
                context << ": image size " << width_px << " x " << height_px << " px is "
                        << width_px * height_px / 1000000.0 << " Mpx, over the memory budget of "
                        << kMaxImagePixels / 1000000 << " Mpx per image (about 110 bytes per pixel when rendered)");
}

std::optional<std::pair<int64_t, int64_t>> PngSize(const std::string& bytes) {
  static constexpr char kSignature[] = "\x89PNG\r\n\x1a\n";
  // signature (8), IHDR length (4), "IHDR" (4), width (4), height (4), big-endian.
  if (bytes.size() < 24 || bytes.compare(0, 8, kSignature, 8) != 0 || bytes.compare(12, 4, "IHDR") != 0) {
    return std::nullopt;
  }
  const auto be32 = [&](size_t at) {
    int64_t v = 0;
    for (size_t i = 0; i < 4; ++i) v = (v << 8) | static_cast<unsigned char>(bytes[at + i]);
    return v;
  };
  return std::make_pair(be32(16), be32(20));
}

}  // namespace handfit
