handfit_add_bench(NAME dataset_bench SRCS dataset_bench.cc LIBS handfit::dataset)
