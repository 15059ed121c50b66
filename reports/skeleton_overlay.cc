#include "reports/skeleton_overlay.h"

#include <algorithm>
#include <cmath>
#include <stdexcept>
#include <vector>

#include <opencv2/imgcodecs.hpp>
#include <opencv2/imgproc.hpp>

#include "core/check.h"
#include "vision/animation_io.h"
#include "vision/fit_overlay.h"

namespace handfit {
namespace {

// BGR colours per finger: thumb, index, middle, ring, little.
const std::array<cv::Scalar, kNumFingers> kFingerBgr = {cv::Scalar(60, 60, 255), cv::Scalar(60, 220, 60),
                                                        cv::Scalar(255, 160, 40), cv::Scalar(40, 220, 255),
                                                        cv::Scalar(230, 80, 230)};
const cv::Scalar kTruthBgr(255, 255, 255);

// Sub-pixel anti-aliased drawing: coordinates in 1/16 px (shift 4). Pixel centres are at
// integers (core/camera.h), which is OpenCV's drawing convention too.
constexpr int kShift = 4;
cv::Point Fixed(const Eigen::Vector2d& p) {
  return {static_cast<int>(std::lround(p.x() * 16)), static_cast<int>(std::lround(p.y() * 16))};
}

// The 21 keypoints' bones: wrist to each finger's first joint, along each finger, and across the
// knuckles of the four fingers (palm, drawn grey); the truth all white.
void DrawSkeleton(cv::Mat& bgr, const KeypointsPx& kp, int thickness, bool truth) {
  const auto bone = [&](int a, int b, const cv::Scalar& color) {
    if (kp[a] && kp[b]) cv::line(bgr, Fixed(*kp[a]), Fixed(*kp[b]), color, thickness, cv::LINE_AA, kShift);
  };
  for (int f = 0; f < kNumFingers; ++f) {
    const int first = 1 + 4 * f;
    bone(0, first, truth ? kTruthBgr : kFingerBgr[f]);
    for (int k = first; k < first + 3; ++k) bone(k, k + 1, truth ? kTruthBgr : kFingerBgr[f]);
  }
  for (int f = 1; f + 1 < kNumFingers; ++f) {
    bone(1 + 4 * f, 1 + 4 * (f + 1), truth ? kTruthBgr : cv::Scalar(220, 220, 220));
  }
  for (int k = 0; k < kNumKeypoints; ++k) {
    if (kp[k]) cv::circle(bgr, Fixed(*kp[k]), (truth ? 2 : 3) * 16, kTruthBgr, -1, cv::LINE_AA, kShift);
  }
}

cv::Mat ToBgrMat(const ImageRgb8& img, const std::string& what) {
  HANDFIT_CHECK(!img.Empty(), what << ": no image");
  HANDFIT_CHECK(img.data.size() == static_cast<size_t>(img.width) * img.height * 3,
                what << ": image data size does not match " << img.width << "x" << img.height);
  cv::Mat rgb(img.height, img.width, CV_8UC3, const_cast<uint8_t*>(img.data.data()));
  cv::Mat bgr;
  cv::cvtColor(rgb, bgr, cv::COLOR_RGB2BGR);
  return bgr;
}

ImageRgb8 FromBgrMat(const cv::Mat& bgr) {
  ImageRgb8 out(bgr.cols, bgr.rows);
  cv::Mat rgb(bgr.rows, bgr.cols, CV_8UC3, out.data.data());
  cv::cvtColor(bgr, rgb, cv::COLOR_BGR2RGB);
  return out;
}

void DrawOverlay(cv::Mat& bgr, const OverlayInputs& in) {
  DrawSkeleton(bgr, in.truth_keypoints_px, 1, true);
  DrawSkeleton(bgr, in.fitted_keypoints_px, 2, false);
  for (const auto& m : in.detected_markers_px) {
    if (!m) continue;
    cv::drawMarker(bgr, cv::Point(static_cast<int>(std::lround(m->x())), static_cast<int>(std::lround(m->y()))),
                   cv::Scalar(0, 0, 0), cv::MARKER_TILTED_CROSS, 9, 1, cv::LINE_AA);
  }
  if (!in.label.empty()) {
    cv::putText(bgr, in.label, cv::Point(8, 22), cv::FONT_HERSHEY_SIMPLEX, 0.6, cv::Scalar(0, 0, 0), 3, cv::LINE_AA);
    cv::putText(bgr, in.label, cv::Point(8, 22), cv::FONT_HERSHEY_SIMPLEX, 0.6, cv::Scalar(255, 255, 255), 1,
                cv::LINE_AA);
  }
}

// The rectangle holding every keypoint of every panel of every frame, `margin_px` around it,
// within a width x height image.
cv::Rect KeypointBounds(const AnimationFigure& figure, int width, int height, int margin_px) {
  double x0 = width, y0 = height, x1 = 0, y1 = 0;
  for (const AnimationFigure::Frame& frame : figure.frames) {
    for (const OverlayFigure& panel : frame.panels) {
      for (const KeypointsPx* kp : {&panel.overlay.fitted_keypoints_px, &panel.overlay.truth_keypoints_px}) {
        for (const auto& p : *kp) {
          if (!p) continue;
          x0 = std::min(x0, p->x()), y0 = std::min(y0, p->y());
          x1 = std::max(x1, p->x()), y1 = std::max(y1, p->y());
        }
      }
    }
  }
  if (x1 < x0) return {0, 0, width, height};  // no keypoint: the whole view
  const int left = std::clamp(static_cast<int>(std::floor(x0)) - margin_px, 0, width - 1);
  const int top = std::clamp(static_cast<int>(std::floor(y0)) - margin_px, 0, height - 1);
  const int right = std::clamp(static_cast<int>(std::ceil(x1)) + margin_px, left + 1, width);
  const int bottom = std::clamp(static_cast<int>(std::ceil(y1)) + margin_px, top + 1, height);
  return {left, top, right - left, bottom - top};
}

}  // namespace

ImageRgb8 DrawSkeletonOverlay(const OverlayInputs& in) {
  HANDFIT_CHECK(in.image != nullptr, "skeleton overlay: no image");
  cv::Mat bgr = ToBgrMat(*in.image, "skeleton overlay");
  DrawOverlay(bgr, in);
  return FromBgrMat(bgr);
}

void WriteSkeletonOverlayPng(const std::string& path, const OverlayInputs& in) {
  HANDFIT_CHECK(in.image != nullptr, "skeleton overlay " << path << ": no image");
  cv::Mat bgr = ToBgrMat(*in.image, "skeleton overlay " + path);
  DrawOverlay(bgr, in);
  if (!cv::imwrite(path, bgr)) throw std::runtime_error("skeleton overlay: cannot write " + path);
}

void WriteOverlayFigure(const std::filesystem::path& dir, const OverlayFigure& figure) {
  const std::filesystem::path path = dir / figure.png;
  std::filesystem::create_directories(path.parent_path());
  OverlayInputs inputs = figure.overlay;
  inputs.image = &figure.image;
  WriteSkeletonOverlayPng(path.string(), inputs);
}

std::string WriteAnimationFigure(const std::filesystem::path& dir, const AnimationFigure& figure) {
  HANDFIT_CHECK(!figure.frames.empty() && !figure.frames.front().panels.empty(),
                "animation " << figure.webp << ": no frames");
  const ImageRgb8& first = figure.frames.front().panels.front().image;
  constexpr int kMarginPx = 40;
  const cv::Rect crop = KeypointBounds(figure, first.width, first.height, kMarginPx);
  std::vector<ImageRgb8> frames;
  for (const AnimationFigure::Frame& frame : figure.frames) {
    HANDFIT_CHECK(frame.panels.size() == figure.frames.front().panels.size(),
                  "animation " << figure.webp << ": frames with " << frame.panels.size() << " and "
                               << figure.frames.front().panels.size() << " panels");
    std::vector<ImageRgb8> drawn;
    std::vector<Panel> panels;
    for (const OverlayFigure& p : frame.panels) {
      HANDFIT_CHECK(p.image.width == first.width && p.image.height == first.height,
                    "animation " << figure.webp << ": panels of " << p.image.width << "x" << p.image.height << " and "
                                 << first.width << "x" << first.height);
      cv::Mat bgr = ToBgrMat(p.image, "animation " + figure.webp);
      OverlayInputs unlabelled = p.overlay;
      unlabelled.label.clear();  // the panel's caption, drawn by ComposePanels inside the crop
      DrawOverlay(bgr, unlabelled);
      drawn.push_back(FromBgrMat(bgr(crop).clone()));
    }
    for (size_t k = 0; k < drawn.size(); ++k) panels.push_back({&drawn[k], frame.panels[k].overlay.label});
    frames.push_back(ComposePanels(panels, frame.title));
  }
  const std::filesystem::path path = dir / figure.webp;
  std::filesystem::create_directories(path.parent_path());
  WriteAnimatedWebp(path.string(), frames, figure.frame_ms);
  return "Cropped to the hand: every frame shows the same " + std::to_string(crop.width) + " x " +
         std::to_string(crop.height) + " px of the " + std::to_string(first.width) + " x " +
         std::to_string(first.height) + " left view, the rectangle around every keypoint of every frame with a " +
         std::to_string(kMarginPx) + " px margin.";
}

}  // namespace handfit
