#include "dataset/sample_renderer.h"

#include <algorithm>
#include <chrono>
#include <cmath>
#include <filesystem>
#include <limits>

#include "core/check.h"
#include "core/palette.h"
#include "core/rng.h"
#include "hand/kinematics.h"

namespace handfit::dataset {
namespace {

double Seconds(std::chrono::steady_clock::time_point since) {
  return std::chrono::duration<double>(std::chrono::steady_clock::now() - since).count();
}

uint64_t Hash3(uint64_t seed, int64_t x, int64_t y) {
  uint64_t h = seed ^ (static_cast<uint64_t>(x) * 0x9e3779b97f4a7c15ull) ^ (static_cast<uint64_t>(y) * 0xc2b2ae3d27d4eb4full);
  h ^= h >> 33;
  h *= 0xff51afd7ed558ccdull;
  h ^= h >> 33;
  h *= 0xc4ceb9fe1a85ec53ull;
  h ^= h >> 33;
  return h;
}

// std::lround of a value in [0, 255] (half away from zero), without the libm call: the
// fractional part x - trunc(x) is exact, so the result is lround's bit for bit.
uint8_t RoundToByte(double x) {
  const auto whole = static_cast<int>(x);
  return static_cast<uint8_t>(whole + (x - whole >= 0.5 ? 1 : 0));
}

// a + t (b - a) rounded; t in [0, 1] keeps it in [min(a, b), max(a, b)].
uint8_t Lerp8(uint8_t a, uint8_t b, double t) { return RoundToByte(a + t * (b - a)); }

// The scale factor of the geometry attached to kinematic frame `frame`: palm frames (the
// wrist, each finger's base and frames up to its MP frame) scale with the uniform factor, the
// phalanx frames beyond the MP frame with uniform * finger[f] (as HandModel scales them).
double FrameScale(const HandScale& scale, int frame) {
  if (frame == 0) return scale.uniform;
  const int f = (frame - 1) / kFramesPerFinger;
  const int k = (frame - 1) % kFramesPerFinger;
  return k > MpFrame(static_cast<Finger>(f)) ? scale.uniform * scale.finger[f] : scale.uniform;
}

std::array<double, 4096> MakeNormalQuantiles() {
  std::array<double, 4096> table{};
  for (int i = 0; i < 4096; ++i) {
    const double p = (i + 0.5) / 4096.0;
    // Bisection on the normal CDF, 0.5 erfc(-x / sqrt(2)).
    double lo = -6, hi = 6;
    for (int it = 0; it < 80; ++it) {
      const double mid = 0.5 * (lo + hi);
      (0.5 * std::erfc(-mid / std::sqrt(2.0)) < p ? lo : hi) = mid;
    }
    table[i] = 0.5 * (lo + hi);
  }
  return table;
}

// Three octaves of value noise, feature size noise_scale_px, normalised to [0, 1]: per octave,
// hashed lattice values in [0, 1) interpolated bilinearly with smoothstep weights, then the
// colours lerped by it. The horizontal lattice cell and weight of each column are the same in
// every row, so they are computed once per octave; each row hashes a cell's four corners once.
void FillValueNoise(const BackgroundSpec& spec, ImageRgb8* image) {
  constexpr int kOctaves = 3;
  const int width = image->width;
  const double inv = 1.0 / spec.noise_scale_px;
  std::vector<int64_t> column_cell(static_cast<size_t>(kOctaves) * width);
  std::vector<double> column_weight(static_cast<size_t>(kOctaves) * width);
  double freq = inv;
  for (int o = 0; o < kOctaves; ++o, freq *= 2) {
    for (int x = 0; x < width; ++x) {
      const double px = x * freq;
      const double fx = std::floor(px);
      double tx = px - fx;
      column_cell[static_cast<size_t>(o) * width + x] = static_cast<int64_t>(fx);
      column_weight[static_cast<size_t>(o) * width + x] = tx * tx * (3 - 2 * tx);
    }
  }
  std::vector<double> octave_row(static_cast<size_t>(kOctaves) * width);
  for (int y = 0; y < image->height; ++y) {
    freq = inv;
    for (int o = 0; o < kOctaves; ++o, freq *= 2) {
      const uint64_t seed = spec.noise_seed + o;
      const double py = y * freq;
      const double fy = std::floor(py);
      const auto iy = static_cast<int64_t>(fy);
      double ty = py - fy;
      ty = ty * ty * (3 - 2 * ty);
      auto v = [&](int64_t a, int64_t b) { return static_cast<double>(Hash3(seed, a, b) >> 11) * 0x1.0p-53; };
      int64_t cell = std::numeric_limits<int64_t>::min();
      double v00 = 0, v10 = 0, v01 = 0, v11 = 0;
      const int64_t* cells = column_cell.data() + static_cast<size_t>(o) * width;
      const double* weights = column_weight.data() + static_cast<size_t>(o) * width;
      double* out = octave_row.data() + static_cast<size_t>(o) * width;
      for (int x = 0; x < width; ++x) {
        if (cells[x] != cell) {
          cell = cells[x];
          v00 = v(cell, iy);
          v10 = v(cell + 1, iy);
          v01 = v(cell, iy + 1);
          v11 = v(cell + 1, iy + 1);
        }
        const double tx = weights[x];
        const double top = v00 + tx * (v10 - v00);
        const double bottom = v01 + tx * (v11 - v01);
        out[x] = top + ty * (bottom - top);
      }
    }
    for (int x = 0; x < width; ++x) {
      double n = 0, amp = 1, norm = 0;
      for (int o = 0; o < kOctaves; ++o) {
        n += amp * octave_row[static_cast<size_t>(o) * width + x];
        norm += amp;
        amp *= 0.5;
      }
      const double t = n / norm;
      uint8_t* p = image->Pixel(x, y);
      for (int c = 0; c < 3; ++c) p[c] = Lerp8(spec.color_a[c], spec.color_b[c], t);
    }
  }
}

}  // namespace

std::vector<std::string> ListBackgroundImages(const std::string& dir) {
  std::vector<std::string> files;
  for (const auto& entry : std::filesystem::directory_iterator(dir)) {
    if (!entry.is_regular_file()) continue;
    std::string ext = entry.path().extension().string();
    std::transform(ext.begin(), ext.end(), ext.begin(), [](unsigned char c) { return static_cast<char>(std::tolower(c)); });
    if (ext == ".png" || ext == ".jpg" || ext == ".jpeg") files.push_back(entry.path().string());
  }
  std::sort(files.begin(), files.end());
  HANDFIT_CHECK(!files.empty(), "background.image_dir: no .png/.jpg images in '" << dir << "'");
  return files;
}

ImageRgb8 MakeBackgroundImage(const BackgroundSpec& spec, int width, int height, const ImageRgb8* source) {
  ImageRgb8 image(width, height);
  switch (spec.kind) {
    case BackgroundSpec::Kind::kSolid:
      for (int y = 0; y < height; ++y)
        for (int x = 0; x < width; ++x) std::copy(spec.color_a.begin(), spec.color_a.end(), image.Pixel(x, y));
      break;
    case BackgroundSpec::Kind::kGradient:
      for (int y = 0; y < height; ++y) {
        const double t = height > 1 ? static_cast<double>(y) / (height - 1) : 0.0;
        const uint8_t row[3] = {Lerp8(spec.color_a[0], spec.color_b[0], t), Lerp8(spec.color_a[1], spec.color_b[1], t),
                                Lerp8(spec.color_a[2], spec.color_b[2], t)};
        for (int x = 0; x < width; ++x) std::copy(row, row + 3, image.Pixel(x, y));
      }
      break;
    case BackgroundSpec::Kind::kNoise:
      FillValueNoise(spec, &image);
      break;
    case BackgroundSpec::Kind::kImage: {
      HANDFIT_CHECK(source != nullptr && !source->Empty(), "image background without a source image");
      // The largest crop with the view's aspect ratio, times crop_fraction, placed by crop_x/y;
      // resampled bilinearly to width x height.
      const double aspect = static_cast<double>(width) / height;
      double cw = source->width, ch = source->width / aspect;
      if (ch > source->height) {
        ch = source->height;
        cw = ch * aspect;
      }
      cw *= spec.crop_fraction;
      ch *= spec.crop_fraction;
      const double x0 = spec.crop_x * (source->width - cw), y0 = spec.crop_y * (source->height - ch);
      for (int y = 0; y < height; ++y) {
        const double sy = std::clamp(y0 + (y + 0.5) * ch / height - 0.5, 0.0, source->height - 1.0);
        const int y1 = static_cast<int>(sy), y2 = std::min(y1 + 1, source->height - 1);
        const double ty = sy - y1;
        for (int x = 0; x < width; ++x) {
          const double sx = std::clamp(x0 + (x + 0.5) * cw / width - 0.5, 0.0, source->width - 1.0);
          const int x1 = static_cast<int>(sx), x2 = std::min(x1 + 1, source->width - 1);
          const double tx = sx - x1;
          uint8_t* p = image.Pixel(x, y);
          for (int c = 0; c < 3; ++c) {
            const double top = source->Pixel(x1, y1)[c] + tx * (source->Pixel(x2, y1)[c] - source->Pixel(x1, y1)[c]);
            const double bot = source->Pixel(x1, y2)[c] + tx * (source->Pixel(x2, y2)[c] - source->Pixel(x1, y2)[c]);
            p[c] = static_cast<uint8_t>(std::clamp(std::lround(top + ty * (bot - top)), 0L, 255L));
          }
        }
      }
      break;
    }
  }
  return image;
}

Background RendererBackground(const BackgroundSpec& spec, int width, int height, const ImageRgb8* source_image) {
  Background background;
  if (spec.kind == BackgroundSpec::Kind::kSolid || spec.kind == BackgroundSpec::Kind::kGradient) {
    background.kind =
        spec.kind == BackgroundSpec::Kind::kSolid ? Background::Kind::kSolid : Background::Kind::kGradient;
    background.color_top = spec.color_a;
    background.color_bottom = spec.kind == BackgroundSpec::Kind::kSolid ? spec.color_a : spec.color_b;
  } else {
    background.kind = Background::Kind::kImage;
    background.image = MakeBackgroundImage(spec, width, height, source_image);
  }
  return background;
}

void AddImageNoise(double sigma, uint64_t seed, ImageRgb8* image) {
  if (sigma <= 0) return;
  static const std::array<double, 4096> kQuantiles = MakeNormalQuantiles();
  std::array<int, 4096> offsets{};
  for (int i = 0; i < 4096; ++i) offsets[i] = static_cast<int>(std::lround(sigma * kQuantiles[i]));
  Rng rng(seed);
  // Five 12-bit slices per 64-bit draw, lowest first, one per byte in order. Whole groups of five
  // bytes take one draw each without a per-byte branch (the hot loop: ~1.8 M bytes per sample).
  const auto noisy = [&](uint8_t v, uint64_t slice) {
    return static_cast<uint8_t>(std::clamp(v + offsets[slice], 0, 255));
  };
  uint8_t* v = image->data.data();
  const size_t n = image->data.size();
  size_t i = 0;
  for (; i + 5 <= n; i += 5) {
    const uint64_t bits = rng();
    v[i] = noisy(v[i], bits & 4095);
    v[i + 1] = noisy(v[i + 1], (bits >> 12) & 4095);
    v[i + 2] = noisy(v[i + 2], (bits >> 24) & 4095);
    v[i + 3] = noisy(v[i + 3], (bits >> 36) & 4095);
    v[i + 4] = noisy(v[i + 4], (bits >> 48) & 4095);
  }
  if (i < n) {
    uint64_t bits = rng();
    for (; i < n; ++i, bits >>= 12) v[i] = noisy(v[i], bits & 4095);
  }
}

// The markers are exact spheres (Mesh::spheres, ray-cast by the renderer), as in the scenes.
const HandMeshModel& DefaultSampleMeshModel() {
  static const HandMeshModel model = [] {
    HandMeshOptions options;
    options.exact_marker_spheres = true;
    return BuildHandMesh(HandModel(), DefaultPalette(), options);
  }();
  return model;
}

SampleRenderer::SampleRenderer(const DatasetConfig& config, std::vector<std::string> background_images)
    : config_(config), background_images_(std::move(background_images)) {
  DefaultSampleMeshModel();
  RendererOptions options;
  options.msaa_samples = config.render.msaa_samples;
  options.msaa_edges_only = true;  // anti-aliasing only where it changes pixels (docs/datasets.md, "Speed")
  renderer_ = std::make_unique<Renderer>(options);
}

SampleRenderer::~SampleRenderer() = default;

const ImageRgb8& SampleRenderer::BackgroundImage(size_t index) {
  HANDFIT_CHECK(index < background_images_.size(), "background image index " << index << " out of range");
  auto it = background_cache_.find(index);
  if (it == background_cache_.end()) {
    if (background_cache_.size() > 64) background_cache_.clear();  // bound the memory
    it = background_cache_.emplace(index, LoadBackgroundImage(background_images_[index])).first;
  }
  return it->second;
}

const HandMeshModel& SampleRenderer::MeshModelFor(const SampledScene& scene) const {
  if (scene.hand_shape_index < 0 && scene.hand_side == Side::kRight) return DefaultSampleMeshModel();
  const std::pair<int, Side> key(scene.hand_shape_index, scene.hand_side);
  auto it = pooled_meshes_.find(key);
  if (it == pooled_meshes_.end()) {
    if (pooled_meshes_.size() >= 256) pooled_meshes_.clear();  // bound the memory (a mesh is about 1 MB)
    HandMeshOptions options;
    options.exact_marker_spheres = true;
    it = pooled_meshes_
             .emplace(key, BuildHandMesh(HandModel(scene.hand_shape, HandScale(), scene.hand_side), DefaultPalette(),
                                         options))
             .first;
  }
  return it->second;
}

Mesh SampleRenderer::BuildSampleMesh(const SampledScene& scene) const {
  const HandMeshModel& mesh_model = MeshModelFor(scene);
  const HandModel model = SampledHandModel(scene);
  const HandKinematics kin = ForwardKinematics(model, scene.pose);
  Mesh mesh = PoseHandMesh(mesh_model, kin);
  const size_t num_skin = mesh_model.NumSkinVertices();
  // Skin: linear-blend skinning of the default-size rest surface, each bone's local geometry
  // scaled by its factor, driven by the scaled model's frames.
  std::array<Eigen::Isometry3d, kNumFrames> world_from_rest_scaled;
  for (int b = 0; b < kNumFrames; ++b) {
    Eigen::Isometry3d scaling = Eigen::Isometry3d::Identity();
    scaling.linear() *= FrameScale(scene.scale, b);
    world_from_rest_scaled[b] = kin.world_from_frame[b] * scaling * mesh_model.frame_from_rest[b];
  }
  for (size_t v = 0; v < num_skin; ++v) {
    const Eigen::Vector3d rest = mesh_model.rest_positions[v].cast<double>();
    Eigen::Vector3d p = Eigen::Vector3d::Zero();
    for (int i = 0; i < kMaxInfluences; ++i) {
      const float w = mesh_model.bone_weights[v][i];
      if (w != 0.0f) p += static_cast<double>(w) * (world_from_rest_scaled[mesh_model.bone_frames[v][i]] * rest);
    }
    mesh.positions[v] = p.cast<float>();
    mesh.colors[v] = scene.skin_srgb;
  }
  // Marker spheres: the sampled radius about each marker site; a removed marker is not drawn.
  std::vector<MeshSphere> markers;
  for (int m = 0; m < kNumMarkers; ++m) {
    MeshSphere sphere = mesh.spheres[m];
    sphere.radius_mm = static_cast<float>(scene.marker_radius_mm);
    if (!scene.marker_removed[m]) markers.push_back(sphere);
  }
  mesh.spheres = std::move(markers);
  // Occluders: grey spheres labelled background.
  for (const Occluder& o : scene.occluders) {
    mesh.spheres.push_back(
        {o.center_in_world.cast<float>(), static_cast<float>(o.radius_mm), {o.grey, o.grey, o.grey}, kLabelBackground});
  }
  ComputeVertexNormals(&mesh);
  return mesh;
}

RenderedSample SampleRenderer::Render(const SampledScene& scene) {
  auto t0 = std::chrono::steady_clock::now();
  const Mesh mesh = BuildSampleMesh(scene);
  timing_.mesh_s = Seconds(t0);
  t0 = std::chrono::steady_clock::now();

  const CameraIntrinsics& cam1 = scene.calibration.camera1;
  const CameraIntrinsics& cam2 = scene.calibration.camera2;
  const BackgroundSpec& bs = scene.background;
  const ImageRgb8* source = bs.kind == BackgroundSpec::Kind::kImage ? &BackgroundImage(bs.image_index) : nullptr;
  Background background = RendererBackground(bs, cam1.width_px, cam1.height_px, source);
  timing_.background_s = Seconds(t0);

  RenderedSample out;
  timing_.gl_s = 0.0;
  auto add_timing = [&] {
    const RenderTiming& rt = renderer_->last_timing();
    timing_.gl_s += rt.upload_s + rt.draw_s + rt.readback_s;
  };
  out.left = renderer_->Render(mesh, cam1, scene.cam1_from_world, scene.lighting, background);
  add_timing();
  out.right = renderer_->Render(mesh, cam2, scene.cam2_from_world, scene.lighting, background);
  add_timing();
  // The renderer recognises an already uploaded background image by its buffer address: keep
  // this sample's image alive until the next one is allocated, so that a new image can never
  // reuse the address of the last uploaded one (which would render a stale background).
  previous_background_ = std::move(background);
  AddImageNoise(scene.image_noise_sigma, scene.image_noise_seed, &out.left.rgb);
  AddImageNoise(scene.image_noise_sigma, scene.image_noise_seed ^ 0x5bd1e995ull, &out.right.rgb);

  const HandModel model = SampledHandModel(scene);
  const HandKinematics kin = ForwardKinematics(model, scene.pose);
  SceneTruth& truth = out.truth;
  truth.pose = scene.pose;
  truth.hand_scale = scene.scale.uniform;
  truth.hand_side = scene.hand_side;
  truth.hand_shape = scene.hand_shape;
  truth.marker_radius_mm = scene.marker_radius_mm;
  truth.cam1_from_world = scene.cam1_from_world;
  truth.markers_in_world = kin.markers;
  truth.keypoints_in_world = kin.keypoints;
  for (int m = 0; m < kNumMarkers; ++m) truth.markers_in_cam1[m] = scene.cam1_from_world * kin.markers[m];
  for (int k = 0; k < kNumKeypoints; ++k) truth.keypoints_in_cam1[k] = scene.cam1_from_world * kin.keypoints[k];
  truth.left = ComputeViewTruth(cam1, scene.cam1_from_world, kin.markers, kin.keypoints, scene.marker_radius_mm, out.left);
  truth.right = ComputeViewTruth(cam2, scene.cam2_from_world, kin.markers, kin.keypoints, scene.marker_radius_mm, out.right);

  const double tolerance_mm = kKeypointDepthToleranceMm * scene.scale.uniform;
  for (int view = 0; view < 2; ++view) {
    const RenderedView& rv = view == 0 ? out.left : out.right;
    const ViewTruth& vt = view == 0 ? truth.left : truth.right;
    const Eigen::Isometry3d& cam_from_world = view == 0 ? scene.cam1_from_world : scene.cam2_from_world;
    for (int k = 0; k < kNumKeypoints; ++k) {
      bool visible = false;
      if (vt.keypoint_in_image[k]) {
        const int u = static_cast<int>(std::lround(vt.keypoint_px[k].x()));
        const int v = static_cast<int>(std::lround(vt.keypoint_px[k].y()));
        if (u >= 0 && v >= 0 && u < rv.mask.width && v < rv.mask.height) {
          const uint8_t label = *rv.mask.Pixel(u, v);
          const float depth = *rv.depth_mm.Pixel(u, v);
          const double z = (cam_from_world * kin.keypoints[k]).z();
          visible = label != kLabelBackground && depth > 0 && z - depth <= tolerance_mm;
        }
      }
      out.keypoint_visible[view][k] = visible;
    }
  }
  timing_.render_s = Seconds(t0);
  return out;
}

}  // namespace handfit::dataset
