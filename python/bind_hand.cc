// handfit.HandModel: the 27-DOF model, forward kinematics, poses as arrays and as named degrees,
// gestures and pose files (hand/).

#include <cmath>
#include <pybind11/stl.h>
#include <string>

#include "core/rng.h"
#include "hand/hand_file.h"
#include "hand/hand_model.h"
#include "hand/hand_pose.h"
#include "hand/handedness.h"
#include "hand/joints.h"
#include "hand/kinematics.h"
#include "hand/pose_io.h"
#include "python/convert.h"

namespace handfit::python {
namespace {

// `shape`: None (the default hand), a HandShape, or the path of a handfit.hand/1 file.
HandModel MakeModel(double hand_scale, const std::optional<std::array<double, kNumFingers>>& finger_scale,
                    const std::string& hand, py::handle shape) {
  HandScale scale;
  scale.uniform = hand_scale;
  if (finger_scale) scale.finger = *finger_scale;
  scale.Check();
  HandShape dims = HandShape::Default();
  if (py::isinstance<HandShape>(shape)) {
    dims = shape.cast<HandShape>();
  } else if (py::isinstance<py::str>(shape) || py::hasattr(shape, "__fspath__")) {
    dims = ReadHandFile(py::str(shape).cast<std::string>()).shape;
  } else if (!shape.is_none()) {
    throw py::type_error("HandModel: shape is a HandShape, the path of a hand file, or None");
  }
  return HandModel(dims, scale, SideFromName(hand));
}

// The poses of a (27,) or (N, 27) array; `batched` says which it was.
std::vector<HandPose> PosesFromArray(py::handle obj, bool* batched) {
  const py::array probe = py::array::ensure(obj);
  *batched = probe && probe.ndim() == 2;
  if (!*batched) return {PoseFromArray(obj)};
  const auto a = RealArray(obj, "poses", {-1, kNumDofs}, "(27,) or (N, 27) (mm, rad)");
  std::vector<HandPose> poses(static_cast<size_t>(a.shape(0)));
  for (size_t i = 0; i < poses.size(); ++i) {
    poses[i] = PoseFromRow(a.data() + i * kNumDofs, "poses[" + std::to_string(i) + "]");
  }
  return poses;
}

// (n, 3) per pose, or (N, n, 3) for a batch: `which` picks keypoints or marker sites.
template <size_t N, typename Pick>
py::array_t<double> PointsOfPoses(const HandModel& model, py::handle poses_obj, Pick pick) {
  bool batched = false;
  const std::vector<HandPose> poses = PosesFromArray(poses_obj, &batched);
  std::vector<py::ssize_t> shape = {static_cast<py::ssize_t>(N), 3};
  if (batched) shape.insert(shape.begin(), static_cast<py::ssize_t>(poses.size()));
  py::array_t<double> out(shape);
  double* dst = out.mutable_data();
  {
    py::gil_scoped_release release;
    for (size_t i = 0; i < poses.size(); ++i) {
      const std::array<Eigen::Vector3d, N> points = pick(ForwardKinematics(model, poses[i]));
      for (size_t k = 0; k < N; ++k) {
        for (int c = 0; c < 3; ++c) dst[(i * N + k) * 3 + c] = points[k][c];
      }
    }
  }
  return out;
}

// {"wrist_tx": mm, ..., "wrist_rx": deg, ..., "index_pip": deg, ...} -> a handfit.pose/1 object.
Json PoseJsonFromDegrees(const py::dict& values, bool constrained) {
  Json angles = Json::object();
  std::array<double, 6> wrist{};
  int wrist_given = 0;
  for (const auto& [key, value] : values) {
    const std::string name = py::str(key).cast<std::string>();
    const int dof = DofFromName(name);
    if (dof < 0) throw py::value_error("pose: unknown degree of freedom '" + name + "' (see handfit.DOF_NAMES)");
    const double v = NumberFrom(value, "pose: " + name);
    if (dof <= kWristRz) {
      wrist[dof] = v;
      ++wrist_given;
    } else {
      angles[name] = v;
    }
  }
  if (wrist_given != 0 && wrist_given != 6) {
    throw py::value_error("pose: give all six wrist values (wrist_tx, wrist_ty, wrist_tz in mm, wrist_rx, wrist_ry, "
                          "wrist_rz in deg) or none, got " + std::to_string(wrist_given));
  }
  Json pose = {{"format", "handfit.pose/1"}, {"constrained", constrained}, {"angles_deg", angles}};
  if (wrist_given) {
    pose["wrist"] = {{"translation_mm", {wrist[0], wrist[1], wrist[2]}},
                     {"rotation_deg", {wrist[3], wrist[4], wrist[5]}}};
  }
  return pose;
}

py::array_t<double> LimitsArray(const HandModel& model) {
  py::array_t<double> out({py::ssize_t{kNumDofs}, py::ssize_t{2}});
  double* dst = out.mutable_data();
  for (int dof = 0; dof < kNumDofs; ++dof) {
    dst[2 * dof] = model.limit(dof).lower;
    dst[2 * dof + 1] = model.limit(dof).upper;
  }
  return out;
}

void RegisterKinematics(py::module_& m) {
  py::class_<HandKinematics>(m, "Kinematics",
                             "Forward kinematics of one pose: every frame, the 21 keypoints and the 7 marker sites "
                             "(world frame = the frame of the pose's wrist transform, mm).")
      .def_property_readonly("keypoints_mm", [](const HandKinematics& k) { return Vector3Rows(k.keypoints); },
                             "(21, 3) keypoints in handfit.KEYPOINT_NAMES order, mm")
      .def_property_readonly("markers_mm", [](const HandKinematics& k) { return Vector3Rows(k.markers); },
                             "(7, 3) marker sites a-g in handfit.MARKER_NAMES order, mm")
      .def_property_readonly("world_from_wrist", [](const HandKinematics& k) { return Matrix4(k.WorldFromWrist()); },
                             "(4, 4) world_from_wrist")
      .def_property_readonly(
          "world_from_frame",
          [](const HandKinematics& k) {
            py::array_t<double> out({py::ssize_t{kNumFrames}, py::ssize_t{4}, py::ssize_t{4}});
            for (int f = 0; f < kNumFrames; ++f) {
              const Eigen::Matrix4d t = k.world_from_frame[f].matrix();
              for (int i = 0; i < 16; ++i) out.mutable_data()[16 * f + i] = t(i / 4, i % 4);
            }
            return out;
          },
          "(31, 4, 4) world_from_frame of every kinematic frame (0 = wrist, then 6 per finger)");
}

void RegisterModel(py::module_& m) {
  py::class_<HandModel>(m, "HandModel",
                        "The 27-DOF hand model (Lien & Huang 1998): a rigid palm and one D-H chain per finger, with "
                        "joint limits and constraints. Immutable.")
      .def(py::init(&MakeModel), py::arg("hand_scale") = 1.0, py::arg("finger_scale") = py::none(),
           py::arg("hand") = "right", py::arg("shape") = py::none(),
           "A hand: its shape (default: the default adult hand; a HandShape or a handfit.hand/1 path) with palm "
           "geometry times hand_scale and each finger's phalanges times hand_scale * finger_scale[f] (thumb, index, "
           "middle, ring, little; factors in [0.5, 2]); hand 'left' is the right hand's mirror image (docs/hands.md).")
      .def_property_readonly(
          "hand", [](const HandModel& h) { return SideName(h.side()); }, "'right' or 'left'")
      .def_property_readonly("shape", &HandModel::shape, "the unscaled HandShape")
      .def_property_readonly("hand_scale", [](const HandModel& h) { return h.scale().uniform; })
      .def_property_readonly("finger_scale", [](const HandModel& h) { return VectorArray(h.scale().finger.data(), 5); })
      .def_property_readonly("limits", &LimitsArray, "(27, 2) lower and upper limit per DOF (mm, rad)")
      .def_property_readonly(
          "finger_length_mm",
          [](const HandModel& h) {
            std::array<double, kNumFingers> l{};
            for (Finger f : kAllFingers) l[FingerIndex(f)] = h.FingerLengthMm(f);
            return VectorArray(l.data(), kNumFingers);
          },
          "(5,) straight MP-to-tip length per finger (Eq. 20's l_i), mm")
      .def(
          "forward_kinematics",
          [](const HandModel& h, py::handle pose) { return ForwardKinematics(h, PoseFromArray(pose)); },
          py::arg("pose"), "Kinematics of a (27,) pose (mm, rad).")
      .def(
          "keypoints",
          [](const HandModel& h, py::handle poses) {
            return PointsOfPoses<kNumKeypoints>(h, poses, [](const HandKinematics& k) { return k.keypoints; });
          },
          py::arg("pose"), "(21, 3) keypoints of a (27,) pose, or (N, 21, 3) of (N, 27) poses, mm.")
      .def(
          "marker_sites",
          [](const HandModel& h, py::handle poses) {
            return PointsOfPoses<kNumMarkers>(h, poses, [](const HandKinematics& k) { return k.markers; });
          },
          py::arg("pose"), "(7, 3) marker sites of a (27,) pose, or (N, 7, 3) of (N, 27) poses, mm.")
      .def(
          "pose_to_degrees",
          [](const HandModel&, py::handle pose) { return JsonToPy(DofsToJson(PoseFromArray(pose))); }, py::arg("pose"),
          "The 27 DOF by name: wrist translation in mm, every angle in degrees.")
      .def(
          "pose_from_degrees",
          [](const HandModel& h, const py::dict& values, bool constrained) {
            return PoseArray(PoseFromJson(h, PoseJsonFromDegrees(values, constrained), "pose"));
          },
          py::arg("angles"), py::arg("constrained") = true,
          "A (27,) pose from named values (wrist_t* mm, angles deg). constrained=True: the 14 independent finger "
          "angles are required and the dependent ones follow from the constraints (a dependent one given must "
          "agree within 0.01 deg); False: all 21 finger angles, taken as given. The wrist is all six or none.")
      .def(
          "pose_to_json",
          [](const HandModel&, py::handle pose, const std::string& name) {
            return JsonToPy(PoseToJson(PoseFromArray(pose), name));
          },
          py::arg("pose"), py::arg("name") = "", "The pose as a handfit.pose/1 object (a pose file's content).")
      .def(
          "pose_from_json",
          [](const HandModel& h, py::handle json) {
            return PoseArray(PoseFromJson(h, PyToJson(json, "pose"), "pose"));
          },
          py::arg("pose"), "A (27,) pose from a handfit.pose/1 object (a dict).")
      .def(
          "load_pose", [](const HandModel& h, const std::string& path) { return PoseArray(LoadPoseFile(h, path)); },
          py::arg("path"), "A (27,) pose from a handfit.pose/1 file.")
      .def(
          "gesture", [](const HandModel& h, const std::string& name) { return PoseArray(LoadGesture(h, name)); },
          py::arg("name"), "A (27,) pose of a named gesture (handfit.gesture_names()), wrist at the identity.")
      .def(
          "sample_pose",
          [](const HandModel& h, uint64_t seed) {
            Rng rng(seed);
            return PoseArray(SampleFingerPose(h, rng));
          },
          py::arg("seed"),
          "A constrained pose with every finger parameter uniform within its limits, the wrist at the identity. "
          "Same seed, same pose.")
      .def(
          "check_limits",
          [](const HandModel& h, py::handle pose, double slack_rad) {
            CheckWithinLimits(h, PoseFromArray(pose), slack_rad);
          },
          py::arg("pose"), py::arg("slack_rad") = 1e-9, "Raises ValueError naming the first DOF outside its limit.")
      .def(
          "to_reduced",
          [](const HandModel& h, py::handle pose, double tolerance_rad) {
            const ReducedPose r = ToReduced(h, PoseFromArray(pose), tolerance_rad);
            return VectorArray(r.p.data(), kNumReduced);
          },
          py::arg("pose"), py::arg("tolerance_rad") = 1e-9,
          "The 20 reduced parameters (handfit.REDUCED_NAMES); ValueError when the pose violates a constraint.")
      .def(
          "to_full",
          [](const HandModel& h, py::handle reduced) {
            const auto a = RealArray(reduced, "reduced", {kNumReduced}, "(20,) (handfit.REDUCED_NAMES; mm, rad)");
            ReducedPose r;
            std::copy(a.data(), a.data() + kNumReduced, r.p.begin());
            return PoseArray(ToFull(h, r));
          },
          py::arg("reduced"), "The (27,) pose of 20 reduced parameters, constraints applied.")
      .def("__repr__", [](const HandModel& h) {
        return "HandModel(hand_scale=" + py::repr(py::float_(h.scale().uniform)).cast<std::string>() + ")";
      });
}

}  // namespace

void RegisterHand(py::module_& m) {
  m.attr("DOF_NAMES") = py::cast(std::vector<std::string>(DofNames().begin(), DofNames().end()));
  m.attr("KEYPOINT_NAMES") = py::cast(std::vector<std::string>(KeypointNames().begin(), KeypointNames().end()));
  m.attr("MARKER_NAMES") = py::cast(std::vector<std::string>(MarkerNames().begin(), MarkerNames().end()));
  std::vector<std::string> reduced;
  for (int dof : ReducedToDof()) reduced.push_back(DofNames()[dof]);
  m.attr("REDUCED_NAMES") = py::cast(reduced);
  m.def("gesture_names", &GestureNames, "The named gestures (assets/gestures/), sorted.");
  RegisterKinematics(m);
  RegisterModel(m);
}

}  // namespace handfit::python
