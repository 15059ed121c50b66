// handfit.HandShape, hand files and subject calibration (hand/hand_shape.h, hand/hand_file.h,
// hand/hand_shape_sampler.h, fitter/calibration.h).

#include <pybind11/stl.h>
#include <string>
#include <vector>

#include "core/check.h"
#include "core/json_io.h"
#include "core/rng.h"
#include "fitter/calibration.h"
#include "hand/hand_file.h"
#include "hand/hand_shape.h"
#include "hand/hand_shape_sampler.h"
#include "hand/handedness.h"
#include "python/convert.h"

namespace handfit::python {
namespace {

HandShape ShapeFromVectorArg(py::handle obj) {
  const auto a = RealArray(obj, "shape vector", {kNumShapeDims}, "(49,) in handfit.SHAPE_DIM_NAMES order");
  ShapeVector v;
  for (int i = 0; i < kNumShapeDims; ++i) v[i] = a.data()[i];
  HandShape shape = ShapeFromVector(v);
  shape.Check();
  return shape;
}

HandShape SampleShape(uint64_t seed, double female_fraction, double individual_variation) {
  HandShapeSamplerOptions options;
  options.female_fraction = female_fraction;
  options.individual_variation = individual_variation;
  options.Check();
  Rng rng(seed);
  return SampleHandShape(rng, options).shape;
}

void SaveShape(const HandShape& shape, const std::string& path, const std::string& hand, const std::string& name,
               const std::string& description) {
  HandFile file;
  file.name = name;
  file.description = description;
  file.side = SideFromName(hand);
  file.shape = shape;
  WriteHandFile(path, file);
}

std::vector<MarkerSet> FramesFromArray(py::handle obj) {
  const auto a = RealArray(obj, "frames", {-1, kNumMarkers, 3}, "(N, 7, 3) mm, NaN rows for missing markers");
  std::vector<MarkerSet> frames(static_cast<size_t>(a.shape(0)));
  for (size_t i = 0; i < frames.size(); ++i) {
    frames[i] = MarkerSetFromRows(a.data() + i * kNumMarkers * 3, "frames[" + std::to_string(i) + "]");
  }
  return frames;
}

CalibrationResult Calibrate(py::handle frames_obj, const std::string& hand, double marker_noise_mm, int flat_frames,
                            int max_iterations, double outlier_sd) {
  CalibrationOptions options;
  options.side = SideFromName(hand);
  options.marker_noise_mm = marker_noise_mm;
  options.flat_frames = flat_frames;
  options.max_iterations = max_iterations;
  options.outlier_sd = outlier_sd;
  options.Check();
  const std::vector<MarkerSet> frames = FramesFromArray(frames_obj);
  py::gil_scoped_release release;
  return CalibrateHandShape(frames, options);
}

py::list DimensionsList(const CalibrationResult& r) {
  py::list out;
  for (const CalibratedDimension& d : r.dimensions) {
    py::dict item;
    item["name"] = d.name;
    item["value"] = d.value;
    item["sd"] = d.sd;
    item["prior_mean"] = d.prior_mean;
    item["prior_sd"] = d.prior_sd;
    item["constrained"] = d.constrained;
    out.append(item);
  }
  return out;
}

void RegisterShapeClass(py::module_& m) {
  py::class_<HandShape>(m, "HandShape",
                        "A hand's dimensions (docs/hands.md): phalanx lengths, CMC and MP joint positions in the "
                        "wrist frame, palm size and marker sites, mm (the thumb's base yaw in degrees).")
      .def(py::init([] { return HandShape::Default(); }), "The default hand (assets/hands/default.json).")
      .def_static("from_vector", &ShapeFromVectorArg, py::arg("vector"),
                  "The shape of a (49,) vector in handfit.SHAPE_DIM_NAMES order; checked like a hand file.")
      .def_static(
          "load", [](const std::string& path) { return ReadHandFile(path).shape; }, py::arg("path"),
          "The shape of a handfit.hand/1 file (its side: handfit.read_hand_side).")
      .def_static(
          "parse",
          [](const std::string& text, const std::string& context) {
            Json json;
            try {
              json = ParseJson(text);
            } catch (const JsonSyntaxError& e) {  // a syntax error, or a number like 1e999
              throw std::invalid_argument(context + ": not JSON (" + e.what() + ")");
            }
            return HandFileFromJson(json, context).shape;
          },
          py::arg("text"), py::arg("context") = "hand file", "The shape of a handfit.hand/1 document.")
      .def_static("sample", &SampleShape, py::arg("seed"), py::arg("female_fraction") = 0.5,
                  py::arg("individual_variation") = 1.0,
                  "An adult hand drawn from published anthropometry (hand/hand_shape_sampler.h); seeded.")
      .def("save", &SaveShape, py::arg("path"), py::arg("hand") = "right", py::arg("name") = "",
           py::arg("description") = "", "Writes a handfit.hand/1 file.")
      .def_property_readonly(
          "vector",
          [](const HandShape& s) {
            const ShapeVector v = ShapeToVector(s);
            return VectorArray(v.data(), kNumShapeDims);
          },
          "(49,) the dimensions in handfit.SHAPE_DIM_NAMES order")
      .def_property_readonly("hand_length_mm", &HandLengthMm, "wrist crease to the middle fingertip, mm")
      .def_property_readonly("hand_breadth_mm", &HandBreadthMm, "across the MP joints II-V, mm")
      .def("__eq__", [](const HandShape& a, const HandShape& b) { return a == b; })
      .def("__repr__", [](const HandShape& s) {
        return StrCat("HandShape(hand_length_mm=", HandLengthMm(s), ", hand_breadth_mm=", HandBreadthMm(s), ")");
      });
}

void RegisterCalibration(py::module_& m) {
  py::class_<CalibrationResult>(m, "HandCalibration", "calibrate_hand's result (fitter/calibration.h)")
      .def_readonly("shape", &CalibrationResult::shape)
      .def_property_readonly("dimensions", &DimensionsList,
                             "one dict per calibrated dimension: name, value, sd, prior_mean, prior_sd, constrained "
                             "(sd under half the prior's)")
      .def_property_readonly(
          "poses",
          [](const CalibrationResult& r) {
            py::array_t<double> out({static_cast<py::ssize_t>(r.poses.size()), py::ssize_t{kNumDofs}});
            for (size_t i = 0; i < r.poses.size(); ++i) {
              for (int d = 0; d < kNumDofs; ++d) out.mutable_data()[i * kNumDofs + d] = r.poses[i][d];
            }
            return out;
          },
          "(N, 27) each frame's fitted pose with the calibrated hand (zero for unused frames)")
      .def_readonly("frame_used", &CalibrationResult::frame_used)
      .def_readonly("frames_used", &CalibrationResult::frames_used)
      .def_readonly("rms_marker_residual_mm", &CalibrationResult::rms_marker_residual_mm)
      .def_readonly("converged", &CalibrationResult::converged)
      .def_readonly("iterations", &CalibrationResult::iterations)
      .def_readonly("solver_message", &CalibrationResult::solver_message)
      .def_readonly("notes", &CalibrationResult::notes);
  m.def("calibrate_hand", &Calibrate, py::arg("frames"), py::arg("hand") = "right", py::arg("marker_noise_mm") = 1.0,
        py::arg("flat_frames") = 0, py::arg("max_iterations") = CalibrationOptions().max_iterations,
        py::arg("outlier_sd") = CalibrationOptions().outlier_sd,
        "One subject's HandShape from a range of motion: (N, 7, 3) marker frames, mm, NaN for missing markers; "
        "flat_frames: the first frames are the hand held flat, as handfit calibrate --flat-frames (docs/hands.md); "
        "outlier_sd: the robust weights' scale, as --outlier-sd (0: plain least squares). "
        "Raises ValueError naming the reason when the frames cannot calibrate a hand.");
  m.def("read_hand_side", [](const std::string& path) { return SideName(ReadHandFile(path).side); },
        py::arg("path"), "'left' or 'right': the side a handfit.hand/1 file records.");
  py::list names;
  for (const std::string& n : ShapeDimNames()) names.append(n);
  m.attr("SHAPE_DIM_NAMES") = py::tuple(names);
}

}  // namespace

void RegisterShape(py::module_& m) {
  RegisterShapeClass(m);
  RegisterCalibration(m);
}

}  // namespace handfit::python
