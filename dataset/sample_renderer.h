#pragma once
// Renders one sampled dataset scene: poses the procedural hand mesh at the sample's hand scale
// (uniform and per finger), recolours the skin, drops removed markers, adds occluders, renders
// both views through the OSMesa Renderer (renderer/renderer.h) and computes the ground truth
// (scenes/render_scene.h ComputeViewTruth, plus a depth-tested visibility for the 21 keypoints).
// One SampleRenderer owns one OSMesa context: use one per worker thread.

#include <array>
#include <map>
#include <memory>
#include <string>
#include <utility>
#include <vector>

#include "core/image.h"
#include "dataset/dataset_config.h"
#include "dataset/scene_sampler.h"
#include "hand/hand_mesh.h"
#include "renderer/renderer.h"
#include "scenes/render_scene.h"

namespace handfit::dataset {

// A keypoint counts as visible in a view when it projects inside the image onto a hand or
// marker pixel whose rendered depth is at most this far in front of the keypoint (keypoints are
// joint centres, inside the flesh), times the hand's uniform scale. A heuristic: see
// docs/datasets.md.
inline constexpr double kKeypointDepthToleranceMm = 18.0;

struct RenderedSample {
  RenderedView left;
  RenderedView right;
  SceneTruth truth;  // truth.left / truth.right hold the per-view projections and marker visibility
  std::array<std::array<bool, kNumKeypoints>, 2> keypoint_visible{};  // [view][keypoint]
};

// The images in `dir` (*.png, *.jpg, *.jpeg, case-insensitive), sorted by file name. Throws
// std::invalid_argument when the folder holds none.
std::vector<std::string> ListBackgroundImages(const std::string& dir);

// The background of one view (both views share it: a backdrop at infinity), width x height.
ImageRgb8 MakeBackgroundImage(const BackgroundSpec& spec, int width, int height, const ImageRgb8* source_image);

// The renderer's background for a sample's spec (both views): solid and gradient backgrounds are
// drawn by the renderer itself, noise and photos (`source_image`, kImage only) are synthesised by
// MakeBackgroundImage and passed as an image.
Background RendererBackground(const BackgroundSpec& spec, int width, int height, const ImageRgb8* source_image);

// Adds zero-mean Gaussian noise (sd `sigma`, 8-bit units) to every channel, seeded. A 4096-entry
// quantile table of the standard normal is indexed by 12-bit slices of the generator's output.
void AddImageNoise(double sigma, uint64_t seed, ImageRgb8* image);

// The default-size hand mesh model every sample is re-skinned from (hand/hand_mesh.h
// BuildHandMesh of the default HandModel and palette). Built once per process on first use
// (~130 ms measured at load 6), then shared read-only by every SampleRenderer, so that neither each worker
// of a run nor each run of a process builds it again. Thread-safe.
const HandMeshModel& DefaultSampleMeshModel();

struct SampleRenderTiming {
  double mesh_s = 0.0;    // posing + skin/marker/occluder edits
  double render_s = 0.0;  // both views, background, noise, truth (all of the below)
  double background_s = 0.0;  // background image synthesis
  double gl_s = 0.0;          // Renderer::Render upload + draw + read-back, both views
};

class SampleRenderer {
 public:
  // Creates this thread's OSMesa context (and the shared mesh model on first use). Throws
  // std::runtime_error when no OSMesa context can be created.
  SampleRenderer(const DatasetConfig& config, std::vector<std::string> background_images);
  ~SampleRenderer();

  RenderedSample Render(const SampledScene& scene);
  // The posed, edited mesh of a sample (world frame, mm), as rendered.
  Mesh BuildSampleMesh(const SampledScene& scene) const;

  const SampleRenderTiming& last_timing() const { return timing_; }
  std::string GlInfo() const { return renderer_->GlInfo(); }

 private:
  const ImageRgb8& BackgroundImage(size_t index);

  DatasetConfig config_;
  std::vector<std::string> background_images_;
  std::map<size_t, ImageRgb8> background_cache_;
  // The rest surface of a sample's hand: the default hand's (shared), or its pooled hand's, built
  // once per job from the shape (and mirrored for a left hand).
  const HandMeshModel& MeshModelFor(const SampledScene& scene) const;
  mutable std::map<std::pair<int, Side>, HandMeshModel> pooled_meshes_;
  std::unique_ptr<Renderer> renderer_;
  Background previous_background_;  // see Render()
  SampleRenderTiming timing_;
};

}  // namespace handfit::dataset
