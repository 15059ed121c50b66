handfit_add_library(NAME handfit_fitter
  SRCS fitter.cc fit_json.cc pose_prior.cc refine.cc ray_refine.cc solution_functions.cc tracker.cc
  PUBLIC handfit::hand
  PRIVATE Ceres::ceres)
