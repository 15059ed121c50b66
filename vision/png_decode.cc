#include "vision/png_decode.h"

#include <png.h>

#include "core/check.h"
#include "core/image_limits.h"

namespace handfit {
namespace {

png_uint_32 FormatOf(PngPixels kind) {
  switch (kind) {
    case PngPixels::kGray8: return PNG_FORMAT_GRAY;
    case PngPixels::kRgb8: return PNG_FORMAT_RGB;
    case PngPixels::kGray16: return PNG_FORMAT_LINEAR_Y;
  }
  return PNG_FORMAT_GRAY;
}

// Decodes `bytes` into the file's own format (kind unset) or, when the file holds exactly that
// format, into `kind`.
std::optional<DecodedPng> Decode(const std::string& bytes, std::optional<PngPixels> kind, std::string* error) {
  png_image image{};
  image.version = PNG_IMAGE_VERSION;
  if (png_image_begin_read_from_memory(&image, bytes.data(), bytes.size()) == 0) {
    *error = image.message;
    return std::nullopt;
  }
  const int64_t width = image.width, height = image.height;
  if (width > kMaxImageSidePx || height > kMaxImageSidePx || width * height > kMaxImagePixels) {
    png_image_free(&image);
    *error = StrCat("its size ", width, " x ", height, " px is over the memory budget of ", kMaxImagePixels / 1000000,
                    " Mpx");
    return std::nullopt;
  }
  if (kind && image.format != FormatOf(*kind)) {
    png_image_free(&image);
    *error = StrCat("it holds pixels of libpng format ", image.format, ", not the expected ", FormatOf(*kind));
    return std::nullopt;
  }
  image.format &= ~static_cast<png_uint_32>(PNG_FORMAT_FLAG_COLORMAP);  // a palette file is expanded
  DecodedPng out;
  out.width = static_cast<int>(width);
  out.height = static_cast<int>(height);
  out.data.resize(PNG_IMAGE_SIZE(image));
  // finish_read frees the image's memory, also on failure.
  if (png_image_finish_read(&image, nullptr, out.data.data(), 0, nullptr) == 0) {
    *error = image.message;
    return std::nullopt;
  }
  return out;
}

}  // namespace

std::optional<DecodedPng> DecodePngAs(const std::string& bytes, PngPixels kind, std::string* error) {
  return Decode(bytes, kind, error);
}

std::string PngDecodeError(const std::string& bytes) {
  std::string error;
  return Decode(bytes, std::nullopt, &error) ? std::string() : error;
}

}  // namespace handfit
