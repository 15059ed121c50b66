// handfit.Fitter, FitResult, BatchFitResult: the fitter of fitter/fitter.h from numpy, one marker
// set at a time or a batch in several threads.

#include <algorithm>
#include <atomic>
#include <exception>
#include <mutex>
#include <optional>
#include <pybind11/stl.h>
#include <string>
#include <thread>
#include <vector>

#include "fitter/fitter.h"
#include "fitter/ray_refine.h"
#include "hand/handedness.h"
#include "hand/pose_io.h"
#include "python/convert.h"

namespace handfit::python {
namespace {

// Everything fit_batch returns, stacked along the first axis (N sets).
struct BatchFitResult {
  py::array_t<int8_t> status;  // FitStatus codes: STATUS_NAMES[code]
  std::vector<std::string> messages;
  py::array_t<double> pose;               // (N, 27)
  py::array_t<double> keypoints_mm;       // (N, 21, 3)
  py::array_t<double> fitted_markers_mm;  // (N, 7, 3)
  py::array_t<double> tip_distance_mm;    // (N, 5)
  py::array_t<double> error_rate;         // (N,)
  py::array_t<double> hand_scale;         // (N,)
  py::array_t<int32_t> iterations;        // (N,)
  py::array_t<bool> converged;            // (N,)
  py::array_t<double> time_us;            // (N,) total per fit
};

// Raw destinations of one BatchFitResult, written by the worker threads without the GIL.
struct BatchRows {
  int8_t* status;
  double* pose;
  double* keypoints;
  double* fitted_markers;
  double* tip_distance;
  double* error_rate;
  double* hand_scale;
  int32_t* iterations;
  bool* converged;
  double* time_us;
  std::string* messages;

