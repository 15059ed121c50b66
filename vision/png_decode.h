#pragma once
// PNG decoding through libpng's simplified API, which returns a corrupt file's reason instead of
// printing "libpng error: ..." on stderr as a decode through OpenCV does. The size in the header is
// checked against the memory budget (core/image_limits.h) before any pixel is inflated.

#include <cstdint>
#include <optional>
#include <string>
#include <vector>

namespace handfit {

enum class PngPixels { kGray8, kRgb8, kGray16 };

struct DecodedPng {
  int width = 0;
  int height = 0;
  std::vector<uint8_t> data;  // rows packed top to bottom; 16-bit samples in native byte order
};

// The pixels of `bytes` when they are a PNG of exactly `kind` (grey or RGB without alpha, 8 or
// 16 bits, no palette) that decodes within the budget; else nullopt, with the reason in *error.
std::optional<DecodedPng> DecodePngAs(const std::string& bytes, PngPixels kind, std::string* error);

// "" when `bytes` decode as a PNG of any kind within the budget, else the reason.
std::string PngDecodeError(const std::string& bytes);

}  // namespace handfit
