# Synthetic stereo pairs (no GL) shared by the vision tests.
add_library(handfit_vision_synthetic STATIC synthetic_stereo.cc)
target_link_libraries(handfit_vision_synthetic PUBLIC handfit::vision handfit::core)
handfit_target_options(handfit_vision_synthetic)

handfit_add_test(NAME vision/calibration_io_test SRCS calibration_io_test.cc LIBS handfit::vision)
handfit_add_test(NAME vision/storage_syntax_test SRCS storage_syntax_test.cc LIBS handfit::vision)
handfit_add_test(NAME vision/triangulation_test SRCS triangulation_test.cc LIBS handfit::vision)
handfit_add_test(NAME vision/marker_detection_test SRCS marker_detection_test.cc LIBS handfit_vision_synthetic)
handfit_add_test(NAME vision/stereo_markers_test SRCS stereo_markers_test.cc LIBS handfit_vision_synthetic)
if(HANDFIT_GL_TESTS AND TARGET handfit_scenes)
  handfit_add_test(NAME vision/stereo_markers_gltest SRCS stereo_markers_gltest.cc
    LIBS handfit_vision_synthetic handfit::scenes ${OpenCV_LIBS})
endif()
handfit_add_test(NAME vision/cmd_detect_test SRCS cmd_detect_test.cc LIBS handfit_vision_synthetic ${OpenCV_LIBS})
handfit_add_test(NAME vision/fit_overlay_test SRCS fit_overlay_test.cc LIBS handfit::vision)
