#include "python/convert.h"

#include <cmath>
#include <sstream>

#include "core/palette.h"
#include "hand/joints.h"

namespace handfit::python {
namespace {

std::string ShapeText(const py::array& a) {
  std::ostringstream out;
  out << "(";
  for (py::ssize_t i = 0; i < a.ndim(); ++i) out << (i ? ", " : "") << a.shape(i);
  out << (a.ndim() == 1 ? ",)" : ")");
  return out.str();
}

std::string DtypeText(const py::array& a) { return py::str(a.dtype()).cast<std::string>(); }

// The array `obj` is, or becomes (lists, tuples); ValueError when numpy cannot make one.
py::array ToArray(py::handle obj, const std::string& what, const std::string& expected) {
  if (py::isinstance<py::array>(obj)) return py::reinterpret_borrow<py::array>(obj);
  py::array a = py::array::ensure(obj);  // null (and the Python error cleared) when numpy cannot
  if (!a) {
    throw py::value_error(what + ": expected " + expected + ", got " +
                          py::str(py::type::of(obj).attr("__name__")).cast<std::string>());
  }
  return a;
}

bool ShapeMatches(const py::array& a, const std::vector<py::ssize_t>& shape) {
  if (a.ndim() != static_cast<py::ssize_t>(shape.size())) return false;
  for (size_t i = 0; i < shape.size(); ++i) {
    if (shape[i] >= 0 && a.shape(static_cast<py::ssize_t>(i)) != shape[i]) return false;
  }
  return true;
}

// A Python int as JSON's 64-bit integers hold it; ValueError (not a cast error) beyond them.
Json IntToJson(py::handle obj, const std::string& what) {
  int overflow = 0;
  const long long value = PyLong_AsLongLongAndOverflow(obj.ptr(), &overflow);
  if (overflow == 0 && !PyErr_Occurred()) return static_cast<int64_t>(value);
  PyErr_Clear();
  if (overflow > 0) {
    const unsigned long long unsigned_value = PyLong_AsUnsignedLongLong(obj.ptr());
    if (!PyErr_Occurred()) return static_cast<uint64_t>(unsigned_value);
    PyErr_Clear();
  }
  // Not its digits: a huge int's text is itself refused by Python (over 4300 digits).
  throw py::value_error(what + ": an integer of " + py::str(obj.attr("bit_length")()).cast<std::string>() +
                        " bits, outside the 64-bit range");
}

}  // namespace

py::array_t<double, py::array::c_style> RealArray(py::handle obj, const std::string& what,
                                                   const std::vector<py::ssize_t>& shape,
                                                   const std::string& shape_text) {
  const std::string expected = "a float array of shape " + shape_text;
  const py::array a = ToArray(obj, what, expected);
  const char kind = a.dtype().kind();
  if (kind != 'f' && kind != 'i' && kind != 'u') {
    throw py::value_error(what + ": expected " + expected + ", got dtype " + DtypeText(a));
  }
  if (!ShapeMatches(a, shape)) {
    throw py::value_error(what + ": expected " + expected + ", got shape " + ShapeText(a));
  }
  return py::array_t<double, py::array::c_style | py::array::forcecast>::ensure(a);
}

py::array_t<uint8_t, py::array::c_style> RgbArray(py::handle obj, const std::string& what) {
  const std::string expected = "a uint8 image of shape (H, W, 3)";
  const py::array a = ToArray(obj, what, expected);
  if (!a.dtype().is(py::dtype::of<uint8_t>())) {
    throw py::value_error(what + ": expected " + expected + ", got dtype " + DtypeText(a));
  }
  if (a.ndim() != 3 || a.shape(2) != 3 || a.shape(0) == 0 || a.shape(1) == 0) {
    throw py::value_error(what + ": expected " + expected + ", got shape " + ShapeText(a));
  }
  return py::array_t<uint8_t, py::array::c_style | py::array::forcecast>::ensure(a);
}

MarkerSet MarkerSetFromRows(const double* rows, const std::string& what) {
  MarkerSet markers;
  for (int m = 0; m < kNumMarkers; ++m) {
    const double* p = rows + 3 * m;
    const int nans = std::isnan(p[0]) + std::isnan(p[1]) + std::isnan(p[2]);
    if (nans == 3) continue;  // missing
    if (nans != 0 || !std::isfinite(p[0]) || !std::isfinite(p[1]) || !std::isfinite(p[2])) {
      std::ostringstream msg;
      msg << what << ": marker " << m << " (" << MarkerNames()[m] << ") is [" << p[0] << ", " << p[1] << ", "
          << p[2] << "]: give three finite numbers, or a row of NaN for a missing marker";
      throw py::value_error(msg.str());
    }
    markers.position_mm[m] = Eigen::Vector3d(p[0], p[1], p[2]);
  }
  return markers;
}

MarkerSet MarkerSetFromArray(py::handle obj, const std::string& what) {
  const auto a = RealArray(obj, what, {kNumMarkers, 3},
                           "(7, 3) (rows wrist, palm, thumb, index, middle, ring, little; x, y, z in mm)");
  return MarkerSetFromRows(a.data(), what);
}

MarkerObservations ObservationsFromRows(const double* markers, const double* rays, const std::string& what) {
  MarkerObservations observations;
  observations.points = MarkerSetFromRows(markers, what);
  if (rays == nullptr) return observations;
  for (int m = 0; m < kNumMarkers; ++m) {
    const double* p = rays + 6 * m;
    bool all_nan = true;
    bool all_finite = true;
    for (int k = 0; k < 6; ++k) {
      all_nan = all_nan && std::isnan(p[k]);
      all_finite = all_finite && std::isfinite(p[k]);
    }
    if (all_nan) continue;
    const std::string name = " ray of marker " + std::to_string(m) + " (" + MarkerNames()[m] + ")";
    const Eigen::Vector3d direction(p[3], p[4], p[5]);
    if (!all_finite || direction.norm() == 0.0) {
      throw py::value_error(what + name +
                            ": needs a finite origin and a finite non-zero direction, or NaN rows for no ray");
    }
    if (observations.points.position_mm[m]) {
      throw py::value_error(what + name + ": the marker has a point too; a ray is for a marker seen in one view "
                                          "only (its point NaN)");
    }
    observations.rays[m] = MarkerRay{Eigen::Vector3d(p[0], p[1], p[2]), direction.normalized()};
  }
  return observations;
}

MarkerObservations ObservationsFromArrays(py::handle markers, py::handle rays) {
  const auto points = RealArray(markers, "markers", {kNumMarkers, 3},
                                "(7, 3) (rows wrist, palm, thumb, index, middle, ring, little; x, y, z in mm)");
  if (rays.is_none()) return ObservationsFromRows(points.data(), nullptr, "markers");
  const auto r = RealArray(rays, "rays", {kNumMarkers, 2, 3},
                           "(7, 2, 3) (per marker: camera centre in mm, direction; NaN where none)");
  return ObservationsFromRows(points.data(), r.data(), "markers");
}

HandPose PoseFromRow(const double* q, const std::string& what) {
  HandPose pose;
  for (int dof = 0; dof < kNumDofs; ++dof) {
    if (!std::isfinite(q[dof])) {
      std::ostringstream msg;
      msg << what << ": " << DofNames()[dof] << " (index " << dof << ") is " << q[dof] << ", not a finite number";
      throw py::value_error(msg.str());
    }
    pose[dof] = q[dof];
  }
  return pose;
}

HandPose PoseFromArray(py::handle obj, const std::string& what) {
  const auto a = RealArray(obj, what, {kNumDofs}, "(27,) (the DOF order of handfit.DOF_NAMES; mm, rad)");
  return PoseFromRow(a.data(), what);
}

py::array_t<double> PoseArray(const HandPose& pose) { return VectorArray(pose.q.data(), kNumDofs); }

py::array_t<double> Vector3Rows(const Eigen::Vector3d* rows, size_t n) {
  py::array_t<double> out({static_cast<py::ssize_t>(n), py::ssize_t{3}});
  double* dst = out.mutable_data();
  for (size_t i = 0; i < n; ++i) {
    for (int k = 0; k < 3; ++k) dst[3 * i + k] = rows[i][k];
  }
  return out;
}

py::array_t<double> VectorArray(const double* values, size_t n) {
  py::array_t<double> out(static_cast<py::ssize_t>(n));
  std::copy(values, values + n, out.mutable_data());
  return out;
}

py::array_t<double> Matrix4(const Eigen::Isometry3d& transform) {
  py::array_t<double> out({py::ssize_t{4}, py::ssize_t{4}});
  double* dst = out.mutable_data();
  const Eigen::Matrix4d m = transform.matrix();
  for (int r = 0; r < 4; ++r) {
    for (int c = 0; c < 4; ++c) dst[4 * r + c] = m(r, c);
  }
  return out;
}

py::array_t<double> MatrixArray(const Eigen::MatrixXd& m) {
  py::array_t<double> out({static_cast<py::ssize_t>(m.rows()), static_cast<py::ssize_t>(m.cols())});
  double* dst = out.mutable_data();
  for (Eigen::Index r = 0; r < m.rows(); ++r) {
    for (Eigen::Index c = 0; c < m.cols(); ++c) dst[r * m.cols() + c] = m(r, c);
  }
  return out;
}

Eigen::Isometry3d IsometryFromArray(py::handle obj, const std::string& what) {
  const auto a = RealArray(obj, what, {4, 4}, "(4, 4) (a homogeneous rigid transform, mm)");
  Eigen::Matrix4d m;
  for (int r = 0; r < 4; ++r) {
    for (int c = 0; c < 4; ++c) m(r, c) = a.data()[4 * r + c];
  }
  const Eigen::Matrix3d rotation = m.topLeftCorner<3, 3>();
  const bool rigid = m.allFinite() && m.row(3).isApprox(Eigen::RowVector4d(0, 0, 0, 1), 0.0) &&
                     (rotation.transpose() * rotation - Eigen::Matrix3d::Identity()).cwiseAbs().maxCoeff() < 1e-6 &&
                     rotation.determinant() > 0;
  if (!rigid) {
    throw py::value_error(what + ": not a rigid transform (the last row must be [0, 0, 0, 1] and the upper-left 3x3 "
                                 "block a rotation)");
  }
  Eigen::Isometry3d transform = Eigen::Isometry3d::Identity();
  transform.matrix() = m;
  return transform;
}

double NumberFrom(py::handle obj, const std::string& what) {
  if (!PyNumber_Check(obj.ptr()) || PyBool_Check(obj.ptr()) || PyComplex_Check(obj.ptr())) {
    throw py::value_error(what + ": expected a number, got " + py::repr(obj).cast<std::string>());
  }
  return py::float_(py::reinterpret_borrow<py::object>(obj)).cast<double>();
}

py::object JsonToPy(const Json& json) {
  switch (json.type()) {
    case Json::value_t::null: return py::none();
    case Json::value_t::boolean: return py::bool_(json.get<bool>());
    case Json::value_t::number_integer: return py::int_(json.get<int64_t>());
    case Json::value_t::number_unsigned: return py::int_(json.get<uint64_t>());
    case Json::value_t::number_float: return py::float_(json.get<double>());
    case Json::value_t::string: return py::str(json.get_ref<const std::string&>());
    case Json::value_t::array: {
      py::list list;
      for (const Json& item : json) list.append(JsonToPy(item));
      return list;
    }
    case Json::value_t::object: {
      py::dict dict;
      for (auto it = json.begin(); it != json.end(); ++it) dict[py::str(it.key())] = JsonToPy(it.value());
      return dict;
    }
    default: return py::none();  // binary and discarded values never come out of our JSON
  }
}

Json PyToJson(py::handle obj, const std::string& what) {
  if (obj.is_none()) return nullptr;
  if (py::isinstance<py::bool_>(obj)) return obj.cast<bool>();
  if (py::isinstance<py::int_>(obj)) return IntToJson(obj, what);
  if (py::isinstance<py::float_>(obj)) {
    // The JSON parser never gives inf or nan: the C++ readers that take this value do not expect them.
    const double value = obj.cast<double>();
    if (!std::isfinite(value)) {
      throw py::value_error(what + ": " + py::repr(obj).cast<std::string>() + " is not a finite number");
    }
    return value;
  }
  if (py::isinstance<py::str>(obj)) return obj.cast<std::string>();
  if (py::isinstance<py::dict>(obj)) {
    Json out = Json::object();
    for (const auto& [key, value] : py::reinterpret_borrow<py::dict>(obj)) {
      if (!py::isinstance<py::str>(key)) {
        throw py::value_error(what + ": keys must be strings, got " + py::repr(key).cast<std::string>());
      }
      const std::string name = key.cast<std::string>();
      out[name] = PyToJson(value, what + "." + name);
    }
    return out;
  }
  if (py::isinstance<py::list>(obj) || py::isinstance<py::tuple>(obj)) {
    Json out = Json::array();
    size_t i = 0;
    for (const py::handle item : obj) out.push_back(PyToJson(item, what + "[" + std::to_string(i++) + "]"));
    return out;
  }
  if (py::isinstance<py::array>(obj) || py::hasattr(obj, "item")) {  // numpy arrays and scalars
    return PyToJson(obj.attr("tolist")(), what);
  }
  throw py::value_error(what + ": cannot be written as JSON: " + py::repr(obj).cast<std::string>());
}

}  // namespace handfit::python
