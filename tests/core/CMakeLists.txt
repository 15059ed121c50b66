handfit_add_test(NAME core/camera_test SRCS camera_test.cc LIBS handfit::core)
handfit_add_test(NAME core/marker_set_test SRCS marker_set_test.cc LIBS handfit::core)
handfit_add_test(NAME core/output_file_test SRCS output_file_test.cc LIBS handfit::core)
handfit_add_test(NAME core/json_io_test SRCS json_io_test.cc LIBS handfit::core)
