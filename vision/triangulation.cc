#include "vision/triangulation.h"

#include <algorithm>
#include <cmath>

#include <Eigen/SVD>

#include "core/check.h"
#include "vision/calibration_io.h"

namespace handfit {
namespace {

Eigen::Matrix3d Skew(const Eigen::Vector3d& v) {
  Eigen::Matrix3d s;
  s << 0, -v.z(), v.y(), v.z(), 0, -v.x(), -v.y(), v.x(), 0;
  return s;
}

void CheckSizes(const std::vector<CalibratedView>& views, const std::vector<Eigen::Vector2d>& pixels) {
  HANDFIT_CHECK(views.size() >= 2, "triangulation needs at least 2 views, got " << views.size());
  HANDFIT_CHECK(views.size() == pixels.size(),
                "triangulation: " << views.size() << " views but " << pixels.size() << " observations");
}

std::optional<Eigen::Vector3d> Dlt(const std::vector<CalibratedView>& views,
                                   const std::vector<Eigen::Vector2d>& normalized) {
  Eigen::MatrixXd a(2 * views.size(), 4);
  for (size_t i = 0; i < views.size(); ++i) {
    const Eigen::Matrix<double, 3, 4> p = views[i].cam_from_ref.matrix().topRows<3>();
    a.row(2 * i) = normalized[i].x() * p.row(2) - p.row(0);
    a.row(2 * i + 1) = normalized[i].y() * p.row(2) - p.row(1);
  }
  // Row scaling keeps the system well conditioned whatever the reference frame's units.
  for (int r = 0; r < a.rows(); ++r) {
    const double n = a.row(r).norm();
    if (n > 0) a.row(r) /= n;
  }
  const Eigen::JacobiSVD<Eigen::MatrixXd> svd(a, Eigen::ComputeFullV);
  const Eigen::Vector4d x = svd.matrixV().col(3);
  if (!(std::fabs(x(3)) > 1e-12 * x.head<3>().norm())) return std::nullopt;  // point at infinity
  const Eigen::Vector3d p = x.head<3>() / x(3);
  if (!p.allFinite()) return std::nullopt;
  return p;
}

}  // namespace

std::vector<CalibratedView> StereoViews(const StereoCalibration& calibration) {
  return {CalibratedView{calibration.camera1, Eigen::Isometry3d::Identity()},
          CalibratedView{calibration.camera2, calibration.Cam2FromCam1()}};
}

void TriangulationOptions::Check() const {
  HANDFIT_CHECK(max_iterations >= 0, "triangulation: max_iterations must be >= 0, got " << max_iterations);
  HANDFIT_CHECK(min_ray_angle_rad >= 0, "triangulation: min_ray_angle_rad must be >= 0, got " << min_ray_angle_rad);
  HANDFIT_CHECK(min_depth_mm >= 0, "triangulation: min_depth_mm must be >= 0, got " << min_depth_mm);
}

std::optional<Eigen::Vector3d> TriangulateDlt(const std::vector<CalibratedView>& views,
                                              const std::vector<Eigen::Vector2d>& pixels) {
  CheckSizes(views, pixels);
  std::vector<Eigen::Vector2d> normalized;
  for (size_t i = 0; i < views.size(); ++i) normalized.push_back(PixelToNormalized(views[i].camera, pixels[i]));
  return Dlt(views, normalized);
}

std::optional<TriangulatedPoint> TriangulatePoint(const std::vector<CalibratedView>& views,
                                                  const std::vector<Eigen::Vector2d>& pixels,
                                                  const TriangulationOptions& options) {
  CheckSizes(views, pixels);
  options.Check();
  const size_t n = views.size();
  std::vector<Eigen::Vector2d> normalized(n);
  std::vector<Eigen::Vector3d> ray_in_ref(n);
  for (size_t i = 0; i < n; ++i) {
    if (!pixels[i].allFinite()) return std::nullopt;
    normalized[i] = PixelToNormalized(views[i].camera, pixels[i]);
    ray_in_ref[i] = (views[i].cam_from_ref.linear().transpose() * normalized[i].homogeneous()).normalized();
  }
  TriangulatedPoint result;
  for (size_t i = 0; i < n; ++i) {
    for (size_t j = i + 1; j < n; ++j) {
      const double angle = std::atan2(ray_in_ref[i].cross(ray_in_ref[j]).norm(), ray_in_ref[i].dot(ray_in_ref[j]));
      result.max_ray_angle_rad = std::max(result.max_ray_angle_rad, angle);
    }
  }
  if (result.max_ray_angle_rad < options.min_ray_angle_rad) return std::nullopt;
  const auto dlt = Dlt(views, normalized);
  if (!dlt) return std::nullopt;
  result.p_dlt_in_ref = *dlt;
  Eigen::Vector3d p = *dlt;
  auto in_front = [&](const Eigen::Vector3d& x) {
    for (const CalibratedView& v : views) {
      if (!((v.cam_from_ref * x).z() >= options.min_depth_mm)) return false;
    }
    return true;
  };
  if (!in_front(p)) return std::nullopt;
  // Gauss-Newton on the reprojection error in undistorted pixels.
  auto cost = [&](const Eigen::Vector3d& x) {
    double c = 0;
    for (size_t i = 0; i < n; ++i) {
      const Eigen::Vector3d q = views[i].cam_from_ref * x;
      const Eigen::Vector2d r = q.head<2>() / q.z() - normalized[i];
      c += std::pow(views[i].camera.fx_px * r.x(), 2) + std::pow(views[i].camera.fy_px * r.y(), 2);
    }
    return c;
  };
  double current = cost(p);
  for (int iter = 0; iter < options.max_iterations; ++iter) {
    Eigen::Matrix3d jtj = Eigen::Matrix3d::Zero();
    Eigen::Vector3d jtr = Eigen::Vector3d::Zero();
    for (size_t i = 0; i < n; ++i) {
      const Eigen::Matrix3d rot = views[i].cam_from_ref.linear();
      const Eigen::Vector3d q = views[i].cam_from_ref * p;
      const double fx = views[i].camera.fx_px, fy = views[i].camera.fy_px;
      Eigen::Matrix<double, 2, 3> j_uv_q;  // d(f * q.xy / q.z) / dq
      j_uv_q << fx / q.z(), 0, -fx * q.x() / (q.z() * q.z()), 0, fy / q.z(), -fy * q.y() / (q.z() * q.z());
      const Eigen::Matrix<double, 2, 3> j = j_uv_q * rot;
      const Eigen::Vector2d r(fx * (q.x() / q.z() - normalized[i].x()), fy * (q.y() / q.z() - normalized[i].y()));
      jtj += j.transpose() * j;
      jtr += j.transpose() * r;
    }
    const Eigen::Vector3d step = jtj.ldlt().solve(-jtr);
    if (!step.allFinite()) break;
    // Step halving keeps the cost non-increasing (GN can overshoot far from the optimum).
    double scale = 1.0;
    bool improved = false;
    for (int k = 0; k < 8; ++k, scale *= 0.5) {
      const Eigen::Vector3d trial = p + scale * step;
      const double c = in_front(trial) ? cost(trial) : INFINITY;
      if (c <= current) {
        p = trial;
        current = c;
        improved = true;
        break;
      }
    }
    result.iterations = iter + 1;
    if (!improved || step.norm() < 1e-10 * (1.0 + p.norm())) break;
  }
  if (!p.allFinite() || !in_front(p)) return std::nullopt;
  result.p_in_ref = p;
  double sum_sq = 0;
  for (size_t i = 0; i < n; ++i) {
    const auto projected = ProjectToPixel(views[i].camera, views[i].cam_from_ref * p);
    if (!projected) return std::nullopt;
    const double e = (*projected - pixels[i]).norm();
    result.reprojection_error_px.push_back(e);
    sum_sq += e * e;
    result.max_reprojection_error_px = std::max(result.max_reprojection_error_px, e);
  }
  result.rms_reprojection_error_px = std::sqrt(sum_sq / n);
  return result;
}

double EpipolarDistancePx(const StereoCalibration& calibration,
                          const Eigen::Vector2d& left_px,
                          const Eigen::Vector2d& right_px) {
  // Essential matrix E = [T]x R maps normalised camera-1 points to camera-2 epipolar lines.
  const Eigen::Matrix3d e = Skew(calibration.T) * calibration.R;
  const Eigen::Matrix3d k1 = calibration.camera1.K(), k2 = calibration.camera2.K();
  const Eigen::Matrix3d f = k2.inverse().transpose() * e * k1.inverse();
  const Eigen::Vector3d x1 = UndistortPixel(calibration.camera1, left_px).homogeneous();
  const Eigen::Vector3d x2 = UndistortPixel(calibration.camera2, right_px).homogeneous();
  const Eigen::Vector3d line2 = f * x1;
  const Eigen::Vector3d line1 = f.transpose() * x2;
  const double d2 = std::fabs(x2.dot(line2)) / std::max(line2.head<2>().norm(), 1e-300);
  const double d1 = std::fabs(x1.dot(line1)) / std::max(line1.head<2>().norm(), 1e-300);
  return 0.5 * (d1 + d2);
}

}  // namespace handfit
