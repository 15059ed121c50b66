// Before/after comparison of the renderer's outputs, for changes meant to keep (or bound the
// change of) RGB, depth and labels (docs/renderer.md, "Speed").
//
//   render_diff --save DIR      renders the cases below and writes each view's raw images
//   render_diff --compare DIR   renders them again and compares with DIR's files
//
// Cases: the default scene (640x480 with its lens distortion and MSAA 4, as `handfit render`),
// the same without MSAA, and at 1280x960 without MSAA; both views each. Reported per view: RGB
// max and mean absolute difference (levels, over all pixels and channels) and the number of
// channels that differ; mask pixels that differ; depth max and mean |difference| (mm) over the
// pixels that are foreground in both, and pixels foreground in only one.

#include <cmath>
#include <cstdio>
#include <fstream>
#include <string>
#include <vector>

#include "renderer/renderer.h"
#include "scenes/render_scene.h"
#include "scenes/scene.h"

namespace handfit {
namespace {

struct Case {
  std::string name;
  int scale;
  int msaa;
};

SceneSpec CaseScene(const Case& c) {
  SceneSpec spec = DefaultScene();
  for (CameraIntrinsics* cam : {&spec.rig.camera1, &spec.rig.camera2}) {
    cam->width_px *= c.scale;
    cam->height_px *= c.scale;
    cam->fx_px *= c.scale;
    cam->fy_px *= c.scale;
    cam->cx_px = c.scale * cam->cx_px + 0.5 * (c.scale - 1);
    cam->cy_px = c.scale * cam->cy_px + 0.5 * (c.scale - 1);
  }
  spec.msaa_samples = c.msaa;
  return spec;
}

template <typename T>
void WriteRaw(const std::string& path, const std::vector<T>& data) {
  std::ofstream out(path, std::ios::binary);
  out.write(reinterpret_cast<const char*>(data.data()), static_cast<std::streamsize>(data.size() * sizeof(T)));
  if (!out) throw std::runtime_error("render_diff: cannot write " + path);
}

template <typename T>
std::vector<T> ReadRaw(const std::string& path, size_t n) {
  std::vector<T> data(n);
  std::ifstream in(path, std::ios::binary);
  in.read(reinterpret_cast<char*>(data.data()), static_cast<std::streamsize>(n * sizeof(T)));
  if (!in) throw std::runtime_error("render_diff: cannot read " + path);
  return data;
}

void Compare(const std::string& label, const RenderedView& now, const std::string& prefix) {
  const size_t npix = static_cast<size_t>(now.rgb.width) * now.rgb.height;
  const auto rgb = ReadRaw<uint8_t>(prefix + "_rgb.raw", npix * 3);
  const auto mask = ReadRaw<uint8_t>(prefix + "_mask.raw", npix);
  const auto depth = ReadRaw<float>(prefix + "_depth.raw", npix);
  int rgb_max = 0;
  double rgb_sum = 0;
  size_t rgb_differ = 0;
  for (size_t i = 0; i < npix * 3; ++i) {
    const int d = std::abs(int(rgb[i]) - int(now.rgb.data[i]));
    rgb_max = std::max(rgb_max, d);
    rgb_sum += d;
    rgb_differ += d != 0;
  }
  size_t mask_differ = 0, depth_only_one = 0, depth_both = 0;
  double depth_max = 0, depth_sum = 0;
  for (size_t i = 0; i < npix; ++i) {
    mask_differ += mask[i] != now.mask.data[i];
    const float a = depth[i];
    const float b = now.depth_mm.data[i];
    if ((a > 0) != (b > 0)) {
      ++depth_only_one;
    } else if (a > 0) {
      const double d = std::abs(double(a) - double(b));
      depth_max = std::max(depth_max, d);
      depth_sum += d;
      ++depth_both;
    }
  }
  std::printf("%-22s rgb max %d mean %.5f differing %zu/%zu | mask differing %zu | depth max %.6f mm mean %.6f mm over %zu px, fg in one only %zu\n",
              label.c_str(), rgb_max, rgb_sum / double(npix * 3), rgb_differ, npix * 3, mask_differ, depth_max,
              depth_both > 0 ? depth_sum / double(depth_both) : 0.0, depth_both, depth_only_one);
}

int Main(int argc, char** argv) {
  if (argc != 3 || (std::string(argv[1]) != "--save" && std::string(argv[1]) != "--compare")) {
    std::fprintf(stderr, "usage: render_diff --save DIR | --compare DIR\n");
    return 2;
  }
  const bool save = std::string(argv[1]) == "--save";
  const std::string dir = argv[2];
  const std::vector<Case> cases = {{"default_msaa4", 1, 4}, {"default_msaa0", 1, 0}, {"x2_msaa0", 2, 0}};
  Renderer renderer;
  for (const Case& c : cases) {
    const SceneSpec spec = CaseScene(c);
    const StereoScene scene = RenderStereoScene(renderer, spec);
    for (const auto& [side, view] : {std::pair<std::string, const RenderedView*>{"left", &scene.left},
                                     std::pair<std::string, const RenderedView*>{"right", &scene.right}}) {
      const std::string prefix = dir + "/" + c.name + "_" + side;
      if (save) {
        WriteRaw(prefix + "_rgb.raw", view->rgb.data);
        WriteRaw(prefix + "_mask.raw", view->mask.data);
        WriteRaw(prefix + "_depth.raw", view->depth_mm.data);
      } else {
        Compare(c.name + " " + side, *view, prefix);
      }
    }
  }
  return 0;
}

}  // namespace
}  // namespace handfit

int main(int argc, char** argv) {
  try {
    return handfit::Main(argc, argv);
  } catch (const std::exception& e) {
    std::fprintf(stderr, "render_diff: %s\n", e.what());
    return 1;
  }
}
