# handfit_core: units, seeded RNG, images, the camera model, the marker palette and marker-set format, checks.
handfit_add_library(NAME handfit_core
  SRCS camera.cc image_limits.cc input_file.cc json_io.cc malloc_tuning.cc marker_set.cc output_file.cc parse_number.cc palette.cc
  PUBLIC Eigen3::Eigen nlohmann_json::nlohmann_json)
