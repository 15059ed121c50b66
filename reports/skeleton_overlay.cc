#include "reports/skeleton_overlay.h"

#include <stdexcept>
#include <vector>

#include <opencv2/imgcodecs.hpp>
#include <opencv2/imgproc.hpp>

#include "core/check.h"

namespace handfit {
namespace {

// BGR colours per finger: thumb, index, middle, ring, little.
const std::array<cv::Scalar, kNumFingers> kFingerBgr = {cv::Scalar(60, 60, 255), cv::Scalar(60, 220, 60),
                                                        cv::Scalar(255, 160, 40), cv::Scalar(40, 220, 255),
                                                        cv::Scalar(230, 80, 230)};

cv::Point2f ToCv(const Eigen::Vector2d& p) { return {static_cast<float>(p.x()), static_cast<float>(p.y())}; }

}  // namespace

void WriteSkeletonOverlayPng(const std::string& path, const OverlayInputs& in) {
  HANDFIT_CHECK(in.image != nullptr && !in.image->Empty(), "skeleton overlay " << path << ": no image");
  const ImageRgb8& img = *in.image;
  HANDFIT_CHECK(img.data.size() == static_cast<size_t>(img.width) * img.height * 3,
                "skeleton overlay " << path << ": image data size does not match " << img.width << "x" << img.height);
  cv::Mat rgb(img.height, img.width, CV_8UC3, const_cast<uint8_t*>(img.data.data()));
  cv::Mat bgr;
  cv::cvtColor(rgb, bgr, cv::COLOR_RGB2BGR);
  const auto& kp = in.fitted_keypoints_px;
  // Sub-pixel anti-aliased drawing: coordinates in 1/16 px (shift 4). Pixel centres are at
  // integers (core/camera.h), which is OpenCV's drawing convention too.
  constexpr int kShift = 4;
  const auto fixed = [](const Eigen::Vector2d& p) {
    return cv::Point(static_cast<int>(std::lround(p.x() * 16)), static_cast<int>(std::lround(p.y() * 16)));
  };
  const auto bone = [&](int a, int b, const cv::Scalar& color) {
    if (kp[a] && kp[b]) cv::line(bgr, fixed(*kp[a]), fixed(*kp[b]), color, 2, cv::LINE_AA, kShift);
  };
  for (int f = 0; f < kNumFingers; ++f) {
    const int first = 1 + 4 * f;
    bone(0, first, kFingerBgr[f]);
    for (int k = first; k < first + 3; ++k) bone(k, k + 1, kFingerBgr[f]);
  }
  for (int f = 1; f + 1 < kNumFingers; ++f) bone(1 + 4 * f, 1 + 4 * (f + 1), cv::Scalar(220, 220, 220));
  for (int k = 0; k < kNumKeypoints; ++k) {
    if (kp[k]) cv::circle(bgr, fixed(*kp[k]), 3 * 16, cv::Scalar(255, 255, 255), -1, cv::LINE_AA, kShift);
  }
  for (const auto& m : in.detected_markers_px) {
    if (!m) continue;
    const cv::Point2f c = ToCv(*m);
    cv::drawMarker(bgr, cv::Point(static_cast<int>(std::lround(c.x)), static_cast<int>(std::lround(c.y))),
                   cv::Scalar(0, 0, 0), cv::MARKER_TILTED_CROSS, 9, 1, cv::LINE_AA);
  }
  if (!in.label.empty()) {
    cv::putText(bgr, in.label, cv::Point(8, 22), cv::FONT_HERSHEY_SIMPLEX, 0.6, cv::Scalar(0, 0, 0), 3, cv::LINE_AA);
    cv::putText(bgr, in.label, cv::Point(8, 22), cv::FONT_HERSHEY_SIMPLEX, 0.6, cv::Scalar(255, 255, 255), 1,
                cv::LINE_AA);
  }
  if (!cv::imwrite(path, bgr)) throw std::runtime_error("skeleton overlay: cannot write " + path);
}

void WriteOverlayFigure(const std::filesystem::path& dir, const OverlayFigure& figure) {
  const std::filesystem::path path = dir / figure.png;
  std::filesystem::create_directories(path.parent_path());
  OverlayInputs inputs = figure.overlay;
  inputs.image = &figure.image;
  WriteSkeletonOverlayPng(path.string(), inputs);
}

}  // namespace handfit
