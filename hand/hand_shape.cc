#include "hand/hand_shape.h"

#include <cmath>
#include <string>
#include <utility>

#include "core/check.h"

namespace handfit {
namespace {

// The paper's Appendix A straight MP-to-tip lengths (mm) and the phalanx proportions along them.
constexpr std::array<double, kNumFingers> kMpToTipMm = {60.0, 88.0, 103.9, 93.0, 77.0};
constexpr std::array<double, 3> kFingerProportions = {0.50, 0.30, 0.20};
constexpr std::array<double, 2> kThumbProportions = {0.55, 0.45};
constexpr double kThumbMetacarpalMm = 46.0;

struct Range {
  double lo, hi;
};

bool Inside(double value, Range range) { return std::isfinite(value) && value >= range.lo && value <= range.hi; }

// `field()` builds the field's name only for the message: the check runs on every sampled hand.
template <typename Name>
void CheckIn(double value, Range range, const Name& field, const char* unit) {
  if (Inside(value, range)) return;
  HANDFIT_CHECK(false, "hand shape: " << field() << " = " << value << " " << unit << " outside [" << range.lo << ", "
                                      << range.hi << "] " << unit);
}

template <typename Name>
void CheckPoint(const Eigen::Vector3d& p, Range x, Range y, Range z, const Name& field) {
  CheckIn(
      p.x(), x, [&] { return field() + "[0] (x)"; }, "mm");
  CheckIn(
      p.y(), y, [&] { return field() + "[1] (y)"; }, "mm");
  CheckIn(
      p.z(), z, [&] { return field() + "[2] (z)"; }, "mm");
}

// Admissible phalanx lengths (mm), docs/conventions.md "Hand shape".
constexpr std::array<std::array<Range, 3>, 2> kPhalanxRanges = {{
    {{{25, 70}, {15, 50}, {12, 45}}},  // thumb: metacarpal, proximal, distal
    {{{20, 70}, {12, 45}, {8, 35}}},   // fingers II-V: proximal, middle, distal
}};
constexpr std::array<const char*, 3> kThumbPhalanxNames = {"metacarpal", "proximal", "distal"};
constexpr std::array<const char*, 3> kFingerPhalanxNames = {"proximal", "middle", "distal"};

}  // namespace

HandShape HandShape::Default() {
  HandShape s;
  s.phalanx_mm[0] = {kThumbMetacarpalMm, kMpToTipMm[0] * kThumbProportions[0], kMpToTipMm[0] * kThumbProportions[1]};
  for (int f = 1; f < kNumFingers; ++f) {
    for (int j = 0; j < 3; ++j) s.phalanx_mm[f][j] = kMpToTipMm[f] * kFingerProportions[j];
  }
  s.cmc_in_wrist = {Eigen::Vector3d(24, 6, 20), Eigen::Vector3d(8, 0, 14), Eigen::Vector3d(8, 0, 0),
                    Eigen::Vector3d(8, 0, -12), Eigen::Vector3d(8, 0, -22)};
  s.mcp_in_wrist = {Eigen::Vector3d(0, 0, 0), Eigen::Vector3d(90, 0, 22), Eigen::Vector3d(94, 0, 0),
                    Eigen::Vector3d(89, 0, -19), Eigen::Vector3d(80, 0, -36)};
  s.thumb_base_yaw_deg = -10.0;
  s.palm_width_mm = 80.0;
  s.palm_length_mm = 103.0;
  s.wrist_marker_in_wrist = Eigen::Vector3d(0, 14, 0);
  s.palm_marker_in_wrist = Eigen::Vector3d(50, 14, -2);
  s.tip_marker_offset_mm = 5.0;
  return s;
}

double HandShape::FingerLengthMm(Finger f) const {
  const std::array<double, 3>& p = phalanx_mm[FingerIndex(f)];
  return f == Finger::kThumb ? p[1] + p[2] : p[0] + p[1] + p[2];
}

void HandShape::Check() const {
  for (Finger f : kAllFingers) {
    const int i = FingerIndex(f);
    const bool thumb = f == Finger::kThumb;
    for (int j = 0; j < 3; ++j) {
      CheckIn(
          phalanx_mm[i][j], kPhalanxRanges[thumb ? 0 : 1][j],
          [&] {
            return "phalanges_mm." + FingerName(f) + "[" + std::to_string(j) + "] (" +
                   (thumb ? kThumbPhalanxNames : kFingerPhalanxNames)[j] + ")";
          },
          "mm");
    }
  }
  CheckPoint(cmc_in_wrist[0], {0, 60}, {-10, 30}, {0, 50}, [] { return std::string("cmc_in_wrist_mm.thumb"); });
  for (Finger f : {Finger::kIndex, Finger::kMiddle, Finger::kRing, Finger::kLittle}) {
    const int i = FingerIndex(f);
    const std::string& name = FingerName(f);
    CheckPoint(cmc_in_wrist[i], {-10, 40}, {-20, 20}, {-60, 50}, [&] { return "cmc_in_wrist_mm." + name; });
    CheckPoint(mcp_in_wrist[i], {50, 140}, {-20, 20}, {-70, 60}, [&] { return "mcp_in_wrist_mm." + name; });
    HANDFIT_CHECK(mcp_in_wrist[i].x() - cmc_in_wrist[i].x() >= 20.0,
                  "hand shape: the " << name << " metacarpal runs " << mcp_in_wrist[i].x() - cmc_in_wrist[i].x()
                                     << " mm along x (mcp_in_wrist_mm." << name << " x minus cmc_in_wrist_mm." << name
                                     << " x); it must be at least 20 mm");
  }
  HANDFIT_CHECK(
      mcp_in_wrist[0].isZero(0.0),
      "hand shape: mcp_in_wrist_mm.thumb must be absent or [0, 0, 0] (the thumb's MP joint follows from its chain)");
  const Eigen::Vector3d& middle = mcp_in_wrist[FingerIndex(Finger::kMiddle)];
  HANDFIT_CHECK(middle.y() == 0.0 && middle.z() == 0.0,
                "hand shape: mcp_in_wrist_mm.middle = [" << middle.x() << ", " << middle.y() << ", " << middle.z()
                                                         << "] must be [x, 0, 0]: it defines the wrist frame's x axis");
  HANDFIT_CHECK(
      mcp_in_wrist[FingerIndex(Finger::kIndex)].y() == 0.0,
      "hand shape: mcp_in_wrist_mm.index y = " << mcp_in_wrist[FingerIndex(Finger::kIndex)].y()
                                               << " must be 0: the index MP joint fixes the wrist frame's roll");
  const double zi = mcp_in_wrist[1].z(), zr = mcp_in_wrist[3].z(), zl = mcp_in_wrist[4].z();
  HANDFIT_CHECK(zi >= 5.0 && zr <= -5.0 && zl <= zr - 5.0,
                "hand shape: MP joints out of order across the palm (z of mcp_in_wrist_mm.index = "
                    << zi << ", ring = " << zr << ", little = " << zl
                    << " mm): a right hand has index > 0 > ring > little along z, at least 5 mm apart");
  CheckIn(
      thumb_base_yaw_deg, {-60, 40}, [] { return std::string("thumb_base_yaw_deg"); }, "deg");
  CheckIn(
      palm_width_mm, {50, 120}, [] { return std::string("palm_width_mm"); }, "mm");
  CheckIn(
      palm_length_mm, {60, 160}, [] { return std::string("palm_length_mm"); }, "mm");
  HANDFIT_CHECK(palm_width_mm >= zi - zl + 10.0,
                "hand shape: palm_width_mm = " << palm_width_mm << " is narrower than the MP joints' spread ("
                                               << zi - zl << " mm) plus 10 mm");
  HANDFIT_CHECK(palm_length_mm >= middle.x() + 5.0,
                "hand shape: palm_length_mm = " << palm_length_mm << " ends before the middle MP joint (x = "
                                                << middle.x() << " mm) plus 5 mm");
  CheckPoint(wrist_marker_in_wrist, {-30, 30}, {5, 30}, {-30, 30}, [] { return std::string("marker_sites_mm.wrist"); });
  CheckPoint(palm_marker_in_wrist, {20, 100}, {5, 30}, {-40, 30}, [] { return std::string("marker_sites_mm.palm"); });
  HANDFIT_CHECK(palm_marker_in_wrist.x() - wrist_marker_in_wrist.x() >= 20.0,
                "hand shape: marker_sites_mm.palm must lie at least 20 mm distal of marker_sites_mm.wrist (x: "
                    << wrist_marker_in_wrist.x() << " -> " << palm_marker_in_wrist.x() << " mm)");
  CheckIn(
      tip_marker_offset_mm, {0, 50}, [] { return std::string("marker_sites_mm.tip_offset"); }, "mm");
}

namespace {

// The MP joint coordinates in the shape vector: (finger, axis) pairs.
constexpr std::array<std::pair<int, int>, 9> kMcpDims = {
    {{1, 0}, {1, 2}, {2, 0}, {3, 0}, {3, 1}, {3, 2}, {4, 0}, {4, 1}, {4, 2}}};
constexpr std::array<const char*, 3> kAxis = {"x", "y", "z"};

}  // namespace

const std::array<std::string, kNumShapeDims>& ShapeDimNames() {
  static const std::array<std::string, kNumShapeDims> names = [] {
    std::array<std::string, kNumShapeDims> n;
    int k = 0;
    for (Finger f : kAllFingers) {
      for (int j = 0; j < 3; ++j) {
        n[k++] = FingerName(f) + "." + (f == Finger::kThumb ? kThumbPhalanxNames : kFingerPhalanxNames)[j] + "_mm";
      }
    }
    for (Finger f : kAllFingers) {
      for (int a = 0; a < 3; ++a) n[k++] = "cmc." + FingerName(f) + "." + kAxis[a] + "_mm";
    }
    for (const auto& [f, a] : kMcpDims) n[k++] = "mcp." + FingerName(static_cast<Finger>(f)) + "." + kAxis[a] + "_mm";
    n[k++] = "thumb_base_yaw_deg";
    n[k++] = "palm_width_mm";
    n[k++] = "palm_length_mm";
    for (const char* site : {"wrist", "palm"}) {
      for (int a = 0; a < 3; ++a) n[k++] = std::string("site.") + site + "." + kAxis[a] + "_mm";
    }
    n[k++] = "tip_offset_mm";
    return n;
  }();
  return names;
}

ShapeVector ShapeToVector(const HandShape& s) {
  ShapeVector v;
  int k = 0;
  for (int f = 0; f < kNumFingers; ++f) {
    for (int j = 0; j < 3; ++j) v[k++] = s.phalanx_mm[f][j];
  }
  for (int f = 0; f < kNumFingers; ++f) {
    for (int a = 0; a < 3; ++a) v[k++] = s.cmc_in_wrist[f][a];
  }
  for (const auto& [f, a] : kMcpDims) v[k++] = s.mcp_in_wrist[f][a];
  v[k++] = s.thumb_base_yaw_deg;
  v[k++] = s.palm_width_mm;
  v[k++] = s.palm_length_mm;
  for (int a = 0; a < 3; ++a) v[k++] = s.wrist_marker_in_wrist[a];
  for (int a = 0; a < 3; ++a) v[k++] = s.palm_marker_in_wrist[a];
  v[k++] = s.tip_marker_offset_mm;
  return v;
}

HandShape ShapeFromVector(const ShapeVector& v) {
  HandShape s;
  int k = 0;
  for (int f = 0; f < kNumFingers; ++f) {
    for (int j = 0; j < 3; ++j) s.phalanx_mm[f][j] = v[k++];
  }
  for (int f = 0; f < kNumFingers; ++f) {
    for (int a = 0; a < 3; ++a) s.cmc_in_wrist[f][a] = v[k++];
  }
  for (auto& p : s.mcp_in_wrist) p.setZero();
  for (const auto& [f, a] : kMcpDims) s.mcp_in_wrist[f][a] = v[k++];
  s.thumb_base_yaw_deg = v[k++];
  s.palm_width_mm = v[k++];
  s.palm_length_mm = v[k++];
  for (int a = 0; a < 3; ++a) s.wrist_marker_in_wrist[a] = v[k++];
  for (int a = 0; a < 3; ++a) s.palm_marker_in_wrist[a] = v[k++];
  s.tip_marker_offset_mm = v[k++];
  return s;
}

bool operator==(const HandShape& a, const HandShape& b) {
  return a.phalanx_mm == b.phalanx_mm && a.cmc_in_wrist == b.cmc_in_wrist && a.mcp_in_wrist == b.mcp_in_wrist &&
         a.thumb_base_yaw_deg == b.thumb_base_yaw_deg && a.palm_width_mm == b.palm_width_mm &&
         a.palm_length_mm == b.palm_length_mm && a.wrist_marker_in_wrist == b.wrist_marker_in_wrist &&
         a.palm_marker_in_wrist == b.palm_marker_in_wrist && a.tip_marker_offset_mm == b.tip_marker_offset_mm;
}

}  // namespace handfit
