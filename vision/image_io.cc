#include "vision/image_io.h"

#include <cstring>
#include <filesystem>
#include <fstream>
#include <iterator>
#include <stdexcept>

#include <opencv2/core.hpp>
#include <opencv2/imgcodecs.hpp>
#include <opencv2/imgproc.hpp>

#include "core/check.h"
#include "core/image_limits.h"
#include "vision/png_decode.h"

namespace handfit {
namespace {

std::string ReadFileBytes(const std::string& path) {
  std::ifstream in(path, std::ios::binary);
  std::string bytes((std::istreambuf_iterator<char>(in)), std::istreambuf_iterator<char>());
  if (!in.good() && !in.eof()) throw std::runtime_error(StrCat("image file '", path, "' cannot be read"));
  return bytes;
}

// A PNG is checked by libpng first: its size against the memory budget before anything is
// inflated, and a corrupt one refused with libpng's reason, which OpenCV would print on stderr.
void CheckPngBeforeDecoding(const std::string& path, const std::string& bytes) {
  const auto size = PngSize(bytes);
  if (!size) return;
  CheckImageSize(size->first, size->second, StrCat("image file '", path, "'"));
  if (const std::string error = PngDecodeError(bytes); !error.empty()) {
    throw std::runtime_error(StrCat("image file '", path, "' is not a valid PNG: ", error));
  }
}

}  // namespace

ImageRgb8 ReadImageRgb(const std::string& path, ImageFileFormat* format) {
  if (!std::filesystem::is_regular_file(path)) {
    throw std::runtime_error(StrCat("image file '", path, "' does not exist"));
  }
  const std::string bytes_in_file = ReadFileBytes(path);
  CheckPngBeforeDecoding(path, bytes_in_file);
  cv::Mat raw;
  try {
    const cv::Mat encoded(1, static_cast<int>(bytes_in_file.size()), CV_8UC1, const_cast<char*>(bytes_in_file.data()));
    raw = cv::imdecode(encoded, cv::IMREAD_UNCHANGED);
  } catch (const cv::Exception& e) {
    throw std::runtime_error(StrCat("image file '", path, "' cannot be decoded: ", e.what()));
  }
  if (raw.empty()) throw std::runtime_error(StrCat("image file '", path, "' cannot be decoded as an image"));
  CheckImageSize(raw.cols, raw.rows, StrCat("image file '", path, "'"));
  if (format != nullptr) {
    format->channels = raw.channels();
    format->bits = raw.depth() == CV_16U ? 16 : 8;
    double max_value = 0.0;
    cv::Mat colour = raw;
    if (raw.channels() == 4) cv::cvtColor(raw, colour, cv::COLOR_BGRA2BGR);  // alpha is not image content
    cv::minMaxLoc(colour.reshape(1), nullptr, &max_value);
    format->max_value = static_cast<int>(max_value);
  }
  cv::Mat bytes;
  if (raw.depth() == CV_16U) {
    raw.convertTo(bytes, CV_8U, 1.0 / 257.0);
  } else if (raw.depth() == CV_8U) {
    bytes = raw;
  } else {
    throw std::runtime_error(StrCat("image file '", path, "' has an unsupported pixel depth (need 8 or 16 bit)"));
  }
  cv::Mat rgb;
  switch (bytes.channels()) {
    case 1: cv::cvtColor(bytes, rgb, cv::COLOR_GRAY2RGB); break;
    case 3: cv::cvtColor(bytes, rgb, cv::COLOR_BGR2RGB); break;
    case 4: cv::cvtColor(bytes, rgb, cv::COLOR_BGRA2RGB); break;
    default:
      throw std::runtime_error(StrCat("image file '", path, "' has ", bytes.channels(), " channels"));
  }
  ImageRgb8 image(rgb.cols, rgb.rows);
  for (int y = 0; y < rgb.rows; ++y) {
    std::memcpy(image.Pixel(0, y), rgb.ptr<uint8_t>(y), static_cast<size_t>(rgb.cols) * 3);
  }
  return image;
}

void WriteImageRgb(const std::string& path, const ImageRgb8& image) {
  HANDFIT_CHECK(!image.Empty(), "cannot write an empty image to '" << path << "'");
  const cv::Mat rgb(image.height, image.width, CV_8UC3, const_cast<uint8_t*>(image.data.data()));
  cv::Mat bgr;
  cv::cvtColor(rgb, bgr, cv::COLOR_RGB2BGR);
  bool ok = false;
  try {
    ok = cv::imwrite(path, bgr, {cv::IMWRITE_PNG_COMPRESSION, 1});  // ignored by other formats
  } catch (const cv::Exception& e) {
    throw std::runtime_error(StrCat("cannot write image '", path, "': ", e.what()));
  }
  if (!ok) throw std::runtime_error(StrCat("cannot write image '", path, "'"));
}

}  // namespace handfit
