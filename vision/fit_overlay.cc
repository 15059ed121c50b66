// DrawStereoOverlay (vision/fit_overlay.h).

#include "vision/fit_overlay.h"

#include <cmath>
#include <cstring>

#include <opencv2/core.hpp>
#include <opencv2/imgproc.hpp>

#include "core/check.h"
#include "vision/calibration_io.h"

namespace handfit {
namespace {

// BGR colours per bone group: thumb, index, middle, ring, little, palm.
const std::array<cv::Scalar, 6> kGroupBgr = {cv::Scalar(60, 60, 255),  cv::Scalar(60, 220, 60),
                                             cv::Scalar(255, 160, 40), cv::Scalar(40, 220, 255),
                                             cv::Scalar(230, 80, 230), cv::Scalar(220, 220, 220)};
const cv::Scalar kGuessedBgr(150, 150, 150);
const cv::Scalar kWhite(255, 255, 255);
const cv::Scalar kBlack(0, 0, 0);

constexpr int kShift = 4;  // sub-pixel drawing: coordinates in 1/16 px
constexpr int kLineHeightPx = 18;

cv::Point Fixed(const Eigen::Vector2d& p, int x_offset) {
  return {static_cast<int>(std::lround((p.x() + x_offset) * 16)), static_cast<int>(std::lround(p.y() * 16))};
}

cv::Point Whole(const Eigen::Vector2d& p, int x_offset) {
  return {static_cast<int>(std::lround(p.x())) + x_offset, static_cast<int>(std::lround(p.y()))};
}

cv::Scalar Bgr(const std::array<uint8_t, 3>& rgb) { return cv::Scalar(rgb[2], rgb[1], rgb[0]); }

// Text with a dark outline, readable on any background.
void Label(cv::Mat& canvas, const std::string& text, cv::Point at, double scale, const cv::Scalar& colour) {
  cv::putText(canvas, text, at, cv::FONT_HERSHEY_SIMPLEX, scale, kBlack, 3, cv::LINE_AA);
  cv::putText(canvas, text, at, cv::FONT_HERSHEY_SIMPLEX, scale, colour, 1, cv::LINE_AA);
}

// A dashed segment: 6 px on, 6 px off (the anti-aliased caps of a 2 px line take about 1 px of
// each gap's ends, so the background shows between the dashes).
void DashedLine(cv::Mat& canvas, const Eigen::Vector2d& a, const Eigen::Vector2d& b, int x_offset,
                const cv::Scalar& colour, int thickness) {
  const double length = (b - a).norm();
  const int dashes = std::max(1, static_cast<int>(length / 12.0));
  for (int k = 0; k < dashes; ++k) {
    const Eigen::Vector2d p = a + (b - a) * (k / static_cast<double>(dashes));
    const Eigen::Vector2d q = a + (b - a) * std::min(1.0, (k + 0.5) / dashes);
    cv::line(canvas, Fixed(p, x_offset), Fixed(q, x_offset), colour, thickness, cv::LINE_AA, kShift);
  }
}

// The view's camera and where its image sits on the canvas.
struct View {
  const CameraIntrinsics* camera;
  Eigen::Isometry3d cam_from_cam1;
  int x_offset;
};

std::optional<Eigen::Vector2d> ProjectIn(const View& view, const Eigen::Vector3d& p_in_cam1) {
  return ProjectToPixel(*view.camera, view.cam_from_cam1 * p_in_cam1);
}

void DrawSkeleton(cv::Mat& canvas, const OverlaySkeleton& skeleton, const View& view, bool truth) {
  std::vector<std::optional<Eigen::Vector2d>> px;
  for (const Eigen::Vector3d& p : skeleton.points_in_cam1) px.push_back(ProjectIn(view, p));
  for (const OverlaySkeleton::Bone& bone : skeleton.bones) {
    const auto& a = px[static_cast<size_t>(bone.from)];
    const auto& b = px[static_cast<size_t>(bone.to)];
    if (!a || !b) continue;
    if (truth) {
      cv::line(canvas, Fixed(*a, view.x_offset), Fixed(*b, view.x_offset), kWhite, 1, cv::LINE_AA, kShift);
    } else if (bone.guessed) {
      DashedLine(canvas, *a, *b, view.x_offset, kGuessedBgr, 2);
    } else {
      cv::line(canvas, Fixed(*a, view.x_offset), Fixed(*b, view.x_offset), kGroupBgr[static_cast<size_t>(bone.group)],
               2, cv::LINE_AA, kShift);
    }
  }
  if (truth) return;
  for (const auto& p : px) {
    if (p) cv::circle(canvas, Fixed(*p, view.x_offset), 2 * 16, kWhite, -1, cv::LINE_AA, kShift);
  }
  for (const auto& m : skeleton.markers_in_cam1) {
    if (!m) continue;
    if (const auto p = ProjectIn(view, *m)) {
      cv::drawMarker(canvas, Whole(*p, view.x_offset), kWhite, cv::MARKER_DIAMOND, 9, 1, cv::LINE_AA);
    }
  }
}

// The epipolar curve of a left pixel in the right view: the camera-1 ray through it, sampled in
// depth and projected through camera 2's lens model.
void DrawEpipolarCurve(cv::Mat& canvas, const StereoCalibration& calibration, const Eigen::Vector2d& left_px,
                       const View& right, const cv::Scalar& colour) {
  const Eigen::Vector2d xy = PixelToNormalized(calibration.camera1, left_px);
  const Eigen::Vector3d direction(xy.x(), xy.y(), 1.0);
  std::vector<cv::Point> curve;
  for (double depth_mm = 50.0; depth_mm < 5000.0; depth_mm *= 1.05) {
    const auto p = ProjectIn(right, direction * depth_mm);
    if (!p || p->x() < -1e4 || p->x() > 1e4 || p->y() < -1e4 || p->y() > 1e4) continue;
    curve.push_back(Fixed(*p, right.x_offset));
  }
  if (curve.size() >= 2) cv::polylines(canvas, curve, false, colour, 1, cv::LINE_AA, kShift);
}

void DrawDetections(cv::Mat& canvas, const OverlayInput& in, const Palette& palette, const View& left,
                    const View& right) {
  const StereoMarkers& d = *in.detection;
  for (int m = 0; m < kNumMarkers; ++m) {
    const cv::Scalar colour = Bgr(palette[m].srgb);
    for (const auto& [view, detection] :
         {std::pair{&left, &d.left.markers[m]}, std::pair{&right, &d.right.markers[m]}}) {
      for (const BlobCandidate& c : detection->candidates) {
        cv::circle(canvas, Fixed(c.centroid_px, view->x_offset), static_cast<int>(std::lround(c.radius_px * 16)),
                   kGuessedBgr, 1, cv::LINE_AA, kShift);
      }
    }
    const MarkerDiagnostics& diag = d.diagnostics[m];
    const std::string name = StrCat(palette[m].letter, " ", palette[m].name);
    const bool one_view = diag.left_px.has_value() != diag.right_px.has_value();
    for (const auto& [view, px, radius] : {std::tuple{&left, diag.left_px, diag.left_radius_px},
                                           std::tuple{&right, diag.right_px, diag.right_radius_px}}) {
      if (!px) continue;
      cv::circle(canvas, Fixed(*px, view->x_offset), static_cast<int>(std::lround(std::max(radius, 3.0) * 16 + 32)),
                 colour, 2, cv::LINE_AA, kShift);
      Label(canvas, one_view ? name + " (one view)" : name, Whole(*px, view->x_offset) + cv::Point(8, -8), 0.45,
            colour);
    }
    if (diag.left_px && diag.right_px) {
      DrawEpipolarCurve(canvas, *in.calibration, *diag.left_px, right, colour);
      cv::line(canvas, Fixed(*diag.left_px, left.x_offset), Fixed(*diag.right_px, right.x_offset), colour, 1,
               cv::LINE_AA, kShift);
    }
  }
}

// The title's lines, wrapped to the canvas width (Hershey simplex at 0.5: about 9 px a character).
std::vector<std::string> Wrapped(const std::string& text, int width_px) {
  const size_t per_line = static_cast<size_t>(std::max(20, width_px / 9));
  std::vector<std::string> lines;
  std::string line;
  size_t start = 0;
  while (start < text.size()) {
    size_t end = text.find(' ', start);
    if (end == std::string::npos) end = text.size();
    const std::string word = text.substr(start, end - start);
    if (!line.empty() && line.size() + 1 + word.size() > per_line) {
      lines.push_back(line);
      line.clear();
    }
    line += (line.empty() ? "" : " ") + word;
    start = end + 1;
  }
  if (!line.empty()) lines.push_back(line);
  return lines;
}

cv::Mat ToBgr(const ImageRgb8& image) {
  cv::Mat rgb(image.height, image.width, CV_8UC3, const_cast<uint8_t*>(image.data.data()));
  cv::Mat bgr;
  cv::cvtColor(rgb, bgr, cv::COLOR_RGB2BGR);
  return bgr;
}

int TitleBandPx(const std::vector<std::string>& title) {
  return static_cast<int>(title.size()) * kLineHeightPx + (title.empty() ? 0 : 8);
}

void DrawTitle(cv::Mat& canvas, const std::vector<std::string>& title) {
  for (size_t k = 0; k < title.size(); ++k) {
    Label(canvas, title[k], cv::Point(8, 16 + static_cast<int>(k) * kLineHeightPx), 0.5, kWhite);
  }
}

ImageRgb8 FromBgr(const cv::Mat& canvas) {
  cv::Mat rgb;
  cv::cvtColor(canvas, rgb, cv::COLOR_BGR2RGB);
  ImageRgb8 out(rgb.cols, rgb.rows);
  for (int y = 0; y < rgb.rows; ++y) {
    std::memcpy(out.Pixel(0, y), rgb.ptr<uint8_t>(y), static_cast<size_t>(rgb.cols) * 3);
  }
  return out;
}

}  // namespace

ImageRgb8 ComposePanels(const std::vector<Panel>& panels, const std::string& title) {
  HANDFIT_CHECK(!panels.empty(), "compose: no panels");
  int width = 0;
  const int height = panels.front().image != nullptr ? panels.front().image->height : 0;
  for (const Panel& p : panels) {
    HANDFIT_CHECK(p.image != nullptr && !p.image->Empty() && p.image->height == height,
                  "compose: every panel needs an image of height " << height);
    width += p.image->width;
  }
  const std::vector<std::string> lines = title.empty() ? std::vector<std::string>{} : Wrapped(title, width - 16);
  const int band = TitleBandPx(lines);
  cv::Mat canvas(height + band, width, CV_8UC3, cv::Scalar(32, 32, 32));
  DrawTitle(canvas, lines);
  int x = 0;
  for (const Panel& p : panels) {
    ToBgr(*p.image).copyTo(canvas(cv::Rect(x, band, p.image->width, height)));
    if (!p.caption.empty()) Label(canvas, p.caption, cv::Point(x + 8, band + 20), 0.55, kWhite);
    x += p.image->width;
  }
  return FromBgr(canvas);
}

ImageRgb8 DrawStereoOverlay(const OverlayInput& in) {
  HANDFIT_CHECK(in.left != nullptr && in.right != nullptr && !in.left->Empty() && !in.right->Empty(),
                "overlay: both images are needed");
  HANDFIT_CHECK(in.calibration != nullptr, "overlay: the calibration is needed");
  CheckImageSizesMatch(*in.calibration, {in.left->width, in.left->height}, {in.right->width, in.right->height},
                       "overlay");
  const Palette& palette = in.palette != nullptr ? *in.palette : DefaultPalette();
  const int width = in.left->width + in.right->width;
  const std::vector<std::string> title = in.title.empty() ? std::vector<std::string>{} : Wrapped(in.title, width - 16);
  const int band = TitleBandPx(title);
  const int height = std::max(in.left->height, in.right->height) + band;
  cv::Mat canvas(height, width, CV_8UC3, cv::Scalar(32, 32, 32));
  ToBgr(*in.left).copyTo(canvas(cv::Rect(0, band, in.left->width, in.left->height)));
  ToBgr(*in.right).copyTo(canvas(cv::Rect(in.left->width, band, in.right->width, in.right->height)));
  DrawTitle(canvas, title);
  cv::Mat views = canvas(cv::Rect(0, band, width, height - band));
  const View left{&in.calibration->camera1, Eigen::Isometry3d::Identity(), 0};
  const View right{&in.calibration->camera2, in.calibration->Cam2FromCam1(), in.left->width};
  if (in.truth) {
    DrawSkeleton(views, *in.truth, left, true);
    DrawSkeleton(views, *in.truth, right, true);
  }
  if (in.detection != nullptr) DrawDetections(views, in, palette, left, right);
  if (in.fit) {
    DrawSkeleton(views, *in.fit, left, false);
    DrawSkeleton(views, *in.fit, right, false);
  }
  return FromBgr(canvas);
}

}  // namespace handfit
