handfit_add_bench(NAME fitter_bench SRCS fitter_bench.cc LIBS handfit::fitter)
