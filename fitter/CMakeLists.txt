# handfit_fitter: the hand fitted to seven 3-D markers (Lien & Huang 1998 §2-3) and beyond it.
handfit_add_library(NAME handfit_fitter
  SRCS fitter.cc wrist_fit.cc paper_alignment.cc finger_fit.cc finger_prior.cc fit_options.cc fit_json.cc
       marker_plausibility.cc pose_prior.cc refine.cc ray_refine.cc solution_functions.cc tracker.cc hand_scale.cc
       calibration.cc
  PUBLIC handfit::hand
  PRIVATE Ceres::ceres)
# One file per translation unit: its sources' time goes to their own code generation (Ceres
# autodiff, the solution functions), which a unity batch does not share (156 CPU-s per file,
# 161 in two batches), and the files compile in parallel.
set_target_properties(handfit_fitter PROPERTIES UNITY_BUILD OFF)
