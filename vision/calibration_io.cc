#include "vision/calibration_io.h"

#include <algorithm>
#include <cctype>
#include <cmath>
#include <cstdint>
#include <filesystem>
#include <fstream>
#include <stdexcept>

#include <opencv2/core.hpp>

#include "core/check.h"
#include "core/input_file.h"
#include "vision/storage_syntax.h"

namespace handfit {
namespace {

std::string LowerExtension(const std::string& path) {
  std::string ext = std::filesystem::path(path).extension().string();
  std::transform(ext.begin(), ext.end(), ext.begin(), [](unsigned char c) { return std::tolower(c); });
  return ext;
}

bool IsSupportedExtension(const std::string& ext) {
  return ext == ".yml" || ext == ".yaml" || ext == ".json" || ext == ".xml";
}

// No calibration field holds more values than this (K and R: 9, distortion: at most 14).
constexpr int kMaxMatrixValues = 64;

// The declared size of an `!!opencv-matrix` node, checked before OpenCV reads it: `node >> mat`
// allocates rows x cols first, so "cols: 2147483647" would ask for gigabytes.
void CheckMatrixNodeSize(const cv::FileNode& node, const std::string& path, const std::string& name) {
  if (!node.isMap()) return;
  const cv::FileNode rows = node["rows"], cols = node["cols"], data = node["data"];
  HANDFIT_CHECK(rows.isInt() && cols.isInt(),
                path << ": calibration field " << Quoted(name) << ": 'rows' and 'cols' must be integers");
  const int64_t r = static_cast<int>(rows), c = static_cast<int>(cols);
  HANDFIT_CHECK(r >= 1 && c >= 1 && r * c <= kMaxMatrixValues,
                path << ": calibration field " << Quoted(name) << " declares " << r << " x " << c
                     << " values: a calibration matrix has 1 to " << kMaxMatrixValues);
  HANDFIT_CHECK(data.isSeq() && static_cast<int64_t>(data.size()) == r * c,
                path << ": calibration field " << Quoted(name) << " declares " << r << " x " << c
                     << " values but 'data' holds "
                     << (data.isSeq() ? std::to_string(data.size()) : std::string("no list")));
}

cv::Mat ReadMatrix(const cv::FileStorage& fs, const std::string& path, const std::string& name) {
  const cv::FileNode node = fs[name];
  HANDFIT_CHECK(!node.empty() && !node.isNone(), path << ": calibration field " << Quoted(name) << " is missing");
  CheckMatrixNodeSize(node, path, name);
  cv::Mat mat;
  try {
    if (node.isSeq()) {
      // Also accept a plain list of numbers (hand-written JSON/YAML).
      std::vector<double> values;
      node >> values;
      mat = cv::Mat(values, true).reshape(1, 1);
    } else {
      node >> mat;
    }
  } catch (const cv::Exception& e) {
    throw std::invalid_argument(StrCat(path, ": calibration field '", name, "' is not a matrix: ", e.what()));
  }
  HANDFIT_CHECK(!mat.empty(),
                path << ": calibration field " << Quoted(name) << " is not a matrix (empty or wrong type)");
  HANDFIT_CHECK(mat.channels() == 1,
                path << ": calibration field " << Quoted(name) << " has " << mat.channels() << " channels, expected 1");
  cv::Mat as_double;
  mat.convertTo(as_double, CV_64F);
  for (int r = 0; r < as_double.rows; ++r) {
    for (int c = 0; c < as_double.cols; ++c) {
      HANDFIT_CHECK(std::isfinite(as_double.at<double>(r, c)), path << ": calibration field " << Quoted(name)
                                                                    << " has a non-finite value at (" << r << ", " << c
                                                                    << ")");
    }
  }
  return as_double;
}

Eigen::Matrix3d ReadMatrix3(const cv::FileStorage& fs, const std::string& path, const std::string& name) {
  cv::Mat mat = ReadMatrix(fs, path, name);
  if (mat.total() == 9) mat = mat.reshape(1, 3);
  HANDFIT_CHECK(mat.rows == 3 && mat.cols == 3,
                path << ": calibration field " << Quoted(name) << " must be 3x3, got " << mat.rows << "x" << mat.cols);
  Eigen::Matrix3d m;
  for (int r = 0; r < 3; ++r) {
    for (int c = 0; c < 3; ++c) m(r, c) = mat.at<double>(r, c);
  }
  return m;
}

Eigen::Vector3d ReadVector3(const cv::FileStorage& fs, const std::string& path, const std::string& name) {
  const cv::Mat mat = ReadMatrix(fs, path, name);
  HANDFIT_CHECK(mat.total() == 3, path << ": calibration field " << Quoted(name) << " must have 3 values, got "
                                       << mat.rows << "x" << mat.cols);
  const cv::Mat flat = mat.reshape(1, 1);
  return {flat.at<double>(0, 0), flat.at<double>(0, 1), flat.at<double>(0, 2)};
}

std::array<double, 5> ReadDistortion(const cv::FileStorage& fs, const std::string& path, const std::string& name) {
  const cv::FileNode node = fs[name];
  std::array<double, 5> d = {0, 0, 0, 0, 0};
  if (node.empty() || node.isNone()) return d;  // no distortion field: an ideal pinhole camera
  const cv::Mat mat = ReadMatrix(fs, path, name);
  const cv::Mat flat = mat.reshape(1, 1);
  const int n = static_cast<int>(flat.total());
  HANDFIT_CHECK(n == 0 || n == 4 || n == 5 || n == 8 || n == 12 || n == 14,
                path << ": calibration field " << Quoted(name) << " has " << n
                     << " coefficients; expected 4, 5, 8, 12 or 14 (OpenCV's layouts)");
  for (int i = 0; i < std::min(n, 5); ++i) d[i] = flat.at<double>(0, i);
  for (int i = 5; i < n; ++i) {
    HANDFIT_CHECK(flat.at<double>(0, i) == 0.0,
                  path << ": calibration field " << Quoted(name) << " coefficient " << i << " = "
                       << flat.at<double>(0, i)
                       << " is not supported (only k1, k2, p1, p2, k3; recalibrate without "
                          "CALIB_RATIONAL_MODEL/THIN_PRISM/TILTED)");
  }
  return d;
}

Eigen::Vector2i ReadSize(const cv::FileStorage& fs, const std::string& path, const std::string& name) {
  const cv::Mat mat = ReadMatrix(fs, path, name);
  HANDFIT_CHECK(mat.total() == 2, path << ": calibration field " << Quoted(name) << " must be [width, height], got "
                                       << mat.total() << " values");
  const cv::Mat flat = mat.reshape(1, 1);
  const double w = flat.at<double>(0, 0), h = flat.at<double>(0, 1);
  HANDFIT_CHECK(w >= 1 && h >= 1 && w == std::floor(w) && h == std::floor(h) && w < 1e6 && h < 1e6,
                path << ": calibration field " << Quoted(name) << " must be positive integers [width, height], got ["
                     << w << ", " << h << "]");
  return {static_cast<int>(w), static_cast<int>(h)};
}

CameraIntrinsics MakeCamera(const Eigen::Matrix3d& k, const std::array<double, 5>& distortion,
                            const Eigen::Vector2i& size, const std::string& path, const std::string& name) {
  HANDFIT_CHECK(k(0, 1) == 0 && k(1, 0) == 0 && k(2, 0) == 0 && k(2, 1) == 0 && k(2, 2) == 1,
                path << ": calibration field '" << name
                     << "' must be [fx 0 cx; 0 fy cy; 0 0 1] (no skew), got row 0 = [" << k(0, 0) << " " << k(0, 1)
                     << " " << k(0, 2) << "], row 2 = [" << k(2, 0) << " " << k(2, 1) << " " << k(2, 2) << "]");
  CameraIntrinsics cam;
  cam.fx_px = k(0, 0);
  cam.fy_px = k(1, 1);
  cam.cx_px = k(0, 2);
  cam.cy_px = k(1, 2);
  cam.distortion = distortion;
  cam.width_px = size.x();
  cam.height_px = size.y();
  return cam;
}

cv::Mat ToCv(const Eigen::Matrix3d& m) {
  cv::Mat out(3, 3, CV_64F);
  for (int r = 0; r < 3; ++r) {
    for (int c = 0; c < 3; ++c) out.at<double>(r, c) = m(r, c);
  }
  return out;
}

cv::Mat DistortionToCv(const std::array<double, 5>& d) {
  cv::Mat out(1, 5, CV_64F);
  for (int i = 0; i < 5; ++i) out.at<double>(0, i) = d[i];
  return out;
}

}  // namespace

namespace {

// The calibration an opened FileStorage holds; `path` names it in the messages.
StereoCalibration CalibrationFromStorage(const cv::FileStorage& fs, const std::string& path) {
  // fs[name] on any other top level is an OpenCV assertion.
  HANDFIT_CHECK(fs.root().isMap(), path << ": not a calibration: the top level must be a map of named fields "
                                           "(imageSize, cameraMatrix1, ...)");
  StereoCalibration calib;
  const Eigen::Vector2i size1 = ReadSize(fs, path, "imageSize");
  const cv::FileNode size2_node = fs["imageSize2"];
  const Eigen::Vector2i size2 =
      (size2_node.empty() || size2_node.isNone()) ? size1 : ReadSize(fs, path, "imageSize2");
  calib.camera1 = MakeCamera(ReadMatrix3(fs, path, "cameraMatrix1"), ReadDistortion(fs, path, "distCoeffs1"), size1,
                             path, "cameraMatrix1");
  calib.camera2 = MakeCamera(ReadMatrix3(fs, path, "cameraMatrix2"), ReadDistortion(fs, path, "distCoeffs2"), size2,
                             path, "cameraMatrix2");
  calib.R = ReadMatrix3(fs, path, "R");
  calib.T = ReadVector3(fs, path, "T");
  try {
    calib.Check();
  } catch (const std::invalid_argument& e) {
    throw std::invalid_argument(StrCat(path, ": invalid calibration: ", e.what()));
  }
  return calib;
}

// Opens the text of a calibration for reading.
void OpenStorage(cv::FileStorage& fs, const std::string& text, const std::string& what) {
  try {
    fs.open(text, cv::FileStorage::READ | cv::FileStorage::MEMORY);
  } catch (const cv::Exception& e) {
    throw std::runtime_error(StrCat(what, " cannot be parsed: ", e.what()));
  } catch (const std::length_error& e) {
    // OpenCV's YAML reader can take a malformed key as a string of negative length.
    throw std::runtime_error(
        StrCat(what, " cannot be parsed: OpenCV's reader failed on malformed text (", e.what(), ")"));
  }
  if (!fs.isOpened()) {
    throw std::runtime_error(StrCat(what, " cannot be opened as OpenCV FileStorage (YAML with %YAML:1.0 header, "
                                          "JSON or XML)"));
  }
}

// The text of a calibration file (or stream), refused past kMaxStorageBytes before it is all read.
std::string ReadStorageText(const std::string& path) {
  std::ifstream in(path, std::ios::binary);
  if (!in) throw std::runtime_error(StrCat("cannot open calibration file '", path, "'"));
  std::string text(kMaxStorageBytes + 1, '\0');
  in.read(text.data(), static_cast<std::streamsize>(text.size()));
  if (in.bad()) throw std::runtime_error(StrCat("cannot read calibration file '", path, "'"));
  text.resize(static_cast<size_t>(in.gcount()));
  return text;  // one byte over the limit when the file is larger: CheckStorageSyntax names it
}

// `what` names the text in parse errors, `context` in field errors.
StereoCalibration CalibrationFromText(const std::string& text, const std::string& context, const std::string& what) {
  CheckStorageSyntax(text, what);  // OpenCV's readers can hang on malformed text
  cv::FileStorage fs;
  OpenStorage(fs, text, what);
  return CalibrationFromStorage(fs, context);
}

}  // namespace

StereoCalibration ReadStereoCalibration(const std::string& path) {
  if (!std::filesystem::exists(path)) {
    throw std::runtime_error(StrCat("calibration file '", path, "' does not exist"));
  }
  CheckInputFile(path, "calibration file");  // a directory would reach OpenCV as an assertion
  return CalibrationFromText(ReadStorageText(path), path, StrCat("calibration file '", path, "'"));
}

StereoCalibration ParseStereoCalibration(const std::string& text, const std::string& context) {
  return CalibrationFromText(text, context, StrCat("calibration '", context, "'"));
}

void WriteStereoCalibration(const std::string& path, const StereoCalibration& calibration) {
  const std::string ext = LowerExtension(path);
  HANDFIT_CHECK(IsSupportedExtension(ext),
                "calibration file '" << path << "': unsupported extension '" << ext
                                     << "' (use .yml, .yaml, .json or .xml)");
  calibration.Check();
  cv::FileStorage fs;
  try {
    fs.open(path, cv::FileStorage::WRITE);
  } catch (const cv::Exception& e) {
    throw std::runtime_error(StrCat("cannot write calibration file '", path, "': ", e.what()));
  }
  if (!fs.isOpened()) throw std::runtime_error(StrCat("cannot write calibration file '", path, "'"));
  const CameraIntrinsics& c1 = calibration.camera1;
  const CameraIntrinsics& c2 = calibration.camera2;
  fs << "imageSize" << cv::Size(c1.width_px, c1.height_px);
  if (c2.width_px != c1.width_px || c2.height_px != c1.height_px) {
    fs << "imageSize2" << cv::Size(c2.width_px, c2.height_px);
  }
  fs << "cameraMatrix1" << ToCv(c1.K()) << "distCoeffs1" << DistortionToCv(c1.distortion);
  fs << "cameraMatrix2" << ToCv(c2.K()) << "distCoeffs2" << DistortionToCv(c2.distortion);
  fs << "R" << ToCv(calibration.R);
  cv::Mat t(3, 1, CV_64F);
  for (int i = 0; i < 3; ++i) t.at<double>(i, 0) = calibration.T(i);
  fs << "T" << t;
  fs << "units" << "mm";
  fs.release();
}

namespace {

// " (half the calibrated size: ...)" when an image is the calibrated size times a whole factor or
// its inverse, else "".
std::string SizeFactorHint(const Eigen::Vector2i& image_px, int calibrated_width, int calibrated_height) {
  for (int k : {2, 3, 4}) {
    if (image_px.x() * k == calibrated_width && image_px.y() * k == calibrated_height) {
      return StrCat(" (1/", k,
                    " of the calibrated size: downscaled images, or a calibration made at another "
                    "resolution? calibrate at the images' size)");
    }
    if (image_px.x() == calibrated_width * k && image_px.y() == calibrated_height * k) {
      return StrCat(" (", k,
                    " times the calibrated size: a calibration made on downscaled images? calibrate at the "
                    "images' size)");
    }
  }
  return "";
}

}  // namespace

void CheckImageSizesMatch(const StereoCalibration& calibration,
                          const Eigen::Vector2i& left_size_px,
                          const Eigen::Vector2i& right_size_px,
                          const std::string& what) {
  const bool same_calibrated_size = calibration.camera1.width_px == calibration.camera2.width_px &&
                                    calibration.camera1.height_px == calibration.camera2.height_px;
  HANDFIT_CHECK(!same_calibrated_size || left_size_px == right_size_px,
                what << ": left image is " << left_size_px.x() << "x" << left_size_px.y() << " but right image is "
                     << right_size_px.x() << "x" << right_size_px.y());
  HANDFIT_CHECK(left_size_px.x() == calibration.camera1.width_px && left_size_px.y() == calibration.camera1.height_px,
                what << ": left image is " << left_size_px.x() << "x" << left_size_px.y()
                     << " but the calibration says " << calibration.camera1.width_px << "x"
                     << calibration.camera1.height_px
                     << SizeFactorHint(left_size_px, calibration.camera1.width_px, calibration.camera1.height_px));
  HANDFIT_CHECK(right_size_px.x() == calibration.camera2.width_px && right_size_px.y() == calibration.camera2.height_px,
                what << ": right image is " << right_size_px.x() << "x" << right_size_px.y()
                     << " but the calibration says " << calibration.camera2.width_px << "x"
                     << calibration.camera2.height_px
                     << SizeFactorHint(right_size_px, calibration.camera2.width_px, calibration.camera2.height_px));
}

Eigen::Vector2d PixelToNormalized(const CameraIntrinsics& camera, const Eigen::Vector2d& pixel) {
  const Eigen::Vector2d distorted((pixel.x() - camera.cx_px) / camera.fx_px, (pixel.y() - camera.cy_px) / camera.fy_px);
  return UndistortNormalized(camera, distorted);
}

Eigen::Vector2d UndistortPixel(const CameraIntrinsics& camera, const Eigen::Vector2d& pixel) {
  const Eigen::Vector2d xy = PixelToNormalized(camera, pixel);
  return {camera.fx_px * xy.x() + camera.cx_px, camera.fy_px * xy.y() + camera.cy_px};
}

}  // namespace handfit
