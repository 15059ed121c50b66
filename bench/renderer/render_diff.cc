// Before/after comparison of the renderer's outputs, for changes meant to keep (or bound the
// change of) RGB, depth and labels (docs/renderer.md, "Speed").
//
//   render_diff --save DIR      renders the cases below and writes each view's raw images
//   render_diff --compare DIR   renders them again and compares with DIR's files
//
//   render_diff --boxed-vs-whole renders the MSAA cases with the boxed MSAA pass (the default)
//                                and with RendererOptions::msaa_whole_view, and compares them
//   render_diff --vertex-vs-pixel renders every case lit per vertex (the default) and with
//                                RendererOptions::lighting_per_pixel, and compares them
//
// Cases: the default scene (640x480 with its lens distortion and MSAA 4, as `handfit render`),
// the same without MSAA, and at 1280x960 without MSAA; then MSAA 4 at 640x480 with the fingers
// of four gestures (fist, point, victory, thumbs_up; the default wrist) and the open hand moved
// so that it is cut by the image border; both views each. Reported per view: RGB max and mean
// absolute difference (levels, over all pixels and channels) and the number of channels that
// differ; mask pixels that differ; depth max and mean |difference| (mm) over the pixels that are
// foreground in both, and pixels foreground in only one.

#include <algorithm>
#include <cmath>
#include <cstdio>
#include <fstream>
#include <optional>
#include <string>
#include <vector>

#include "hand/joints.h"
#include "hand/pose_io.h"
#include "renderer/renderer.h"
#include "scenes/render_scene.h"
#include "scenes/scene.h"

