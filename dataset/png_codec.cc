#include "dataset/png_codec.h"

#include <algorithm>
#include <cmath>
#include <cstring>
#include <libdeflate.h>
#include <memory>
#include <optional>
#include <stdexcept>

#include "core/check.h"
#include "vision/png_decode.h"

namespace handfit::dataset {
namespace {

// PNG row filter types (PNG spec 9.2).
constexpr uint8_t kFilterNone = 0;
constexpr uint8_t kFilterUp = 2;
constexpr uint8_t kColorGrey = 0;
constexpr uint8_t kColorRgb = 2;

// One libdeflate compressor per thread, re-made when the level changes (allocating one costs
// more than compressing a mask).
libdeflate_compressor* ThreadCompressor(int level) {
  struct Cache {
    std::unique_ptr<libdeflate_compressor, decltype(&libdeflate_free_compressor)> compressor{nullptr,
                                                                                            &libdeflate_free_compressor};
    int level = -1;
  };
  thread_local Cache cache;
  if (cache.level != level) {
    cache.compressor.reset(libdeflate_alloc_compressor(level));
    HANDFIT_CHECK(cache.compressor != nullptr, "PNG encoding: libdeflate has no compression level " << level);
    cache.level = level;
  }
  return cache.compressor.get();
}

void AppendU32(uint32_t v, std::string* out) {
  const char bytes[4] = {static_cast<char>(v >> 24), static_cast<char>(v >> 16), static_cast<char>(v >> 8),
                         static_cast<char>(v)};
  out->append(bytes, 4);
}

// A PNG chunk: length, type, data, CRC-32 of type and data.
void AppendChunk(const char* type, const void* data, size_t bytes, std::string* out) {
  AppendU32(static_cast<uint32_t>(bytes), out);
  const size_t at = out->size();
  out->append(type, 4);
  out->append(static_cast<const char*>(data), bytes);
  AppendU32(libdeflate_crc32(0, out->data() + at, bytes + 4), out);
}

// `height` rows of `row_bytes` bytes each, already in PNG sample order (16-bit samples
// big-endian), filtered with `filter` (none or up), zlib-compressed in one IDAT chunk.
std::string EncodePng(const uint8_t* rows, int width, int height, size_t row_bytes, int bit_depth, uint8_t color_type,
                      uint8_t filter, int compression) {
  HANDFIT_CHECK(compression >= 0 && compression <= 9, "PNG compression level " << compression << " outside [0, 9]");
  thread_local std::vector<uint8_t> filtered;
  thread_local std::vector<uint8_t> deflated;
  const size_t stride = row_bytes + 1;
  filtered.resize(stride * static_cast<size_t>(height));
  for (int y = 0; y < height; ++y) {
    uint8_t* out = filtered.data() + stride * static_cast<size_t>(y);
    const uint8_t* row = rows + row_bytes * static_cast<size_t>(y);
    out[0] = filter;
    if (filter == kFilterUp && y > 0) {
      const uint8_t* above = row - row_bytes;
      for (size_t i = 0; i < row_bytes; ++i) out[1 + i] = static_cast<uint8_t>(row[i] - above[i]);
    } else {
      std::memcpy(out + 1, row, row_bytes);
    }
  }
  libdeflate_compressor* compressor = ThreadCompressor(compression);
  deflated.resize(libdeflate_zlib_compress_bound(compressor, filtered.size()));
  const size_t deflated_bytes =
      libdeflate_zlib_compress(compressor, filtered.data(), filtered.size(), deflated.data(), deflated.size());
  if (deflated_bytes == 0) throw std::runtime_error("PNG encoding: libdeflate found no room for the compressed rows");
  std::string png;
  png.reserve(8 + 25 + 12 + deflated_bytes + 12);
  png.append("\x89PNG\r\n\x1a\n", 8);
  std::string header;
  AppendU32(static_cast<uint32_t>(width), &header);
  AppendU32(static_cast<uint32_t>(height), &header);
  header += {static_cast<char>(bit_depth), static_cast<char>(color_type), 0, 0, 0};  // deflate, filter set 0, no interlace
  AppendChunk("IHDR", header.data(), header.size(), &png);
  AppendChunk("IDAT", deflated.data(), deflated_bytes, &png);
  AppendChunk("IEND", nullptr, 0, &png);
  return png;
}

}  // namespace

// Filters: "up" for RGB and depth (smooth vertically; within 10 % of the adaptive choice's
// size at a third of its time), none for the label masks (long runs of one value).
std::string EncodePngRgb(const ImageRgb8& image, int compression) {
  return EncodePng(image.data.data(), image.width, image.height, 3 * static_cast<size_t>(image.width), 8, kColorRgb,
                   kFilterUp, compression);
}

std::string EncodePngGray8(const ImageGray8& image, int compression) {
  return EncodePng(image.data.data(), image.width, image.height, static_cast<size_t>(image.width), 8, kColorGrey,
                   kFilterNone, compression);
}

std::string EncodePngDepth16(const ImageDepth32f& depth_mm, double units_per_mm, int compression) {
  thread_local std::vector<uint8_t> big_endian;
  big_endian.resize(2 * depth_mm.data.size());
  for (size_t i = 0; i < depth_mm.data.size(); ++i) {
    // round(clamp(x)) = clamp(round(x)) here; std::round of x in [0, 65535] without the libm
    // call: trunc plus one when the (exact) fraction is at least a half, bit for bit the same.
    const double x = std::clamp(static_cast<double>(depth_mm.data[i]) * units_per_mm, 0.0, 65535.0);
    const auto whole = static_cast<uint32_t>(x);
    const auto value = static_cast<uint16_t>(whole + (x - whole >= 0.5 ? 1 : 0));
    big_endian[2 * i] = static_cast<uint8_t>(value >> 8);
    big_endian[2 * i + 1] = static_cast<uint8_t>(value);
  }
  return EncodePng(big_endian.data(), depth_mm.width, depth_mm.height, 2 * static_cast<size_t>(depth_mm.width), 16,
                   kColorGrey, kFilterUp, compression);
}

bool DecodePngRgb(const std::string& bytes, ImageRgb8* image) {
  std::string error;
  const std::optional<DecodedPng> png = DecodePngAs(bytes, PngPixels::kRgb8, &error);
  if (!png) return false;
  *image = ImageRgb8(png->width, png->height);
  std::copy(png->data.begin(), png->data.end(), image->Pixel(0, 0));
  return true;
}

bool DecodePngGray8(const std::string& bytes, ImageGray8* image) {
  std::string error;
  const std::optional<DecodedPng> png = DecodePngAs(bytes, PngPixels::kGray8, &error);
  if (!png) return false;
  *image = ImageGray8(png->width, png->height);
  std::copy(png->data.begin(), png->data.end(), image->Pixel(0, 0));
  return true;
}

bool DecodePng16(const std::string& bytes, int* width, int* height, std::vector<uint16_t>* values) {
  std::string error;
  const std::optional<DecodedPng> png = DecodePngAs(bytes, PngPixels::kGray16, &error);
  if (!png) return false;
  *width = png->width;
  *height = png->height;
  values->resize(png->data.size() / 2);
  std::memcpy(values->data(), png->data.data(), png->data.size());
  return true;
}

}  // namespace handfit::dataset
