#pragma once
// Reading and writing images at the edge of the vision stage (cv::imread / cv::imwrite).

#include <string>

#include "core/image.h"

namespace handfit {

// Reads any image OpenCV can decode (PNG, JPEG, TIFF, ...) as 8-bit sRGB; grey images are
// expanded to three channels, alpha is dropped, 16-bit images are scaled to 8 bits. Throws
// std::runtime_error naming the file when it is missing or cannot be decoded.
ImageRgb8 ReadImageRgb(const std::string& path);

// Writes an RGB image (format by extension; PNG at zlib level 1, fast: the scenes' and the CLI's
// renders). Throws std::runtime_error naming the file.
void WriteImageRgb(const std::string& path, const ImageRgb8& image);

}  // namespace handfit
