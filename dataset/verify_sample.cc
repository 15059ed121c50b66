#include "dataset/verify_sample.h"

#include <algorithm>
#include <cmath>

#include "core/camera.h"
#include "core/check.h"
#include "core/json_io.h"
#include "dataset/sample_io.h"
#include "hand/mesh.h"
#include "vision/calibration_io.h"

namespace handfit::dataset {

void VerifyCollector::Add(const std::string& sample, const std::string& file, const std::string& message) {
  std::lock_guard<std::mutex> lock(mutex);
  problems.push_back({sample, file, message});
}

void VerifyCollector::Error(double e) {
  std::lock_guard<std::mutex> lock(mutex);
  max_error_px = std::max(max_error_px, e);
}

namespace {

Eigen::Vector3d Vec3(const Json& j) { return {j.at(0).get<double>(), j.at(1).get<double>(), j.at(2).get<double>()}; }

// A hand pixel whose depth is 65535 was clamped by the 16-bit encoding (depth_units_per_mm too
// large for the distance): its depth is lost, though the file decodes.
template <typename Problem>
void CheckDepthNotSaturated(const ImageGray8& mask, const std::vector<uint16_t>& depth, const std::string& view,
                            const Problem& problem) {
  if (depth.size() != mask.data.size()) return;
  size_t hand = 0, saturated = 0;
  for (size_t i = 0; i < depth.size(); ++i) {
    if (mask.data[i] == 0) continue;
    ++hand;
    saturated += depth[i] == 65535 ? 1 : 0;
  }
  if (saturated > 0) {
    problem(view + "_depth.png", StrCat(saturated, " of ", hand,
                                        " hand pixels clamped at 65535 (depth_units_per_mm "
                                        "too large for the distance: their depth is lost)"));
  }
}

}  // namespace

void CheckSampleContents(const SampleToCheck& s, VerifyCollector* out) {
  const std::string& sample = s.sample;
  const std::map<std::string, std::string>& files = s.files;
  auto problem = [&](const std::string& file, const std::string& message) { out->Add(sample, s.file_prefix + file, message); };
  auto get = [&](const std::string& name) -> const std::string* {
    auto it = files.find(name);
    return it == files.end() ? nullptr : &it->second;
  };
  // Calibration and truth.
  std::optional<StereoCalibration> calib;
  if (get("calib.yml")) {
    try {
      calib = ReadStereoCalibration(s.calib_path);
    } catch (const std::exception& e) {
      problem("calib.yml", std::string("does not read as a stereo calibration: ") + e.what());
    }
  }
  Json truth;
  if (const std::string* t = get("truth.json")) {
    try {
      truth = ParseJson(*t);
    } catch (const JsonSyntaxError& e) {
      problem("truth.json", std::string("does not parse: ") + e.what());
    }
  }
  // Images.
  std::array<ImageGray8, 2> masks;
  std::array<bool, 2> mask_ok{};
  std::array<std::vector<uint16_t>, 2> depths;  // empty unless decoded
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
      if (!DecodePng16(*b, &w, &h, &depths[view])) {
        problem(name + "_depth.png", "does not decode as a 16-bit grey PNG");
        depths[view].clear();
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
  for (int view = 0; view < 2; ++view) {
    if (mask_ok[view]) CheckDepthNotSaturated(masks[view], depths[view], kViewNames[view], problem);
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
            problem("truth.json", StrCat(name, " view, ", what, ": stored 2-D point ", ShownJson(stored),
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
      const Json* coco = s.coco[view];
      if (coco) {
        const Json expected = CocoEntriesFromTruth(truth, view, s.count, s.layout);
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

}  // namespace handfit::dataset
