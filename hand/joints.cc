#include "hand/joints.h"

namespace handfit {

const std::string& FingerName(Finger f) {
  static const std::array<std::string, kNumFingers> kNames = {"thumb", "index", "middle", "ring", "little"};
  return kNames[static_cast<int>(f)];
}

const std::array<std::string, kNumDofs>& DofNames() {
  static const std::array<std::string, kNumDofs> kNames = {
      "wrist_tx",        "wrist_ty",       "wrist_tz",       "wrist_rx",        "wrist_ry",       "wrist_rz",
      "thumb_cmc_rot",   "thumb_cmc_flex", "thumb_mcp_abd",  "thumb_mcp_flex",  "thumb_ip",       "index_mcp_abd",
      "index_mcp_flex",  "index_pip",      "index_dip",      "middle_mcp_abd",  "middle_mcp_flex", "middle_pip",
      "middle_dip",      "ring_mcp_abd",   "ring_mcp_flex",  "ring_pip",        "ring_dip",       "little_mcp_abd",
      "little_mcp_flex", "little_pip",     "little_dip"};
  return kNames;
}

int DofFromName(const std::string& name) {
  const auto& names = DofNames();
  for (int i = 0; i < kNumDofs; ++i) {
    if (names[i] == name) return i;
  }
  return -1;
}

const std::array<std::string, kNumKeypoints>& KeypointNames() {
  static const std::array<std::string, kNumKeypoints> kNames = {
      "wrist",      "thumb_cmc",  "thumb_mcp",  "thumb_ip",   "thumb_tip",  "index_mcp", "index_pip",
      "index_dip",  "index_tip",  "middle_mcp", "middle_pip", "middle_dip", "middle_tip", "ring_mcp",
      "ring_pip",   "ring_dip",   "ring_tip",   "little_mcp", "little_pip", "little_dip", "little_tip"};
  return kNames;
}

}  // namespace handfit