  void Store(size_t i, const FitResult& r) const {
    status[i] = static_cast<int8_t>(r.status);
    std::copy(r.pose.q.begin(), r.pose.q.end(), pose + i * kNumDofs);
    for (int k = 0; k < kNumKeypoints; ++k) {
      for (int c = 0; c < 3; ++c) keypoints[(i * kNumKeypoints + k) * 3 + c] = r.keypoints[k][c];
    }
    for (int k = 0; k < kNumMarkers; ++k) {
      for (int c = 0; c < 3; ++c) fitted_markers[(i * kNumMarkers + k) * 3 + c] = r.fitted_markers[k][c];
    }
    std::copy(r.tip_distance_mm.begin(), r.tip_distance_mm.end(), tip_distance + i * kNumFingers);
    error_rate[i] = r.error_rate;
    hand_scale[i] = r.hand_scale;
    iterations[i] = r.iterations;
    converged[i] = r.converged;
    time_us[i] = r.time.total_us;
    messages[i] = r.message;
  }
};

BatchFitResult AllocateBatch(size_t n, BatchRows* rows) {
  const auto N = static_cast<py::ssize_t>(n);
  BatchFitResult b{py::array_t<int8_t>(N),
                   std::vector<std::string>(n),
                   py::array_t<double>({N, py::ssize_t{kNumDofs}}),
                   py::array_t<double>({N, py::ssize_t{kNumKeypoints}, py::ssize_t{3}}),
                   py::array_t<double>({N, py::ssize_t{kNumMarkers}, py::ssize_t{3}}),
                   py::array_t<double>({N, py::ssize_t{kNumFingers}}),
                   py::array_t<double>(N),
                   py::array_t<double>(N),
                   py::array_t<int32_t>(N),
                   py::array_t<bool>(N),
                   py::array_t<double>(N)};
  *rows = BatchRows{b.status.mutable_data(),     b.pose.mutable_data(),       b.keypoints_mm.mutable_data(),
                    b.fitted_markers_mm.mutable_data(), b.tip_distance_mm.mutable_data(),
                    b.error_rate.mutable_data(), b.hand_scale.mutable_data(), b.iterations.mutable_data(),
                    b.converged.mutable_data(),  b.time_us.mutable_data(),    b.messages.data()};
  return b;
}

// Runs fit(i) for i in [0, n) on `threads` threads (0: one per core), in chunks taken from a
// shared counter. The first exception stops the others and is rethrown here.
template <typename Fit>
void ParallelFor(size_t n, int threads, Fit fit) {
  const unsigned cores = std::max(1u, std::thread::hardware_concurrency());
  const size_t workers = std::min<size_t>(threads > 0 ? static_cast<size_t>(threads) : cores, std::max<size_t>(n, 1));
  constexpr size_t kChunk = 16;
  std::atomic<size_t> next{0};
  std::atomic<bool> stop{false};
  std::exception_ptr error;
  std::mutex error_mutex;
  auto work = [&] {
    for (size_t first; !stop && (first = next.fetch_add(kChunk)) < n;) {
      try {
        for (size_t i = first; i < std::min(n, first + kChunk); ++i) fit(i);
      } catch (...) {
        const std::lock_guard<std::mutex> lock(error_mutex);
        if (!error) error = std::current_exception();
        stop = true;
      }
    }
  };
  std::vector<std::thread> pool;
  for (size_t t = 1; t < workers; ++t) pool.emplace_back(work);
  work();
  for (std::thread& t : pool) t.join();
  if (error) std::rethrow_exception(error);
}

BatchFitResult FitBatch(const HandFitter& fitter, py::handle markers, py::handle rays, const FitOptions& options,
                        int threads) {
  const auto points = RealArray(markers, "markers", {-1, kNumMarkers, 3},
                                "(N, 7, 3) (N marker sets; rows wrist ... little; x, y, z in mm; NaN rows missing)");
  const size_t n = static_cast<size_t>(points.shape(0));
  std::optional<py::array_t<double, py::array::c_style>> ray_rows;
  if (!rays.is_none()) {
    ray_rows = RealArray(rays, "rays", {static_cast<py::ssize_t>(n), kNumMarkers, 2, 3},
                         "(N, 7, 2, 3), N as for markers (per marker: camera centre mm, direction; NaN where none)");
  }
  if (threads < 0) throw py::value_error("threads: " + std::to_string(threads) + " must be >= 0 (0: one per core)");
  options.Check();
  std::vector<MarkerObservations> observations(n);
  for (size_t i = 0; i < n; ++i) {
    observations[i] = ObservationsFromRows(points.data() + i * 3 * kNumMarkers,
                                           ray_rows ? ray_rows->data() + i * 6 * kNumMarkers : nullptr,
                                           "markers[" + std::to_string(i) + "]");
  }
  BatchRows rows{};
  BatchFitResult batch = AllocateBatch(n, &rows);
  py::gil_scoped_release release;
  ParallelFor(n, threads, [&](size_t i) { rows.Store(i, FitObservations(fitter, observations[i], options)); });
  return batch;
}

FitResult FitOne(const HandFitter& fitter, py::handle markers, py::handle rays, const FitOptions& options) {
  const MarkerObservations observations = ObservationsFromArrays(markers, rays);
  py::gil_scoped_release release;
  return FitObservations(fitter, observations, options);
}

template <size_t N>
py::array_t<bool> BoolArray(const std::array<bool, N>& values) {
  py::array_t<bool> out(static_cast<py::ssize_t>(N));
  std::copy(values.begin(), values.end(), out.mutable_data());
  return out;
}

void RegisterFitResult(py::module_& m) {
  py::class_<FitResult>(m, "FitResult", "One fit: the pose, what follows from it, and why the fit ended as it did.")
      .def_property_readonly(
          "status", [](const FitResult& r) { return FitStatusName(r.status); },
          "'ok', 'clamped' (a tip target outside the reachable region), 'partial' (some markers "
          "missing) or 'failed' (no fit; the pose is zero)")
      .def_readonly("message", &FitResult::message)
      .def_property_readonly(
          "hand", [](const FitResult& r) { return SideName(r.hand); }, "'right' or 'left'")
      .def_property_readonly("method", [](const FitResult& r) { return FitMethodName(r.method); })
      .def_property_readonly(
          "pose", [](const FitResult& r) { return PoseArray(r.pose); },
          "(27,) fitted pose in handfit.DOF_NAMES order: wrist in the markers' frame (mm, rad), "
          "joint angles (rad)")
      .def_property_readonly(
          "angles_deg", [](const FitResult& r) { return JsonToPy(DofsToJson(r.pose)); },
          "The pose by name: wrist translation mm, every angle in degrees")
      .def_property_readonly(
          "world_from_wrist", [](const FitResult& r) { return Matrix4(r.pose.WorldFromWrist()); },
          "(4, 4) the markers' frame from the wrist frame")
      .def_readonly("hand_scale", &FitResult::hand_scale)
      .def_property_readonly(
          "fitted_markers_mm", [](const FitResult& r) { return Vector3Rows(r.fitted_markers); },
          "(7, 3) the model's marker sites, markers' frame, mm")
      .def_property_readonly(
          "keypoints_mm", [](const FitResult& r) { return Vector3Rows(r.keypoints); },
          "(21, 3) keypoints in handfit.KEYPOINT_NAMES order, markers' frame, mm")
      .def_property_readonly(
          "tip_distance_mm", [](const FitResult& r) { return VectorArray(r.tip_distance_mm.data(), kNumFingers); },
          "(5,) |fitted tip - measured tip| per finger (thumb ... little), 0 where missing, mm")
      .def_property_readonly("tip_measured", [](const FitResult& r) { return BoolArray(r.tip_measured); })
      .def_property_readonly(
          "fitted_to_ray", [](const FitResult& r) { return BoolArray(r.fitted_to_ray); },
          "(7,) the marker was fitted to its camera ray")
      .def_readonly("error_rate", &FitResult::error_rate, "E of Eq. (20) over the measured tips")
      .def_property_readonly(
          "error_rate_per_step",
          [](const FitResult& r) { return VectorArray(r.error_rate_per_step.data(), r.error_rate_per_step.size()); },
          "E(j) after each adjustment step (step_names)")
      .def_readonly("step_names", &FitResult::step_names)
      .def_readonly("iterations", &FitResult::iterations)
      .def_readonly("converged", &FitResult::converged)
      .def_readonly("prior_used", &FitResult::prior_used)
      .def_readonly("prior_template", &FitResult::prior_template)
      .def_readonly("pose_prior_used", &FitResult::pose_prior_used)
      .def_readonly("pose_prior_rejected", &FitResult::pose_prior_rejected)
      .def_readonly("pose_prior_chi2", &FitResult::pose_prior_chi2)
      .def_property_readonly(
          "time_us",
          [](const FitResult& r) {
            py::dict t;
            t["wrist"] = r.time.wrist_us;
            t["fingers"] = r.time.fingers_us;
            t["thumb"] = r.time.thumb_us;
            t["refine"] = r.time.refine_us;
            t["total"] = r.time.total_us;
            return t;
          },
          "Wall time per phase, microseconds (wrist, fingers, thumb, refine, total)")
      .def("summary", &FitResult::Summary)
      .def(
          "to_json", [](const FitResult& r) { return JsonToPy(FitResultToJson(r)); },
          "The object `handfit fit` writes for this fit (docs/fitter.md, Output)")
      .def("__repr__", [](const FitResult& r) { return "<FitResult " + r.Summary() + ">"; });
}

void RegisterBatchFitResult(py::module_& m) {
  py::class_<BatchFitResult>(m, "BatchFitResult", "fit_batch's results, stacked along the first axis")
      .def_readonly("status", &BatchFitResult::status, "(N,) int8 codes: handfit.STATUS_NAMES[code]")
      .def_readonly("messages", &BatchFitResult::messages)
      .def_readonly("pose", &BatchFitResult::pose, "(N, 27) poses (mm, rad)")
      .def_readonly("keypoints_mm", &BatchFitResult::keypoints_mm, "(N, 21, 3)")
      .def_readonly("fitted_markers_mm", &BatchFitResult::fitted_markers_mm, "(N, 7, 3)")
      .def_readonly("tip_distance_mm", &BatchFitResult::tip_distance_mm, "(N, 5)")
      .def_readonly("error_rate", &BatchFitResult::error_rate, "(N,) E of Eq. (20)")
      .def_readonly("hand_scale", &BatchFitResult::hand_scale, "(N,)")
      .def_readonly("iterations", &BatchFitResult::iterations, "(N,) int32")
      .def_readonly("converged", &BatchFitResult::converged, "(N,) bool")
      .def_readonly("time_us", &BatchFitResult::time_us, "(N,) total wall time of each fit, microseconds")
      .def("__len__", [](const BatchFitResult& b) { return b.messages.size(); });
}

void RegisterFitterClass(py::module_& m) {
  py::class_<HandFitter>(m, "Fitter",
                         "Fits the hand model to seven 3-D markers (fitter/fitter.h). Builds the model's solution "
                         "functions once; thread-safe, its calls release the GIL.")
      .def(py::init([](const HandModel& model) {
             py::gil_scoped_release release;
             return std::make_unique<HandFitter>(model);
           }),
           py::arg("model") = HandModel())
      .def_property_readonly("model", &HandFitter::model, py::return_value_policy::reference_internal)
      .def(
          "fit",
          [](const HandFitter& f, py::handle markers, py::handle rays, const std::string& method,
             py::handle hand_scale, py::handle finger_prior, std::optional<double> marker_noise_mm,
             double prior_sigma_deg) {
            const FitOptions options =
                FitOptionsFromArgs(f.model(), method, hand_scale, finger_prior, marker_noise_mm, prior_sigma_deg);
            return FitOne(f, markers, rays, options);
          },
          py::arg("markers"), py::kw_only(), py::arg("rays") = py::none(), py::arg("method") = "exact",
          py::arg("hand_scale") = py::none(), py::arg("finger_prior") = py::none(),
          py::arg("marker_noise_mm") = py::none(), py::arg("prior_sigma_deg") = 10.0,
          "Fits a (7, 3) marker array (mm, any rigid frame; a NaN row is a missing marker). rays: (7, 2, 3) "
          "camera rays of markers seen in one view (Detection.rays), fitted by method='refined'.")
      .def(
          "fit_batch",
          [](const HandFitter& f, py::handle markers, py::handle rays, const std::string& method,
             py::handle hand_scale, py::handle finger_prior, std::optional<double> marker_noise_mm,
             double prior_sigma_deg, int threads) {
            const FitOptions options =
                FitOptionsFromArgs(f.model(), method, hand_scale, finger_prior, marker_noise_mm, prior_sigma_deg);
            return FitBatch(f, markers, rays, options, threads);
          },
          py::arg("markers"), py::kw_only(), py::arg("rays") = py::none(), py::arg("method") = "exact",
          py::arg("hand_scale") = py::none(), py::arg("finger_prior") = py::none(),
          py::arg("marker_noise_mm") = py::none(), py::arg("prior_sigma_deg") = 10.0, py::arg("threads") = 0,
          "Fits (N, 7, 3) marker sets on `threads` threads (0: one per core); each result equals fit()'s.");
}

}  // namespace

FitOptions FitOptionsFromArgs(const HandModel& model, const std::string& method, py::handle hand_scale,
                              py::handle finger_prior, std::optional<double> marker_noise_mm,
                              double prior_sigma_deg) {
  FitOptions options;
  options.method = FitMethodFromName(method);
  if (py::isinstance<py::str>(hand_scale)) {
    const std::string text = hand_scale.cast<std::string>();
    if (text != "auto") throw py::value_error("hand_scale: '" + text + "' is neither a number, None nor 'auto'");
    options.auto_hand_scale = true;
  } else if (!hand_scale.is_none()) {
    options.hand_scale = NumberFrom(hand_scale, "hand_scale");
  }
  if (!finger_prior.is_none()) {
    FingerPrior prior;
    if (py::isinstance<py::str>(finger_prior)) {
      const std::string source = finger_prior.cast<std::string>();
      if (source != "gestures") {
        throw py::value_error("finger_prior: '" + source + "' is neither 'gestures' nor a list of (27,) poses");
      }
      for (const std::string& name : GestureNames()) {
        prior.templates.push_back(LoadGesture(model, name));
        prior.names.push_back(name);
      }
    } else {
      size_t i = 0;
      for (const py::handle pose : finger_prior) {
        prior.templates.push_back(PoseFromArray(pose, "finger_prior[" + std::to_string(i++) + "]"));
      }
    }
    if (!marker_noise_mm) {
      throw py::value_error("finger_prior needs marker_noise_mm (the markers' per-axis sigma, the prior's weight)");
    }
    prior.marker_noise_mm = *marker_noise_mm;
    prior.sigma_deg = prior_sigma_deg;
    options.finger_prior = prior;
  } else if (marker_noise_mm) {
    throw py::value_error("marker_noise_mm is only used with finger_prior");
  }
  options.Check();
  return options;
}

void RegisterFitter(py::module_& m) {
  std::vector<std::string> names;
  for (FitStatus s : {FitStatus::kOk, FitStatus::kClamped, FitStatus::kPartial, FitStatus::kFailed}) {
    names.push_back(FitStatusName(s));
  }
  m.attr("STATUS_NAMES") = py::cast(names);
  std::vector<std::string> methods;
  for (FitMethod method : kAllFitMethods) methods.push_back(FitMethodName(method));
  m.attr("METHODS") = py::cast(methods);
  RegisterFitResult(m);
  RegisterBatchFitResult(m);
  RegisterFitterClass(m);
}

}  // namespace handfit::python
