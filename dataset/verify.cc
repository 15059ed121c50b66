#include "dataset/verify.h"

#include <algorithm>
#include <atomic>
#include <cmath>
#include <filesystem>
#include <map>
#include <mutex>
#include <set>
#include <thread>

#include "core/camera.h"
#include "core/check.h"
#include "core/json_io.h"
#include "dataset/sample_io.h"
#include "dataset/sha256.h"
#include "hand/mesh.h"
#include "vision/calibration_io.h"

namespace handfit::dataset {
namespace fs = std::filesystem;
namespace {

struct Collector {
  std::mutex mutex;
  std::vector<VerifyProblem> problems;
  double max_error_px = 0.0;
  void Add(const std::string& sample, const std::string& file, const std::string& message) {
    std::lock_guard<std::mutex> lock(mutex);
    problems.push_back({sample, file, message});
  }
  void Error(double e) {
    std::lock_guard<std::mutex> lock(mutex);
    max_error_px = std::max(max_error_px, e);
  }
};

Eigen::Vector3d Vec3(const Json& j) { return {j.at(0).get<double>(), j.at(1).get<double>(), j.at(2).get<double>()}; }

// Checks one sample's decoded contents; `files` maps name -> bytes of the files present.
void CheckSampleContents(const std::string& sample,
                         const std::string& rel_dir,
                         const std::map<std::string, std::string>& files,
                         const fs::path& dir,
                         const Json* coco_left,
                         const Json* coco_right,
                         uint64_t count,
                         Collector* out) {
  auto problem = [&](const std::string& file, const std::string& message) { out->Add(sample, rel_dir + "/" + file, message); };
  auto get = [&](const std::string& name) -> const std::string* {
    auto it = files.find(name);
    return it == files.end() ? nullptr : &it->second;
  };
  // Calibration and truth.
  std::optional<StereoCalibration> calib;
  if (get("calib.yml")) {
    try {
      calib = ReadStereoCalibration((dir / "calib.yml").string());
    } catch (const std::exception& e) {
      problem("calib.yml", std::string("does not read as a stereo calibration: ") + e.what());
    }
  }
  Json truth;
  if (const std::string* t = get("truth.json")) {
    try {
      truth = Json::parse(*t);
    } catch (const Json::exception& e) {
      problem("truth.json", std::string("does not parse: ") + e.what());
    }
  }
  // Images.
  std::array<ImageGray8, 2> masks;
  std::array<bool, 2> mask_ok{};
  for (int view = 0; view < 2; ++view) {
    const std::string name = kViewNames[view];
    const CameraIntrinsics* cam = calib ? (view == 0 ? &calib->camera1 : &calib->camera2) : nullptr;
    auto check_size = [&](const std::string& file, int w, int h) {
      if (cam && (w != cam->width_px || h != cam->height_px))
        problem(file, StrCat("is ", w, "x", h, " but calib.yml says ", cam->width_px, "x", cam->height_px));
    };
    if (const std::string* b = get(name + ".png")) {
      ImageRgb8 rgb;
      if (!DecodePngRgb(*b, &rgb)) {
        problem(name + ".png", "does not decode as an 8-bit RGB PNG");
      } else {
        check_size(name + ".png", rgb.width, rgb.height);
      }
    }
    if (const std::string* b = get(name + "_depth.png")) {
      int w = 0, h = 0;
      std::vector<uint16_t> values;
      if (!DecodePng16(*b, &w, &h, &values)) {
        problem(name + "_depth.png", "does not decode as a 16-bit grey PNG");
      } else {
        check_size(name + "_depth.png", w, h);
      }
    }
    if (const std::string* b = get(name + "_mask.png")) {
      if (!DecodePngGray8(*b, &masks[view])) {
        problem(name + "_mask.png", "does not decode as an 8-bit grey PNG");
      } else {
        mask_ok[view] = true;
        check_size(name + "_mask.png", masks[view].width, masks[view].height);
        for (uint8_t label : masks[view].data) {
          if (label > kLabelFirstMarker + kNumMarkers - 1) {
            problem(name + "_mask.png", StrCat("label ", int(label), " outside 0..", kLabelFirstMarker + kNumMarkers - 1));
            mask_ok[view] = false;
            break;
          }
        }
      }
    }
  }
  if (!calib || truth.is_null()) return;
  try {
    // Re-projection of the 3-D points through the stored calibration.
    std::array<Eigen::Vector3d, kNumMarkers> markers_in_cam1;
    std::array<bool, kNumMarkers> removed{};
    for (int m = 0; m < kNumMarkers; ++m) {
      markers_in_cam1[m] = Vec3(truth.at("markers").at(m).at("in_cam1_mm"));
      removed[m] = truth.at("markers").at(m).at("removed").get<bool>();
    }
    std::array<Eigen::Vector3d, kNumKeypoints> keypoints_in_cam1;
    for (int k = 0; k < kNumKeypoints; ++k) keypoints_in_cam1[k] = Vec3(truth.at("keypoints").at(k).at("in_cam1_mm"));
    for (int view = 0; view < 2; ++view) {
      const Json& v = truth.at("views").at(view);
      const std::string name = kViewNames[view];
      const CameraIntrinsics& cam = view == 0 ? calib->camera1 : calib->camera2;
      auto reproject = [&](const Eigen::Vector3d& p_in_cam1, const Json& stored, const std::string& what) {
        const Eigen::Vector3d p = view == 0 ? p_in_cam1 : Eigen::Vector3d(calib->R * p_in_cam1 + calib->T);
        const auto px = ProjectToPixel(cam, p);
        if (!px || stored.is_null()) {
          if (px.has_value() != !stored.is_null())
            problem("truth.json", StrCat(name, " view, ", what, ": stored 2-D point ", stored.dump(),
                                         " but the 3-D point ", px ? "projects" : "is behind the camera"));
          return;
        }
        const double e = (*px - Eigen::Vector2d(stored.at(0).get<double>(), stored.at(1).get<double>())).norm();
        out->Error(e);
        if (!(e <= kReprojectionTolerancePx))
          problem("truth.json", StrCat(name, " view, ", what, ": 3-D point re-projects ", e, " px from the stored 2-D point (",
                                       "tolerance ", kReprojectionTolerancePx, " px)"));
      };
      for (int m = 0; m < kNumMarkers; ++m)
        reproject(markers_in_cam1[m], v.at("markers").at(m).at("px"), "marker " + MarkerNames()[m]);
      for (int k = 0; k < kNumKeypoints; ++k)
        reproject(keypoints_in_cam1[k], v.at("keypoints").at(k).at("px"), "keypoint " + KeypointNames()[k]);
      // Mask labels against visibility flags.
      if (mask_ok[view]) {
        const ImageGray8& mask = masks[view];
        std::array<int, kNumMarkers> counts{};
        for (uint8_t label : mask.data)
          if (label >= kLabelFirstMarker) ++counts[label - kLabelFirstMarker];
        auto label_at = [&](const Json& px) -> int {
          const long u = std::lround(px.at(0).get<double>()), w = std::lround(px.at(1).get<double>());
          if (u < 0 || w < 0 || u >= mask.width || w >= mask.height) return -1;
          return *mask.Pixel(static_cast<int>(u), static_cast<int>(w));
        };
        const std::string mask_file = name + "_mask.png";
        for (int m = 0; m < kNumMarkers; ++m) {
          const Json& mk = v.at("markers").at(m);
          const int stored = mk.at("pixel_count").get<int>();
          if (stored != counts[m])
            problem(mask_file, StrCat("marker ", MarkerNames()[m], ": truth.json says ", stored, " mask pixels, the mask has ",
                                      counts[m]));
          if (removed[m] && counts[m] > 0)
            problem(mask_file, StrCat("marker ", MarkerNames()[m], " is removed but has ", counts[m], " mask pixels"));
          if (mk.at("visible").get<bool>() && label_at(mk.at("px")) != kLabelFirstMarker + m)
            problem(mask_file, StrCat("marker ", MarkerNames()[m], " is flagged visible but its centre pixel has label ",
                                      label_at(mk.at("px"))));
          if (mk.at("v").get<int>() == 2 && !mk.at("visible").get<bool>())
            problem("truth.json", StrCat(name, " view, marker ", MarkerNames()[m], ": v = 2 but not visible"));
        }
        for (int k = 0; k < kNumKeypoints; ++k) {
          const Json& kp = v.at("keypoints").at(k);
          if (kp.at("visible").get<bool>() && label_at(kp.at("px")) <= kLabelBackground)
            problem(mask_file, StrCat("keypoint ", KeypointNames()[k], " is flagged visible but lies on a background pixel"));
        }
      }
      // COCO annotations against truth.json.
      const Json* coco = view == 0 ? coco_left : coco_right;
      if (coco) {
        const Json expected = CocoEntriesFromTruth(truth, view, count);
        const std::string coco_file = std::string("annotations/") + name + ".json";
        if (coco->at("image") != expected.at("image"))
          out->Add(sample, coco_file, "image entry differs from what truth.json implies");
        if (coco->at("annotation") != expected.at("annotation")) {
          std::string fields;
          for (const auto& [key, value] : expected.at("annotation").items())
            if (!coco->at("annotation").contains(key) || coco->at("annotation").at(key) != value)
              fields += (fields.empty() ? "" : ", ") + key;
          out->Add(sample, coco_file, "annotation differs from what truth.json implies (" + fields + ")");
        }
      }
    }
  } catch (const std::exception& e) {
    problem("truth.json", std::string("malformed: ") + e.what());
  }
}

}  // namespace

VerifyReport VerifyDataset(const std::string& dataset_dir, int jobs) {
  HANDFIT_CHECK(jobs >= 1, "verify: --jobs must be at least 1, got " << jobs);
  VerifyReport report;
  Collector out;
  const fs::path root(dataset_dir);
  Json manifest;
  try {
    manifest = ReadJsonFile((root / "manifest.json").string());
    HANDFIT_CHECK(manifest.value("format", "") == "handfit.dataset/1", "not a handfit.dataset/1 manifest");
  } catch (const std::exception& e) {
    report.problems.push_back({"", "manifest.json", e.what()});
    return report;
  }
  uint64_t count = 0;
  try {
    count = manifest.at("count").get<uint64_t>();
    const std::string hash = "sha256:" + Sha256Hex(manifest.at("config").dump());
    if (hash != manifest.at("config_hash").get<std::string>())
      out.Add("", "manifest.json", "config_hash " + manifest.at("config_hash").get<std::string>() +
                                       " does not match its config (" + hash + ")");
  } catch (const std::exception& e) {
    report.problems.push_back({"", "manifest.json", std::string("malformed: ") + e.what()});
    return report;
  }
  // Annotation files.
  std::array<Json, 2> coco;
  try {
    for (const Json& a : manifest.at("annotations")) {
      const std::string path = a.at("path").get<std::string>();
      std::string bytes;
      try {
        bytes = ReadFileBytes((root / path).string());
      } catch (const std::exception&) {
        out.Add("", path, "missing");
        continue;
      }
      ++report.files_checked;
      if (Sha256Hex(bytes) != a.at("sha256").get<std::string>()) out.Add("", path, "SHA-256 does not match the manifest");
      try {
        const Json j = Json::parse(bytes);
        for (int view = 0; view < 2; ++view)
          if (path == std::string("annotations/") + kViewNames[view] + ".json") coco[view] = j;
      } catch (const Json::exception& e) {
        out.Add("", path, std::string("does not parse: ") + e.what());
      }
    }
  } catch (const std::exception& e) {
    out.Add("", "manifest.json", std::string("malformed annotations list: ") + e.what());
  }
  // COCO entries by image id.
  std::array<std::map<uint64_t, Json>, 2> coco_by_index;
  for (int view = 0; view < 2; ++view) {
    if (coco[view].is_null()) continue;
    try {
      for (const Json& img : coco[view].at("images")) coco_by_index[view][img.at("id").get<uint64_t>() - 1]["image"] = img;
      for (const Json& ann : coco[view].at("annotations"))
        coco_by_index[view][ann.at("image_id").get<uint64_t>() - 1]["annotation"] = ann;
    } catch (const std::exception& e) {
      out.Add("", std::string("annotations/") + kViewNames[view] + ".json", std::string("malformed: ") + e.what());
    }
  }
  const Json& samples = manifest.at("samples");
  if (samples.size() != count)
    out.Add("", "manifest.json", StrCat("lists ", samples.size(), " samples but count is ", count));
  std::set<std::string> listed_dirs;
  for (uint64_t i = 0; i < samples.size(); ++i) listed_dirs.insert(SampleDirName(samples[i].value("index", i), count));

  std::atomic<size_t> next{0};
  std::atomic<uint64_t> files_checked{0};
  auto worker = [&] {
    for (size_t s = next++; s < samples.size(); s = next++) {
      const Json& entry = samples[s];
      const uint64_t index = entry.value("index", static_cast<uint64_t>(s));
      const std::string sample = SampleDirName(index, count);
      const std::string rel_dir = SampleRelDir(index, count);
      std::map<std::string, std::string> files;
      try {
        for (const Json& f : entry.at("files")) {
          const std::string path = f.at("path").get<std::string>();
          const std::string name = path.substr(path.rfind('/') + 1);
          std::string bytes;
          try {
            bytes = ReadFileBytes((root / path).string());
          } catch (const std::exception&) {
            out.Add(sample, path, "missing");
            continue;
          }
          ++files_checked;
          if (bytes.size() != f.at("bytes").get<uint64_t>())
            out.Add(sample, path, StrCat("size ", bytes.size(), " bytes, manifest says ", f.at("bytes").get<uint64_t>()));
          if (Sha256Hex(bytes) != f.at("sha256").get<std::string>()) out.Add(sample, path, "SHA-256 does not match the manifest");
          files.emplace(name, std::move(bytes));
        }
      } catch (const std::exception& e) {
        out.Add(sample, "manifest.json", std::string("malformed sample entry: ") + e.what());
        continue;
      }
      for (const std::string& name : SampleFileNames())
        if (!files.count(name) && !fs::exists(root / rel_dir / name)) out.Add(sample, rel_dir + "/" + name, "missing");
      const Json* left = nullptr;
      const Json* right = nullptr;
      auto find = [&](int view) -> const Json* {
        auto it = coco_by_index[view].find(index);
        if (coco[view].is_null()) return nullptr;
        if (it == coco_by_index[view].end() || !it->second.contains("image") || !it->second.contains("annotation")) {
          out.Add(sample, std::string("annotations/") + kViewNames[view] + ".json", "no image/annotation for this sample");
          return nullptr;
        }
        return &it->second;
      };
      left = find(0);
      right = find(1);
      CheckSampleContents(sample, rel_dir, files, root / rel_dir, left, right, count, &out);
    }
  };
  std::vector<std::thread> threads;
  for (int j = 0; j < jobs; ++j) threads.emplace_back(worker);
  for (std::thread& t : threads) t.join();
  report.files_checked += files_checked;
  report.samples_checked = samples.size();
  // Sample folders the manifest does not know.
  if (fs::is_directory(root / "samples")) {
    for (const auto& e : fs::directory_iterator(root / "samples")) {
      const std::string name = e.path().filename().string();
      if (!listed_dirs.count(name)) out.Add(name, "samples/" + name, "sample folder not listed in the manifest");
    }
  }
  report.problems = std::move(out.problems);
  report.max_reprojection_error_px = out.max_error_px;
  std::sort(report.problems.begin(), report.problems.end(), [](const VerifyProblem& a, const VerifyProblem& b) {
    return std::tie(a.sample, a.file, a.message) < std::tie(b.sample, b.file, b.message);
  });
  return report;
}

}  // namespace handfit::dataset
