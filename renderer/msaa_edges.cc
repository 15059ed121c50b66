#include "renderer/msaa_edges.h"

#include <algorithm>
#include <cmath>
#include <cstring>

namespace handfit::internal {
namespace {

// The box of the pixels with depth > 0 (every mesh fragment has one), empty when none.
PixelBox DrawnBox(const float* depth_mm, int width, int height) {
  PixelBox box{width, height, 0, 0};
  for (int y = 0; y < height; ++y) {
    const float* row = depth_mm + static_cast<size_t>(width) * y;
    int x0 = 0;
    while (x0 < width && !(row[x0] > 0)) ++x0;
    if (x0 == width) continue;
    int x1 = width;
    while (!(row[x1 - 1] > 0)) --x1;
    box.x0 = std::min(box.x0, x0);
    box.x1 = std::max(box.x1, x1);
    box.y0 = std::min(box.y0, y);
    box.y1 = y + 1;
  }
  return box.Empty() ? PixelBox{} : box;
}

}  // namespace

PixelBox MarkEdgePixels(const uint8_t* mask, const float* depth_mm, int width, int height, float step_mm,
                        std::vector<uint8_t>* edges) {
  edges->assign(static_cast<size_t>(width) * height, 0);
  const PixelBox drawn = DrawnBox(depth_mm, width, height);
  if (drawn.Empty()) return PixelBox{};
  // Pairs (p, q) with q right of, below, below-right or below-left of p cover every 8-neighbour
  // pair once; a pair that differs marks both. Outside `drawn` grown by one all pairs are equal.
  const int x0 = std::max(drawn.x0 - 1, 0), x1 = std::min(drawn.x1 + 1, width);
  const int y0 = std::max(drawn.y0 - 1, 0), y1 = std::min(drawn.y1 + 1, height);
  uint8_t* e = edges->data();
  const auto differ = [&](size_t p, size_t q) {
    return mask[p] != mask[q] || std::fabs(depth_mm[p] - depth_mm[q]) > step_mm;
  };
  const auto check = [&](size_t p, size_t q) {
    if (differ(p, q)) e[p] = e[q] = 1;
  };
  for (int y = y0; y < y1; ++y) {
    const size_t row = static_cast<size_t>(width) * y;
    const bool last_row = y + 1 >= height;
    for (int x = x0; x < x1; ++x) {
      const size_t p = row + x;
      if (x + 1 < width) check(p, p + 1);
      if (last_row) continue;
      const size_t below = p + width;
      check(p, below);
      if (x + 1 < width) check(p, below + 1);
      if (x > 0) check(p, below - 1);
    }
  }
  PixelBox box{x1, y1, x0, y0};
  for (int y = y0; y < y1; ++y) {
    const uint8_t* row = e + static_cast<size_t>(width) * y;
    const uint8_t* first = std::find(row + x0, row + x1, 1);
    if (first == row + x1) continue;
    const int last =
        static_cast<int>(std::find(std::reverse_iterator(row + x1), std::reverse_iterator(row + x0), 1).base() - row);
    box.x0 = std::min(box.x0, static_cast<int>(first - row));
    box.x1 = std::max(box.x1, last);
    box.y0 = std::min(box.y0, y);
    box.y1 = y + 1;
  }
  return box.Empty() ? PixelBox{} : box;
}

void SelectEdgeTriangles(const Mesh& mesh, const CameraIntrinsics& camera, const Eigen::Isometry3d& cam_from_world,
                         double near_mm, double r2_max, const std::vector<uint8_t>& edges, const PixelBox& edge_box,
                         std::vector<Eigen::Vector3i>* selected) {
  if (edge_box.Empty()) return;
  // Summed-area table of the marks over edge_box: sat[(y - y0 + 1) * (bw + 1) + (x - x0 + 1)] =
  // marks in [x0, x] x [y0, y].
  const int bw = edge_box.Width(), bh = edge_box.Height();
  const size_t stride = static_cast<size_t>(bw) + 1;
  std::vector<uint32_t> sat(stride * (static_cast<size_t>(bh) + 1), 0);
  for (int y = 0; y < bh; ++y) {
    const uint8_t* row = edges.data() + static_cast<size_t>(camera.width_px) * (edge_box.y0 + y) + edge_box.x0;
    uint32_t run = 0;
    for (int x = 0; x < bw; ++x) {
      run += row[x];
      sat[(y + 1) * stride + x + 1] = sat[y * stride + x + 1] + run;
    }
  }
  // Projected vertices, pixel units; NaN for a vertex at or behind the near plane.
  const bool distort = camera.HasDistortion();
  std::vector<Eigen::Vector2f> px(mesh.positions.size());
  for (size_t i = 0; i < mesh.positions.size(); ++i) {
    const Eigen::Vector3d c = cam_from_world * mesh.positions[i].cast<double>();
    if (!(c.z() > near_mm)) {
      px[i] = Eigen::Vector2f::Constant(NAN);
      continue;
    }
    Eigen::Vector2d xy = c.head<2>() / c.z();
    if (distort) xy = DistortNormalized(camera, xy, r2_max);
    px[i] = Eigen::Vector2f(static_cast<float>(camera.fx_px * xy.x() + camera.cx_px),
                            static_cast<float>(camera.fy_px * xy.y() + camera.cy_px));
  }
  for (const Eigen::Vector3i& tri : mesh.triangles) {
    const Eigen::Vector2f& a = px[tri[0]];
    const Eigen::Vector2f& b = px[tri[1]];
    const Eigen::Vector2f& c = px[tri[2]];
    if (!(a.allFinite() && b.allFinite() && c.allFinite())) {
      selected->push_back(tri);
      continue;
    }
    // Pixel u holds the samples in [u - 0.5, u + 0.5): the pixels of the box grown by the slack.
    const float lo = 0.5f - kProjectionSlackPx, hi = 0.5f + kProjectionSlackPx;
    const int u0 = static_cast<int>(std::floor(std::min({a.x(), b.x(), c.x()}) + lo));
    const int u1 = static_cast<int>(std::floor(std::max({a.x(), b.x(), c.x()}) + hi)) + 1;
    const int v0 = static_cast<int>(std::floor(std::min({a.y(), b.y(), c.y()}) + lo));
    const int v1 = static_cast<int>(std::floor(std::max({a.y(), b.y(), c.y()}) + hi)) + 1;
    const int qx0 = std::clamp(u0, edge_box.x0, edge_box.x1) - edge_box.x0;
    const int qx1 = std::clamp(u1, edge_box.x0, edge_box.x1) - edge_box.x0;
    const int qy0 = std::clamp(v0, edge_box.y0, edge_box.y1) - edge_box.y0;
    const int qy1 = std::clamp(v1, edge_box.y0, edge_box.y1) - edge_box.y0;
    if (qx1 <= qx0 || qy1 <= qy0) continue;
    const uint32_t marks =
        sat[qy1 * stride + qx1] - sat[qy0 * stride + qx1] - sat[qy1 * stride + qx0] + sat[qy0 * stride + qx0];
    if (marks > 0) selected->push_back(tri);
  }
}

void CopyEdgePixels(const uint8_t* msaa_rgb, const std::vector<uint8_t>& edges, int width, const PixelBox& box,
                    uint8_t* rgb) {
  for (int y = box.y0; y < box.y1; ++y) {
    const size_t row = static_cast<size_t>(width) * y;
    for (int x = box.x0; x < box.x1; ++x) {
      if (edges[row + x] != 0) std::memcpy(rgb + 3 * (row + x), msaa_rgb + 3 * (row + x), 3);
    }
  }
}

}  // namespace handfit::internal
