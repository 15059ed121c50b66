#pragma once
// The MAP fit under a pose prior (FitOptions::pose_prior), shared by HandFitter::Fit (the markers'
// points) and FitWithRays (points and one-view rays): the prior in the solver's units, the two
// starts, and the gate that drops a prior the markers contradict.

#include <functional>
#include <sstream>

#include "fitter/fitter.h"
#include "fitter/refine.h"

namespace handfit {

// `prior` as the least squares' ParameterPrior in the model's units (markers / s): the mean's
// translation / s, its information s^2 x (the error scales by s), the noise / s; W = sqrt(D) V^T of
// the eigen-decomposition of noise^2 x information. Throws std::invalid_argument for a mean that
// violates the model's constraints.
ParameterPrior ToParameterPrior(const HandModel& model, const PosePrior& prior, double s);

struct PosePriorFit {
  LeastSquaresFit ls;  // the MAP; its final_cost includes the prior's term
  bool rejected = false;
  double chi2 = 0.0;
  int iterations = 0;
};

// The least squares of some marker residuals from `start` with `prior` added (its cost in mm^2,
// like the markers').
using PriorSolve = std::function<LeastSquaresFit(const ReducedPose& start, const ParameterPrior& prior)>;

// The MAP under `prior`, from `plain` (the same residuals' fit without it) and from the prior's mean
// (within the limits); the lower posterior cost wins. Gate: chi2 = 2 (the MAP's marker cost -
// plain's) / noise^2, rejected above gate_chi2 (or when not finite). Noise in the model's units.
PosePriorFit MapUnderPosePrior(const HandModel& model, const PriorSolve& solve, const ParameterPrior& prior,
                               double marker_noise, double gate_chi2, const LeastSquaresFit& plain);

// Appends the prior's outcome to a fit's message ("pose prior: chi2 X", or "pose prior rejected: ...";
// after "; " when the message already has something).
void AppendPosePriorOutcome(const FitResult& result, double gate_chi2, std::ostringstream* msg);

}  // namespace handfit
