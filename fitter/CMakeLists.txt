# handfit_fitter: the hand fitted to seven 3-D markers (Lien & Huang 1998 §2-3) and beyond it.
handfit_add_library(NAME handfit_fitter
  SRCS fitter.cc wrist_fit.cc paper_alignment.cc finger_fit.cc finger_prior.cc fit_options.cc fit_json.cc
       marker_plausibility.cc pose_prior.cc refine.cc ray_refine.cc solution_functions.cc tracker.cc hand_scale.cc
       calibration.cc
  PUBLIC handfit::hand
  PRIVATE Ceres::ceres)
