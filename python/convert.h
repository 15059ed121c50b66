#pragma once
// What every binding file shares: numpy arrays in (checked against the shape and dtype the
// caller must give, with a message naming them) and out, JSON <-> Python objects, and the
// registration functions of each part of the module.
//
// Conventions of the Python API (docs/python.md): arrays are float64 unless named otherwise,
// lengths in mm, angles in rad, images row-major with the top row first (OpenCV order). Bad input
// raises ValueError naming the value; the C++ library's own std::invalid_argument becomes
// ValueError and its std::runtime_error RuntimeError, with the same message.

#include <array>
#include <optional>
#include <string>
#include <vector>

#include <pybind11/numpy.h>
#include <pybind11/pybind11.h>

#include <Eigen/Core>
#include <Eigen/Geometry>

#include "core/json_io.h"
#include "core/marker_set.h"
#include "fitter/fitter.h"
#include "hand/hand_pose.h"

namespace handfit::python {

namespace py = pybind11;

// A float64 C-contiguous copy (or view) of `obj` when it is an array-like of real numbers (float,
// int or uint dtypes) of shape `shape` (-1: any extent). Raises ValueError otherwise, naming
// `what`, the expected shape `shape_text` and what was given.
py::array_t<double, py::array::c_style> RealArray(py::handle obj, const std::string& what,
                                                   const std::vector<py::ssize_t>& shape,
                                                   const std::string& shape_text);

// A uint8 C-contiguous (H, W, 3) image; raises ValueError naming `what` for any other dtype or shape.
py::array_t<uint8_t, py::array::c_style> RgbArray(py::handle obj, const std::string& what);

// The seven markers of a (7, 3) array, rows in MarkerNames() order; a row of NaN is a missing
// marker. A row that is partly NaN or holds an infinity raises ValueError naming the marker.
MarkerSet MarkerSetFromRows(const double* rows, const std::string& what);
MarkerSet MarkerSetFromArray(py::handle obj, const std::string& what = "markers");

// Observations: the markers plus optional one-view rays, a (7, 2, 3) array of (origin, direction)
// per marker, NaN rows for markers without one (what Detection.rays holds).
MarkerObservations ObservationsFromArrays(py::handle markers, py::handle rays);
// The same from raw rows: 21 marker values and, unless null, 42 ray values.
MarkerObservations ObservationsFromRows(const double* markers, const double* rays, const std::string& what);

// A pose from a (27,) array-like in the DOF order of hand/joints.h (mm, rad); ValueError when
// the shape is wrong or a value is not finite.
HandPose PoseFromArray(py::handle obj, const std::string& what = "pose");
HandPose PoseFromRow(const double* q, const std::string& what);
py::array_t<double> PoseArray(const HandPose& pose);  // (27,)

// Fresh numpy arrays holding a copy of the values.
py::array_t<double> Vector3Rows(const Eigen::Vector3d* rows, size_t n);  // (n, 3)
template <size_t N>
py::array_t<double> Vector3Rows(const std::array<Eigen::Vector3d, N>& rows) {
  return Vector3Rows(rows.data(), N);
}
py::array_t<double> VectorArray(const double* values, size_t n);  // (n,)
py::array_t<double> Matrix4(const Eigen::Isometry3d& transform);  // (4, 4), homogeneous
py::array_t<double> MatrixArray(const Eigen::MatrixXd& m);         // (rows, cols)

// A rigid transform from a (4, 4) array-like; raises ValueError when the last row is not
// (0, 0, 0, 1) or the rotation block is not orthonormal within 1e-6.
Eigen::Isometry3d IsometryFromArray(py::handle obj, const std::string& what);

// A Python number (int, float, numpy scalar) as a double; ValueError naming `what` otherwise.
double NumberFrom(py::handle obj, const std::string& what);

// JSON values as Python objects (dict, list, str, float, int, bool, None) and back. PyToJson
// takes numpy arrays and scalars too (as lists and numbers); anything else, an integer beyond
// 64 bits or a float that is not finite (which no JSON text gives) raises ValueError.
py::object JsonToPy(const Json& json);
Json PyToJson(py::handle obj, const std::string& what);

// FitOptions from fit()'s keyword arguments: method name, hand_scale (None, a number or "auto"),
// finger_prior (None, "gestures" or a list of (27,) poses) with marker_noise_mm and
// prior_sigma_deg. ValueError naming the value for anything FitOptions::Check refuses.
FitOptions FitOptionsFromArgs(const HandModel& model, const std::string& method, py::handle hand_scale,
                              py::handle finger_prior, std::optional<double> marker_noise_mm,
                              double prior_sigma_deg);

// One part of the module each (bind_*.cc).
void RegisterShape(py::module_& m);
void RegisterHand(py::module_& m);
void RegisterFitter(py::module_& m);
void RegisterTracker(py::module_& m);
void RegisterRender(py::module_& m);
void RegisterVision(py::module_& m);
void RegisterDataset(py::module_& m);

}  // namespace handfit::python
