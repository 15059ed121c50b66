// handfit.Calibration, Detector and the image files: vision/ from numpy. Calibration files are
// OpenCV FileStorage with cv::stereoCalibrate's names (vision/calibration_io.h).

#include <cmath>
#include <memory>
#include <optional>
#include <string>

#include <pybind11/stl.h>

#include "core/palette.h"
#include "scenes/render_scene.h"
#include "vision/calibration_io.h"
#include "vision/image_io.h"
#include "vision/marker_detection.h"
#include "vision/stereo_markers.h"
#include "python/convert.h"

namespace handfit::python {
namespace {

py::array_t<double> KArray(const CameraIntrinsics& c) { return MatrixArray(c.K()); }

void SetK(CameraIntrinsics& c, py::handle k, const std::string& what) {
  const auto a = RealArray(k, what, {3, 3}, "(3, 3) (fx, 0, cx; 0, fy, cy; 0, 0, 1), pixels");
  const double* v = a.data();
  if (v[1] != 0 || v[3] != 0 || v[6] != 0 || v[7] != 0 || v[8] != 1) {
    throw py::value_error(what + ": expected (fx, 0, cx; 0, fy, cy; 0, 0, 1) with zero skew");
  }
  c.fx_px = v[0];
  c.cx_px = v[2];
  c.fy_px = v[4];
  c.cy_px = v[5];
}

void SetDistortion(CameraIntrinsics& c, py::handle d, const std::string& what) {
  const auto a = RealArray(d, what, {-1}, "(5,) or (4,) (k1, k2, p1, p2[, k3])");
  if (a.shape(0) != 4 && a.shape(0) != 5) {
    throw py::value_error(what + ": expected (5,) or (4,) (k1, k2, p1, p2[, k3]), got " + std::to_string(a.shape(0)) +
                          " values");
  }
  c.distortion = {0, 0, 0, 0, 0};
  std::copy(a.data(), a.data() + a.shape(0), c.distortion.begin());
}

void SetSize(CameraIntrinsics& c, const std::array<int, 2>& size) {
  c.width_px = size[0];
  c.height_px = size[1];
}

StereoCalibration MakeCalibration(py::handle k1, py::handle d1, py::handle k2, py::handle d2, py::handle r,
                                  py::handle t, std::array<int, 2> image_size, std::optional<std::array<int, 2>> size2) {
  StereoCalibration c;
  if (!k1.is_none()) SetK(c.camera1, k1, "camera_matrix1");
  if (!d1.is_none()) SetDistortion(c.camera1, d1, "dist_coeffs1");
  if (!k2.is_none()) SetK(c.camera2, k2, "camera_matrix2");
  if (!d2.is_none()) SetDistortion(c.camera2, d2, "dist_coeffs2");
  if (!r.is_none()) {
    const auto a = RealArray(r, "R", {3, 3}, "(3, 3) (cam2_from_cam1 rotation)");
    for (int i = 0; i < 9; ++i) c.R(i / 3, i % 3) = a.data()[i];
  }
  if (!t.is_none()) {
    const auto a = RealArray(t, "T", {3}, "(3,) (cam2_from_cam1 translation, mm)");
    c.T = Eigen::Vector3d(a.data()[0], a.data()[1], a.data()[2]);
  }
  SetSize(c.camera1, image_size);
  SetSize(c.camera2, size2.value_or(image_size));
  c.Check();
  return c;
}

py::dict CalibrationToOpenCv(const StereoCalibration& c) {
  py::dict d;
  d["cameraMatrix1"] = KArray(c.camera1);
  d["distCoeffs1"] = VectorArray(c.camera1.distortion.data(), 5);
  d["cameraMatrix2"] = KArray(c.camera2);
  d["distCoeffs2"] = VectorArray(c.camera2.distortion.data(), 5);
  d["R"] = MatrixArray(c.R);
  d["T"] = VectorArray(c.T.data(), 3);
  d["imageSize"] = py::make_tuple(c.camera1.width_px, c.camera1.height_px);
  if (c.camera2.width_px != c.camera1.width_px || c.camera2.height_px != c.camera1.height_px) {
    d["imageSize2"] = py::make_tuple(c.camera2.width_px, c.camera2.height_px);
  }
  return d;
}

StereoCalibration CalibrationFromOpenCv(const py::dict& d) {
  for (const char* key : {"cameraMatrix1", "distCoeffs1", "cameraMatrix2", "distCoeffs2", "R", "T", "imageSize"}) {
    if (!d.contains(key)) throw py::value_error(std::string("calibration: missing '") + key + "'");
  }
  for (const auto& [key, value] : d) {
    const std::string k = py::str(key).cast<std::string>();
    static const std::array<const char*, 8> kKnown = {"cameraMatrix1", "distCoeffs1", "cameraMatrix2", "distCoeffs2",
                                                      "R",             "T",           "imageSize",     "imageSize2"};
    if (std::find(kKnown.begin(), kKnown.end(), k) == kKnown.end()) {
      throw py::value_error("calibration: unknown key '" + k + "'");
    }
  }
  const py::object flat = py::module_::import("numpy").attr("ravel");
  std::optional<std::array<int, 2>> size2;
  if (d.contains("imageSize2")) size2 = d["imageSize2"].cast<std::array<int, 2>>();
  return MakeCalibration(d["cameraMatrix1"], flat(d["distCoeffs1"]), d["cameraMatrix2"], flat(d["distCoeffs2"]), d["R"],
                         flat(d["T"]), d["imageSize"].cast<std::array<int, 2>>(), size2);
}

void RegisterStereoCalibration(py::module_& m) {
  py::class_<StereoCalibration>(m, "Calibration",
                                "A stereo calibration, cv::stereoCalibrate's convention: camera 1 = left is the "
                                "reference, x_in_cam2 = R x_in_cam1 + T, T in mm, pixel centres at integers.")
      .def(py::init(&MakeCalibration), py::kw_only(), py::arg("camera_matrix1") = py::none(),
           py::arg("dist_coeffs1") = py::none(), py::arg("camera_matrix2") = py::none(),
           py::arg("dist_coeffs2") = py::none(), py::arg("R") = py::none(), py::arg("T") = py::none(),
           py::arg("image_size") = std::array<int, 2>{640, 480}, py::arg("image_size2") = py::none(),
           "Any value not given is the default rig's (f 600 px, 640x480, 120 mm baseline). ValueError when the result "
           "is not a calibration (focal length, R not a rotation, zero baseline).")
      .def_static("read", &ReadStereoCalibration, py::arg("path"),
                  "Reads an OpenCV FileStorage file (.yml/.yaml/.json/.xml) with cameraMatrix1, distCoeffs1, "
                  "cameraMatrix2, distCoeffs2, R, T (mm), imageSize[, imageSize2].")
      .def_static("parse", &ParseStereoCalibration, py::arg("text"), py::arg("context") = "calibration",
                  "The same from a file's text (YAML, JSON or XML); `context` names it in errors.")
      .def("write", [](const StereoCalibration& c, const std::string& path) { WriteStereoCalibration(path, c); },
           py::arg("path"), "Writes the file in the format of its extension (.yml/.yaml/.json/.xml).")
      .def_static("from_opencv", &CalibrationFromOpenCv, py::arg("values"),
                  "From a dict with the OpenCV names (to_opencv()'s keys).")
      .def("to_opencv", &CalibrationToOpenCv, "A dict with the OpenCV names: cameraMatrix1, distCoeffs1, ...")
      .def_property_readonly("camera_matrix1", [](const StereoCalibration& c) { return KArray(c.camera1); })
      .def_property_readonly("dist_coeffs1",
                             [](const StereoCalibration& c) { return VectorArray(c.camera1.distortion.data(), 5); })
      .def_property_readonly("camera_matrix2", [](const StereoCalibration& c) { return KArray(c.camera2); })
      .def_property_readonly("dist_coeffs2",
                             [](const StereoCalibration& c) { return VectorArray(c.camera2.distortion.data(), 5); })
      .def_property_readonly("R", [](const StereoCalibration& c) { return MatrixArray(c.R); })
      .def_property_readonly("T", [](const StereoCalibration& c) { return VectorArray(c.T.data(), 3); })
      .def_property_readonly("image_size", [](const StereoCalibration& c) {
        return py::make_tuple(c.camera1.width_px, c.camera1.height_px);
      })
      .def_property_readonly("image_size2", [](const StereoCalibration& c) {
        return py::make_tuple(c.camera2.width_px, c.camera2.height_px);
      })
      .def_property_readonly("cam2_from_cam1", [](const StereoCalibration& c) { return Matrix4(c.Cam2FromCam1()); })
      .def_property_readonly("baseline_mm", &StereoCalibration::BaselineMm)
      .def("__repr__", [](const StereoCalibration& c) {
        return "<Calibration " + std::to_string(c.camera1.width_px) + "x" + std::to_string(c.camera1.height_px) +
               ", baseline " + std::to_string(c.BaselineMm()) + " mm>";
      });
}

ImageRgb8 ImageFromArray(py::handle obj, const std::string& what) {
  const auto a = RgbArray(obj, what);
  ImageRgb8 image;
  image.width = static_cast<int>(a.shape(1));
  image.height = static_cast<int>(a.shape(0));
  image.data.assign(a.data(), a.data() + a.size());
  return image;
}

template <typename T, int C>
py::array_t<T> ArrayFromImage(const Image<T, C>& image) {
  std::vector<py::ssize_t> shape = {image.height, image.width};
  if (C > 1) shape.push_back(C);
  py::array_t<T> out(shape);
  std::copy(image.data.begin(), image.data.end(), out.mutable_data());
  return out;
}

// What Detector.detect found: the markers in the camera-1 frame, the rays of markers seen in one
// view, and the diagnostics.
struct Detection {
  StereoMarkers markers;
};

py::array_t<double> MarkersWithNan(const MarkerSet& set) {
  py::array_t<double> out({py::ssize_t{kNumMarkers}, py::ssize_t{3}});
  for (int m = 0; m < kNumMarkers; ++m) {
    for (int c = 0; c < 3; ++c) out.mutable_data()[3 * m + c] = set.position_mm[m] ? (*set.position_mm[m])[c] : NAN;
  }
  return out;
}

py::array_t<double> RaysWithNan(const std::array<std::optional<MarkerRay>, kNumMarkers>& rays) {
  py::array_t<double> out({py::ssize_t{kNumMarkers}, py::ssize_t{2}, py::ssize_t{3}});
  for (int m = 0; m < kNumMarkers; ++m) {
    for (int c = 0; c < 3; ++c) {
      out.mutable_data()[6 * m + c] = rays[m] ? rays[m]->origin_mm[c] : NAN;
      out.mutable_data()[6 * m + 3 + c] = rays[m] ? rays[m]->direction[c] : NAN;
    }
  }
  return out;
}

class Detector {
 public:
  Detector(StereoCalibration calibration, const std::optional<std::string>& palette, const StereoMatchOptions& options)
      : calibration_(std::move(calibration)),
        detector_(palette ? LoadPalette(*palette) : DefaultPalette()),
        options_(options) {
    options_.Check();
  }
  Detection Detect(py::handle left, py::handle right) const {
    const ImageRgb8 l = ImageFromArray(left, "left");
    const ImageRgb8 r = ImageFromArray(right, "right");
    py::gil_scoped_release release;
    CheckImageSizesMatch(calibration_, {l.width, l.height}, {r.width, r.height}, "detect");
    return {DetectStereoMarkers(l, r, calibration_, detector_, options_)};
  }
  const StereoCalibration& calibration() const { return calibration_; }

