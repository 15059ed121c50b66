#include "hand/handedness.h"

#include "core/check.h"

namespace handfit {

std::string SideName(Side side) { return side == Side::kLeft ? "left" : "right"; }

Side SideFromName(const std::string& name) {
  if (name == "right") return Side::kRight;
  if (name == "left") return Side::kLeft;
  HANDFIT_CHECK(false, "unknown hand " << Quoted(name) << " (expected right or left)");
  return Side::kRight;
}

Eigen::Isometry3d MirrorConjugate(const Eigen::Isometry3d& transform) {
  // M T M with M = diag(1, 1, -1): the rotation's entries that mix z with x or y change sign, and
  // the translation's z.
  Eigen::Isometry3d out = transform;
  out.linear()(0, 2) = -out.linear()(0, 2);
  out.linear()(1, 2) = -out.linear()(1, 2);
  out.linear()(2, 0) = -out.linear()(2, 0);
  out.linear()(2, 1) = -out.linear()(2, 1);
  out.translation().z() = -out.translation().z();
  return out;
}

MarkerSet MirrorMarkers(const MarkerSet& markers) {
  MarkerSet out = markers;
  for (auto& p : out.position_mm) {
    if (p) *p = MirrorPoint(*p);
  }
  return out;
}

MarkerObservations MirrorObservations(const MarkerObservations& observations) {
  MarkerObservations out = observations;
  out.points = MirrorMarkers(observations.points);
  for (auto& ray : out.rays) {
    if (!ray) continue;
    ray->origin_mm = MirrorPoint(ray->origin_mm);
    ray->direction = MirrorPoint(ray->direction);
  }
  return out;
}

}  // namespace handfit