namespace handfit {
namespace {

struct Case {
  std::string name;
  int scale;
  int msaa;
  std::string gesture;  // "": the default pose; else this gesture's fingers on the default wrist
  double wrist_shift_x_mm = 0.0;  // added to the wrist's world x
};

SceneSpec CaseScene(const Case& c) {
  SceneSpec spec = DefaultScene();
  if (!c.gesture.empty()) {
    const HandPose fingers = LoadGesture(SceneHandModel(spec), c.gesture);
    for (int dof = kWristRz + 1; dof < kNumDofs; ++dof) spec.pose[dof] = fingers[dof];
  }
  spec.pose[kWristTx] += c.wrist_shift_x_mm;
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

void Compare(const std::string& label, const RenderedView& now, const std::vector<uint8_t>& rgb,
             const std::vector<uint8_t>& mask, const std::vector<float>& depth) {
  const size_t npix = static_cast<size_t>(now.rgb.width) * now.rgb.height;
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
  // RGB away from label edges (a pixel whose 3x3 neighbourhood has one label), where shading
  // rather than coverage decides the colour.
  int interior_max = 0;
  size_t over8 = 0, over8_edge = 0;
  const int w = now.rgb.width;
  for (size_t i = 0; i < npix; ++i) {
    int d = 0;
    for (int k = 0; k < 3; ++k) d = std::max(d, std::abs(int(rgb[3 * i + k]) - int(now.rgb.data[3 * i + k])));
    const int x = static_cast<int>(i % w), y = static_cast<int>(i / w);
    bool edge = false;
    for (int dy = -1; dy <= 1; ++dy) {
      for (int dx = -1; dx <= 1; ++dx) {
        const int xx = std::clamp(x + dx, 0, w - 1), yy = std::clamp(y + dy, 0, now.rgb.height - 1);
        edge = edge || now.mask.data[static_cast<size_t>(yy) * w + xx] != now.mask.data[i];
      }
    }
    if (!edge) interior_max = std::max(interior_max, d);
    if (d > 8) ++(edge ? over8_edge : over8);
  }
  std::printf("%-22s rgb away from label edges: max %d; pixels > 8 levels off: %zu inside, %zu at an edge\n",
              label.c_str(), interior_max, over8, over8_edge);
  size_t border = 0;  // mask pixels on the image border (the border case must have some)
  for (int x = 0; x < now.mask.width; ++x) {
    border += now.mask.data[x] != 0;
    border += now.mask.data[static_cast<size_t>(now.mask.height - 1) * now.mask.width + x] != 0;
  }
  for (int y = 0; y < now.mask.height; ++y) {
    border += now.mask.data[static_cast<size_t>(y) * now.mask.width] != 0;
    border += now.mask.data[static_cast<size_t>(y) * now.mask.width + now.mask.width - 1] != 0;
  }
  if (border > 0) std::printf("%-22s %zu mask pixels on the image border\n", label.c_str(), border);
}

void CompareWithFiles(const std::string& label, const RenderedView& now, const std::string& prefix) {
  if (!std::ifstream(prefix + "_rgb.raw")) {
    std::printf("%-22s not in the saved set (an older render_diff): skipped\n", label.c_str());
    return;
  }
  const size_t npix = static_cast<size_t>(now.rgb.width) * now.rgb.height;
  Compare(label, now, ReadRaw<uint8_t>(prefix + "_rgb.raw", npix * 3), ReadRaw<uint8_t>(prefix + "_mask.raw", npix),
          ReadRaw<float>(prefix + "_depth.raw", npix));
}

int Main(int argc, char** argv) {
  const std::string mode = argc >= 2 ? argv[1] : "";
  const bool boxed_vs_whole = argc == 2 && mode == "--boxed-vs-whole";
  const bool vertex_vs_pixel = argc == 2 && mode == "--vertex-vs-pixel";
  if (!boxed_vs_whole && !vertex_vs_pixel && (argc != 3 || (mode != "--save" && mode != "--compare"))) {
    std::fprintf(stderr, "usage: render_diff --save DIR | --compare DIR | --boxed-vs-whole | --vertex-vs-pixel\n");
    return 2;
  }
  const bool save = mode == "--save";
  const std::string dir = argc == 3 ? argv[2] : "";
  const std::vector<Case> cases = {{"default_msaa4", 1, 4, "", 0.0},       {"default_msaa0", 1, 0, "", 0.0},
                                   {"x2_msaa0", 2, 0, "", 0.0},            {"fist_msaa4", 1, 4, "fist", 0.0},
                                   {"point_msaa4", 1, 4, "point", 0.0},    {"victory_msaa4", 1, 4, "victory", 0.0},
                                   {"thumbs_up_msaa4", 1, 4, "thumbs_up", 0.0}, {"border_msaa4", 1, 4, "", 160.0}};
  Renderer renderer;
  RendererOptions whole_options;
  whole_options.msaa_whole_view = true;
  Renderer whole(whole_options);
  RendererOptions per_pixel_options;
  per_pixel_options.lighting_per_pixel = true;
  Renderer per_pixel(per_pixel_options);
  for (const Case& c : cases) {
    if (boxed_vs_whole && c.msaa == 0) continue;
    const SceneSpec spec = CaseScene(c);
    const StereoScene scene = RenderStereoScene(renderer, spec);
    if (vertex_vs_pixel) {
      const StereoScene ref = RenderStereoScene(per_pixel, spec);
      Compare(c.name + " left", scene.left, ref.left.rgb.data, ref.left.mask.data, ref.left.depth_mm.data);
      Compare(c.name + " right", scene.right, ref.right.rgb.data, ref.right.mask.data, ref.right.depth_mm.data);
      continue;
    }
    std::optional<StereoScene> reference;
    if (boxed_vs_whole) reference = RenderStereoScene(whole, spec);
    for (const auto& [side, view] : {std::pair<std::string, const RenderedView*>{"left", &scene.left},
                                     std::pair<std::string, const RenderedView*>{"right", &scene.right}}) {
      const std::string prefix = dir + "/" + c.name + "_" + side;
      if (boxed_vs_whole) {
        const RenderedView& ref = side == "left" ? reference->left : reference->right;
        Compare(c.name + " " + side, *view, ref.rgb.data, ref.mask.data, ref.depth_mm.data);
        // RGB only, as the end-to-end pipeline renders (no label pass; the box from the vertices).
        const StereoCalibration& calib = scene.calibration;
        const Eigen::Isometry3d cam1_from_world = Cam1FromWorld(spec.rig);
        const bool left = side == "left";
        RenderedView rgb_only = renderer.Render(scene.mesh, left ? calib.camera1 : calib.camera2,
                                                left ? cam1_from_world : calib.Cam2FromCam1() * cam1_from_world,
                                                spec.lighting, spec.background, RenderOutputs{true, false, false});
        rgb_only.mask = ref.mask;  // not rendered: the reference's, so that only RGB is compared
        rgb_only.depth_mm = ref.depth_mm;
        Compare(c.name + " " + side + " rgb", rgb_only, ref.rgb.data, ref.mask.data, ref.depth_mm.data);
      } else if (save) {
        WriteRaw(prefix + "_rgb.raw", view->rgb.data);
        WriteRaw(prefix + "_mask.raw", view->mask.data);
        WriteRaw(prefix + "_depth.raw", view->depth_mm.data);
      } else {
        CompareWithFiles(c.name + " " + side, *view, prefix);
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
