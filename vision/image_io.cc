#include "vision/image_io.h"

#include <cstring>
#include <filesystem>
#include <fstream>
#include <stdexcept>

#include <opencv2/core.hpp>
#include <opencv2/imgcodecs.hpp>
#include <opencv2/imgproc.hpp>

#include "core/check.h"
#include "core/image_limits.h"

namespace handfit {
namespace {

// A PNG's size from its header, checked against the memory budget before OpenCV inflates it.
void CheckPngSizeBeforeDecoding(const std::string& path) {
  std::ifstream in(path, std::ios::binary);
  std::string header(24, '\0');
  in.read(header.data(), static_cast<std::streamsize>(header.size()));
  header.resize(static_cast<size_t>(in.gcount()));
  if (const auto size = PngSize(header)) CheckImageSize(size->first, size->second, StrCat("image file '", path, "'"));
}

}  // namespace

ImageRgb8 ReadImageRgb(const std::string& path) {
  if (!std::filesystem::is_regular_file(path)) {
    throw std::runtime_error(StrCat("image file '", path, "' does not exist"));
  }
  CheckPngSizeBeforeDecoding(path);
  cv::Mat raw;
  try {
    raw = cv::imread(path, cv::IMREAD_UNCHANGED);
  } catch (const cv::Exception& e) {
    throw std::runtime_error(StrCat("image file '", path, "' cannot be decoded: ", e.what()));
  }
  if (raw.empty()) throw std::runtime_error(StrCat("image file '", path, "' cannot be decoded as an image"));
  CheckImageSize(raw.cols, raw.rows, StrCat("image file '", path, "'"));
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
