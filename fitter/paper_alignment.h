#pragma once
// The paper's alignment measure as a number, for analysis (the report's "Gestures under rigid
// motions" section): U of Eq. (13) at a given wrist rotation, with the initial model of §4.3.

#include <Eigen/Core>

#include "core/marker_set.h"
#include "hand/hand_model.h"

namespace handfit {

// U (Eq. 13: the weighted volumes of Eq. 12, middle finger 1, index, ring and little 0.25) of the
// markers (mm, any frame) for the world-from-wrist rotation `world_from_wrist`, the wrist placed on
// marker a. Needs the wrist marker; a missing tip's term is left out. Throws std::invalid_argument
// when the wrist marker is missing.
double PaperAlignmentMeasure(const HandModel& model, const MarkerSet& markers, const Eigen::Matrix3d& world_from_wrist);

}  // namespace handfit
