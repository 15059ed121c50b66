#include "dataset/sample_io.h"

#include <algorithm>
#include <chrono>
#include <cmath>
#include <filesystem>
#include <fstream>
#include <functional>
#include <sstream>
#include <thread>
#include <unistd.h>

#include "core/check.h"
#include "core/marker_set.h"
#include "core/stopwatch.h"
#include "core/units.h"
#include "dataset/sha256.h"
#include "hand/hand_file.h"
#include "hand/pose_io.h"
#include "vision/calibration_io.h"

namespace handfit::dataset {
namespace fs = std::filesystem;
namespace {

bool InImage(const CameraIntrinsics& cam, const Eigen::Vector2d& px) {
  return px.x() >= -0.5 && px.y() >= -0.5 && px.x() < cam.width_px - 0.5 && px.y() < cam.height_px - 0.5;
}

Json PixelJson(const std::optional<Eigen::Vector2d>& px) {
  return px ? Json::array({px->x(), px->y()}) : Json(nullptr);
}

void WriteBytes(const fs::path& path, const std::string& bytes) {
  std::ofstream out(path, std::ios::binary);
  if (!out) throw std::runtime_error("cannot write '" + path.string() + "'");
  out.write(bytes.data(), static_cast<std::streamsize>(bytes.size()));
  if (!out) throw std::runtime_error("write failed for '" + path.string() + "'");
}

}  // namespace

const std::vector<std::string>& SampleFileNames() {
  static const std::vector<std::string> kNames = {"calib.yml",      "left.png",       "left_depth.png",
                                                  "left_mask.png",  "right.png",      "right_depth.png",
                                                  "right_mask.png", "truth.json"};
  return kNames;
}

std::string SampleDirName(uint64_t index, uint64_t count) {
  size_t digits = 1;
  for (uint64_t n = count > 0 ? count - 1 : 0; n >= 10; n /= 10) ++digits;
  std::string s = std::to_string(index);
  const size_t width = std::max<size_t>(6, digits);
  return std::string(s.size() < width ? width - s.size() : 0, '0') + s;
}

std::string SampleRelDir(uint64_t index, uint64_t count) { return "samples/" + SampleDirName(index, count); }

std::string ReadFileBytes(const std::string& path) {
  std::ifstream in(path, std::ios::binary);
  if (!in) throw std::runtime_error("cannot read '" + path + "'");
  std::ostringstream buffer;
  buffer << in.rdbuf();
  return buffer.str();
}

Json SampleTruthToJson(const SampledScene& scene, const RenderedSample& rendered, uint64_t count) {
  const SceneTruth& truth = rendered.truth;
  const StereoCalibration& calib = scene.calibration;
  Json j;
  j["format"] = "handfit.dataset-truth/1";
  j["index"] = scene.index;
  j["sample_dir"] = SampleRelDir(scene.index, count);
  Json q = Json::array();
  for (double v : scene.pose.q) q.push_back(v);
  j["pose"] = {{"dofs_deg_mm", DofsToJson(scene.pose)}, {"q_mm_rad", q}, {"source", scene.pose_source}};
  j["hand_scale"] = {{"uniform", scene.scale.uniform}, {"finger", scene.scale.finger}};
  j["hand"] = SideName(scene.hand_side);
  HandFile hand;
  hand.name = scene.hand_shape_index < 0 ? "default" : "pool-" + std::to_string(scene.hand_shape_index);
  hand.side = scene.hand_side;
  hand.shape = scene.hand_shape;
  j["hand_shape"] = HandFileToJson(hand);
  Json rotation = Json::array();
  for (int r = 0; r < 3; ++r)
    rotation.push_back({scene.cam1_from_world.linear()(r, 0), scene.cam1_from_world.linear()(r, 1),
                        scene.cam1_from_world.linear()(r, 2)});
  j["cam1_from_world"] = {{"rotation", rotation}, {"translation_mm", Vector3ToJson(scene.cam1_from_world.translation())}};
  j["marker_radius_mm"] = scene.marker_radius_mm;
  j["depth_units_per_mm"] = 0.0;  // filled by EncodeSample
  Json markers = Json::array();
  for (int m = 0; m < kNumMarkers; ++m) {
    markers.push_back({{"name", MarkerNames()[m]},
                       {"label", kLabelFirstMarker + m},
                       {"in_world_mm", Vector3ToJson(truth.markers_in_world[m])},
                       {"in_cam1_mm", Vector3ToJson(truth.markers_in_cam1[m])},
                       {"removed", scene.marker_removed[m]}});
  }
  j["markers"] = markers;
  Json keypoints = Json::array();
  for (int k = 0; k < kNumKeypoints; ++k) {
    keypoints.push_back({{"name", KeypointNames()[k]},
                         {"in_world_mm", Vector3ToJson(truth.keypoints_in_world[k])},
                         {"in_cam1_mm", Vector3ToJson(truth.keypoints_in_cam1[k])}});
  }
  j["keypoints"] = keypoints;
  Json views = Json::array();
  for (int view = 0; view < 2; ++view) {
    const CameraIntrinsics& cam = view == 0 ? calib.camera1 : calib.camera2;
    const ViewTruth& vt = view == 0 ? truth.left : truth.right;
    const RenderedView& rv = view == 0 ? rendered.left : rendered.right;
    // Projections through the calibration exactly as `verify` recomputes them.
    auto project = [&](const Eigen::Vector3d& p_in_cam1) {
      const Eigen::Vector3d p = view == 0 ? p_in_cam1 : Eigen::Vector3d(calib.R * p_in_cam1 + calib.T);
      return ProjectToPixel(cam, p);
    };
    Json vm = Json::array();
    for (int m = 0; m < kNumMarkers; ++m) {
      const auto px = project(truth.markers_in_cam1[m]);
      const bool in_image = px && InImage(cam, *px);
      const bool visible = in_image && !scene.marker_removed[m] && vt.marker_visible[m];
      const int v = scene.marker_removed[m] || !in_image ? 0 : (visible ? 2 : 1);
      vm.push_back({{"name", MarkerNames()[m]},
                    {"px", PixelJson(px)},
                    {"in_image", in_image},
                    {"visible", visible},
                    {"pixel_count", vt.marker_pixel_count[m]},
                    {"v", v}});
    }
    Json vk = Json::array();
    for (int k = 0; k < kNumKeypoints; ++k) {
      const auto px = project(truth.keypoints_in_cam1[k]);
      const bool in_image = px && InImage(cam, *px);
      const bool visible = in_image && rendered.keypoint_visible[view][k];
      vk.push_back({{"name", KeypointNames()[k]},
                    {"px", PixelJson(px)},
                    {"in_image", in_image},
                    {"visible", visible},
                    {"v", !in_image ? 0 : (visible ? 2 : 1)}});
    }
    // Tight box of the hand and marker pixels, COCO convention: pixel u covers [u, u + 1).
    int u0 = rv.mask.width, v0 = rv.mask.height, u1 = -1, v1 = -1;
    int64_t area = 0;
    for (int y = 0; y < rv.mask.height; ++y) {
      for (int x = 0; x < rv.mask.width; ++x) {
        if (*rv.mask.Pixel(x, y) == kLabelBackground) continue;
        ++area;
        u0 = std::min(u0, x);
        v0 = std::min(v0, y);
        u1 = std::max(u1, x);
        v1 = std::max(v1, y);
      }
    }
    const Json bbox = area > 0 ? Json::array({u0, v0, u1 - u0 + 1, v1 - v0 + 1}) : Json::array({0, 0, 0, 0});
    const std::string name = kViewNames[view];
    views.push_back({{"name", name},
                     {"image", name + ".png"},
                     {"depth", name + "_depth.png"},
                     {"mask", name + "_mask.png"},
                     {"width", cam.width_px},
                     {"height", cam.height_px},
                     {"markers", vm},
                     {"keypoints", vk},
                     {"bbox_px", bbox},
                     {"area_px", area}});
  }
  j["views"] = views;
  j["sample"] = SampledSceneToJson(scene);
  return j;
}

std::vector<EncodedFile> EncodeSample(const SampledScene& scene,
                                      const RenderedSample& rendered,
                                      const OutputConfig& output,
                                      uint64_t count,
                                      EncodeTiming* timing) {
  auto t0 = std::chrono::steady_clock::now();
  std::vector<EncodedFile> files;
  const int level = output.png_compression;
  const int runs_level = DeflateLevelForRuns(level);
  const double units = output.depth_units_per_mm;
  files.push_back({"left.png", EncodePngRgb(rendered.left.rgb, level)});
  files.push_back({"left_depth.png", EncodePngDepth16(rendered.left.depth_mm, units, runs_level)});
  files.push_back({"left_mask.png", EncodePngGray8(rendered.left.mask, runs_level)});
  files.push_back({"right.png", EncodePngRgb(rendered.right.rgb, level)});
  files.push_back({"right_depth.png", EncodePngDepth16(rendered.right.depth_mm, units, runs_level)});
  files.push_back({"right_mask.png", EncodePngGray8(rendered.right.mask, runs_level)});
  if (timing) timing->png_s += SecondsSince(t0);
  t0 = std::chrono::steady_clock::now();
  Json truth = SampleTruthToJson(scene, rendered, count);
  truth["depth_units_per_mm"] = output.depth_units_per_mm;
  files.push_back({"truth.json", truth.dump(1) + "\n"});
  if (timing) timing->json_s += SecondsSince(t0);
  return files;
}

std::vector<FileEntry> WriteSample(const std::string& dataset_dir,
                                   uint64_t index,
                                   uint64_t count,
                                   const StereoCalibration& calibration,
                                   const std::vector<EncodedFile>& files,
                                   double* hash_s) {
  const fs::path root(dataset_dir);
  const fs::path tmp = root / ".tmp" /
                       StrCat(SampleDirName(index, count), ".", ::getpid(), ".",
                              std::hash<std::thread::id>{}(std::this_thread::get_id()) % 1000000);
  fs::remove_all(tmp);
  fs::create_directories(tmp);
  std::vector<FileEntry> entries;
  double hashing = 0.0;
  for (const EncodedFile& f : files) {
    WriteBytes(tmp / f.name, f.bytes);
    const auto t0 = std::chrono::steady_clock::now();
    entries.push_back({f.name, Sha256Hex(f.bytes), f.bytes.size()});
    hashing += SecondsSince(t0);
  }
  WriteStereoCalibration((tmp / "calib.yml").string(), calibration);
  const std::string calib_bytes = ReadFileBytes((tmp / "calib.yml").string());
  entries.push_back({"calib.yml", Sha256Hex(calib_bytes), calib_bytes.size()});
  std::sort(entries.begin(), entries.end(), [](const FileEntry& a, const FileEntry& b) { return a.name < b.name; });
  std::string checksums;
  for (const FileEntry& e : entries) checksums += e.sha256 + "  " + e.name + "\n";
  WriteBytes(tmp / "checksums.sha256", checksums);
  {
    const auto t0 = std::chrono::steady_clock::now();
    entries.push_back({"checksums.sha256", Sha256Hex(checksums), checksums.size()});
    std::sort(entries.begin(), entries.end(), [](const FileEntry& a, const FileEntry& b) { return a.name < b.name; });
    hashing += SecondsSince(t0);
  }
  const fs::path final_dir = root / SampleRelDir(index, count);
  fs::create_directories(final_dir.parent_path());
  if (fs::exists(final_dir)) fs::remove_all(final_dir);
  fs::rename(tmp, final_dir);
  if (hash_s) *hash_s += hashing;
  return entries;
}

std::string EncodeCalibration(const StereoCalibration& calibration, const std::string& scratch_path) {
  WriteStereoCalibration(scratch_path, calibration);
  std::string bytes = ReadFileBytes(scratch_path);
  std::error_code ec;
  fs::remove(scratch_path, ec);
  return bytes;
}

std::vector<FileEntry> ReadSampleChecksums(const std::string& sample_dir) {
  const std::string path = (fs::path(sample_dir) / "checksums.sha256").string();
  std::istringstream in(ReadFileBytes(path));
  std::vector<FileEntry> entries;
  std::string line;
  while (std::getline(in, line)) {
    HANDFIT_CHECK(line.size() > 66 && line.compare(64, 2, "  ") == 0, path << ": malformed line " << Quoted(line));
    FileEntry e{line.substr(66), line.substr(0, 64), 0};
    const fs::path file = fs::path(sample_dir) / e.name;
    std::error_code ec;
    e.bytes = fs::file_size(file, ec);
    if (ec) throw std::runtime_error(StrCat("missing file '", file.string(), "' listed in ", path));
    entries.push_back(e);
  }
  return entries;
}

const std::vector<std::string>& CocoKeypointNames() {
  static const std::vector<std::string> kNames = [] {
    std::vector<std::string> names(KeypointNames().begin(), KeypointNames().end());
    for (const auto& m : MarkerNames()) names.push_back("marker_" + m);
    return names;
  }();
  return kNames;
}

Json CocoCategories() {
  // 1-based keypoint indices: wrist 1; thumb 2-5; index 6-9; middle 10-13; ring 14-17; little 18-21.
  Json skeleton = Json::array();
  for (int f = 0; f < kNumFingers; ++f) {
    const int first = 2 + 4 * f;
    skeleton.push_back({1, first});
    for (int k = 0; k < 3; ++k) skeleton.push_back({first + k, first + k + 1});
  }
  return Json::array({{{"id", 1},
                       {"name", "hand"},
                       {"supercategory", "hand"},
                       {"keypoints", CocoKeypointNames()},
                       {"skeleton", skeleton}}});
}

Json CocoEntriesFromTruth(const Json& truth, int view, uint64_t count, const OutputLayout& layout) {
  const uint64_t index = truth.at("index").get<uint64_t>();
  const Json& v = truth.at("views").at(view);
  const auto file = [&](const char* key) {
    const std::string name = v.at(key).get<std::string>();
    return layout.webdataset() ? TarMemberName(index, count, name) : SampleRelDir(index, count) + "/" + name;
  };
  Json image = {{"id", index + 1},
                {"file_name", file("image")},
                {"depth_file_name", file("depth")},
                {"mask_file_name", file("mask")},
                {"width", v.at("width")},
                {"height", v.at("height")}};
  if (layout.webdataset()) {
    const uint64_t tar = index / layout.samples_per_tar;
    image["tar"] = TarRelPath(tar, count, layout);
  }
  Json keypoints = Json::array();
  int num_keypoints = 0;
  auto add = [&](const Json& point) {
    const int vis = point.at("v").get<int>();
    if (vis > 0) {
      keypoints.push_back(point.at("px")[0]);
      keypoints.push_back(point.at("px")[1]);
      ++num_keypoints;
    } else {
      keypoints.push_back(0);
      keypoints.push_back(0);
    }
    keypoints.push_back(vis);
  };
  for (const Json& k : v.at("keypoints")) add(k);
  for (const Json& m : v.at("markers")) add(m);
  Json annotation = {{"id", index + 1},
                     {"image_id", index + 1},
                     {"category_id", 1},
                     {"iscrowd", 0},
                     {"keypoints", keypoints},
                     {"num_keypoints", num_keypoints},
                     {"bbox", v.at("bbox_px")},
                     {"area", v.at("area_px")}};
  return {{"image", image}, {"annotation", annotation}};
}

}  // namespace handfit::dataset
