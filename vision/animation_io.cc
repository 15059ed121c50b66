// WriteAnimatedWebp / ReadAnimatedWebp (vision/animation_io.h).

#include "vision/animation_io.h"

#include <cstring>
#include <fstream>
#include <iterator>
#include <memory>
#include <stdexcept>
#include <webp/demux.h>
#include <webp/encode.h>
#include <webp/mux.h>

#include "core/check.h"

namespace handfit {
namespace {

struct EncoderDeleter {
  void operator()(WebPAnimEncoder* e) const { WebPAnimEncoderDelete(e); }
};
struct DecoderDeleter {
  void operator()(WebPAnimDecoder* d) const { WebPAnimDecoderDelete(d); }
};

}  // namespace

void WriteAnimatedWebp(const std::string& path, const std::vector<ImageRgb8>& frames, int frame_ms) {
  HANDFIT_CHECK(!frames.empty(), "animation '" << path << "': no frames");
  HANDFIT_CHECK(frame_ms > 0, "animation '" << path << "': frame duration " << frame_ms << " ms must be > 0");
  const int width = frames.front().width, height = frames.front().height;
  for (size_t i = 0; i < frames.size(); ++i) {
    HANDFIT_CHECK(frames[i].width == width && frames[i].height == height,
                  "animation '" << path << "': frame " << i << " is " << frames[i].width << "x" << frames[i].height
                                << ", the first " << width << "x" << height);
  }
  WebPAnimEncoderOptions options;
  HANDFIT_CHECK(WebPAnimEncoderOptionsInit(&options), "animation: libwebp version mismatch");
  std::unique_ptr<WebPAnimEncoder, EncoderDeleter> encoder(WebPAnimEncoderNew(width, height, &options));
  if (!encoder) throw std::runtime_error("animation '" + path + "': cannot create the WebP encoder");
  WebPConfig config;
  HANDFIT_CHECK(WebPConfigInit(&config), "animation: libwebp version mismatch");
  config.lossless = 1;
  config.method = 1;  // fast; lossless either way
  int timestamp_ms = 0;
  for (const ImageRgb8& frame : frames) {
    WebPPicture picture;
    HANDFIT_CHECK(WebPPictureInit(&picture), "animation: libwebp version mismatch");
    picture.use_argb = 1;
    picture.width = width;
    picture.height = height;
    const bool imported = WebPPictureImportRGB(&picture, frame.data.data(), 3 * width) != 0;
    const bool added = imported && WebPAnimEncoderAdd(encoder.get(), &picture, timestamp_ms, &config) != 0;
    WebPPictureFree(&picture);
    if (!added) {
      throw std::runtime_error(StrCat("animation '", path, "': cannot encode frame at ", timestamp_ms,
                                      " ms: ", WebPAnimEncoderGetError(encoder.get())));
    }
    timestamp_ms += frame_ms;
  }
  WebPAnimEncoderAdd(encoder.get(), nullptr, timestamp_ms, nullptr);
  WebPData data;
  WebPDataInit(&data);
  if (!WebPAnimEncoderAssemble(encoder.get(), &data)) {
    throw std::runtime_error("animation '" + path + "': " + WebPAnimEncoderGetError(encoder.get()));
  }
  std::ofstream out(path, std::ios::binary);
  out.write(reinterpret_cast<const char*>(data.bytes), static_cast<std::streamsize>(data.size));
  WebPDataClear(&data);
  if (!out) throw std::runtime_error("animation: cannot write '" + path + "'");
}

std::vector<ImageRgb8> ReadAnimatedWebp(const std::string& path) {
  std::ifstream in(path, std::ios::binary);
  if (!in) throw std::runtime_error("animation: cannot read '" + path + "'");
  const std::vector<uint8_t> bytes((std::istreambuf_iterator<char>(in)), std::istreambuf_iterator<char>());
  WebPData data{bytes.data(), bytes.size()};
  WebPAnimDecoderOptions options;
  if (!WebPAnimDecoderOptionsInit(&options)) throw std::runtime_error("animation: libwebp version mismatch");
  options.color_mode = MODE_RGBA;
  std::unique_ptr<WebPAnimDecoder, DecoderDeleter> decoder(WebPAnimDecoderNew(&data, &options));
  if (!decoder) throw std::runtime_error("animation '" + path + "' is not a WebP animation");
  WebPAnimInfo info;
  WebPAnimDecoderGetInfo(decoder.get(), &info);
  std::vector<ImageRgb8> frames;
  while (WebPAnimDecoderHasMoreFrames(decoder.get())) {
    uint8_t* rgba = nullptr;
    int timestamp_ms = 0;
    if (!WebPAnimDecoderGetNext(decoder.get(), &rgba, &timestamp_ms)) {
      throw std::runtime_error("animation '" + path + "': cannot decode frame " + std::to_string(frames.size()));
    }
    ImageRgb8 frame(static_cast<int>(info.canvas_width), static_cast<int>(info.canvas_height));
    for (size_t i = 0; i < frame.data.size() / 3; ++i) std::memcpy(&frame.data[3 * i], rgba + 4 * i, 3);
    frames.push_back(std::move(frame));
  }
  return frames;
}

}  // namespace handfit
