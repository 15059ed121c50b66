# handfit_silhouette: hand segmentation and the silhouette refinement (docs/silhouette.md).
handfit_add_library(NAME handfit_silhouette
  SRCS hand_segmentation.cc silhouette_refine.cc
  PUBLIC handfit::core handfit::hand handfit::fitter handfit::renderer
  PRIVATE ${OpenCV_LIBS})
# Two files, one of them heavy (its own Eigen code): nothing shared to gain from a unity batch.
set_target_properties(handfit_silhouette PROPERTIES UNITY_BUILD OFF)
target_include_directories(handfit_silhouette SYSTEM PRIVATE ${OpenCV_INCLUDE_DIRS})
