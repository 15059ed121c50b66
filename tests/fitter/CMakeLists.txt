handfit_add_test(NAME fitter/fitter_test SRCS fitter_test.cc LIBS handfit::fitter)
