# handfit_vision: marker detection, calibration files, triangulation, image I/O (OpenCV and
# libpng PRIVATE); libwebp's animation encoder and demuxer (animated WebP, vision/animation_io.h);
# libyaml and libxml2 check a calibration's syntax before OpenCV reads it (vision/storage_syntax.h).
find_package(PNG REQUIRED)
find_package(LibXml2 REQUIRED)
pkg_check_modules(WEBPMUX REQUIRED IMPORTED_TARGET libwebpmux libwebpdemux)
pkg_check_modules(YAML REQUIRED IMPORTED_TARGET yaml-0.1)
handfit_add_library(NAME handfit_vision
  SRCS calibration_io.cc marker_detection.cc triangulation.cc stereo_markers.cc image_io.cc png_decode.cc
       input_checks.cc fit_overlay.cc animation_io.cc storage_syntax.cc
  PUBLIC handfit::core
  PRIVATE ${OpenCV_LIBS} PNG::PNG PkgConfig::WEBPMUX PkgConfig::YAML LibXml2::LibXml2)
target_include_directories(handfit_vision SYSTEM PRIVATE ${OpenCV_INCLUDE_DIRS})
