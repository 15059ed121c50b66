#pragma once
// The memory budget of one image, checked before anything is allocated or decoded: a render, a
// dataset resolution, an image file read by `detect`. A render holds about 110 bytes per pixel
// (colour, depth, masks, the MSAA buffers and their copies; a 16384 x 16384 render took 30 GB), so
// kMaxImagePixels keeps one view under about 3 GB. A PNG's size is read from its header, so that a
// small file that inflates to gigabytes (a decompression bomb) is refused unread.

#include <cstdint>
#include <optional>
#include <string>
#include <utility>

namespace handfit {

inline constexpr int64_t kMaxImageSidePx = 16384;
inline constexpr int64_t kMaxImagePixels = 25'000'000;  // e.g. 5000 x 5000, 6144 x 4069

// Throws std::invalid_argument "<context>: image size W x H ..." unless 1 <= W, H <=
// kMaxImageSidePx and W * H <= kMaxImagePixels.
void CheckImageSize(int64_t width_px, int64_t height_px, const std::string& context);

// The width and height in a PNG's IHDR chunk; nullopt when `bytes` does not start with a PNG
// signature and an IHDR chunk (then the file is some other format, or no image).
std::optional<std::pair<int64_t, int64_t>> PngSize(const std::string& bytes);

}  // namespace handfit
