#include "scenes/render_scene.h"

#include <cmath>
#include <filesystem>
#include <mutex>
#include <stdexcept>
#include <thread>

#include <opencv2/core.hpp>
#include <opencv2/imgcodecs.hpp>

#include "core/check.h"
#include "core/json_io.h"
#include "core/marker_set.h"
#include "core/rng.h"
#include "core/units.h"
#include "hand/hand_file.h"
#include "hand/hand_mesh.h"
#include "hand/kinematics.h"
#include "hand/pose_io.h"
#include "hand/webxr_hand.h"
#include "vision/calibration_io.h"
#include "vision/image_io.h"

namespace handfit {
namespace {

namespace fs = std::filesystem;

// The marker spheres are exact (Mesh::spheres), ray-cast by the renderer (docs/renderer.md, "Exact
// spheres"), faster than icospheres of level 3 (1280 triangles each, 40 % of the scene's
// triangles; RendererOptions::spheres_as_triangles) and more accurate (quick report, seed 1:
// detection 0.064 against 0.086 px, the report rig's triangulation 0.16 against 0.20 mm).

// Building the procedural surface (surface nets + skinning weights) costs far more than posing
// it; scenes with the same hand size and marker radius share one build. The cache is keyed by
// value, guarded by a mutex, bounded, and never changes a result (a pure memo).
std::shared_ptr<const HandMeshModel> CachedHandMesh(const HandModel& model, double marker_radius_mm) {
  struct Entry {
    HandShape shape;
    HandScale scale;
    Side side;
    double marker_radius_mm;
    std::shared_ptr<const HandMeshModel> mesh;
  };
  static std::mutex mutex;
  static std::vector<Entry> cache;
  const auto same = [&](const Entry& e) {
    return e.shape == model.shape() && e.scale.uniform == model.scale().uniform &&
           e.scale.finger == model.scale().finger && e.side == model.side() && e.marker_radius_mm == marker_radius_mm;
  };
  {
    std::lock_guard<std::mutex> lock(mutex);
    for (const Entry& e : cache) {
      if (same(e)) return e.mesh;
    }
  }
  HandMeshOptions options;
  options.marker_radius_mm = marker_radius_mm;
  options.exact_marker_spheres = true;
  auto mesh = std::make_shared<const HandMeshModel>(BuildHandMesh(model, DefaultPalette(), options));
  std::lock_guard<std::mutex> lock(mutex);
  if (cache.size() >= 8) cache.erase(cache.begin());
  cache.push_back({model.shape(), model.scale(), model.side(), marker_radius_mm, mesh});
  return mesh;
}

void AddNoise(ImageRgb8& image, double sigma, Rng& rng) {
  if (sigma <= 0) return;
  for (uint8_t& c : image.data) {
    const double v = c + sigma * StandardNormal(rng);
    c = static_cast<uint8_t>(std::clamp(std::lround(v), 0L, 255L));
  }
}

// The WebXR asset, loaded once per process (a pure memo like CachedHandMesh).
std::shared_ptr<const WebXrHand> CachedWebXrHand() {
  static std::mutex mutex;
  static std::shared_ptr<const WebXrHand> hand;
  std::lock_guard<std::mutex> lock(mutex);
  if (hand) return hand;
  const std::string path = DefaultWebXrHandPath();
  if (!fs::exists(path)) {
    throw std::runtime_error("mesh 'webxr-right': asset " + path +
                             " is missing; fetch it with assets/fetch-webxr-hand.sh (npm pack "
                             "@webxr-input-profiles/assets@1.0.20), or use mesh 'procedural'");
  }
  hand = std::make_shared<const WebXrHand>(LoadWebXrHand(path));
  return hand;
}

Json Vec2Json(const Eigen::Vector2d& v) { return Json::array({v.x(), v.y()}); }

Json ViewMarkerJson(const ViewTruth& view, int m) {
  return {{"px", Vec2Json(view.marker_px[m])}, {"visible", view.marker_visible[m]}, {"pixels", view.marker_pixel_count[m]}};
}

void Write(const std::string& path, const cv::Mat& mat, const std::vector<int>& params = {}) {
  bool ok = false;
  try {
    ok = cv::imwrite(path, mat, params);
  } catch (const cv::Exception& e) {
    throw std::runtime_error("cannot write '" + path + "': " + e.what());
  }
  if (!ok) throw std::runtime_error("cannot write '" + path + "'");
}

cv::Mat Read(const std::string& path, int flags) {
  const cv::Mat m = cv::imread(path, flags);
  if (m.empty()) throw std::runtime_error("cannot read image '" + path + "'");
  return m;
}

}  // namespace

PosedScene PoseScene(const SceneSpec& spec) {
  spec.Check();
  const HandModel model = SceneHandModel(spec);
  const HandKinematics kin = ForwardKinematics(model, spec.pose);
  PosedScene out;
  out.markers_in_world = kin.markers;
  out.keypoints_in_world = kin.keypoints;
  if (spec.mesh == MeshKind::kProcedural) {
    const std::shared_ptr<const HandMeshModel> mesh_model = CachedHandMesh(model, spec.marker_radius_mm);
    PoseHandMesh(*mesh_model, kin, &out.mesh);
  } else {
    HandMeshOptions options;
    options.marker_radius_mm = spec.marker_radius_mm;
    options.exact_marker_spheres = true;
    out.mesh = PoseWebXrHand(*CachedWebXrHand(), model, kin, DefaultPalette(), options);
  }
  return out;
}

ViewTruth ComputeViewTruth(const CameraIntrinsics& camera,
                           const Eigen::Isometry3d& cam_from_world,
                           const std::array<Eigen::Vector3d, kNumMarkers>& markers_in_world,
                           const std::array<Eigen::Vector3d, kNumKeypoints>& keypoints_in_world,
                           double marker_radius_mm,
                           const RenderedView& view) {
  ViewTruth t;
  const bool have_mask = !view.mask.Empty();
  if (have_mask) {
    for (uint8_t label : view.mask.data) {
      if (label >= kLabelFirstMarker && label < kLabelFirstMarker + kNumMarkers) ++t.marker_pixel_count[label - kLabelFirstMarker];
    }
  }
  const auto inside = [&](const Eigen::Vector2d& px) {
    return px.x() > -0.5 && px.y() > -0.5 && px.x() < camera.width_px - 0.5 && px.y() < camera.height_px - 0.5;
  };
  for (int m = 0; m < kNumMarkers; ++m) {
    const Eigen::Vector3d p = cam_from_world * markers_in_world[m];
    const std::optional<Eigen::Vector2d> px = ProjectToPixel(camera, p);
    t.marker_px[m] = px.value_or(Eigen::Vector2d(-1, -1));
    if (!px || !inside(*px) || !have_mask) continue;
    const int u = static_cast<int>(std::lround(px->x()));
    const int v = static_cast<int>(std::lround(px->y()));
    const bool own_label = *view.mask.Pixel(u, v) == kLabelFirstMarker + m;
    bool depth_ok = true;
    if (!view.depth_mm.Empty()) {
      // The front surface of the sphere along this pixel's ray lies in [z - r, z].
      const double depth = *view.depth_mm.Pixel(u, v);
      const double slack_mm = std::max(1.0, 0.1 * marker_radius_mm);
      depth_ok = depth >= p.z() - marker_radius_mm - slack_mm && depth <= p.z() + slack_mm;
    }
    t.marker_visible[m] = own_label && depth_ok;
  }
  for (int k = 0; k < kNumKeypoints; ++k) {
    const std::optional<Eigen::Vector2d> px = ProjectToPixel(camera, cam_from_world * keypoints_in_world[k]);
    t.keypoint_px[k] = px.value_or(Eigen::Vector2d(-1, -1));
    t.keypoint_in_image[k] = px.has_value() && inside(*px);
  }
  return t;
}

namespace {

StereoScene Prepare(const SceneSpec& spec, PosedScene& posed) {
  StereoScene scene;
  scene.spec = spec;
  scene.calibration = RigCalibration(spec.rig);
  posed = PoseScene(spec);
  SceneTruth& t = scene.truth;
  t.pose = spec.pose;
  t.hand_scale = spec.hand_scale;
  t.hand_side = spec.hand_side;
  t.hand_shape = spec.hand_shape;
  t.marker_radius_mm = spec.marker_radius_mm;
  t.cam1_from_world = Cam1FromWorld(spec.rig);
  t.markers_in_world = posed.markers_in_world;
  t.keypoints_in_world = posed.keypoints_in_world;
  for (int m = 0; m < kNumMarkers; ++m) t.markers_in_cam1[m] = t.cam1_from_world * t.markers_in_world[m];
  for (int k = 0; k < kNumKeypoints; ++k) t.keypoints_in_cam1[k] = t.cam1_from_world * t.keypoints_in_world[k];
  return scene;
}

void Finish(StereoScene& scene, const PosedScene& posed) {
  const Eigen::Isometry3d cam2_from_world = scene.calibration.Cam2FromCam1() * scene.truth.cam1_from_world;
  scene.truth.left = ComputeViewTruth(scene.calibration.camera1, scene.truth.cam1_from_world, posed.markers_in_world,
                                      posed.keypoints_in_world, scene.spec.marker_radius_mm, scene.left);
  scene.truth.right = ComputeViewTruth(scene.calibration.camera2, cam2_from_world, posed.markers_in_world,
                                       posed.keypoints_in_world, scene.spec.marker_radius_mm, scene.right);
  if (scene.spec.image_noise_sigma > 0) {
    Rng rng = RngForItem(scene.spec.seed, 1);
    AddNoise(scene.left.rgb, scene.spec.image_noise_sigma, rng);
    AddNoise(scene.right.rgb, scene.spec.image_noise_sigma, rng);
  }
  scene.mesh = posed.mesh;
}

}  // namespace

StereoScene RenderStereoScene(Renderer& renderer, const SceneSpec& spec) {
  renderer.SetMsaaSamples(spec.msaa_samples);
  PosedScene posed;
  StereoScene scene = Prepare(spec, posed);
  const Eigen::Isometry3d cam2_from_world = scene.calibration.Cam2FromCam1() * scene.truth.cam1_from_world;
  scene.left = renderer.Render(posed.mesh, scene.calibration.camera1, scene.truth.cam1_from_world, spec.lighting, spec.background);
  scene.right = renderer.Render(posed.mesh, scene.calibration.camera2, cam2_from_world, spec.lighting, spec.background);
  Finish(scene, posed);
  return scene;
}

StereoScene RenderStereoScene(Renderer& left_renderer, Renderer& right_renderer, const SceneSpec& spec) {
  HANDFIT_CHECK(&left_renderer != &right_renderer, "RenderStereoScene: the two renderers must be distinct objects");
  left_renderer.SetMsaaSamples(spec.msaa_samples);
  right_renderer.SetMsaaSamples(spec.msaa_samples);
  PosedScene posed;
  StereoScene scene = Prepare(spec, posed);
  const Eigen::Isometry3d cam2_from_world = scene.calibration.Cam2FromCam1() * scene.truth.cam1_from_world;
  std::exception_ptr right_error;
  std::thread right_thread([&] {
    try {
      scene.right = right_renderer.Render(posed.mesh, scene.calibration.camera2, cam2_from_world, spec.lighting,
                                          spec.background);
    } catch (...) {
      right_error = std::current_exception();
    }
  });
  std::exception_ptr left_error;
  try {
    scene.left = left_renderer.Render(posed.mesh, scene.calibration.camera1, scene.truth.cam1_from_world,
                                      spec.lighting, spec.background);
  } catch (...) {
    left_error = std::current_exception();
  }
  right_thread.join();
  if (left_error) std::rethrow_exception(left_error);
  if (right_error) std::rethrow_exception(right_error);
  Finish(scene, posed);
  return scene;
}

ExtraView ParseExtraView(const std::string& name) {
  if (name == "three-quarter") return ExtraView::kThreeQuarter;
  throw std::invalid_argument("unknown view '" + name + "' (choices: three-quarter)");
}

CameraPlacement ExtraViewPlacement(const SceneSpec& spec, ExtraView view) {
  CameraPlacement p = spec.rig.placement;
  if (view == ExtraView::kThreeQuarter) {
    // From the thumb side and from the fingertips' side of the rig's viewpoint, slightly further.
    p.azimuth_rad += DegToRad(40.0);
    p.elevation_rad = std::clamp(p.elevation_rad + DegToRad(25.0), -DegToRad(80.0), DegToRad(80.0));
    p.distance_mm *= 1.15;
  }
  return p;
}

RenderedView RenderExtraView(Renderer& renderer, const SceneSpec& spec, const Mesh& posed_mesh, ExtraView view) {
  renderer.SetMsaaSamples(spec.msaa_samples);
  return renderer.Render(posed_mesh, spec.rig.camera1, CamFromWorldForPlacement(ExtraViewPlacement(spec, view)),
                         spec.lighting, spec.background);
}

Json SceneTruthToJson(const SceneTruth& t, const StereoCalibration& calibration) {
  Json j = {{"format", "handfit.truth/1"},
            {"units", {{"length", "mm"}, {"angle", "deg"}, {"image", "px, pixel centres at integers"}}},
            {"hand_scale", t.hand_scale},
            {"marker_radius_mm", t.marker_radius_mm}};
  HandFile hand;
  hand.name = "truth";
  hand.side = t.hand_side;
  hand.shape = t.hand_shape;
  j["hand"] = SideName(t.hand_side);
  j["hand_shape"] = HandFileToJson(hand);
  j["pose"] = PoseToJson(t.pose);
  j["dofs"] = DofsToJson(t.pose);
  Json rad = Json::array();
  for (double q : t.pose.q) rad.push_back(q);
  j["dofs_rad_mm"] = rad;
  const Eigen::Matrix3d r = t.cam1_from_world.linear();
  j["cam1_from_world"] = {{"R", {{r(0, 0), r(0, 1), r(0, 2)}, {r(1, 0), r(1, 1), r(1, 2)}, {r(2, 0), r(2, 1), r(2, 2)}}},
                          {"t_mm", Vector3ToJson(t.cam1_from_world.translation())}};
  const Eigen::Matrix3d r2 = calibration.R;
  j["cam2_from_cam1"] = {{"R", {{r2(0, 0), r2(0, 1), r2(0, 2)}, {r2(1, 0), r2(1, 1), r2(1, 2)}, {r2(2, 0), r2(2, 1), r2(2, 2)}}},
                         {"t_mm", Vector3ToJson(calibration.T)}};
  Json markers = Json::array();
  for (int m = 0; m < kNumMarkers; ++m) {
    markers.push_back({{"id", m},
                       {"name", MarkerNames()[m]},
                       {"label", kLabelFirstMarker + m},
                       {"world_mm", Vector3ToJson(t.markers_in_world[m])},
                       {"cam1_mm", Vector3ToJson(t.markers_in_cam1[m])},
                       {"left", ViewMarkerJson(t.left, m)},
                       {"right", ViewMarkerJson(t.right, m)}});
  }
  j["markers"] = markers;
  Json keypoints = Json::array();
  for (int k = 0; k < kNumKeypoints; ++k) {
    keypoints.push_back({{"name", KeypointNames()[k]},
                         {"world_mm", Vector3ToJson(t.keypoints_in_world[k])},
                         {"cam1_mm", Vector3ToJson(t.keypoints_in_cam1[k])},
                         {"left", {{"px", Vec2Json(t.left.keypoint_px[k])}, {"in_image", t.left.keypoint_in_image[k]}}},
                         {"right", {{"px", Vec2Json(t.right.keypoint_px[k])}, {"in_image", t.right.keypoint_in_image[k]}}}});
  }
  j["keypoints"] = keypoints;
  return j;
}

void WritePng(const std::string& path, const ImageGray8& image) {
  const cv::Mat m(image.height, image.width, CV_8UC1, const_cast<uint8_t*>(image.data.data()));
  Write(path, m, {cv::IMWRITE_PNG_COMPRESSION, 1});
}

void WriteDepthTiff(const std::string& path, const ImageDepth32f& depth_mm) {
  const cv::Mat m(depth_mm.height, depth_mm.width, CV_32FC1, const_cast<float*>(depth_mm.data.data()));
  Write(path, m);
}

ImageGray8 ReadPngGray(const std::string& path) {
  const cv::Mat m = Read(path, cv::IMREAD_UNCHANGED);
  if (m.type() != CV_8UC1) throw std::runtime_error("'" + path + "' is not an 8-bit single-channel image");
  ImageGray8 out(m.cols, m.rows);
  for (int y = 0; y < m.rows; ++y) std::memcpy(out.Pixel(0, y), m.ptr(y), static_cast<size_t>(m.cols));
  return out;
}

ImageDepth32f ReadDepthTiff(const std::string& path) {
  const cv::Mat m = Read(path, cv::IMREAD_UNCHANGED);
  if (m.type() != CV_32FC1) throw std::runtime_error("'" + path + "' is not a 32-bit float single-channel image");
  ImageDepth32f out(m.cols, m.rows);
  for (int y = 0; y < m.rows; ++y) std::memcpy(out.Pixel(0, y), m.ptr(y), static_cast<size_t>(m.cols) * sizeof(float));
  return out;
}

Json TruthFileJson(const StereoScene& scene) {
  Json truth = SceneTruthToJson(scene.truth, scene.calibration);
  truth["scene"] = scene.spec.name;
  truth["seed"] = scene.spec.seed;
  truth["mesh"] = MeshKindName(scene.spec.mesh);
  return truth;
}

void WriteSceneOutputs(const std::string& dir, const StereoScene& scene) {
  std::error_code ec;
  fs::create_directories(dir, ec);
  if (ec) throw std::runtime_error("cannot create output folder '" + dir + "': " + ec.message());
  const fs::path d(dir);
  WriteImageRgb((d / "left.png").string(), scene.left.rgb);
  WriteImageRgb((d / "right.png").string(), scene.right.rgb);
  WriteDepthTiff((d / "left_depth.tiff").string(), scene.left.depth_mm);
  WriteDepthTiff((d / "right_depth.tiff").string(), scene.right.depth_mm);
  WritePng((d / "left_mask.png").string(), scene.left.mask);
  WritePng((d / "right_mask.png").string(), scene.right.mask);
  WriteJsonFile((d / "truth.json").string(), TruthFileJson(scene));
  WriteStereoCalibration((d / "calib.yml").string(), scene.calibration);
  WriteJsonFile((d / "scene.json").string(), SceneToJson(scene.spec));
}

}  // namespace handfit
