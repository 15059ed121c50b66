#include "vision/marker_detection.h"

#include <algorithm>
#include <cmath>
#include <numeric>
#include <optional>

#include <Eigen/Eigenvalues>
#include <opencv2/core.hpp>
#include <opencv2/imgproc.hpp>

#include "core/check.h"
#include "vision/hsv.h"

namespace handfit {
namespace {

using internal::HueDistanceDeg;
using internal::ToHsv;
using Hsv = internal::Hsv;

constexpr double kPi = 3.14159265358979323846;

int LutIndex(uint8_t r, uint8_t g, uint8_t b) { return (r >> 2) << 12 | (g >> 2) << 6 | (b >> 2); }

void CheckImage(const ImageRgb8& image) {
  HANDFIT_CHECK(image.width > 0 && image.height > 0,
                "marker detection: empty image (" << image.width << "x" << image.height << ")");
  HANDFIT_CHECK(image.data.size() == static_cast<size_t>(image.width) * image.height * 3,
                "marker detection: image data has " << image.data.size() << " bytes, expected " << image.width
                                                    << "x" << image.height << "x3");
}

// A horizontal run of one label in one row; x1 inclusive.
struct Run {
  int y = 0;
  int x0 = 0;
  int x1 = 0;
  uint8_t label = 0;
  int parent = 0;  // union-find
};

int FindRoot(std::vector<Run>& runs, int i) {
  while (runs[i].parent != i) {
    runs[i].parent = runs[runs[i].parent].parent;
    i = runs[i].parent;
  }
  return i;
}

void Unite(std::vector<Run>& runs, int a, int b) {
  a = FindRoot(runs, a);
  b = FindRoot(runs, b);
  if (a == b) return;
  if (a < b) {
    runs[b].parent = a;
  } else {
    runs[a].parent = b;
  }
}

// A row span of a blob after clean-up.
struct Span {
  int y = 0;
  int x0 = 0;
  int x1 = 0;
};

struct Moments {
  double n = 0, sx = 0, sy = 0, sxx = 0, syy = 0, sxy = 0;
  void AddSpan(const Span& s) {
    // Sums over x = x0..x1 at row y, closed form.
    const double len = s.x1 - s.x0 + 1;
    const double sum_x = (s.x0 + s.x1) * len / 2.0;
    const double sum_xx = (SumSquares(s.x1) - SumSquares(s.x0 - 1));
    n += len;
    sx += sum_x;
    sy += s.y * len;
    sxx += sum_xx;
    syy += static_cast<double>(s.y) * s.y * len;
    sxy += s.y * sum_x;
  }
  static double SumSquares(double k) {  // sum_{i=0..k} i^2 for k >= -1
    return k * (k + 1) * (2 * k + 1) / 6.0;
  }
};

// Topmost and bottommost row of a blob's pixels in each column xmin + i (INT32_MAX / INT32_MIN
// where the column is empty); no columns for no spans.
struct ColumnExtents {
  int xmin = 0;
  std::vector<int> top, bottom;
  int Count() const { return static_cast<int>(top.size()); }
};

ColumnExtents ColumnExtentsOf(const std::vector<Span>& spans) {
  ColumnExtents out;
  if (spans.empty()) return out;
  int xmax = spans.front().x1;
  out.xmin = spans.front().x0;
  for (const Span& s : spans) {
    out.xmin = std::min(out.xmin, s.x0);
    xmax = std::max(xmax, s.x1);
  }
  out.top.assign(static_cast<size_t>(xmax - out.xmin + 1), INT32_MAX);
  out.bottom.assign(out.top.size(), INT32_MIN);
  for (const Span& s : spans) {
    for (int x = s.x0; x <= s.x1; ++x) {
      const size_t i = static_cast<size_t>(x - out.xmin);
      out.top[i] = std::min(out.top[i], s.y);
      out.bottom[i] = std::max(out.bottom[i], s.y);
    }
  }
  return out;
}

// Outline points (pixel-edge midpoints) of a filled blob given as sorted row spans.
std::vector<Eigen::Vector2d> OutlinePoints(const std::vector<Span>& spans, int width, int height) {
  std::vector<Eigen::Vector2d> points;
  points.reserve(spans.size() * 4);
  // Left/right ends of each row span, skipping the image border (cut by the frame, not round).
  for (const Span& s : spans) {
    if (s.x0 > 0) points.emplace_back(s.x0 - 0.5, s.y);
    if (s.x1 < width - 1) points.emplace_back(s.x1 + 0.5, s.y);
  }
  // Top/bottom ends of each column.
  const ColumnExtents cols = ColumnExtentsOf(spans);
  for (int i = 0; i < cols.Count(); ++i) {
    if (cols.top[i] == INT32_MAX) continue;
    if (cols.top[i] > 0) points.emplace_back(cols.xmin + i, cols.top[i] - 0.5);
    if (cols.bottom[i] < height - 1) points.emplace_back(cols.xmin + i, cols.bottom[i] + 0.5);
  }
  return points;
}

struct Circle {
  Eigen::Vector2d centre = Eigen::Vector2d::Zero();
  double radius = 0;
  std::vector<Eigen::Vector2d> inliers;
};

std::optional<Circle> CircleThrough(const Eigen::Vector2d& a, const Eigen::Vector2d& b, const Eigen::Vector2d& c) {
  const Eigen::Vector2d ab = b - a, ac = c - a;
  const double d = 2.0 * (ab.x() * ac.y() - ab.y() * ac.x());
  if (std::fabs(d) < 1e-9) return std::nullopt;
  const double ab2 = ab.squaredNorm(), ac2 = ac.squaredNorm();
  const Eigen::Vector2d offset((ac.y() * ab2 - ab.y() * ac2) / d, (ab.x() * ac2 - ac.x() * ab2) / d);
  return Circle{a + offset, offset.norm(), {}};
}

// Least-squares geometric circle fit (Gauss-Newton) on the given points, from `start`.
Circle RefineCircle(const std::vector<Eigen::Vector2d>& points, Circle circle) {
  for (int iter = 0; iter < 10; ++iter) {
    Eigen::Matrix3d jtj = Eigen::Matrix3d::Zero();
    Eigen::Vector3d jtr = Eigen::Vector3d::Zero();
    for (const Eigen::Vector2d& p : points) {
      const Eigen::Vector2d d = p - circle.centre;
      const double dist = d.norm();
      if (dist < 1e-9) continue;
      const double r = dist - circle.radius;
      const Eigen::Vector3d j(-d.x() / dist, -d.y() / dist, -1.0);
      jtj += j * j.transpose();
      jtr += j * r;
    }
    const Eigen::Vector3d step = jtj.ldlt().solve(-jtr);
    if (!step.allFinite()) break;
    circle.centre += step.head<2>();
    circle.radius += step.z();
    if (step.norm() < 1e-6) break;
  }
  return circle;
}

std::optional<Circle> RefineOutlineCircle(const std::vector<Eigen::Vector2d>& points, Circle circle);

// Robust circle fit to the visible part of a partially hidden disc: deterministic sampling of
// point triples spread along the outline, scored by inliers minus blob pixels left outside the
// circle, then a least-squares refinement on the inliers.
std::optional<Circle> FitOutlineCircle(std::vector<Eigen::Vector2d> points, const Eigen::Vector2d& centroid,
                                       double equivalent_radius, const std::vector<Span>& spans) {
  const int n = static_cast<int>(points.size());
  if (n < 12) return std::nullopt;
  std::sort(points.begin(), points.end(), [&](const Eigen::Vector2d& a, const Eigen::Vector2d& b) {
    return std::atan2(a.y() - centroid.y(), a.x() - centroid.x()) <
           std::atan2(b.y() - centroid.y(), b.x() - centroid.x());
  });
  constexpr double kInlierPx = 0.8;
  const int num_starts = std::min(n, 24);
  std::optional<Circle> best;
  double best_score = -1e300;
  for (int span_div : {3, 4, 6}) {  // triples over 2/3, 1/2 and 1/3 of the outline
    const int step = std::max(1, n / span_div);
    for (int k = 0; k < num_starts; ++k) {
      const int i = k * n / num_starts;
      const auto c = CircleThrough(points[i], points[(i + step) % n], points[(i + 2 * step) % n]);
      if (!c || c->radius < 0.9 * equivalent_radius || c->radius > 3.0 * equivalent_radius + 2.0) continue;
      int inliers = 0;
      for (const Eigen::Vector2d& p : points) {
        if (std::fabs((p - c->centre).norm() - c->radius) < kInlierPx) ++inliers;
      }
      // Blob pixels outside the circle by more than a pixel contradict it (the sphere's image
      // contains every visible marker pixel). Checked on span ends, where violations occur.
      int outside = 0;
      for (const Span& s : spans) {
        if ((Eigen::Vector2d(s.x0, s.y) - c->centre).norm() > c->radius + 1.0) ++outside;
        if ((Eigen::Vector2d(s.x1, s.y) - c->centre).norm() > c->radius + 1.0) ++outside;
      }
      const double score = inliers - 4.0 * outside;
      if (score > best_score) {
        best_score = score;
        best = c;
      }
    }
  }
  if (!best) return std::nullopt;
  return RefineOutlineCircle(points, *best);
}

std::optional<Circle> RefineOutlineCircle(const std::vector<Eigen::Vector2d>& points, Circle circle) {
  constexpr double kInlierPx = 0.8;
  // Refinement with a shrinking inlier band: the sub-pixel outline is accurate to a few
  // hundredths of a pixel, and occlusion-edge points near the circle (where the occluder's
  // edge meets it) would otherwise pull it inwards.
  for (const double band_px : {1.5 * kInlierPx, 0.6, 0.4}) {
    std::vector<Eigen::Vector2d> inliers;
    for (const Eigen::Vector2d& p : points) {
      if (std::fabs((p - circle.centre).norm() - circle.radius) < band_px) {
        inliers.push_back(p);
      }
    }
    if (inliers.size() < 8) return std::nullopt;
    circle = RefineCircle(inliers, circle);
    circle.inliers = std::move(inliers);
  }
  if (!circle.centre.allFinite() || !(circle.radius > 0)) return std::nullopt;
  return circle;
}


// Sub-pixel centroid from per-pixel coverage. Anti-aliasing, blur and the MSAA resolve mix the
// marker colour M into the colour B of whatever surrounds it, c = a M + (1 - a) B, so a binary
// mask's edge sits where the classifier's threshold happens to fall — nearer the marker on
// bright skin than on a dark background, which biases the centroid by tenths of a pixel. Here
// the pixels of a band around the blob edge get a = (c - B).(M - B) / |M - B|^2, with M the mean
// of nearby interior marker pixels and B the mean of nearby pixels well outside; interior
// pixels count 1. Works on the 8-bit values as stored (the renderer's MSAA resolve averages
// encoded sRGB values). Returns nullopt when the blob touches the image border.
struct CoverageResult {
  Eigen::Vector2d centroid_px = Eigen::Vector2d::Zero();
  double coverage_area_px = 0;
  // The coverage of every pixel of the padded bounding box (x0, y0, width, height), row-major.
  int x0 = 0, y0 = 0, width = 0, height = 0;
  std::vector<float> coverage;
  float At(int x, int y) const {  // image coordinates; 0 outside the box
    if (x < x0 || y < y0 || x >= x0 + width || y >= y0 + height) return 0.0f;
    return coverage[static_cast<size_t>(y - y0) * width + (x - x0)];
  }
};

std::optional<CoverageResult> CoverageCentroid(const ImageRgb8& image, const std::vector<Span>& spans,
                                               uint8_t label, const std::vector<uint8_t>& lut) {
  constexpr int kPad = 4;
  int xmin = INT32_MAX, xmax = INT32_MIN;
  for (const Span& s : spans) {
    xmin = std::min(xmin, s.x0);
    xmax = std::max(xmax, s.x1);
  }
  const int ymin = spans.front().y, ymax = spans.back().y;
  if (xmin - kPad < 0 || ymin - kPad < 0 || xmax + kPad >= image.width || ymax + kPad >= image.height) {
    return std::nullopt;
  }
  const int bx = xmin - kPad, by = ymin - kPad;
  const int bw = xmax - xmin + 1 + 2 * kPad, bh = ymax - ymin + 1 + 2 * kPad;
  // inside: 1 for blob pixels (after clean-up).
  std::vector<uint8_t> inside(static_cast<size_t>(bw) * bh, 0);
  for (const Span& s : spans) {
    for (int x = s.x0; x <= s.x1; ++x) inside[(s.y - by) * bw + (x - bx)] = 1;
  }
  auto at = [&](int x, int y) { return inside[y * bw + x]; };
  // Chebyshev distance class: 0 core (inside, all 8 neighbours inside), 1 edge band (inside
  // touching outside, or outside touching inside), 2 near outside, 3 far outside (>= 3 px).
  std::vector<uint8_t> cls(inside.size(), 3);
  for (int y = 0; y < bh; ++y) {
    for (int x = 0; x < bw; ++x) {
      const bool in = at(x, y);
      int nearest = 99;  // Chebyshev distance to a pixel of the other kind, capped at 3
      for (int r = 1; r <= 3 && nearest == 99; ++r) {
        for (int dy = -r; dy <= r && nearest == 99; ++dy) {
          for (int dx = -r; dx <= r; ++dx) {
            if (std::max(std::abs(dx), std::abs(dy)) != r) continue;
            const int xx = x + dx, yy = y + dy;
            const bool other_in = (xx >= 0 && yy >= 0 && xx < bw && yy < bh) ? at(xx, yy) : false;
            if (other_in != in) {
              nearest = r;
              break;
            }
          }
        }
      }
      if (in) {
        cls[y * bw + x] = nearest == 1 ? 1 : 0;
      } else {
        cls[y * bw + x] = nearest == 1 ? 1 : nearest == 2 ? 2 : 3;
      }
    }
  }
  Moments m;
  for (const Span& s : spans) m.AddSpan(s);
  const Eigen::Vector2d centre_local(m.sx / m.n - bx, m.sy / m.n - by);
  double sum_a = 0, sum_ax = 0, sum_ay = 0;
  std::vector<float> coverage(inside.size(), 0.0f);
  for (int y = 0; y < bh; ++y) {
    for (int x = 0; x < bw; ++x) {
      const uint8_t c = cls[y * bw + x];
      double a = 0;
      if (c == 0) {
        a = 1;
      } else if (c == 1) {
        // Local marker colour M from interior marker pixels 2-3 px inwards, and the local
        // surround B from pixels 3-4 px outwards, along the ray from the blob centre: the
        // surround differs around the blob (skin on one side, background on the other).
        const Eigen::Vector2d offset = Eigen::Vector2d(x, y) - centre_local;
        const double len = offset.norm();
        const Eigen::Vector2d dir = len > 1e-6 ? Eigen::Vector2d(offset / len) : Eigen::Vector2d(1, 0);
        Eigen::Vector3d m_sum = Eigen::Vector3d::Zero();
        int m_n = 0;
        for (double step : {2.0, 3.0}) {
          const int xx = static_cast<int>(std::lround(x - step * dir.x()));
          const int yy = static_cast<int>(std::lround(y - step * dir.y()));
          if (xx < 0 || yy < 0 || xx >= bw || yy >= bh || cls[yy * bw + xx] != 0) continue;
          const uint8_t* p = image.Pixel(bx + xx, by + yy);
          if (lut[LutIndex(p[0], p[1], p[2])] != label) continue;
          m_sum += Eigen::Vector3d(p[0], p[1], p[2]);
          ++m_n;
        }
        // Surround B: candidates are the nearest pure-outside pixel (class >= 2) along the ray
        // and along each of the 8 pixel directions; the one whose mixture with M explains the
        // pixel best is taken. Near a change of surround (the skin/background edge, an
        // occluder beside the marker) a single sample direction picks the wrong one.
        const bool in = at(x, y);
        const uint8_t* pc = image.Pixel(bx + x, by + y);
        const Eigen::Vector3d col(pc[0], pc[1], pc[2]);
        a = in ? 1 : 0;
        if (m_n > 0) {
          const Eigen::Vector3d m_col = m_sum / m_n;
          const double mm = m_col.squaredNorm();
          double best_residual = 1e300;
          auto try_surround = [&](int xx, int yy) {
            const uint8_t* p = image.Pixel(bx + xx, by + yy);
            const Eigen::Vector3d b_col(p[0], p[1], p[2]);
            if ((m_col - b_col).squaredNorm() < 30.0 * 30.0) return;
            // c = u M + (1 - a) B with the marker's shading u / a free: the limb of a lit
            // sphere is darker than the interior sample M, which a fixed M would read as
            // partial coverage. Least squares on the three channels (2x2 normal equations).
            const double bb = b_col.squaredNorm(), mb = m_col.dot(b_col);
            const double det = mm * bb - mb * mb;
            if (!(det > 0.05 * mm * bb)) return;
            const double u = (bb * col.dot(m_col) - mb * col.dot(b_col)) / det;
            const double v = (mm * col.dot(b_col) - mb * col.dot(m_col)) / det;
            const double residual = (col - u * m_col - v * b_col).norm();
            // A colour the mixture does not explain (another surface right at the edge) keeps
            // its binary label.
            if (u < -0.05 || residual > std::max(10.0, 0.08 * (m_col - b_col).norm())) return;
            if (residual < best_residual) {
              best_residual = residual;
              a = std::clamp(1.0 - v, 0.0, 1.0);
            }
          };
          auto first_pure = [&](double dx, double dy) {
            for (double step : {1.0, 2.0, 3.0}) {
              const int xx = static_cast<int>(std::lround(x + step * dx));
              const int yy = static_cast<int>(std::lround(y + step * dy));
              if (xx < 0 || yy < 0 || xx >= bw || yy >= bh) return;
              if (cls[yy * bw + xx] >= 2) {
                try_surround(xx, yy);
                return;
              }
            }
          };
          first_pure(dir.x(), dir.y());
          if (!(best_residual < 4.0)) {  // the ray's surround does not explain the pixel
            for (int dy = -1; dy <= 1; ++dy) {
              for (int dx = -1; dx <= 1; ++dx) {
                if (dx != 0 || dy != 0) first_pure(dx, dy);
              }
            }
          }
        }
      }
      coverage[y * bw + x] = static_cast<float>(a);
      if (a <= 0) continue;
      sum_a += a;
      sum_ax += a * (bx + x);
      sum_ay += a * (by + y);
    }
  }
  if (!(sum_a > 0)) return std::nullopt;
  return CoverageResult{Eigen::Vector2d(sum_ax / sum_a, sum_ay / sum_a), sum_a, bx, by, bw, bh, std::move(coverage)};
}

// Sub-pixel outline from the coverage: for a straight edge crossing a one-pixel row, the
// summed coverage of the row's pixels up to the span's middle equals the length of the row
// segment inside the marker, so the edge lies at (span middle + 1/2) - sum, exactly for a
// straight edge and to second order for a curved one. Used where the edge is steep for the row
// (the span ends of the neighbouring rows within one pixel), and the same on columns for the
// flat parts, so every part of the outline is measured across it. Image-border ends are left
// out (cut by the frame, not round).
std::vector<Eigen::Vector2d> SubPixelOutline(const CoverageResult& cov, const std::vector<Span>& spans, int width,
                                             int height) {
  std::vector<Eigen::Vector2d> points;
  const int n = static_cast<int>(spans.size());
  points.reserve(4 * n);
  auto steep = [&](int i, bool left) {
    if (i == 0 || i == n - 1) return false;
    if (spans[i - 1].y != spans[i].y - 1 || spans[i + 1].y != spans[i].y + 1) return false;
    const int a = left ? spans[i - 1].x0 : spans[i - 1].x1;
    const int b = left ? spans[i + 1].x0 : spans[i + 1].x1;
    return std::abs(a - b) <= 2;
  };
  for (int i = 0; i < n; ++i) {
    const Span& s = spans[i];
    const int mid = (s.x0 + s.x1) / 2;
    if (s.x0 > 0 && steep(i, true)) {
      double sum = 0;
      for (int x = cov.x0; x <= mid; ++x) sum += cov.At(x, s.y);
      points.emplace_back(mid + 0.5 - sum, s.y);
    }
    if (s.x1 < width - 1 && steep(i, false)) {
      double sum = 0;
      for (int x = mid + 1; x < cov.x0 + cov.width; ++x) sum += cov.At(x, s.y);
      points.emplace_back(mid + 0.5 + sum, s.y);
    }
  }
  // Columns: top and bottom of the blob in each column (the blob is filled per row, so a
  // column's pixels need not be contiguous; its extreme rows are used).
  const ColumnExtents cols = ColumnExtentsOf(spans);
  const int xmin = cols.xmin, ncols = cols.Count();
  const std::vector<int>& top = cols.top;
  const std::vector<int>& bottom = cols.bottom;
  for (int i = 1; i + 1 < ncols; ++i) {
    if (top[i] == INT32_MAX || top[i - 1] == INT32_MAX || top[i + 1] == INT32_MAX) continue;
    const int x = xmin + i;
    const int mid = (top[i] + bottom[i]) / 2;
    if (top[i] > 0 && std::abs(top[i - 1] - top[i + 1]) <= 2) {
      double sum = 0;
      for (int y = cov.y0; y <= mid; ++y) sum += cov.At(x, y);
      points.emplace_back(x, mid + 0.5 - sum);
    }
    if (bottom[i] < height - 1 && std::abs(bottom[i - 1] - bottom[i + 1]) <= 2) {
      double sum = 0;
      for (int y = mid + 1; y < cov.y0 + cov.height; ++y) sum += cov.At(x, y);
      points.emplace_back(x, mid + 0.5 + sum);
    }
  }
  return points;
}

// RMS radial distance (px) of outline points from the ellipse with the blob's second moments:
// a filled ellipse with covariance C has its boundary at p' C^-1 p = 4 (p from the centroid).
double EllipseResidualPx(const std::vector<Eigen::Vector2d>& outline, const Eigen::Vector2d& centroid,
                         const Eigen::Matrix2d& cov) {
  if (outline.empty()) return 0.0;
  const Eigen::Matrix2d inv = cov.inverse();
  double sum_sq = 0;
  for (const Eigen::Vector2d& q : outline) {
    const Eigen::Vector2d p = q - centroid;
    const double m = std::sqrt(std::max(p.dot(inv * p), 1e-12));
    const double dev = p.norm() * (1.0 - 2.0 / m);
    sum_sq += dev * dev;
  }
  return std::sqrt(sum_sq / outline.size());
}

struct BlobBuilder {
  uint8_t label = 0;
  std::vector<int> run_indices;
};

// Shape statistics and candidate from cleaned spans (sorted by row).
BlobCandidate MakeCandidate(const ImageRgb8& image, const std::vector<Span>& spans, uint8_t label,
                            const std::vector<uint8_t>& lut, const DetectionOptions& options) {
  const int width = image.width, height = image.height;
  Moments m;
  int xmin = INT32_MAX, xmax = INT32_MIN;
  for (const Span& s : spans) {
    m.AddSpan(s);
    xmin = std::min(xmin, s.x0);
    xmax = std::max(xmax, s.x1);
  }
  BlobCandidate blob;
  blob.area_px = static_cast<int>(m.n);
  const Eigen::Vector2d centroid(m.sx / m.n, m.sy / m.n);
  blob.centroid_px = centroid;
  blob.bbox_px = Eigen::Vector4i(xmin, spans.front().y, xmax - xmin + 1, spans.back().y - spans.front().y + 1);
  // Covariance of pixel centres plus the 1/12 of each pixel's own extent.
  Eigen::Matrix2d cov;
  cov(0, 0) = m.sxx / m.n - centroid.x() * centroid.x() + 1.0 / 12.0;
  cov(1, 1) = m.syy / m.n - centroid.y() * centroid.y() + 1.0 / 12.0;
  cov(0, 1) = cov(1, 0) = m.sxy / m.n - centroid.x() * centroid.y();
  const Eigen::SelfAdjointEigenSolver<Eigen::Matrix2d> eig(cov);
  const double l_min = std::max(eig.eigenvalues()(0), 1e-12), l_max = std::max(eig.eigenvalues()(1), 1e-12);
  blob.axis_ratio = std::sqrt(l_min / l_max);
  blob.ellipse_fill = m.n / (4.0 * kPi * std::sqrt(l_min * l_max));
  blob.radius_px = std::sqrt(m.n / kPi);
  std::optional<CoverageResult> coverage;
  if (options.coverage_centroid) {
    coverage = CoverageCentroid(image, spans, label, lut);
    if (coverage) {
      blob.centroid_px = coverage->centroid_px;
      blob.radius_px = std::sqrt(coverage->coverage_area_px / kPi);
    }
  }
  const bool touches_border =
      xmin == 0 || spans.front().y == 0 || xmax == width - 1 || spans.back().y == height - 1;
  std::vector<Eigen::Vector2d> outline = OutlinePoints(spans, width, height);
  blob.ellipse_residual_px = EllipseResidualPx(outline, centroid, cov);
  // Outline circle fit for every blob: its inlier points (the visible silhouette) go to the
  // stereo step, which refits the sphere centre on the rays. The circle replaces the area
  // centroid only when a part of the disc is cut off.
  const bool cut = blob.ellipse_residual_px > options.circle_fit_above_ellipse_residual_px || touches_border;
  if (blob.area_px >= options.min_area_px) {
    if (coverage) {
      std::vector<Eigen::Vector2d> fine = SubPixelOutline(*coverage, spans, width, height);
      if (fine.size() >= 12) outline = std::move(fine);
    }
    const auto circle = FitOutlineCircle(std::move(outline), centroid, blob.radius_px, spans);
    if (circle) {
      blob.outline_px = circle->inliers;
      if (cut) {
        blob.centroid_px = circle->centre;
        blob.radius_px = circle->radius;
        blob.circle_fit = true;
      }
    }
  }
  const double size_term = 1.0 - std::exp(-blob.area_px / 40.0);
  const double visible_fraction =
      std::min(1.0, blob.area_px / (kPi * blob.radius_px * blob.radius_px));  // < 1 when partly hidden
  blob.confidence = std::clamp(blob.axis_ratio, 0.0, 1.0) * std::clamp(blob.ellipse_fill, 0.0, 1.0) * size_term *
                    std::sqrt(visible_fraction);
  return blob;
}

// Applies the filters; returns the rejection reason or "" when accepted.
std::string RejectReason(const BlobCandidate& blob, const DetectionOptions& options, int max_area_px) {
  if (blob.area_px < options.min_area_px) {
    return StrCat("too small: ", blob.area_px, " px < ", options.min_area_px, " px");
  }
  if (blob.area_px > max_area_px) return StrCat("too large: ", blob.area_px, " px > ", max_area_px, " px");
  if (blob.axis_ratio < options.min_axis_ratio && !blob.circle_fit) {
    return StrCat("not round: axis ratio ", blob.axis_ratio, " < ", options.min_axis_ratio);
  }
  if (blob.ellipse_fill < options.min_ellipse_fill) {
    return StrCat("not a filled blob: ellipse fill ", blob.ellipse_fill, " < ", options.min_ellipse_fill);
  }
  return "";
}

constexpr int kMaxRejectedKept = 12;

void FinishDetections(std::array<std::vector<BlobCandidate>, kNumMarkers>& accepted, ViewDetections& out,
                      const DetectionOptions& options) {
  for (int m = 0; m < kNumMarkers; ++m) {
    auto& list = accepted[m];
    std::stable_sort(list.begin(), list.end(),
                     [](const BlobCandidate& a, const BlobCandidate& b) { return a.confidence > b.confidence; });
    auto& det = out.markers[m];
    for (size_t i = 0; i < list.size(); ++i) {
      if (static_cast<int>(i) < options.max_candidates) {
        det.candidates.push_back(list[i]);
      } else if (det.rejected.size() < kMaxRejectedKept) {
        det.rejected.push_back({list[i], StrCat("beyond the ", options.max_candidates, " best candidates")});
      }
    }
  }
}

}  // namespace

Eigen::Vector2d FitCircleCentreWithRadius(const std::vector<Eigen::Vector2d>& outline_px,
                                          const Eigen::Vector2d& centre_px, double radius_px) {
  Eigen::Vector2d c = centre_px;
  for (int iter = 0; iter < 15; ++iter) {
    Eigen::Matrix2d jtj = Eigen::Matrix2d::Zero();
    Eigen::Vector2d jtr = Eigen::Vector2d::Zero();
    int used = 0;
    for (const Eigen::Vector2d& p : outline_px) {
      const Eigen::Vector2d d = p - c;
      const double dist = d.norm();
      if (dist < 1e-9) continue;
      const double r = dist - radius_px;
      if (iter >= 3 && std::fabs(r) > 1.0) continue;
      const Eigen::Vector2d j = -d / dist;
      jtj += j * j.transpose();
      jtr += j * r;
      ++used;
    }
    if (used < 3) break;
    const Eigen::Vector2d step = jtj.ldlt().solve(-jtr);
    if (!step.allFinite()) break;
    c += step;
    if (step.norm() < 1e-6) break;
  }
  return c.allFinite() ? c : centre_px;
}

void DetectionOptions::Check() const {
  HANDFIT_CHECK(hue_tolerance_deg > 0 && hue_tolerance_deg <= 60,
                "detection: hue_tolerance_deg must be in (0, 60], got " << hue_tolerance_deg);
  HANDFIT_CHECK(min_saturation >= 0 && min_saturation < 1,
                "detection: min_saturation must be in [0, 1), got " << min_saturation);
  HANDFIT_CHECK(min_chroma >= 0 && min_chroma < 1, "detection: min_chroma must be in [0, 1), got " << min_chroma);
  HANDFIT_CHECK(min_value >= 0 && min_value < 1, "detection: min_value must be in [0, 1), got " << min_value);
  HANDFIT_CHECK(min_area_px >= 1, "detection: min_area_px must be >= 1, got " << min_area_px);
  HANDFIT_CHECK(max_area_fraction > 0 && max_area_fraction <= 1,
                "detection: max_area_fraction must be in (0, 1], got " << max_area_fraction);
  HANDFIT_CHECK(min_axis_ratio >= 0 && min_axis_ratio <= 1,
                "detection: min_axis_ratio must be in [0, 1], got " << min_axis_ratio);
  HANDFIT_CHECK(min_ellipse_fill >= 0 && min_ellipse_fill <= 1.5,
                "detection: min_ellipse_fill must be in [0, 1.5], got " << min_ellipse_fill);
  HANDFIT_CHECK(max_candidates >= 1, "detection: max_candidates must be >= 1, got " << max_candidates);
  HANDFIT_CHECK(circle_fit_above_ellipse_residual_px >= 0,
                "detection: circle_fit_above_ellipse_residual_px must be >= 0, got "
                    << circle_fit_above_ellipse_residual_px);
}

MarkerDetector::MarkerDetector(const Palette& palette, const DetectionOptions& options)
    : palette_(palette), options_(options), lut_(64 * 64 * 64, 0) {
  options_.Check();
  std::array<double, kNumMarkers> hues{};
  for (int m = 0; m < kNumMarkers; ++m) {
    const auto& c = palette_[m].srgb;
    const Hsv hsv = ToHsv(c[0], c[1], c[2]);
    HANDFIT_CHECK(hsv.saturation >= options_.min_saturation && hsv.chroma >= options_.min_chroma &&
                      hsv.value >= options_.min_value,
                  "detection: palette colour of marker '" << palette_[m].name << "' (" << int(c[0]) << ", "
                                                          << int(c[1]) << ", " << int(c[2])
                                                          << ") is not saturated enough to be segmented");
    hues[m] = hsv.hue_deg;
  }
  for (int m = 0; m < kNumMarkers; ++m) {
    for (int k = m + 1; k < kNumMarkers; ++k) {
      HANDFIT_CHECK(HueDistanceDeg(hues[m], hues[k]) > 2 * options_.hue_tolerance_deg,
                    "detection: palette hues of '" << palette_[m].name << "' (" << hues[m] << " deg) and '"
                                                   << palette_[k].name << "' (" << hues[k]
                                                   << " deg) are closer than twice the hue tolerance "
                                                   << options_.hue_tolerance_deg << " deg");
    }
  }
  for (int r = 0; r < 64; ++r) {
    for (int g = 0; g < 64; ++g) {
      for (int b = 0; b < 64; ++b) {
        const Hsv hsv = ToHsv(r * 4 + 1.5, g * 4 + 1.5, b * 4 + 1.5);  // bin centre
        if (hsv.saturation < options_.min_saturation || hsv.chroma < options_.min_chroma ||
            hsv.value < options_.min_value) {
          continue;
        }
        for (int m = 0; m < kNumMarkers; ++m) {
          if (HueDistanceDeg(hsv.hue_deg, hues[m]) <= options_.hue_tolerance_deg) {
            lut_[r << 12 | g << 6 | b] = static_cast<uint8_t>(m + 1);
            break;
          }
        }
      }
    }
  }
}

uint8_t MarkerDetector::ClassifyPixel(uint8_t r, uint8_t g, uint8_t b) const { return lut_[LutIndex(r, g, b)]; }

ImageGray8 MarkerDetector::Classify(const ImageRgb8& image) const {
  CheckImage(image);
  ImageGray8 labels(image.width, image.height);
  const uint8_t* src = image.data.data();
  for (size_t i = 0; i < labels.data.size(); ++i, src += 3) labels.data[i] = lut_[LutIndex(src[0], src[1], src[2])];
  return labels;
}

ViewDetections MarkerDetector::Detect(const ImageRgb8& image) const {
  CheckImage(image);
  const int width = image.width, height = image.height;
  // Pass 1 (the only full-image pass): classify and collect runs, joining each run to the
  // overlapping runs of the same label in the previous row (8-connectivity).
  std::vector<Run> runs;
  runs.reserve(1024);
  int prev_begin = 0, prev_end = 0;
  const uint8_t* lut = lut_.data();
  for (int y = 0; y < height; ++y) {
    const uint8_t* row = image.data.data() + static_cast<size_t>(y) * width * 3;
    const int row_begin = static_cast<int>(runs.size());
    int x = 0;
    while (x < width) {
      const uint8_t label = lut[LutIndex(row[3 * x], row[3 * x + 1], row[3 * x + 2])];
      if (label == 0) {
        ++x;
        continue;
      }
      const int x0 = x;
      while (x + 1 < width && lut[LutIndex(row[3 * (x + 1)], row[3 * (x + 1) + 1], row[3 * (x + 1) + 2])] == label) {
        ++x;
      }
      const int idx = static_cast<int>(runs.size());
      runs.push_back({y, x0, x, label, idx});
      ++x;
    }
    const int row_end = static_cast<int>(runs.size());
    // Two-pointer merge with the previous row.
    int p = prev_begin;
    for (int c = row_begin; c < row_end; ++c) {
      while (p < prev_end && runs[p].x1 + 1 < runs[c].x0) ++p;
      for (int q = p; q < prev_end && runs[q].x0 <= runs[c].x1 + 1; ++q) {
        if (runs[q].label == runs[c].label) Unite(runs, q, c);
      }
    }
    prev_begin = row_begin;
    prev_end = row_end;
  }
  // Group runs by blob (runs are already in row order).
  std::vector<int> blob_of_root(runs.size(), -1);
  std::vector<BlobBuilder> blobs;
  for (int i = 0; i < static_cast<int>(runs.size()); ++i) {
    const int root = FindRoot(runs, i);
    if (blob_of_root[root] < 0) {
      blob_of_root[root] = static_cast<int>(blobs.size());
      blobs.push_back({runs[i].label, {}});
    }
    blobs[blob_of_root[root]].run_indices.push_back(i);
  }
  ViewDetections out;
  out.width_px = width;
  out.height_px = height;
  const int max_area_px = static_cast<int>(options_.max_area_fraction * width * height);
  std::array<std::vector<BlobCandidate>, kNumMarkers> accepted;
  std::vector<Span> spans;
  for (const BlobBuilder& b : blobs) {
    const int m = b.label - 1;
    int raw_area = 0;
    for (int i : b.run_indices) raw_area += runs[i].x1 - runs[i].x0 + 1;
    if (raw_area < options_.min_area_px) {
      // Noise speckle: counted, a few kept for the diagnostics, no shape analysis.
      auto& rejected = out.markers[m].rejected;
      if (rejected.size() < kMaxRejectedKept && raw_area >= 3) {
        BlobCandidate blob;
        blob.area_px = raw_area;
        const Run& r0 = runs[b.run_indices.front()];
        blob.centroid_px = Eigen::Vector2d((r0.x0 + r0.x1) / 2.0, r0.y);
        rejected.push_back({blob, StrCat("too small: ", raw_area, " px < ", options_.min_area_px, " px")});
      }
      continue;
    }
    // Clean-up: one span per row from the leftmost to the rightmost run (fills specular holes
    // and one-pixel gaps inside the blob).
    spans.clear();
    for (int i : b.run_indices) {
      const Run& r = runs[i];
      if (!spans.empty() && spans.back().y == r.y) {
        spans.back().x0 = std::min(spans.back().x0, r.x0);
        spans.back().x1 = std::max(spans.back().x1, r.x1);
      } else {
        spans.push_back({r.y, r.x0, r.x1});
      }
    }
    BlobCandidate blob = MakeCandidate(image, spans, b.label, lut_, options_);
    std::string reason = RejectReason(blob, options_, max_area_px);
    if (reason.empty()) {
      accepted[m].push_back(blob);
    } else if (out.markers[m].rejected.size() < kMaxRejectedKept) {
      out.markers[m].rejected.push_back({blob, reason});
    }
  }
  FinishDetections(accepted, out, options_);
  return out;
}

ViewDetections DetectMarkersSevenPass(const ImageRgb8& image, const Palette& palette, const DetectionOptions& options) {
  CheckImage(image);
  options.Check();
  const cv::Mat rgb(image.height, image.width, CV_8UC3, const_cast<uint8_t*>(image.data.data()));
  cv::Mat hsv;
  cv::cvtColor(rgb, hsv, cv::COLOR_RGB2HSV_FULL);  // H in 0..255 for 0..360 deg
  ViewDetections out;
  out.width_px = image.width;
  out.height_px = image.height;
  const int max_area_px = static_cast<int>(options.max_area_fraction * image.width * image.height);
  std::array<std::vector<BlobCandidate>, kNumMarkers> accepted;
  const double s_min = options.min_saturation * 255.0;
  const double v_min = std::max(options.min_value, options.min_chroma) * 255.0;
  cv::Mat mask, mask2, labels, stats, centroids;
  for (int m = 0; m < kNumMarkers; ++m) {
    const auto& c = palette[m].srgb;
    const double hue = ToHsv(c[0], c[1], c[2]).hue_deg * 255.0 / 360.0;
    const double tol = options.hue_tolerance_deg * 255.0 / 360.0;
    const double lo = hue - tol, hi = hue + tol;
    cv::inRange(hsv, cv::Scalar(std::max(lo, 0.0), s_min, v_min), cv::Scalar(std::min(hi, 255.0), 255, 255), mask);
    if (lo < 0) {
      cv::inRange(hsv, cv::Scalar(lo + 256, s_min, v_min), cv::Scalar(255, 255, 255), mask2);
      mask |= mask2;
    } else if (hi > 255) {
      cv::inRange(hsv, cv::Scalar(0, s_min, v_min), cv::Scalar(hi - 256, 255, 255), mask2);
      mask |= mask2;
    }
    const int n = cv::connectedComponentsWithStats(mask, labels, stats, centroids, 8, CV_32S);
    for (int i = 1; i < n; ++i) {
      BlobCandidate blob;
      blob.area_px = stats.at<int>(i, cv::CC_STAT_AREA);
      blob.centroid_px = Eigen::Vector2d(centroids.at<double>(i, 0), centroids.at<double>(i, 1));
      blob.bbox_px = Eigen::Vector4i(stats.at<int>(i, cv::CC_STAT_LEFT), stats.at<int>(i, cv::CC_STAT_TOP),
                                     stats.at<int>(i, cv::CC_STAT_WIDTH), stats.at<int>(i, cv::CC_STAT_HEIGHT));
      blob.radius_px = std::sqrt(blob.area_px / kPi);
      const double bbox_ratio = static_cast<double>(std::min(blob.bbox_px[2], blob.bbox_px[3])) /
                                std::max(blob.bbox_px[2], blob.bbox_px[3]);
      blob.axis_ratio = bbox_ratio;
      blob.ellipse_fill = blob.area_px / (kPi / 4.0 * blob.bbox_px[2] * blob.bbox_px[3]);
      blob.confidence = bbox_ratio * std::min(1.0, blob.ellipse_fill) * (1.0 - std::exp(-blob.area_px / 40.0));
      const std::string reason = RejectReason(blob, options, max_area_px);
      if (reason.empty()) {
        accepted[m].push_back(blob);
      } else if (out.markers[m].rejected.size() < kMaxRejectedKept && blob.area_px >= 3) {
        out.markers[m].rejected.push_back({blob, reason});
      }
    }
  }
  FinishDetections(accepted, out, options);
  return out;
}

}  // namespace handfit
