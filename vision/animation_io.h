#pragma once
// Animations at the edge of the vision stage: a sequence of RGB frames as one animated WebP
// (libwebp's WebPAnimEncoder, lossless), which browsers and image viewers play.

#include <string>
#include <vector>

#include "core/image.h"

namespace handfit {

// Writes `frames` (all of one size) shown `frame_ms` each, looping. Throws std::invalid_argument
// for no frames, frames of different sizes or a non-positive duration, and std::runtime_error
// naming the file when encoding or writing fails.
void WriteAnimatedWebp(const std::string& path, const std::vector<ImageRgb8>& frames, int frame_ms);

// The frames of an animated WebP (for tests and checks): decoded with libwebp's demuxer.
// Throws std::runtime_error naming the file when it cannot be read or decoded.
std::vector<ImageRgb8> ReadAnimatedWebp(const std::string& path);

}  // namespace handfit
