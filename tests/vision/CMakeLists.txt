handfit_add_test(NAME vision/calibration_io_test SRCS calibration_io_test.cc LIBS handfit::vision)
