#pragma once
// Images that cross stage boundaries. Row-major, top row first (OpenCV order), tightly packed.
// cv::Mat stays inside vision/; GL buffers stay inside renderer/.

#include <cstdint>
#include <vector>

namespace handfit {

template <typename T, int kChannels>
struct Image {
  int width = 0;
  int height = 0;
  std::vector<T> data;  // width * height * kChannels values

  static constexpr int channels = kChannels;
  Image() = default;
  Image(int w, int h, T fill = T{}) : width(w), height(h), data(static_cast<size_t>(w) * h * kChannels, fill) {}
  T* Pixel(int x, int y) { return data.data() + (static_cast<size_t>(y) * width + x) * kChannels; }
  const T* Pixel(int x, int y) const { return data.data() + (static_cast<size_t>(y) * width + x) * kChannels; }
  bool Empty() const { return data.empty(); }
};

using ImageRgb8 = Image<uint8_t, 3>;   // sRGB
using ImageGray8 = Image<uint8_t, 1>;  // labels (instance masks) or grey
using ImageDepth32f = Image<float, 1>; // metric depth along the camera z axis, mm; 0 = background

}  // namespace handfit
