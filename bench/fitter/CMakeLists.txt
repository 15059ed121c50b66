handfit_add_bench(NAME fitter_bench SRCS fitter_bench.cc LIBS handfit::fitter)
handfit_add_bench(NAME hands_bench SRCS hands_bench.cc LIBS handfit::fitter)