 private:
  StereoCalibration calibration_;
  MarkerDetector detector_;
  StereoMatchOptions options_;
};

StereoCalibration CalibrationArg(py::handle calibration) {
  if (py::isinstance<StereoCalibration>(calibration)) return calibration.cast<StereoCalibration>();
  return ReadStereoCalibration(py::str(py::module_::import("os").attr("fspath")(calibration)).cast<std::string>());
}

void RegisterDetector(py::module_& m) {
  py::class_<Detection>(m, "Detection", "The seven markers found in a stereo pair (camera-1 frame, mm)")
      .def_property_readonly("markers_mm", [](const Detection& d) { return MarkersWithNan(d.markers.markers_in_cam1); },
                             "(7, 3) triangulated markers, NaN rows where not measured (fit()'s input)")
      .def_property_readonly("rays", [](const Detection& d) { return RaysWithNan(d.markers.rays_in_cam1); },
                             "(7, 2, 3) camera-1 ray (origin mm, unit direction) of each marker seen in one view only, "
                             "NaN elsewhere (fit()'s rays)")
      .def_property_readonly(
          "status",
          [](const Detection& d) {
            std::vector<std::string> s;
            for (const MarkerDiagnostics& diag : d.markers.diagnostics) s.push_back(MarkerStatusName(diag.status));
            return s;
          },
          "per marker: 'ok', 'missing_left', 'missing_right', 'missing_both' or 'inconsistent'")
      .def_property_readonly(
          "diagnostics", [](const Detection& d) { return JsonToPy(StereoMarkersToJson(d.markers)["diagnostics"]); },
          "per marker name: status, message, chosen pixels, epipolar and reprojection errors, depth, rejections")
      .def("to_json", [](const Detection& d) { return JsonToPy(StereoMarkersToJson(d.markers)); },
           "The object `handfit detect` writes (the fitter's marker format with rays and diagnostics)");

  py::class_<Detector>(m, "Detector", "Marker detection and triangulation for one calibrated stereo rig")
      .def(py::init([](py::handle calibration, std::optional<std::string> palette, double marker_radius_mm,
                       double max_epipolar_px) {
             StereoMatchOptions options;
             options.marker_radius_mm = marker_radius_mm;
             options.max_epipolar_distance_px = max_epipolar_px;
             return std::make_unique<Detector>(CalibrationArg(calibration), palette, options);
           }),
           py::arg("calibration"), py::kw_only(), py::arg("palette") = py::none(),
           py::arg("marker_radius_mm") = StereoMatchOptions().marker_radius_mm,
           py::arg("max_epipolar_px") = StereoMatchOptions().max_epipolar_distance_px,
           "calibration: a Calibration or a calibration file; palette: a palette file (default assets/markers.json)")
      .def("detect", &Detector::Detect, py::arg("left"), py::arg("right"),
           "Detects and triangulates the markers of a (H, W, 3) uint8 pair (the calibration's size).")
      .def_property_readonly("calibration", &Detector::calibration);
}

}  // namespace

void RegisterVision(py::module_& m) {
  RegisterStereoCalibration(m);
  RegisterDetector(m);
  m.def(
      "read_image", [](const std::string& path) { return ArrayFromImage(ReadImageRgb(path)); }, py::arg("path"),
      "(H, W, 3) uint8 sRGB from any image OpenCV decodes (grey expanded, alpha dropped).");
  m.def(
      "write_image", [](const std::string& path, py::handle rgb) { WriteImageRgb(path, ImageFromArray(rgb, "rgb")); },
      py::arg("path"), py::arg("rgb"), "Writes a (H, W, 3) uint8 image, format by extension.");
  m.def(
      "read_depth_tiff", [](const std::string& path) { return ArrayFromImage(ReadDepthTiff(path)); }, py::arg("path"),
      "(H, W) float32 depth in mm from a render's {left,right}_depth.tiff.");
  m.def(
      "read_mask_png", [](const std::string& path) { return ArrayFromImage(ReadPngGray(path)); }, py::arg("path"),
      "(H, W) uint8 labels from a render's {left,right}_mask.png.");
}

}  // namespace handfit::python
