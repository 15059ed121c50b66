# Scene and rig files, their loader, and the "render a scene" pipeline (views + ground truth).
handfit_add_library(NAME handfit_scenes
  SRCS scene.cc render_scene.cc
  PUBLIC handfit::renderer handfit::hand
  PRIVATE handfit::vision ${OpenCV_LIBS})
target_include_directories(handfit_scenes SYSTEM PRIVATE ${OpenCV_INCLUDE_DIRS})
