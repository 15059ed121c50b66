#include "silhouette/hand_segmentation.h"

#include <array>
#include <cmath>
#include <stdexcept>
#include <string>
#include <vector>

#include <Eigen/Dense>
#include <opencv2/imgproc.hpp>

#include "core/check.h"

namespace handfit {

void SegmentationOptions::Check() const {
  HANDFIT_CHECK(border_columns >= 1 && border_columns <= 64,
                "segmentation: border_columns " << border_columns << " outside [1, 64]");
  HANDFIT_CHECK(std::isfinite(threshold) && threshold > 0 && threshold < 442,
                "segmentation: threshold " << threshold << " outside (0, 442)");
  HANDFIT_CHECK(std::isfinite(outlier_distance) && outlier_distance > 0,
                "segmentation: outlier_distance " << outlier_distance << " must be > 0");
  HANDFIT_CHECK(min_component_px >= 0, "segmentation: min_component_px " << min_component_px << " must be >= 0");
  HANDFIT_CHECK(max_hole_px >= 0, "segmentation: max_hole_px " << max_hole_px << " must be >= 0");
}

namespace {

// Per channel c(v) = a + b v, least squares over the samples with keep[i].
struct RowModel {
  std::array<double, 3> a{}, b{};
  double Distance(const uint8_t* px, int v) const {
    double d2 = 0;
    for (int c = 0; c < 3; ++c) {
      const double d = px[c] - (a[c] + b[c] * v);
      d2 += d * d;
    }
    return std::sqrt(d2);
  }
};

struct Sample {
  int v;
  const uint8_t* px;
};

RowModel FitRowModel(const std::vector<Sample>& samples, const std::vector<bool>& keep) {
  Eigen::Matrix2d ata = Eigen::Matrix2d::Zero();
  Eigen::Matrix<double, 2, 3> atb = Eigen::Matrix<double, 2, 3>::Zero();
  for (size_t i = 0; i < samples.size(); ++i) {
    if (!keep[i]) continue;
    const Eigen::Vector2d row(1.0, samples[i].v);
    ata += row * row.transpose();
    for (int c = 0; c < 3; ++c) atb.col(c) += row * samples[i].px[c];
  }
  RowModel m;
  if (ata(0, 0) < 2) throw std::invalid_argument("segmentation: no background pixels on the image borders");
  // Singular only when every kept sample sits on one row; then a solid colour.
  const Eigen::Matrix<double, 2, 3> x = ata.ldlt().solve(atb);
  for (int c = 0; c < 3; ++c) {
    m.a[c] = x(0, c);
    m.b[c] = x(1, c);
  }
  return m;
}

}  // namespace

ImageGray8 SegmentHand(const ImageRgb8& rgb, const SegmentationOptions& options) {
  options.Check();
  HANDFIT_CHECK(!rgb.Empty() && rgb.width > 2 * options.border_columns && rgb.height >= 2,
                "segmentation: image " << rgb.width << "x" << rgb.height << " too small for " << options.border_columns
                                       << " border columns per side");
  const int w = rgb.width, h = rgb.height, bc = options.border_columns;
  std::vector<Sample> samples;
  samples.reserve(static_cast<size_t>(2 * bc * h));
  for (int v = 0; v < h; ++v) {
    for (int u = 0; u < bc; ++u) {
      samples.push_back({v, rgb.Pixel(u, v)});
      samples.push_back({v, rgb.Pixel(w - 1 - u, v)});
    }
  }
  std::vector<bool> keep(samples.size(), true);
  RowModel model = FitRowModel(samples, keep);
  for (int round = 0; round < 2; ++round) {
    for (size_t i = 0; i < samples.size(); ++i) keep[i] = model.Distance(samples[i].px, samples[i].v) <= options.outlier_distance;
    model = FitRowModel(samples, keep);
  }
  cv::Mat fg(h, w, CV_8UC1, cv::Scalar(0));
  for (int v = 0; v < h; ++v) {
    uint8_t* out = fg.ptr<uint8_t>(v);
    for (int u = 0; u < w; ++u) out[u] = model.Distance(rgb.Pixel(u, v), v) > options.threshold ? 255 : 0;
  }
  cv::morphologyEx(fg, fg, cv::MORPH_OPEN, cv::getStructuringElement(cv::MORPH_RECT, cv::Size(3, 3)));
  // Drop small hand components; fill holes (background components off the border).
  cv::Mat labels, stats, centroids;
  const int n = cv::connectedComponentsWithStats(fg, labels, stats, centroids, 8, CV_32S);
  std::vector<uint8_t> keep_label(static_cast<size_t>(n), 0);
  for (int i = 1; i < n; ++i) keep_label[i] = stats.at<int>(i, cv::CC_STAT_AREA) >= options.min_component_px;
  for (int v = 0; v < h; ++v) {
    uint8_t* out = fg.ptr<uint8_t>(v);
    const int* lab = labels.ptr<int>(v);
    for (int u = 0; u < w; ++u) out[u] = keep_label[lab[u]] ? 255 : 0;
  }
  cv::Mat bg = 255 - fg;
  const int nb = cv::connectedComponentsWithStats(bg, labels, stats, centroids, 4, CV_32S);
  std::vector<uint8_t> hole(static_cast<size_t>(nb), 0);
  for (int i = 1; i < nb; ++i) {
    const int x = stats.at<int>(i, cv::CC_STAT_LEFT), y = stats.at<int>(i, cv::CC_STAT_TOP);
    const int bw = stats.at<int>(i, cv::CC_STAT_WIDTH), bh = stats.at<int>(i, cv::CC_STAT_HEIGHT);
    hole[i] = x > 0 && y > 0 && x + bw < w && y + bh < h && stats.at<int>(i, cv::CC_STAT_AREA) <= options.max_hole_px;
  }
  ImageGray8 out(w, h, 0);
  for (int v = 0; v < h; ++v) {
    const uint8_t* f = fg.ptr<uint8_t>(v);
    const int* lab = labels.ptr<int>(v);
    for (int u = 0; u < w; ++u) out.Pixel(u, v)[0] = (f[u] || hole[lab[u]]) ? 255 : 0;
  }
  return out;
}

}  // namespace handfit
