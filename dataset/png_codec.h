#pragma once
// The dataset's PNG files: 8-bit RGB, 8-bit grey (masks) and 16-bit grey (depth), encoded with a
// fixed row filter per kind ("up" for RGB and depth, none for masks) and libdeflate (a faster
// deflate than zlib's, and the same standard zlib stream: any PNG reader decodes them), decoded
// with OpenCV (verify). The same pixels and level give the same bytes with a given libdeflate.

#include <cstdint>
#include <string>
#include <vector>

#include "core/image.h"

namespace handfit::dataset {

// The deflate level for the depth and mask images when `level` is asked for: on their long runs
// of one value libdeflate's level 2 is faster than its level 1 and no larger (docs/datasets.md,
// "Where the time goes"), so 1 becomes 2; other levels stay.
inline int DeflateLevelForRuns(int level) { return level == 1 ? 2 : level; }

// `compression`: deflate level 0 (stored) .. 9; std::invalid_argument outside.
std::string EncodePngRgb(const ImageRgb8& image, int compression);
std::string EncodePngGray8(const ImageGray8& image, int compression);
// value = round(depth_mm * units_per_mm), clamped to [0, 65535].
std::string EncodePngDepth16(const ImageDepth32f& depth_mm, double units_per_mm, int compression);

// Decoders return false when the bytes are not a PNG of the expected type, or when its header
// gives a size beyond the memory budget (core/image_limits.h; checked before decoding).
bool DecodePngRgb(const std::string& bytes, ImageRgb8* image);
bool DecodePngGray8(const std::string& bytes, ImageGray8* image);
bool DecodePng16(const std::string& bytes, int* width, int* height, std::vector<uint16_t>* values);

}  // namespace handfit::dataset
