// PaperAlignmentMeasure (fitter/paper_alignment.h).

#include "fitter/paper_alignment.h"

#include "core/check.h"
#include "fitter/fit_state.h"
#include "fitter/wrist_fit.h"

namespace handfit {

double PaperAlignmentMeasure(const HandModel& model, const MarkerSet& markers,
                             const Eigen::Matrix3d& world_from_wrist) {
  HANDFIT_CHECK(markers.position_mm[kWristMarker].has_value(), "alignment measure: the wrist marker is needed");
  internal::Measured m;
  for (int i = 0; i < kNumMarkers; ++i) {
    m.present[i] = markers.position_mm[i].has_value() && markers.position_mm[i]->allFinite();
    if (m.present[i]) m.p[i] = *markers.position_mm[i];
  }
  const internal::WristSolver solver(model, internal::InitialPose(ReducedLimits(model)));
  return solver.AlignmentMeasure(m, world_from_wrist);
}

}  // namespace handfit
