#pragma once
// Test meshes built in code: UV spheres (marker-like) and boxes, with labels and colours; and
// the renderer tests' camera.

#include <cmath>

#include <Eigen/Core>

#include "core/camera.h"
#include "hand/mesh.h"

namespace handfit::testing {

// A small pinhole camera: 320x240, fx != fy, the principal point off the image centre.
inline CameraIntrinsics SmallTestCamera() {
  CameraIntrinsics c;
  c.width_px = 320;
  c.height_px = 240;
  c.fx_px = 400.0;
  c.fy_px = 410.0;
  c.cx_px = 161.3;
  c.cy_px = 118.6;
  return c;
}

// Appends a UV sphere (outward normals, CCW from outside) to `mesh`.
inline void AppendSphere(Mesh& mesh,
                         const Eigen::Vector3d& center_mm,
                         double radius_mm,
                         uint8_t label,
                         std::array<uint8_t, 3> color,
                         int slices = 48,
                         int stacks = 24) {
  const int base = static_cast<int>(mesh.positions.size());
  for (int i = 0; i <= stacks; ++i) {
    const double theta = M_PI * i / stacks;
    for (int j = 0; j < slices; ++j) {
      const double phi = 2 * M_PI * j / slices;
      const Eigen::Vector3d n(std::sin(theta) * std::cos(phi), std::sin(theta) * std::sin(phi), std::cos(theta));
      mesh.positions.push_back((center_mm + radius_mm * n).cast<float>());
      mesh.normals.push_back(n.cast<float>());
      mesh.colors.push_back(color);
      mesh.labels.push_back(label);
    }
  }
  for (int i = 0; i < stacks; ++i) {
    for (int j = 0; j < slices; ++j) {
      const int a = base + i * slices + j;
      const int b = base + i * slices + (j + 1) % slices;
      const int c = base + (i + 1) * slices + j;
      const int d = base + (i + 1) * slices + (j + 1) % slices;
      // theta grows towards -z, phi counter-clockwise about z: (a, c, b) is CCW from outside.
      if (i != 0) mesh.triangles.emplace_back(a, c, b);
      if (i != stacks - 1) mesh.triangles.emplace_back(b, c, d);
    }
  }
}

// Appends an axis-aligned box with the given centre and half sizes (flat normals).
inline void AppendBox(Mesh& mesh,
                      const Eigen::Vector3d& center_mm,
                      const Eigen::Vector3d& half_mm,
                      uint8_t label,
                      std::array<uint8_t, 3> color) {
  for (int axis = 0; axis < 3; ++axis) {
    for (int sign = -1; sign <= 1; sign += 2) {
      Eigen::Vector3d n = Eigen::Vector3d::Zero();
      n[axis] = sign;
      const int u_axis = (axis + 1) % 3;
      const int v_axis = (axis + 2) % 3;
      Eigen::Vector3d u = Eigen::Vector3d::Zero();
      Eigen::Vector3d v = Eigen::Vector3d::Zero();
      u[u_axis] = half_mm[u_axis];
      v[v_axis] = half_mm[v_axis];
      const Eigen::Vector3d c = center_mm + n.cwiseProduct(half_mm);
      const int base = static_cast<int>(mesh.positions.size());
      const Eigen::Vector3d corners[4] = {c - u - v, c + u - v, c + u + v, c - u + v};
      for (const Eigen::Vector3d& p : corners) {
        mesh.positions.push_back(p.cast<float>());
        mesh.normals.push_back(n.cast<float>());
        mesh.colors.push_back(color);
        mesh.labels.push_back(label);
      }
      // u x v = +n for (axis, axis+1, axis+2) cyclic: CCW from outside when sign > 0.
      if (sign > 0) {
        mesh.triangles.emplace_back(base, base + 1, base + 2);
        mesh.triangles.emplace_back(base, base + 2, base + 3);
      } else {
        mesh.triangles.emplace_back(base, base + 2, base + 1);
        mesh.triangles.emplace_back(base, base + 3, base + 2);
      }
    }
  }
}

}  // namespace handfit::testing
