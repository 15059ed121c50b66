#pragma once
// Reading and writing images at the edge of the vision stage (cv::imread / cv::imwrite).

#include <string>

#include "core/image.h"

namespace handfit {

// What an image file held before ReadImageRgb converted it.
struct ImageFileFormat {
  int channels = 3;   // 1 grey, 3 colour, 4 colour with alpha
  int bits = 8;       // per channel: 8 or 16
  int max_value = 0;  // the largest channel value in the file (before any scaling)
};

// Reads any image OpenCV can decode (PNG, JPEG, TIFF, ...) as 8-bit sRGB; grey images are
// expanded to three channels, alpha is dropped, 16-bit images are scaled to 8 bits (value / 257).
// `format`, when given, says what the file held. Throws std::runtime_error naming the file when it
// is missing or cannot be decoded.
ImageRgb8 ReadImageRgb(const std::string& path, ImageFileFormat* format = nullptr);

// Writes an RGB image (format by extension; PNG at zlib level 1, fast: the scenes' and the CLI's
// renders). Throws std::runtime_error naming the file.
void WriteImageRgb(const std::string& path, const ImageRgb8& image);

}  // namespace handfit
