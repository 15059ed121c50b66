# handfit_vision: marker detection, calibration files, triangulation, image I/O (OpenCV and
# libpng PRIVATE); libwebp's animation encoder and demuxer (animated WebP, vision/animation_io.h).
find_package(PNG REQUIRED)
pkg_check_modules(WEBPMUX REQUIRED IMPORTED_TARGET libwebpmux libwebpdemux)
handfit_add_library(NAME handfit_vision
  SRCS calibration_io.cc marker_detection.cc triangulation.cc stereo_markers.cc image_io.cc png_decode.cc
       input_checks.cc fit_overlay.cc animation_io.cc
  PUBLIC handfit::core
  PRIVATE ${OpenCV_LIBS} PNG::PNG PkgConfig::WEBPMUX)
target_include_directories(handfit_vision SYSTEM PRIVATE ${OpenCV_INCLUDE_DIRS})
