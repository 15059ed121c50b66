#pragma once
// Internal to renderer/: the CPU side of edge-only multisampling (RendererOptions::
// msaa_edges_only). After a single-sample lit pass, the pixels where multisampling can change the
// colour are found from the label and depth images (an 8-neighbour differs in label, or in depth
// by more than kMsaaEdgeDepthStepMm), and only the triangles whose pixels can reach one of them
// are drawn multisampled; the edge pixels then take the resolved colour, the others keep the
// single-sample one (docs/renderer.md, "Edge-only multisampling").
//
// Why the 8-neighbourhood suffices: a sample of pixel p lies within 0.375 px of p's centre in x and
// y (4x; less for 2x, 8x is within 0.5). If another surface covers that sample but not p's centre,
// and its boundary is straight at the pixel's scale, the boundary's half-plane n.x >= c contains the
// neighbour centre p + d with d = (sign n_x, sign n_y), since n.d = |n_x| + |n_y| exceeds the
// sample's offset along n. So p or that neighbour is marked. Features thinner than a pixel (a
// sliver no pixel centre sees) are missed: their pixels keep the single-sample colour.

#include <cstdint>
#include <vector>

#include <Eigen/Geometry>

#include "core/camera.h"
#include "hand/mesh.h"
#include "renderer/readback.h"

namespace handfit::internal {

// Neighbouring pixels of one label whose depths differ by more than this are an edge (a finger in
// front of the palm). Adjacent pixels of one smooth surface differ by less except at grazing
// angles near a silhouette, which is an edge anyway; a smaller step only marks more pixels.
inline constexpr float kMsaaEdgeDepthStepMm = 2.0f;

// Sets edges[p] = 1 (else 0) for every pixel p of the width x height images whose 8-neighbourhood
// holds a pixel of another label, or of a depth (mm, 0 = background) differing by more than
// step_mm. Returns the bounding box of the marked pixels (empty when none). Only the box of the
// drawn pixels (depth > 0), grown by one pixel, is scanned: elsewhere all is background.
PixelBox MarkEdgePixels(const uint8_t* mask, const float* depth_mm, int width, int height, float step_mm,
                        std::vector<uint8_t>* edges);

// How far the CPU's projection of a vertex (double) may be from the vertex shader's (float):
// ~1e-4 px at 640 px; the triangle test below grows each box by this much.
inline constexpr float kProjectionSlackPx = 0.05f;

// The triangles of `mesh` (appended to `selected`, their vertex indices as in mesh.triangles)
// that can put a multisample into a marked pixel: those
// whose vertices' projected bounding box (the vertex shader's mapping, as VertexBoundingBox; grown
// by kProjectionSlackPx) holds one, found with a summed-area table of `edges` over
// `edge_box`. A triangle with a vertex at or behind the near plane, or a non-finite projection, is
// kept (its clipped image can reach anywhere).
void SelectEdgeTriangles(const Mesh& mesh, const CameraIntrinsics& camera, const Eigen::Isometry3d& cam_from_world,
                         double near_mm, double r2_max, const std::vector<uint8_t>& edges, const PixelBox& edge_box,
                         std::vector<Eigen::Vector3i>* selected);

// rgb[p] = msaa_rgb[p] (3 bytes) for every marked pixel of `box`; both buffers are width wide.
void CopyEdgePixels(const uint8_t* msaa_rgb, const std::vector<uint8_t>& edges, int width, const PixelBox& box,
                    uint8_t* rgb);

}  // namespace handfit::internal
