# handfit_vision: marker detection, calibration files, triangulation, image I/O (OpenCV and
# libpng PRIVATE).
find_package(PNG REQUIRED)
handfit_add_library(NAME handfit_vision
  SRCS calibration_io.cc marker_detection.cc triangulation.cc stereo_markers.cc image_io.cc png_decode.cc
  PUBLIC handfit::core
  PRIVATE ${OpenCV_LIBS} PNG::PNG)
target_include_directories(handfit_vision SYSTEM PRIVATE ${OpenCV_INCLUDE_DIRS})
